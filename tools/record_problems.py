"""Record the solver problems of PANOC-driven closed loops into one compressed file: the fixed
set the quality regression test (tests/test_quality.py) solves.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/record_problems.py \
        scenarios/krossholmen.toml scenarios/sharp-turn.toml scenarios/berths/canal-facing-out.toml \
        scenarios/traffic/crossing-ferry.toml --every 2 --out tests/data/problems/recorded.npz

Every ``--every``-th step of each run is kept: its parameter vector and the warm start the
controller gave the solver (``StepResult.params``, ``StepResult.warm``), with the scenario and
the step. The file is data, not a result: the test solves it again with PANOC and IPOPT. Record
it again only when the sizes change (the test says so), and then look again at its list of
exceptions.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+", help="scenario files")
    ap.add_argument("--every", type=int, default=4, help="keep every k-th step (default 4)")
    ap.add_argument("--out", type=Path, required=True, help="the .npz to write")
    a = ap.parse_args(argv)
    if a.every < 1:
        print("record_problems: --every must be at least 1", file=sys.stderr)
        return 2
    from autoberth.bench.work_precision import record_steps

    data = record_steps(a.files, a.every, log=lambda m: print(m, file=sys.stderr))
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(a.out, commit=np.array(commit), every=np.array(a.every), **data)
    print(f"{a.out}: {len(data['step'])} problems, {a.out.stat().st_size / 1e6:.2f} MB "
          f"(recorded at {commit})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
