"""Record or check the golden closed-loop runs of every shipped scenario.

    python tools/golden.py            # check every shipped scenario against tests/data/golden/
    python tools/golden.py --update   # record them again (after an intended behaviour change)
    python tools/golden.py --update scenarios/small.toml

A golden record is the run's behaviour (docked, reason, time, final errors, least clearance,
modes and events) and its trajectory (t, x, y, psi, u, v, r at full precision), gzip-compressed
JSON with no timestamp, so that recording twice on one machine gives the same bytes. A check
compares the behaviour at ``autoberth.suite.golden.TOLERANCES`` and says whether the trajectory
is also bit for bit the recorded one (it is on the machine that recorded it).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from autoberth.suite import golden

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
GOLDENS = ROOT / "tests" / "data" / "golden"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", help="scenario files (default: every shipped one)")
    ap.add_argument("--update", action="store_true", help="record instead of check")
    a = ap.parse_args(argv)
    paths = [Path(s) for s in a.scenarios] or golden.shipped_scenarios(SCENARIOS)
    bad = 0
    for path in paths:
        name = path.resolve().relative_to(ROOT) if path.resolve().is_relative_to(ROOT) else path
        t0 = time.perf_counter()
        run = golden.record(path)
        wall = time.perf_counter() - t0
        out = golden.golden_path(path, SCENARIOS, GOLDENS)
        if a.update:
            golden.save(run, out)
            b = run["behaviour"]
            print(f"{name}: {run['reason']} at t = {b['t_end']:.2f} s, {len(run['t'])} rows, "
                  f"final {b['final_position_error_m']:.4f} m {b['final_heading_error_deg']:.3f}°, "
                  f"least clearance {b['min_clearance_m']:.3f} m, {wall:.1f} s wall -> {out.relative_to(ROOT)}",
                  flush=True)
            continue
        old = golden.load(out)
        problem = golden.compare(run, old)
        bad += problem is not None
        same = "bit for bit" if run["digest"] == old["digest"] else golden.trajectory_parts(run, old)
        print(f"{name}: {'ok' if problem is None else problem}; trajectory: {same} ({wall:.1f} s wall)",
              flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
