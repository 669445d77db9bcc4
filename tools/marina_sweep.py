"""Generate seeded marinas (autoberth.suite.marinas) and dock them all through the suite machinery.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/marina_sweep.py --seeds 1000:1100 \
        --workers 2 --out /tmp/marinas

writes the scenario files into ``OUT/scenarios/`` (``autoberth suite OUT/scenarios`` runs the
same files), runs them as ``autoberth suite`` does (``make_tasks``; local worker processes, or a
Dask cluster with ``--scheduler tcp://HOST:PORT``) and writes the suite's outputs into ``OUT``
(``suite.csv``, ``suite.md``, ``summary.json``, ``report.html``, ``runs/``), plus
``marinas.csv`` (one row per run: kind, berth, outcome class, where the boat ended) and
``marinas.json`` (the figures printed at the end: docked / total, failures by class and by kind,
median time to dock).

Progress: a progress bar when stderr is a terminal, else one line per finished run on stderr.
Seeds: ``A:B`` is A..B-1, or a comma list; ``--kind`` fixes the kind (default: the seed's kind,
``KINDS[seed % 6]``). Exit status 0 when every run docked without contact, 1 otherwise, 2 on bad
input.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import re
import sys
import time
from collections import Counter, defaultdict
from dataclasses import replace
from pathlib import Path

import numpy as np

from autoberth import geometry
from autoberth import suite as S
from autoberth.suite import marinas

CSV_COLUMNS = ("run", "seed", "kind", "berth", "approach", "status", "outcome", "time_to_dock_s",
               "final_position_error_m", "final_heading_error_deg", "min_clearance_m",
               "min_margin_clearance_m", "end_goal_distance_m", "end_nearest", "end_clearance_m",
               "transit_speed_ratio", "steps", "solve_ms_p99", "solve_ms_over_5ms", "wall_s", "failure")


def parse_seeds(text: str) -> list[int]:
    if ":" in text:
        a, b = (int(x) for x in text.split(":", 1))
        return list(range(a, b))
    return [int(x) for x in text.split(",") if x.strip()]


def outcome(row: dict) -> str:
    """A failure class: ``docked``, ``not docked: stuck``, ``contact``, or the exception's
    message with the numbers taken out (so that equal refusals count together)."""
    if row.get("status") == "ok":
        return "docked"
    failure = str(row.get("failure") or row.get("reason") or "?")
    if failure.startswith("contact"):
        return "contact"
    if failure.startswith("not docked") or failure.startswith("timeout"):
        return failure.split(" after ")[0]
    text = re.sub(r"\([^()]*\d[^()]*\)", "", failure)  # poses and coordinates
    text = re.sub(r"\b(obstacle|boat|finger)[- ]\d+\b", r"\1", text)
    text = re.sub(r"[-+]?\d+(\.\d+)?", "N", text)
    text = re.sub(r"N(\s*(,|and)\s*N)+", "N", text)  # "obstacles N, N and N"
    text = re.sub(r"\s+([,.)])", r"\1", text)
    m = re.match(r"(\w+): ([^:;]+?)\s*:\s*(.*)$", text)
    if m:  # "Error: what: part; part; ...": the distinct parts, without their leading figures
        parts = [re.sub(r"^\w+ N m: ", "", p.strip()) for p in m.group(3).split(";")]
        distinct = dict.fromkeys(p for p in parts if p and p not in ("...", "…"))
        text = f"{m.group(1)}: {m.group(2)}: " + " / ".join(distinct)
    return " ".join(text.split())[:200]


def where_it_ended(task: S.Task) -> dict:
    """From the run's trajectory: the distance to the goal and the obstacle nearest the hull at
    the end (name, clearance); empty when the run wrote no trajectory."""
    path = Path(task.out_dir) / "trajectory.csv"
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError):
        return {}
    if data.size == 0:
        return {}
    sc = task.scenario
    pose = data[-1, 1:4]
    out: dict = {"end_goal_distance_m": round(float(math.hypot(pose[0] - sc.goal.pose[0],
                                                              pose[1] - sc.goal.pose[1])), 3)}
    hull = geometry.hull_polygon(pose, sc.vessel.length, sc.vessel.beam)
    gaps = geometry.obstacle_clearances(hull, sc.harbor)
    if gaps.size:
        i = int(np.argmin(gaps))
        name = sc.harbor.obstacle_names[i] if sc.harbor.obstacle_names else None
        out["end_nearest"] = name or f"obstacle {i}"
        out["end_clearance_m"] = round(float(gaps[i]), 3)
    return out


def run(tasks: list[S.Task], workers: int, client) -> list[dict]:
    """The suite's runner with a line per finished run when stderr is not a terminal (the
    suite's own ``run_tasks`` shows a bar only on a terminal)."""
    rows: dict[int, dict] = {}
    t0, n = time.perf_counter(), len(tasks)
    tty = sys.stderr.isatty()
    bar = None
    if tty:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
        bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                       TimeElapsedColumn(), transient=True)
        bar.start()
        bar_id = bar.add_task("marinas", total=n)

    def on_row(task: S.Task, row: dict) -> None:
        rows[task.index] = row
        docked = sum(1 for r in rows.values() if r.get("status") == "ok")
        if bar is not None:
            bar.update(bar_id, advance=1, description=f"{task.run} {row['status']} ({docked} docked)")
        else:
            t = row.get("time_to_dock_s")
            print(f"[{len(rows)}/{n}] {task.run}: {outcome(row)}"
                  + (f" t={t:.1f}s" if t is not None else "")
                  + f" wall={row.get('wall_s') or 0:.1f}s; {docked} docked; "
                  f"{time.perf_counter() - t0:.0f} s elapsed", file=sys.stderr, flush=True)

    try:
        if client is not None:
            S._run_dask(tasks, client, on_row)
        else:
            S._run_local(tasks, workers, on_row)
    finally:
        if bar is not None:
            bar.stop()
    return [rows[t.index] for t in tasks if t.index in rows]


#: (m, deg): the final errors a docked run must be within, as the summary counts them
SETTLED = ((0.10, 1.0), (0.3, 3.0))


def figures(rows: list[dict], tasks: list[S.Task], facts: dict[str, dict]) -> tuple[list[dict], dict]:
    table = []
    for task, row in zip(tasks, rows):
        f = facts[task.scenario.name]
        rec = {"run": task.run, "seed": f["seed"], "kind": f["kind"], "berth": f.get("berth"),
               "approach": f.get("approach"), "status": row.get("status"), "outcome": outcome(row),
               "time_to_dock_s": row.get("time_to_dock_s"),
               "final_position_error_m": row.get("final_position_error_m"),
               "final_heading_error_deg": row.get("final_heading_error_deg"),
               "min_clearance_m": row.get("min_clearance_m"),
               "min_margin_clearance_m": row.get("min_margin_clearance_m"),
               "transit_speed_ratio": row.get("transit_speed_ratio"), "steps": row.get("steps"),
               "solve_ms_p99": row.get("solve_ms_p99"), "solve_ms_over_5ms": row.get("solve_ms_over_5ms"),
               "wall_s": row.get("wall_s"), "failure": row.get("failure") or ""}
        if row.get("status") != "ok":
            rec.update(where_it_ended(task))
        if rec["kind"] == "undock":
            rec["berth"] = f"from {f.get('start_berth')} to {f.get('berth')}"
        table.append(rec)
    docked = [r for r in table if r["status"] == "ok"]
    timed = [r for r in table if r["solve_ms_over_5ms"] not in (None, "") and r["steps"]]
    times = [float(r["time_to_dock_s"]) for r in docked if r["time_to_dock_s"] is not None]
    by_kind: dict[str, dict] = defaultdict(lambda: {"runs": 0, "docked": 0, "outcomes": Counter(),
                                                     "times": []})
    for r in table:
        k = by_kind[r["kind"]]
        k["runs"] += 1
        k["docked"] += r["status"] == "ok"
        k["outcomes"][r["outcome"]] += 1
        if r["status"] == "ok" and r["time_to_dock_s"] is not None:
            k["times"].append(float(r["time_to_dock_s"]))
    summary = {
        "runs": len(table), "docked": len(docked),
        "docked_share": len(docked) / len(table) if table else None,
        "time_to_dock_s_median": float(np.median(times)) if times else None,
        "outcomes": dict(Counter(r["outcome"] for r in table).most_common()),
        "by_kind": {kind: {"runs": k["runs"], "docked": k["docked"],
                           "time_to_dock_s_median": float(np.median(k["times"])) if k["times"] else None,
                           "outcomes": dict(k["outcomes"].most_common())}
                    for kind, k in sorted(by_kind.items())},
        # docked and settled within the bars: 0.10 m and 1 deg (kinematic), 0.3 m and 3 deg
        **{f"settled_within_{d:g}m_{a:g}deg": sum(
            1 for r in docked if r["final_position_error_m"] is not None
            and float(r["final_position_error_m"]) <= d and float(r["final_heading_error_deg"]) <= a)
           for d, a in SETTLED},
        "contacts": sum(1 for r in table if r["min_clearance_m"] is not None and float(r["min_clearance_m"]) <= 0),
        "margin_broken": sum(1 for r in table if r["min_margin_clearance_m"] is not None
                             and float(r["min_margin_clearance_m"]) < 0),
        # issue 23's transit bar (mean speed on legs with 3 m of room over the limit) and
        # solve-time bar (the pooled p99 <= 5 ms: at most 1 % of all solves above 5 ms)
        "transit_speed_ratio_median": _median(r["transit_speed_ratio"] for r in table),
        "solve_share_over_5ms": (sum(int(r["solve_ms_over_5ms"]) for r in timed) / sum(int(r["steps"]) for r in timed)
                                 if timed else None),
        "solve_ms_p99_median": _median(r["solve_ms_p99"] for r in table),
        "stuck_near_boat": sum(1 for r in table if r["outcome"] == "not docked: stuck"
                               and str(r.get("end_nearest", "")).startswith("boat-")),
    }
    return table, summary


def _median(values) -> float | None:
    got = [float(v) for v in values if v not in (None, "")]
    return float(np.median(got)) if got else None


def print_summary(summary: dict, wall: float) -> None:
    n, d = summary["runs"], summary["docked"]
    med = summary["time_to_dock_s_median"]
    print(f"marinas: {d} / {n} docked ({100.0 * d / n if n else 0:.1f} %); median time to dock "
          f"{med:.1f} s" if med is not None else f"marinas: {d} / {n} docked", flush=True)
    print("failures by class:")
    for what, count in summary["outcomes"].items():
        if what != "docked":
            print(f"  {count:4d}  {what}")
    print(f"  ({summary['stuck_near_boat']} stuck runs ended nearest a moored boat)")
    print("settled: " + ", ".join(f"{summary[f'settled_within_{m:g}m_{a:g}deg']} within {m:g} m and {a:g} deg"
                                  for m, a in SETTLED)
          + f"; {summary['contacts']} with contact, {summary['margin_broken']} under the margin")
    ratio, share, p99 = (summary[k] for k in ("transit_speed_ratio_median", "solve_share_over_5ms",
                                                "solve_ms_p99_median"))
    if ratio is not None:
        print(f"transit speed over the limit (legs with 3 m of room): median {ratio:.2f}")
    if share is not None:
        print(f"solves above 5 ms: {100 * share:.2f} % of all (the pooled p99 is under 5 ms if <= 1 %); "
              f"median of per-run p99 {p99:.2f} ms")
    print("by kind:")
    for kind, k in summary["by_kind"].items():
        fails = ", ".join(f"{w} {c}" for w, c in k["outcomes"].items() if w != "docked") or "-"
        med_k = k["time_to_dock_s_median"]
        print(f"  {kind:10s} {k['docked']:3d} / {k['runs']:3d} docked"
              + (f", median {med_k:.1f} s" if med_k is not None else "") + f"; {fails}")
    print(f"wall {wall:.0f} s", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1000:1100", help="A:B (A..B-1) or a comma list (default 1000:1100)")
    ap.add_argument("--kind", choices=marinas.KINDS, default=None,
                    help="one kind for every seed (default: KINDS[seed %% 6])")
    ap.add_argument("--out", type=Path, default=Path("marinas-out"), help="output folder")
    ap.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    ap.add_argument("--scheduler", default=None, help="a Dask scheduler address, tcp://HOST:PORT")
    ap.add_argument("--plant", choices=S.PLANTS, default="kinematic")
    ap.add_argument("--solver", default="panoc")
    ap.add_argument("--realtime", action="store_true",
                    help="cap each PANOC solve at its real-time budget (wall clock: the runs then "
                         "depend on the machine's load)")
    ap.add_argument("--timeout", type=float, default=S.DEFAULT_TIMEOUT_S,
                    help="wall-clock seconds per run (default %(default)g)")
    ap.add_argument("--weather", action="store_true",
                    help="random weather for every run (the suite's random_weather of the seed: wind "
                         f"up to {S.WIND_MAX:g} m/s with gusts, current up to {S.CURRENT_MAX:g} m/s); "
                         "for the dynamic and CAN plants")
    ap.add_argument("--generate-only", action="store_true", help="write the scenario files and stop")
    args = ap.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError:
        ap.error(f"--seeds: expected A:B or a comma list of integers, got {args.seeds!r}")
    if not seeds or args.workers < 1:
        ap.error("no seeds" if not seeds else "--workers must be >= 1")
    if args.weather and args.plant == "kinematic":
        ap.error("--weather: the kinematic plant models no wind or current (use --plant dynamic)")
    t0 = time.perf_counter()
    folder = args.out / "scenarios"
    if folder.exists():
        for old in folder.glob("marina-*.toml"):
            old.unlink()
    paths = marinas.write_marinas(folder, seeds, args.kind)
    facts = {}
    for s in seeds:
        m = marinas.marina(s, args.kind)
        facts[m.name] = m.facts
    kinds = Counter(f["kind"] for f in facts.values())
    print(f"marinas: {len(paths)} scenario files in {folder} ("
          + ", ".join(f"{k} {c}" for k, c in sorted(kinds.items())) + ")", flush=True)
    if args.generate_only:
        return 0
    try:
        scenarios, errors = S.collect([folder])
        if args.weather:
            scenarios = [replace(sc, environment=S.random_weather(facts[sc.name]["seed"], 0, 0))
                         for sc in scenarios]
        client = S.connect(args.scheduler) if args.scheduler else None
        tasks = S.make_tasks(scenarios, args.out, solver=args.solver, timeout=args.timeout,
                             plant=args.plant, realtime=args.realtime)
    except S.SuiteError as exc:
        print(f"marina_sweep: {exc}", file=sys.stderr)
        return 2
    if errors:  # a generated file that does not load is a bug of the generator
        for src, msg in errors:
            print(f"marina_sweep: {src}: {msg}", file=sys.stderr)
        return 2
    try:
        rows = run(tasks, args.workers, client)
    finally:
        if client is not None:
            client.close()
    S.write_suite(rows, S.summarize(rows), args.out)
    table, summary = figures(rows, tasks, facts)
    with open(args.out / "marinas.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_COLUMNS, lineterminator="\n", extrasaction="ignore")
        w.writeheader()
        for r in table:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in CSV_COLUMNS})
    wall = time.perf_counter() - t0
    summary["wall_s"] = round(wall, 1)
    summary["seeds"] = args.seeds
    summary["plant"] = args.plant
    summary["weather"] = "random" if args.weather else "calm"
    (args.out / "marinas.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    print_summary(summary, wall)
    return 0 if summary["docked"] == summary["runs"] else 1


if __name__ == "__main__":
    sys.exit(main())
