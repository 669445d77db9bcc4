"""Dock every generated berth of a harbor from seeded random starts; one CSV line per run.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/berth_sweep.py scenarios/krossholmen.toml \
        --starts 3 --seed 0 --out /tmp/krossholmen-berths.csv

The runs are ``autoberth.suite.berths.variants(scenario, starts, seed)``: a berth ``offset`` m off every
obstacle face at least a hull long, in both headings, each from ``starts`` random start poses
(seeded, so the same arguments give the same runs). Each run is docked on the kinematic plant
(``--plant dynamic`` or ``can``: that plant, calm, with ``MpcConfig.for_plant``'s settings)
with PANOC (reproducible: PANOC stops on its tolerance or iteration cap, never on the clock).
One progress line per run on stdout, then a summary line with the counts (a run is *clean*
when it docked without contact, held the margin, ``min_margin_clearance_m`` >= 0, and kept
under ``harbor.speed_limit``); with ``--save-failures DIR`` every run that is not clean writes its outputs
(trajectory, metrics, events, picture) into ``DIR/<run name>``.

Exit status: 0 when every run docked without contact, 1 otherwise, 2 on bad input.
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

import autoberth
from autoberth import geometry
from autoberth.outputs.metrics import margin_series
from autoberth.planning import approach
from autoberth.planning.approach import berth_requirements
from autoberth.suite import berths

COLUMNS = ("name", "berth", "start_x", "start_y", "start_psi_deg", "goal_x", "goal_y",
           "goal_psi_deg", "docked", "collision", "reason", "time_s", "final_position_error_m",
           "final_heading_error_deg", "min_clearance_m", "min_margin_clearance_m", "top_speed_mps",
           "speed_limit_mps", "replans", "modes", "last_mode", "approach", "wall_s", "why")


def _modes(m: dict) -> str:
    return " ".join(f"{k}={v:g}" for k, v in (m.get("time_in_mode_s") or {}).items())


def _last_mode(m: dict) -> str:
    last = ""
    for e in m.get("events", []):
        if e["event"] == "mode":
            last = e["detail"].split("->")[-1].strip()
    return last or "transit"


def _approach(sc) -> str:
    """The approach the controller starts with (planned as ``Controller`` plans it)."""
    try:
        plan = approach.plan_approach(sc, sc.harbor, approach.route_maps(sc.harbor, sc.vessel), sc.start)
    except Exception as exc:  # noqa: BLE001 - a column of the report, never fatal
        return f"none ({exc})"
    return plan.approach.describe()


def _worst(run) -> str:
    """Where the margin was smallest: time, mode, and what the hull came closest to."""
    r = run.result
    series = margin_series(r)
    k = int(np.argmin(series))
    sc = r.scenario
    harbor = r.harbor_at(k)
    req, req_b = berth_requirements(sc, harbor)
    hull = geometry.hull_polygon(r.eta[k], sc.vessel.length, sc.vessel.beam)
    what = [("the boundary", geometry.boundary_clearance(hull, harbor.boundary) - req_b)]
    if harbor.obstacles:
        what += [(harbor.obstacle_label(i), c) for i, c in
                 enumerate(geometry.obstacle_clearances(hull, harbor) - req)]
    name, value = min(what, key=lambda w: w[1])
    modes = getattr(r, "modes", [])
    mode = modes[k] if k < len(modes) else "?"
    return f"margin {value:+.2f} m to {name} at t={r.t[k]:.1f}s ({mode})"


def _why(run, m: dict, clean: bool) -> str:
    """For a run that is not clean: the events that tell what happened (compact)."""
    if clean:
        return ""
    keep = [e for e in m.get("events", []) if e["event"] != "mode"]
    tail = [f"{e['t']:.1f} {e['event']}: {e['detail']}" for e in keep[-6:]]
    return f"ended in {_last_mode(m)} ({m['reason']}); {_worst(run)}; " + " | ".join(tail)


def run_sweep(scenario, starts: int, seed: int, offset: float, out_csv: Path | None,
              save_failures: Path | None = None, limit: int | None = None,
              plant: str = "kinematic") -> Counter:
    runs = list(berths.variants(scenario, starts=starts, seed=seed, offset=offset))
    if limit is not None:
        runs = runs[:limit]
    n_berths = len(berths.pier_berths(scenario, offset))
    print(f"{scenario.name}: {n_berths} berths x {starts} starts (seed {seed}) -> {len(runs)} runs",
          flush=True)
    counts: Counter = Counter()
    fh = open(out_csv, "w", newline="", encoding="utf-8") if out_csv else None
    writer = csv.DictWriter(fh, fieldnames=COLUMNS) if fh else None
    if writer:
        writer.writeheader()
    try:
        for i, sc in enumerate(runs, 1):
            t0 = time.perf_counter()
            run = autoberth.dock(sc, plant=plant)
            wall = time.perf_counter() - t0
            m = run.metrics()
            over = (m["top_speed_mps"] or 0.0) > sc.harbor.speed_limit + 1e-9
            margin_broken = (m["min_margin_clearance_m"] or 0.0) < 0.0
            clean = m["docked"] and not m["collision"] and not margin_broken and not over
            counts["runs"] += 1
            counts["docked"] += bool(m["docked"])
            counts["contact"] += bool(m["collision"])
            counts[f"reason:{m['reason']}"] += 1
            counts["margin_broken"] += margin_broken
            counts["over_speed"] += over
            counts["clean"] += clean
            if not clean and save_failures is not None:
                run.save(save_failures / sc.name)
            berth = sc.name[len(scenario.name) + 1:].rsplit("-s", 1)[0]
            row = {
                "name": sc.name, "berth": berth,
                "start_x": round(sc.start[0], 3), "start_y": round(sc.start[1], 3),
                "start_psi_deg": round(math.degrees(sc.start[2]), 2),
                "goal_x": round(sc.goal.pose[0], 3), "goal_y": round(sc.goal.pose[1], 3),
                "goal_psi_deg": round(math.degrees(sc.goal.pose[2]), 2),
                "docked": m["docked"], "collision": m["collision"], "reason": m["reason"],
                "time_s": m["time_to_dock_s"] if m["docked"] else run.result.t[-1],
                "final_position_error_m": _r(m["final_position_error_m"]),
                "final_heading_error_deg": _r(m["final_heading_error_deg"]),
                "min_clearance_m": _r(m["min_clearance_m"]),
                "min_margin_clearance_m": _r(m["min_margin_clearance_m"]),
                "top_speed_mps": _r(m["top_speed_mps"]), "speed_limit_mps": sc.harbor.speed_limit,
                "replans": m["replans"], "modes": _modes(m), "last_mode": _last_mode(m),
                "approach": _approach(sc), "wall_s": round(wall, 2), "why": _why(run, m, clean),
            }
            if writer and fh:
                writer.writerow(row)
                fh.flush()
            status = ("DOCKED" if clean else "CONTACT" if m["collision"]
                      else "DOCKED-BELOW-MARGIN" if m["docked"] and margin_broken
                      else "DOCKED-OVER-SPEED" if m["docked"] else m["reason"].upper())
            print(f"[{i}/{len(runs)}] {sc.name}: {status} t={row['time_s']:.1f}s "
                  f"err={m['final_position_error_m']:.3f}m/{m['final_heading_error_deg']:.2f}deg "
                  f"margin={m['min_margin_clearance_m']:.2f}m vmax={m['top_speed_mps']:.2f} "
                  f"[{row['modes']}] {row['approach']} ({wall:.1f}s)" + (f"  {row['why']}" if row["why"] else ""),
                  flush=True)
    finally:
        if fh:
            fh.close()
    return counts


def _r(x, nd: int = 4):
    return None if x is None else round(float(x), nd)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", help="scenario file (its harbor, vessel and goal tolerances are used)")
    ap.add_argument("--starts", type=int, default=3, help="random starts per berth (default 3)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random starts (default 0)")
    ap.add_argument("--offset", type=float, default=1.0, help="m from hull side to face (default 1)")
    ap.add_argument("--out", type=Path, default=None, help="CSV file, one line per run")
    ap.add_argument("--save-failures", type=Path, default=None,
                    help="folder for the outputs of every run that does not dock cleanly")
    ap.add_argument("--limit", type=int, default=None, help="only the first N runs (for a quick look)")
    ap.add_argument("--plant", choices=("kinematic", "dynamic", "can"), default="kinematic",
                    help="the plant every run docks on (default kinematic)")
    args = ap.parse_args(argv)
    if args.starts < 1:
        ap.error("--starts must be >= 1")
    try:
        scenario = autoberth.load_scenario(args.scenario)
    except (OSError, ValueError) as exc:
        print(f"berth_sweep: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    c = run_sweep(scenario, args.starts, args.seed, args.offset, args.out, args.save_failures,
                  args.limit, args.plant)
    reasons = ", ".join(f"{k[7:]} {v}" for k, v in sorted(c.items()) if k.startswith("reason:"))
    n = c["runs"]
    pct = 100.0 * c["docked"] / n if n else 0.0
    print(f"summary: {scenario.name}: {n} runs, {c['docked']} docked ({pct:.1f} %), "
          f"{c['contact']} contacts, {c['margin_broken']} below the margin, "
          f"{c['clean']} clean (docked, no contact, margin held, under the limit), "
          f"{c['over_speed']} over the speed limit; reasons: {reasons}; "
          f"{time.perf_counter() - t0:.0f} s wall", flush=True)
    return 0 if n and c["docked"] == n and c["contact"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
