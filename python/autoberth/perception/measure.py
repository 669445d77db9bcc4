"""The perception table of docs/results.md: every scenario given, docked with ``truth``, with
``fused``, with ``ais`` with every transponder of class B, and the same with lost tracks held
until ``delete_after`` however large they grow (``max_sigma`` 10 km); one JSON object per run.

    python -m autoberth.perception.measure scenarios/traffic/*.toml scenarios/busy/*.toml \\
        > docs/results/perception.jsonl

``--only NAME`` (repeatable) runs only the runs of that name (``truth``, ``fused``,
``ais-class-B``, ``ais-class-B-held``). ``--dinghy`` docks :func:`dinghy_scenario` with
``truth`` and ``fused`` instead:

    python -m autoberth.perception.measure --dinghy > docs/results/perception-dinghy.jsonl
"""
from __future__ import annotations

import json
import sys
import time
import tomllib
from dataclasses import replace
from pathlib import Path

from ..api import simulate
from ..outputs.metrics import compute_metrics
from ..scenario import Scenario, load_scenario, parse_scenario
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
            "sensed_obstacles": [e["detail"] for e in m["events"] if e["event"] == "sensed_obstacle"],
            **{k: p[k] for k in ("rms_position_error_m", "track_breaks", "false_tracks", "tracks",
                                 "tracked_fraction", "ais_sent", "ais_lost", "radar_returns", "radar_clutter",
                                 "lidar_clusters") if k in p},
            "wall_s": round(time.perf_counter() - t0, 1),
        })
    return rows


DINGHY = ((33.5, 17.5), (36.5, 17.5), (36.5, 18.9), (33.5, 18.9))  # 3 m x 1.4 m, on small.toml's first leg


def dinghy_scenario() -> Scenario:
    """``scenarios/small.toml`` with a moored dinghy in its fairway (on the route's first leg),
    not on the chart (``[perception] uncharted``)."""
    doc = tomllib.loads((Path(__file__).resolve().parents[3] / "scenarios/small.toml").read_text())
    doc["harbor"]["obstacles"].append({"name": "dinghy", "vertices": [list(v) for v in DINGHY]})
    doc["perception"] = {"uncharted": ["dinghy"]}
    return parse_scenario(doc, "small.toml + an uncharted dinghy")


def measure_dinghy() -> list[dict]:
    from shapely.geometry import Polygon

    from .. import geometry

    sc = dinghy_scenario()
    dinghy = Polygon(DINGHY)
    rows = []
    for mode in ("truth", "fused"):
        run = simulate(sc, perception=mode)
        gaps = [dinghy.distance(geometry.hull_polygon(e, sc.vessel.length, sc.vessel.beam)) for e in run.eta]
        rows.append({"scenario": sc.source, "mode": mode, "docked": bool(run.docked), "reason": run.reason,
                     "time_s": float(run.t[-1]), "min_clearance_to_dinghy_m": round(min(gaps), 3),
                     "replans": run.replans,
                     "events": [e for e in run.events if e["event"] in ("sensed_obstacle", "replan", "hold")]})
    return rows


def main(argv: list[str]) -> int:
    if "--dinghy" in argv:
        for row in measure_dinghy():
            print(json.dumps(row), flush=True)
        return 0
    only = tuple(argv[i + 1] for i, a in enumerate(argv) if a == "--only")
    paths = [a for i, a in enumerate(argv) if a != "--only" and (i == 0 or argv[i - 1] != "--only")]
    for path in paths:
        for row in measure(path, only):
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
