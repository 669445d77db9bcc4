"""Record or check the golden closed-loop runs of every shipped scenario.

    python tools/golden.py            # check every shipped scenario against tests/data/golden/
    python tools/golden.py --update   # record them again (after an intended behaviour change)
    python tools/golden.py --update scenarios/small.toml

A golden run is the trajectory (t, x, y, psi, u, v, r at full precision), the reason the run
ended and its events, gzip-compressed JSON with no timestamp, so that recording twice gives the
same bytes. Runs are reproducible (PANOC stops on its tolerance or iteration cap, never on the
clock), so a check is exact up to ``autoberth.suite.golden.TOLERANCE``.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from autoberth.suite import golden


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", help="scenario files (default: every shipped one)")
    ap.add_argument("--update", action="store_true", help="record instead of check")
    a = ap.parse_args(argv)
    paths = [Path(s) for s in a.scenarios] or golden.shipped_scenarios()
    bad = 0
    for path in paths:
        t0 = time.perf_counter()
        run = golden.record(path)
        wall = time.perf_counter() - t0
        if a.update:
            out = golden.save(run, path)
            print(f"{path}: {run['reason']} at t = {run['t'][-1]:.2f} s, {len(run['t'])} rows, "
                  f"{wall:.1f} s wall -> {out}", flush=True)
            continue
        problem = golden.compare(run, golden.load(path))
        bad += problem is not None
        print(f"{path}: {'ok' if problem is None else problem} ({wall:.1f} s wall)", flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
