"""Dock scenarios on the dynamic plant, calm and in weather from four directions; one table.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/weather_sweep.py     # scenarios/*.toml, shapes/*.toml
    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/weather_sweep.py --plant can --bus-drop 0.05 --bus-delay 0.05
    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/weather_sweep.py --kinematic-settings   # the MPC's defaults
    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/weather_sweep.py scenarios/small.toml --json out.jsonl

The MPC runs with ``MpcConfig.for_plant(plant, vessel)`` (what ``autoberth.dock`` uses), or with
the kinematic plant's defaults (``--kinematic-settings``).

Weather: a current of ``--current`` m/s running with a wind of ``--wind`` m/s from N, E, S and W,
NORSOK gusts seeded by ``--seed`` (docs/vessel-model.md, "Closed loop", was measured with the
defaults). ``--acc-r`` overrides the MPC's yaw-rate change weight and ``--cruise`` the vessel's
cruise speed, the two settings that docs/vessel-model.md measures. Runs one scenario at a time.
"""
from __future__ import annotations

import argparse
import dataclasses as dc
import glob
import json
import math
import sys
import time

import autoberth
from autoberth.bus.rig import BusFaults
from autoberth.control.mpc import MpcConfig
from autoberth.outputs.metrics import compute_metrics
from autoberth.scenario import Environment

DIRECTIONS = (("N", 0.0), ("E", 90.0), ("S", 180.0), ("W", 270.0))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", help="scenario files (default: scenarios/*.toml)")
    ap.add_argument("--wind", type=float, default=8.0, help="m/s (default 8)")
    ap.add_argument("--current", type=float, default=0.3, help="m/s, running with the wind (default 0.3)")
    ap.add_argument("--seed", type=int, default=1, help="gust seed (default 1)")
    ap.add_argument("--acc-r", type=float, default=None, help="MPC weight acc_r (default: MpcConfig's)")
    ap.add_argument("--cruise", type=float, default=None, help="vessel cruise speed m/s (default: the scenario's)")
    ap.add_argument("--vessel", default=None, help="vessel file (default: the shipped cranchi-e41)")
    ap.add_argument("--plant", default="dynamic", choices=("dynamic", "can"), help="default dynamic")
    ap.add_argument("--bus-drop", type=float, default=0.0, help="--plant can: frame loss probability")
    ap.add_argument("--bus-delay", type=float, default=0.0, help="--plant can: largest frame delay s")
    ap.add_argument("--kinematic-settings", action="store_true",
                    help="the MPC's kinematic-plant defaults instead of MpcConfig.for_plant")
    ap.add_argument("--weather", default="calm,N,E,S,W", help="comma-separated subset of calm,N,E,S,W")
    ap.add_argument("--json", default=None, help="also write one JSON line per run to this file")
    args = ap.parse_args(argv)
    files = args.scenarios or sorted(glob.glob("scenarios/*.toml")) + sorted(glob.glob("scenarios/shapes/*.toml"))
    config = MpcConfig() if args.kinematic_settings else MpcConfig.for_plant(args.plant, args.vessel)
    if args.acc_r is not None:
        config = dc.replace(config, weights={**config.weights, "acc_r": args.acc_r})
    bus = BusFaults(drop=args.bus_drop, delay=args.bus_delay) if args.plant == "can" else None
    wanted = args.weather.split(",")
    out = open(args.json, "w", encoding="utf-8") if args.json else None
    print("| scenario | weather | result | pos err m | heading err deg | min clearance m | time s | sim speed "
          "| mismatch RMS u, v, r |" + (" dropped / sent | max state age s |" if bus else ""))
    print("|---|---|---|---|---|---|---|---|---|" + ("---|---|" if bus else ""))
    ok = total = 0
    for path in files:
        base = autoberth.load_scenario(path)
        if args.cruise is not None:
            base = dc.replace(base, vessel=dc.replace(base.vessel, cruise_speed=args.cruise))
        for name, deg in (("calm", None), *DIRECTIONS):
            if name not in wanted:
                continue
            sc = base
            if deg is not None:
                frm = math.radians(deg)
                current = (-args.current * math.sin(frm), -args.current * math.cos(frm))
                sc = dc.replace(base, environment=Environment(current=current, wind=(args.wind, frm),
                                                              gusts=True, seed=args.seed))
            t0 = time.perf_counter()
            run = autoberth.simulate(sc, plant=args.plant, config=config, vessel=args.vessel, bus=bus)
            wall = time.perf_counter() - t0
            m = compute_metrics(run)
            good = m["docked"] and not m["collision"]
            ok, total = ok + good, total + 1
            print(f"| {base.name} | {name} | {'docked' if good else m['reason']} | "
                  f"{m['final_position_error_m']:.3f} | {m['final_heading_error_deg']:.2f} | "
                  f"{m['min_clearance_m']:.2f} | {run.t[-1]:.1f} | {run.t[-1] / wall:.0f}× | "
                  f"{', '.join(f'{x:.3f}' for x in m['velocity_mismatch']['rms'])} |" + (
                      f" {m['bus']['dropped_total']} / {sum(m['bus']['sent'].values())} | "
                      f"{m['bus']['max_state_age_s']:.3f} |" if bus else ""), flush=True)
            if out is not None:
                out.write(json.dumps({"scenario": base.name, "weather": name, "wall_s": wall, **{
                    k: m[k] for k in ("docked", "collision", "reason", "final_position_error_m",
                                      "final_heading_error_deg", "min_clearance_m", "environment", "rig",
                                      "velocity_mismatch", "time_to_dock_s")}, "t_end_s": float(run.t[-1]), "bus": (
                    {k: v for k, v in m["bus"].items() if k != "events"} if bus else None)}) + "\n")
    print(f"\n{ok} of {total} docked without contact", file=sys.stderr)
    if out is not None:
        out.close()
    return 0 if ok == total else 1


if __name__ == "__main__":
    raise SystemExit(main())
