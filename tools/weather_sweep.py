"""Dock scenarios on the dynamic plant, calm and in weather from four directions; one table.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/weather_sweep.py                  # scenarios/*.toml
    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/weather_sweep.py --acc-r 2000 --cruise 1.0
    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/weather_sweep.py scenarios/small.toml --json out.jsonl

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
from autoberth.metrics import compute_metrics
from autoberth.mpc import DEFAULT_WEIGHTS, MpcConfig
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
    ap.add_argument("--vessel", default=None, help="vessel file (default vessels/cranchi-e41.toml)")
    ap.add_argument("--json", default=None, help="also write one JSON line per run to this file")
    args = ap.parse_args(argv)
    files = args.scenarios or sorted(glob.glob("scenarios/*.toml"))
    weights = dict(DEFAULT_WEIGHTS)
    if args.acc_r is not None:
        weights["acc_r"] = args.acc_r
    config = MpcConfig(weights=weights)
    out = open(args.json, "w", encoding="utf-8") if args.json else None
    print("| scenario | weather | result | pos err m | heading err deg | min clearance m | time s | sim speed |")
    print("|---|---|---|---|---|---|---|---|")
    ok = total = 0
    for path in files:
        base = autoberth.load_scenario(path)
        if args.cruise is not None:
            base = dc.replace(base, vessel=dc.replace(base.vessel, cruise_speed=args.cruise))
        for name, deg in (("calm", None), *DIRECTIONS):
            sc = base
            if deg is not None:
                frm = math.radians(deg)
                current = (-args.current * math.sin(frm), -args.current * math.cos(frm))
                sc = dc.replace(base, environment=Environment(current=current, wind=(args.wind, frm),
                                                              gusts=True, seed=args.seed))
            t0 = time.perf_counter()
            run = autoberth.simulate(sc, plant="dynamic", config=config, vessel=args.vessel)
            wall = time.perf_counter() - t0
            m = compute_metrics(run)
            good = m["docked"] and not m["collision"]
            ok, total = ok + good, total + 1
            print(f"| {base.name} | {name} | {'docked' if good else m['reason']} | "
                  f"{m['final_position_error_m']:.3f} | {m['final_heading_error_deg']:.2f} | "
                  f"{m['min_clearance_m']:.2f} | {run.t[-1]:.1f} | {run.t[-1] / wall:.0f}× |", flush=True)
            if out is not None:
                out.write(json.dumps({"scenario": base.name, "weather": name, "wall_s": wall, **{
                    k: m[k] for k in ("docked", "collision", "reason", "final_position_error_m",
                                      "final_heading_error_deg", "min_clearance_m", "environment", "rig",
                                      "velocity_mismatch")}}) + "\n")
    print(f"\n{ok} of {total} docked without contact", file=sys.stderr)
    if out is not None:
        out.close()
    return 0 if ok == total else 1


if __name__ == "__main__":
    raise SystemExit(main())
