"""Write a run's outputs (docs/scenario-format.md, "Run outputs"): trajectory.csv,
metrics.json, run.png and, on request, run.gif."""
from __future__ import annotations

import json
from pathlib import Path

from ..sim import RunResult
from .metrics import clearance_series, compute_metrics, trajectory_rows
from .plot import animate_run, plot_run

__all__ = ["TRACKS_HEADER", "TRAJECTORY_HEADER", "write_outputs", "write_tracks", "write_trajectory"]

TRAJECTORY_HEADER = ("t", "x", "y", "psi", "u", "v", "r")


def write_trajectory(run: RunResult, path) -> None:
    """Write ``trajectory.csv``: one row per control step, psi in radians."""
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(TRAJECTORY_HEADER) + "\n")
        for row in trajectory_rows(run):
            f.write(",".join(f"{x:.6f}" for x in row) + "\n")


TRACKS_HEADER = ("t", "track", "mmsi", "x", "y", "vx", "vy", "sxx", "sxy", "syy", "svxvx", "svyvy",
                 "age", "a", "b", "heading")


def write_tracks(run: RunResult, path) -> None:
    """Write ``tracks.csv`` (runs with perception): one row per confirmed track and step, the
    track's state predicted to t, its position covariance (sxx, sxy, syy, m^2), its velocity
    variances (m^2/s^2), the age of its last update (s) and the ellipse the controller was
    given (semi-axes a, b in m, heading in rad)."""
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(TRACKS_HEADER) + "\n")
        assert run.perception is not None
        for step in run.perception.log:
            for tr, seen in zip(step.tracks, step.seen):
                c = tr.covariance
                f.write(f"{step.t:.2f},{tr.id},{'' if tr.mmsi is None else tr.mmsi},"
                        + ",".join(f"{x:.4f}" for x in (tr.position[0], tr.position[1], tr.velocity[0],
                                                         tr.velocity[1], c[0, 0], c[0, 2], c[2, 2], c[1, 1],
                                                         c[3, 3], tr.age, seen.semi_axes[0], seen.semi_axes[1],
                                                         seen.heading)) + "\n")


def write_outputs(run: RunResult, out_dir, animate: bool = False) -> dict:
    """Write DIR/trajectory.csv, DIR/metrics.json, DIR/run.png and, with ``animate``, DIR/run.gif.

    Creates ``out_dir`` if needed and returns the metrics dictionary.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    clear = clearance_series(run)
    metrics = compute_metrics(run, clearances=clear)

    write_trajectory(run, out / "trajectory.csv")
    # Extension: every world event, re-plan and hold, in time order.
    with open(out / "events.csv", "w", encoding="utf-8", newline="\n") as f:
        f.write("t,event,detail\n")
        for e in getattr(run, "events", []):
            detail = str(e["detail"]).replace('"', "'")
            f.write(f'{float(e["t"]):.2f},{e["event"]},"{detail}"\n')
    # allow_nan=False: the contract has no NaN; a bug that produces one must fail loudly here.
    (out / "metrics.json").write_text(
        json.dumps(metrics, indent=2, allow_nan=False) + "\n", encoding="utf-8"
    )

    if run.perception is not None:
        write_tracks(run, out / "tracks.csv")
    fig = plot_run(run, metrics=metrics, clearances=clear)
    try:
        fig.savefig(out / "run.png", dpi=110)
    finally:
        fig.clear()  # not a pyplot figure; clearing releases its artists promptly
    if animate:
        animate_run(run, out / "run.gif")
    return metrics
