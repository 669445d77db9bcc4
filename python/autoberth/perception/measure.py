"""The perception table of docs/results.md: every scenario given, docked with ``truth``, with
``fused``, with ``ais`` with every transponder of class B, and the same with lost tracks held
until ``delete_after`` however large they grow (``max_sigma`` 10 km); one JSON object per run.

    python -m autoberth.perception.measure scenarios/traffic/*.toml scenarios/busy/*.toml \\
        > docs/results/perception.jsonl

``--only NAME`` (repeatable) runs only the runs of that name (``truth``, ``fused``,
``ais-class-B``, ``ais-class-B-held``).
"""
from __future__ import annotations

import json
import sys
import time
from dataclasses import replace

from ..api import simulate
from ..outputs.metrics import compute_metrics
from ..scenario import load_scenario
from . import with_ais_class

RUNS = (("truth", None, False), ("fused", None, False), ("ais", "B", False), ("ais", "B", True))


def _name(mode: str, ais_class: str | None, held: bool) -> str:
    return mode + (f"-class-{ais_class}" if ais_class else "") + ("-held" if held else "")


def measure(path: str, only: tuple[str, ...] = ()) -> list[dict]:
    base = load_scenario(path)
    rows = []
    for mode, ais_class, held in RUNS:
        if only and _name(mode, ais_class, held) not in only:
            continue
        sc = with_ais_class(base, ais_class) if ais_class else base
        if held:
            pc = sc.perception
            sc = replace(sc, perception=replace(pc, tracker=replace(pc.tracker, max_sigma=1e4)))
        t0 = time.perf_counter()
        run = simulate(sc, perception=mode)
        m = compute_metrics(run)
        p = m.get("perception") or {}
        rows.append({
            "scenario": path, "mode": _name(mode, ais_class, held),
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
    only = tuple(argv[i + 1] for i, a in enumerate(argv) if a == "--only")
    paths = [a for i, a in enumerate(argv) if a != "--only" and (i == 0 or argv[i - 1] != "--only")]
    for path in paths:
        for row in measure(path, only):
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
