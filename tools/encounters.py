"""Generate seeded COLREG encounters (autoberth.suite.encounters), and sum up a suite of them.

    .venv/bin/python tools/encounters.py generate --count 200 --seed 0 --out /tmp/enc/scenarios
    OPENBLAS_NUM_THREADS=1 .venv/bin/autoberth suite /tmp/enc/scenarios --out /tmp/enc/suite
    .venv/bin/python tools/encounters.py summarize /tmp/enc/suite [--json docs/results/x.json]

``generate`` writes one scenario file per encounter (``--behaviour colreg``, the default: the
other vessel gives way when it must; ``script``: it holds its course whatever). ``summarize``
reads the suite's ``suite.csv`` and each run's ``metrics.json`` and prints, per kind drawn:
runs, docked, contacts, the traffic margin held, the smallest ``min_traffic_clearance_m``, the
classes the classifier gave, and the first-action and crossing figures. Exit status 2 on bad
input.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from collections import Counter, defaultdict
from pathlib import Path

from autoberth.suite import encounters


def _generate(a) -> int:
    paths = encounters.write(a.out, a.count, a.seed, a.behaviour)
    kinds = Counter(encounters.draw(a.seed, i).kind for i in range(a.count))
    print(f"wrote {len(paths)} scenario files into {a.out}: "
          + ", ".join(f"{k} {kinds[k]}" for k in encounters.KINDS))
    return 0


def _kind(run: str) -> str:
    return next((k for k in sorted(encounters.KINDS, key=len, reverse=True) if run.endswith(k)), "?")


def _summarize(a) -> int:
    folder = Path(a.suite)
    table = folder / "suite.csv"
    if not table.is_file():
        print(f"encounters.py: {table}: no suite.csv (run autoberth suite first)", file=sys.stderr)
        return 2
    rows = list(csv.DictReader(table.open(encoding="utf-8")))
    by_kind: dict[str, dict] = defaultdict(lambda: {"runs": 0, "docked": 0, "contacts": 0, "failed": 0,
                                                    "margin_held": 0, "min_traffic_clearance_m": None,
                                                    "classes": Counter(), "first_action_tcpa_s": [],
                                                    "crossed_ahead": 0, "starboard_share": []})
    for r in rows:
        k = by_kind[_kind(r["run"])]
        k["runs"] += 1
        k["docked"] += r.get("docked") == "True"
        k["contacts"] += r.get("collision") == "True"
        k["failed"] += r.get("status") != "ok"
        metrics = folder / "runs" / r["run"] / "metrics.json"
        if not metrics.is_file():
            continue
        m = json.loads(metrics.read_text(encoding="utf-8"))
        k["margin_held"] += bool(m.get("traffic_margin_held"))
        c = m.get("min_traffic_clearance_m")
        if c is not None:
            old = k["min_traffic_clearance_m"]
            k["min_traffic_clearance_m"] = c if old is None else min(old, c)
        encs = [e for v in m.get("traffic", []) for e in v.get("encounters", [])]
        k["classes"].update(e["class"] for e in encs)
        if not encs:
            k["classes"]["safe"] += 1
        for e in encs:
            if e.get("first_action_tcpa_s") is not None:
                k["first_action_tcpa_s"].append(e["first_action_tcpa_s"])
            k["crossed_ahead"] += bool(e.get("crossed_ahead"))
        if m.get("starboard_share") is not None:
            k["starboard_share"].append(m["starboard_share"])
    out = {}
    for kind in [*encounters.KINDS, "?"]:
        if kind not in by_kind:
            continue
        k = by_kind[kind]
        tc = sorted(k["first_action_tcpa_s"])
        share = k["starboard_share"]
        out[kind] = {"runs": k["runs"], "docked": k["docked"], "contacts": k["contacts"],
                     "failed": k["failed"], "traffic_margin_held": k["margin_held"],
                     "min_traffic_clearance_m": k["min_traffic_clearance_m"],
                     "classes": dict(sorted(k["classes"].items())),
                     "first_action_tcpa_s_median": tc[len(tc) // 2] if tc else None,
                     "first_action_tcpa_ge_20s": sum(1 for x in tc if x >= 20.0),
                     "crossed_ahead": k["crossed_ahead"],
                     "starboard_share_mean": sum(share) / len(share) if share else None}
        print(f"{kind}: " + json.dumps(out[kind]))
    total: Counter[str] = Counter()
    for k in by_kind.values():
        total.update(k["classes"])
    out["classes_total"] = dict(sorted(total.items()))
    print("classes over every run: " + json.dumps(out["classes_total"]))
    out["by_class"] = _by_class(folder, rows)
    for cls, figures in out["by_class"].items():
        print(f"class {cls}: " + json.dumps(figures))
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
    return 0


def _by_class(folder: Path, rows: list[dict]) -> dict:
    """Per encounter class (as classified), the rule figures of its encounters: how many, the
    closest pass, how many had a first action of ours, how many of those were to starboard, how
    many were Rule 16's (at TCPA >= 20 s, >= 15 deg or >= 30 % slower), how many kept course and
    speed (no action), and how many crossed ahead of the other vessel."""
    acc: dict[str, dict] = defaultdict(lambda: {"encounters": 0, "dcpa_m_min": None, "acted": 0,
                                                "acted_to_starboard": 0, "rule16_action": 0,
                                                "kept_course_and_speed": 0, "crossed_ahead": 0})
    for r in rows:
        metrics = folder / "runs" / r["run"] / "metrics.json"
        if not metrics.is_file():
            continue
        m = json.loads(metrics.read_text(encoding="utf-8"))
        for v in m.get("traffic", []):
            for e in v.get("encounters", []):
                a = acc[e["class"]]
                a["encounters"] += 1
                d = e.get("dcpa_m")
                if d is not None:
                    a["dcpa_m_min"] = d if a["dcpa_m_min"] is None else min(a["dcpa_m_min"], d)
                if e.get("first_action_s") is None:
                    a["kept_course_and_speed"] += 1
                else:
                    a["acted"] += 1
                    course, speed = e.get("course_change_deg") or 0.0, e.get("speed_change_pct") or 0.0
                    a["acted_to_starboard"] += course > 0
                    tcpa = e.get("first_action_tcpa_s")
                    a["rule16_action"] += bool(tcpa is not None and tcpa >= 20.0
                                               and (abs(course) >= 15.0 or speed <= -30.0))
                a["crossed_ahead"] += bool(e.get("crossed_ahead"))
    return dict(sorted(acc.items()))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate", help="write the scenario files")
    g.add_argument("--count", type=int, default=200)
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--behaviour", choices=("colreg", "script"), default="colreg")
    g.add_argument("--out", required=True)
    s = sub.add_parser("summarize", help="sum up a suite of them")
    s.add_argument("suite")
    s.add_argument("--json", help="also write the figures as JSON here")
    a = ap.parse_args(argv)
    try:
        return _generate(a) if a.cmd == "generate" else _summarize(a)
    except (ValueError, OSError) as exc:
        print(f"encounters.py: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
