"""The perception table of docs/results.md: every scenario given, docked with ``truth``, with
``fused`` and with ``ais`` with every transponder of class B; one JSON object per run.

    python -m autoberth.perception.measure scenarios/traffic/*.toml scenarios/busy/*.toml \\
        > docs/results/perception.jsonl
"""
from __future__ import annotations

import json
import sys
import time

from ..api import simulate
from ..outputs.metrics import compute_metrics
from ..scenario import load_scenario
from . import with_ais_class

RUNS = (("truth", None), ("fused", None), ("ais", "B"))


def measure(path: str) -> list[dict]:
    base = load_scenario(path)
    rows = []
    for mode, ais_class in RUNS:
        sc = with_ais_class(base, ais_class) if ais_class else base
        t0 = time.perf_counter()
        run = simulate(sc, perception=mode)
        m = compute_metrics(run)
        p = m.get("perception") or {}
        rows.append({
            "scenario": path, "mode": mode + (f"-class-{ais_class}" if ais_class else ""),
            "docked": m["docked"], "reason": m["reason"], "contact": m["collision"],
            "time_s": float(run.t[-1]), "replans": m["replans"], "time_held_s": m["time_held_s"],
            "holds": sum(e["event"] == "hold" for e in m["events"]),
            "min_clearance_vessels_m": min([c for c in m["min_clearance_per_vessel_m"] if c is not None],
                                           default=None),
            "min_clearance_m": m["min_clearance_m"],
            **{k: p[k] for k in ("rms_position_error_m", "track_breaks", "false_tracks", "tracks",
                                 "tracked_fraction", "ais_sent", "ais_lost", "radar_returns", "radar_clutter",
                                 "lidar_clusters") if k in p},
            "wall_s": round(time.perf_counter() - t0, 1),
        })
    return rows


def main(argv: list[str]) -> int:
    for path in argv:
        for row in measure(path):
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
