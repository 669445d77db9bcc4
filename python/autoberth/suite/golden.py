"""Golden closed-loop runs: a shipped scenario's whole trajectory, stored and compared.

Runs are reproducible (no wall-clock cap by default), so a new run of the same scenario with the
same code gives the same numbers; ``compare`` says at which row and in which column a run first
parts from its golden record. ``tools/golden.py --update`` records them again.
"""
from __future__ import annotations

import gzip
import io
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
GOLDEN = ROOT / "tests" / "data" / "golden"
COLUMNS = ("t", "x", "y", "psi", "u", "v", "r")
#: largest difference accepted in any column (m, rad, m/s, rad/s): the same binary on the same
#: kind of machine reproduces runs exactly; this only absorbs last-digit libm differences.
TOLERANCE = 1e-6


def shipped_scenarios() -> list[Path]:
    """Every scenario file under scenarios/, in a fixed order."""
    return sorted(SCENARIOS.rglob("*.toml"))


def golden_path(scenario_path: Path) -> Path:
    rel = Path(scenario_path).resolve().relative_to(SCENARIOS)
    return GOLDEN / (str(rel.with_suffix("")).replace("/", "__") + ".json.gz")


def record(scenario_path: Path, solver: str = "panoc") -> dict:
    """Dock the scenario and return its golden record."""
    from ..scenario import load_scenario
    from ..api import simulate

    r = simulate(load_scenario(scenario_path), solver=solver)
    rows = np.column_stack([r.t, r.eta, r.nu])
    return {"scenario": r.scenario.name, "solver": r.solver, "reason": r.reason,
            "docked": bool(r.docked), "t": r.t.tolist(), "rows": rows.tolist(),
            "events": [[float(e["t"]), str(e["event"]), str(e["detail"])] for e in r.events]}


def save(rec: dict, scenario_path: Path) -> Path:
    out = golden_path(scenario_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    with gzip.GzipFile(fileobj=buf, mode="wb", mtime=0, compresslevel=9) as f:  # no timestamp
        f.write(json.dumps(rec, separators=(",", ":")).encode())
    out.write_bytes(buf.getvalue())
    return out


def load(scenario_path: Path) -> dict:
    path = golden_path(scenario_path)
    if not path.exists():
        raise FileNotFoundError(f"no golden run for {scenario_path}: record it with "
                                f"tools/golden.py --update {scenario_path}")
    return json.loads(gzip.decompress(path.read_bytes()))


def compare(new: dict, old: dict, tol: float = TOLERANCE) -> str | None:
    """None if ``new`` reproduces ``old``; else one line saying where they part."""
    a, b = np.asarray(new["rows"], float), np.asarray(old["rows"], float)
    n = min(len(a), len(b))
    diff = np.abs(a[:n] - b[:n])
    if n and diff.max() > tol:
        k, j = np.unravel_index(int(np.argmax(diff > tol)), diff.shape)
        return (f"parts from the golden run at t = {b[k, 0]:.2f} s (row {k}): {COLUMNS[j]} "
                f"{a[k, j]:.9g} against {b[k, j]:.9g}")
    if len(a) != len(b):
        return f"{len(a)} rows against the golden run's {len(b)}"
    if new["reason"] != old["reason"]:
        return f"ended with {new['reason']!r} against the golden run's {old['reason']!r}"
    # "mode" events (the supervisor's mode changes) were added after the first recording; the
    # decisions themselves (re-plans, holds, turns) are compared one for one.
    ev_new = [tuple(e) for e in new["events"] if e[1] != "mode"]
    ev_old = [tuple(e) for e in old["events"] if e[1] != "mode"]
    if ev_new != ev_old:
        first = next((i for i, (x, y) in enumerate(zip(ev_new, ev_old)) if x != y), min(len(ev_new), len(ev_old)))
        got = ev_new[first] if first < len(ev_new) else "nothing"
        want = ev_old[first] if first < len(ev_old) else "nothing"
        return f"event {first} differs: {got} against the golden run's {want}"
    return None
