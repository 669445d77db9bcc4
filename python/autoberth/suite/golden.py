"""Golden closed-loop runs: what a docking did, stored and compared as a boat's behaviour.

A record holds the run's behaviour (docked, why it ended, when, the final errors, the least
clearance, the sequence of modes and events) and, for diagnosis, its whole trajectory.
``compare`` judges the behaviour at tolerances that mean something for a boat
(:data:`TOLERANCES`), not the last bits of the trajectory: those move with the CPU (numpy's
AVX-512 ``exp`` and ``arctan2``, OpenBLAS's kernel choice), while a run on one machine repeats
itself bit for bit (``digest``).

The caller says where scenarios and records live: nothing here knows about a checkout.
``tools/golden.py --update`` records them again.
"""
from __future__ import annotations

import gzip
import hashlib
import io
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["COLUMNS", "TOLERANCES", "Tolerances", "behaviour", "compare", "digest", "golden_path",
           "load", "record", "save", "shipped_scenarios", "trajectory_parts"]

COLUMNS = ("t", "x", "y", "psi", "u", "v", "r")
_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


@dataclass(frozen=True)
class Tolerances:
    """How far a run may be from its golden record and still be the same behaviour."""

    steps: int = 2  # control steps: the time to dock, and each event's time
    #: share of the time to dock it may also move by: on a long, slow leg the CPU's last bits
    #: add up to a lag (``berths/canal-facing-out`` crabbing past the hull terms' edge ends 3 steps
    #: later under ``OPENBLAS_CORETYPE=Haswell``, its modes and events the same)
    t_share: float = 0.005
    position_m: float = 1e-3  # m: the final position error
    heading_deg: float = 0.05  # deg: the final heading error
    clearance_m: float = 0.01  # m: the least clearance over the run


TOLERANCES = Tolerances()


def shipped_scenarios(root: Path) -> list[Path]:
    """Every scenario file under ``root``, in a fixed order."""
    return sorted(Path(root).rglob("*.toml"))


def golden_path(scenario_path: Path, scenarios: Path, goldens: Path) -> Path:
    """Where the record of ``scenario_path`` (under ``scenarios``) lives in ``goldens``."""
    rel = Path(scenario_path).resolve().relative_to(Path(scenarios).resolve())
    return Path(goldens) / (str(rel.with_suffix("")).replace("/", "__") + ".json.gz")


def digest(rows) -> str:
    """sha256 of the trajectory's float64 bytes: equal only for a bit-for-bit repeat."""
    return hashlib.sha256(np.ascontiguousarray(rows, dtype="<f8").tobytes()).hexdigest()


def behaviour(run) -> dict:
    """The parts of a run (``sim.RunResult``) that a golden record holds to tolerances."""
    from ..outputs.metrics import compute_metrics

    m = compute_metrics(run)
    return {"docked": bool(run.docked), "reason": str(run.reason), "t_end": float(run.t[-1]),
            "dt": float(run.dt), "final_position_error_m": m["final_position_error_m"],
            "final_heading_error_deg": m["final_heading_error_deg"],
            "min_clearance_m": m["min_clearance_m"]}


def record(scenario_path: Path, solver: str = "panoc") -> dict:
    """Dock the scenario and return its golden record."""
    from ..api import simulate
    from ..scenario import load_scenario

    r = simulate(load_scenario(scenario_path), solver=solver)
    rows = np.column_stack([r.t, r.eta, r.nu])
    return {"scenario": r.scenario.name, "solver": r.solver, "reason": r.reason,
            "docked": bool(r.docked), "behaviour": behaviour(r), "digest": digest(rows),
            "t": r.t.tolist(), "rows": rows.tolist(),
            "events": [[float(e["t"]), str(e["event"]), str(e["detail"])] for e in r.events]}


def save(rec: dict, path: Path) -> Path:
    """Write ``rec`` to ``path`` as gzip-compressed JSON with no timestamp (same run, same bytes)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    with gzip.GzipFile(fileobj=buf, mode="wb", mtime=0, compresslevel=9) as f:
        f.write(json.dumps(rec, separators=(",", ":")).encode())
    path.write_bytes(buf.getvalue())
    return path


def load(path: Path) -> dict:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no golden run at {path}: record it with tools/golden.py --update")
    rec = json.loads(gzip.decompress(path.read_bytes()))
    if "behaviour" not in rec:
        raise ValueError(f"{path}: a record without its behaviour (an older format): "
                         f"record it again with tools/golden.py --update")
    return rec


def _events(rec: dict) -> list[tuple[float, str, str]]:
    """(t, kind, detail with its numbers masked): numbers in details (a path's length, a speed)
    are measurements, compared through the behaviour's own tolerances, not as text."""
    return [(float(t), kind, _NUMBER.sub("#", detail)) for t, kind, detail in rec["events"]]


def trajectory_parts(new: dict, old: dict, tol: float = 1e-6) -> str | None:
    """Where the trajectories first differ by more than ``tol`` (for diagnosis), or None."""
    a, b = np.asarray(new["rows"], float), np.asarray(old["rows"], float)
    n = min(len(a), len(b))
    if not n:
        return None
    diff = np.abs(a[:n] - b[:n])
    if diff.max() <= tol:
        return None if len(a) == len(b) else f"{len(a)} rows against {len(b)}"
    k, j = np.unravel_index(int(np.argmax(diff > tol)), diff.shape)
    return (f"the trajectory parts at t = {b[k, 0]:.2f} s (row {k}): {COLUMNS[j]} "
            f"{a[k, j]:.9g} against {b[k, j]:.9g}")


def compare(new: dict, old: dict, tol: Tolerances = TOLERANCES) -> str | None:
    """None if ``new`` behaves as ``old`` did; else one line saying how it differs."""
    bn, bo = new["behaviour"], old["behaviour"]
    problem = _compare_behaviour(bn, bo, tol) or _compare_events(new, old, bo["dt"] * tol.steps)
    if problem is None:
        return None
    where = trajectory_parts(new, old)
    return problem + (f" ({where})" if where else "")


def _compare_behaviour(bn: dict, bo: dict, tol: Tolerances) -> str | None:
    if bn["docked"] != bo["docked"] or bn["reason"] != bo["reason"]:
        return f"ended with {bn['reason']!r} against the golden run's {bo['reason']!r}"
    window = max(bo["dt"] * tol.steps, tol.t_share * bo["t_end"])
    if abs(bn["t_end"] - bo["t_end"]) > window + 1e-9:
        return (f"ended at t = {bn['t_end']:.2f} s against the golden run's {bo['t_end']:.2f} s "
                f"(more than {tol.steps} control steps and {100 * tol.t_share:g} % of it apart)")
    for key, limit, unit in (("final_position_error_m", tol.position_m, "m"),
                             ("final_heading_error_deg", tol.heading_deg, "°"),
                             ("min_clearance_m", tol.clearance_m, "m")):
        a, b = bn[key], bo[key]
        if (a is None) != (b is None) or (a is not None and not math.isclose(a, b, abs_tol=limit)):
            return f"{key} {a} against the golden run's {b} (tolerance {limit:g} {unit})"
    return None


def _compare_events(new: dict, old: dict, window: float) -> str | None:
    ev_new, ev_old = _events(new), _events(old)
    for i, (x, y) in enumerate(zip(ev_new, ev_old)):
        if x[1:] != y[1:] or abs(x[0] - y[0]) > window + 1e-9:
            return (f"event {i} differs: {x[1]} at {x[0]:.2f} s ({x[2]}) against the golden "
                    f"run's {y[1]} at {y[0]:.2f} s ({y[2]})")
    if len(ev_new) != len(ev_old):
        extra = (ev_new if len(ev_new) > len(ev_old) else ev_old)[min(len(ev_new), len(ev_old))]
        return (f"{len(ev_new)} events against the golden run's {len(ev_old)} (the first unmatched: "
                f"{extra[1]} at {extra[0]:.2f} s)")
    return None
