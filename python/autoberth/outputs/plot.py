"""A run -> figures and animations.

Nothing here draws as a side effect: :func:`plot_map` draws on the ``ax`` it is given,
:func:`plot_run` returns a new :class:`matplotlib.figure.Figure` that is not registered with
pyplot (so it never leaks into ``plt`` state and needs no ``plt.close``), and
:func:`animate_run` writes a GIF through :class:`matplotlib.animation.PillowWriter`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as PolygonPatch

from .. import geometry
from ..scenario import Scenario
from ..sim import RunResult
from ..solvers.base import Status
from .metrics import clearance_series, compute_metrics, traffic_ellipse

__all__ = ["animate_run", "plot_map", "plot_run"]

HULL_EVERY_S = 5.0  # s between hull outlines drawn along the track
TRAFFIC_SNAPSHOTS = 5  # ellipses drawn per traffic vessel in the static figure

_WATER = "#eef5fb"
_LAND = "#9a9a9a"
_TRAFFIC = "#d95f02"
_TRACKED = "#7570b3"  # perceived tracks
_TRACK = "#1f5fa8"
_PATH = "#2ca02c"


def _xy(poly) -> np.ndarray:
    """(n, 2) vertices of a shapely polygon exterior or an array-like of vertices."""
    if hasattr(poly, "exterior"):
        return np.asarray(poly.exterior.coords)[:-1]
    return np.asarray(poly, dtype=float).reshape(-1, 2)


def _closed(xy: np.ndarray) -> np.ndarray:
    return np.vstack([xy, xy[:1]]) if len(xy) else xy


def _hull_xy(scenario: Scenario, pose) -> np.ndarray:
    v = scenario.vessel
    return _xy(geometry.hull_polygon(pose, v.length, v.beam))


def _new_figure(figsize, layout="constrained") -> Figure:
    fig = Figure(figsize=figsize, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def plot_map(ax, scenario: Scenario, padded_obstacles=None, padded_boundary=None):
    """Draw the harbor, its padded shapes and the start and goal hulls on ``ax``.

    Obstacles and the boundary are drawn as given; the convex pieces of split obstacles and
    of a non-convex boundary's notches (what the MPC's slots take) as light dotted outlines.

    Parameters
    ----------
    ax : matplotlib Axes
    scenario : Scenario
    padded_obstacles : sequence of (n, 2) arrays or shapely polygons, optional
        Drawn as dashed outlines.
    padded_boundary : (n, 2) array or shapely polygon, optional
        Drawn as a dashed outline.

    Returns
    -------
    ax
    """
    h = scenario.harbor
    boundary = _closed(_xy(h.boundary))
    ax.fill(boundary[:, 0], boundary[:, 1], color=_WATER, zorder=0)
    ax.plot(boundary[:, 0], boundary[:, 1], color="k", lw=2.0, zorder=2, label="boundary")
    for i, obs in enumerate(h.obstacles):
        xy = _xy(obs)
        ax.fill(xy[:, 0], xy[:, 1], color=_LAND, ec="#555555", lw=0.8, zorder=1,
                label="obstacle" if i == 0 else None)
    _plot_pieces(ax, h)
    dashed = dict(color="#555555", lw=0.8, ls="--", zorder=1.5)
    for i, pad in enumerate(padded_obstacles or ()):
        xy = _closed(_xy(pad))
        if len(xy):
            ax.plot(xy[:, 0], xy[:, 1], **dashed, label="padded" if i == 0 else None)
    if padded_boundary is not None:
        xy = _closed(_xy(padded_boundary))
        if len(xy):
            ax.plot(xy[:, 0], xy[:, 1], **dashed,
                    label=None if padded_obstacles else "padded")

    for pose, color, name in ((scenario.start, "#1f77b4", "start"),
                              (scenario.goal.pose, "#2ca02c", "goal")):
        ax.add_patch(PolygonPatch(_hull_xy(scenario, pose), closed=True, fill=False,
                                  ec=color, lw=1.6, zorder=4, label=name))
        # A short arrow shows the heading of the pose.
        ax.annotate("", xy=(pose[0] + 0.4 * scenario.vessel.length * np.cos(pose[2]),
                            pose[1] + 0.4 * scenario.vessel.length * np.sin(pose[2])),
                    xytext=(pose[0], pose[1]),
                    arrowprops=dict(arrowstyle="->", color=color, lw=1.2), zorder=4)

    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    return ax


def _plot_pieces(ax, harbor) -> None:
    """The convex pieces the MPC takes, lightly, where they differ from the shapes drawn: the
    pieces of a split obstacle and of the notches of a non-convex boundary."""
    pieces = geometry.convex_pieces(harbor)
    split = {o for o in pieces.owner if o[0] == "notch" or pieces.owner.count(o) > 1}
    first = True
    for piece, owner in zip(pieces.pieces, pieces.owner):
        if owner in split:
            xy = _closed(_xy(piece))
            ax.plot(xy[:, 0], xy[:, 1], color="#777777", lw=0.5, ls=":", zorder=1.6,
                    label="convex pieces" if first else None)
            first = False


def _snapshot_indices(t: np.ndarray, every: float) -> np.ndarray:
    """Row indices about ``every`` seconds apart, always including the first and last row."""
    if len(t) == 0:
        return np.zeros(0, dtype=int)
    marks = np.arange(t[0], t[-1], every)
    idx = np.searchsorted(t, marks)
    return np.unique(np.concatenate([idx, [len(t) - 1]])).astype(int)


def _title(run: RunResult, metrics: dict) -> str:
    state = "docked" if metrics["docked"] else "not docked"
    if metrics.get("reason") and metrics["reason"] != "docked":
        state += f" ({metrics['reason']})"
    pe, he = metrics["final_position_error_m"], metrics["final_heading_error_deg"]
    err = (f"final error {pe:.2f} m, {he:.1f}°" if pe is not None and he is not None
           else "no final pose")
    mc = metrics["min_clearance_m"]
    clear = f"min clearance {mc:.2f} m" if mc is not None else ""
    return f"{metrics['scenario']} — {run.solver} / {run.plant} — {state}\n{err}; {clear}"


def plot_run(run: RunResult, metrics: dict | None = None, clearances=None) -> Figure:
    """The summary figure of one run (``run.png``).

    Top: the map with padded shapes, the planned path, the sailed track, the hull every
    ~5 s and the traffic tracks with a few ellipse snapshots (and, on a plant that models them,
    wind and current arrows). Bottom left: applied u, v, r vs t (on a dynamic plant: commanded,
    with the measured u, v, r dashed).
    Bottom right: solve time per MPC step.

    Parameters
    ----------
    run : RunResult
    metrics : dict, optional
        The result of :func:`autoberth.outputs.metrics.compute_metrics`, to avoid recomputing it.
    clearances : optional
        The result of :func:`autoberth.outputs.metrics.clearance_series`, likewise.

    Returns
    -------
    matplotlib.figure.Figure
    """
    sc = run.scenario
    t = np.asarray(run.t, dtype=float)
    eta = np.asarray(run.eta, dtype=float).reshape(len(t), 3)
    nu = np.asarray(run.nu, dtype=float).reshape(len(t), 3)
    clear = clearances if clearances is not None else clearance_series(run)
    if metrics is None:
        metrics = compute_metrics(run, clearances=clear)

    fig = _new_figure((11.0, 10.0))
    gs = fig.add_gridspec(2, 2, height_ratios=[3.2, 1.0])
    ax = fig.add_subplot(gs[0, :])
    ax_nu = fig.add_subplot(gs[1, 0])
    ax_ms = fig.add_subplot(gs[1, 1])

    plot_map(ax, sc, run.padded_obstacles, run.padded_boundary)

    path = np.asarray(run.path, dtype=float).reshape(-1, 2)
    if len(path):
        ax.plot(path[:, 0], path[:, 1], color=_PATH, lw=1.2, ls="-.", marker="o", ms=3,
                zorder=3, label="planned path")

    # Traffic: the centre track over the run and the ellipse at a few times.
    if len(t):
        ks = np.unique(np.linspace(0, len(t) - 1, TRAFFIC_SNAPSHOTS).round().astype(int))
        for j in range(len(sc.traffic)):
            c = np.array([run.traffic_at(k)[j].center for k in range(len(t))])
            ax.plot(c[:, 0], c[:, 1], color=_TRAFFIC, lw=1.0, ls=":", zorder=2,
                    label="traffic track" if j == 0 else None)
            for i, k in enumerate(ks):
                vessel = run.traffic_at(k)[j]
                alpha = 0.15 + 0.55 * i / max(len(ks) - 1, 1)
                ax.add_patch(PolygonPatch(_xy(traffic_ellipse(vessel, 0.0)), closed=True,
                                          fc=_TRAFFIC, ec=_TRAFFIC, alpha=alpha, lw=0.8,
                                          zorder=2))
                cx, cy = vessel.center
                ax.text(cx, cy, f"{t[k]:.0f}", fontsize=6, ha="center", va="center", color="k", zorder=5)
        _plot_tracks(ax, run)
        # obstacles that appeared during the run (events), hatched
        base = {tuple(map(tuple, o)) for o in sc.harbor.obstacles}
        extra = {tuple(map(tuple, o)) for k in range(len(t)) for o in run.harbor_at(k).obstacles} - base
        for j, o in enumerate(sorted(extra)):
            ax.add_patch(PolygonPatch(np.asarray(o), closed=True, fc="none", ec="k", hatch="///",
                                      lw=1.0, zorder=3, label="appeared" if j == 0 else None))

    # The hull along the track, light, with the time of each outline.
    for k in _snapshot_indices(t, HULL_EVERY_S):
        ax.add_patch(PolygonPatch(_hull_xy(sc, eta[k]), closed=True, fc=_TRACK, ec=_TRACK,
                                  alpha=0.12, lw=0.6, zorder=3))
        ax.text(eta[k, 0], eta[k, 1], f"{t[k]:.0f}", fontsize=6, ha="center", va="center",
                color=_TRACK, zorder=5)
    if len(t):
        ax.plot(eta[:, 0], eta[:, 1], color=_TRACK, lw=1.6, zorder=4, label="sailed track")
        ax.add_patch(PolygonPatch(_hull_xy(sc, eta[-1]), closed=True, fill=False, ec=_TRACK,
                                  lw=1.6, zorder=4, label="final hull"))
        # Where the hull came closest to anything.
        k = int(np.argmin(clear[0]))
        ax.plot(eta[k, 0], eta[k, 1], marker="x", color="crimson", ms=8, mew=2, zorder=6,
                label=f"min clearance {clear[0][k]:.2f} m at t = {t[k]:.1f} s")

    _plot_weather(ax, run)
    ax.legend(loc="best", fontsize=7, framealpha=0.85)
    ax.set_title(_title(run, metrics), fontsize=10)

    # Applied body velocities, held over each step.
    if len(t):
        for i, (name, color) in enumerate((("u (m/s)", "C0"), ("v (m/s)", "C1"),
                                           ("r (rad/s)", "C2"))):
            ax_nu.step(t, nu[:, i], where="post", color=color, lw=1.0, label=name)
    actual = _actual_nu(run)
    if actual is not None:  # a dynamic plant: what the boat did, beside what was commanded
        for i, color in enumerate(("C0", "C1", "C2")):
            ax_nu.plot(t, actual[:, i], color=color, lw=0.9, ls="--",
                       label="actual (dashed)" if i == 0 else None)
    ax_nu.axhline(0.0, color="k", lw=0.5)
    ax_nu.set_xlabel("t (s)")
    ax_nu.set_ylabel("commanded ν" if actual is not None else "applied ν")
    ax_nu.legend(loc="best", fontsize=7, ncol=3)
    ax_nu.grid(alpha=0.3)

    solve_ms = np.asarray(run.solve_ms, dtype=float).ravel()
    if solve_ms.size:
        ts = t[: solve_ms.size] if len(t) >= solve_ms.size else np.arange(solve_ms.size) * run.dt
        ax_ms.plot(ts, solve_ms, color="k", lw=0.8, label="solve time")
        status = list(run.solver_status)[: solve_ms.size]
        status += [Status.CONVERGED] * (solve_ms.size - len(status))
        for label, which, mark, color in (
                ("stopped on its step bound", {Status.STEP_BOUND}, ".", "darkorange"),
                ("capped or failed", set(Status) - {Status.CONVERGED, Status.STEP_BOUND}, "x", "crimson")):
            bad = np.array([s in which for s in status])
            if bad.any():
                ax_ms.plot(ts[bad], solve_ms[bad], mark, color=color, ms=5,
                           label=f"{label} ({int(bad.sum())})")
        ax_ms.legend(loc="best", fontsize=7)
    else:
        ax_ms.text(0.5, 0.5, "no MPC steps", transform=ax_ms.transAxes, ha="center",
                   va="center")
    ax_ms.set_xlabel("t (s)")
    ax_ms.set_ylabel("solve (ms)")
    ax_ms.grid(alpha=0.3)
    return fig


def _plot_tracks(ax, run: RunResult) -> None:
    """A run with perception: each track's centre over the run, beside the true traffic, and
    the ellipse the controller was given at the track's last step (dashed)."""
    if run.perception is None:
        return
    paths: dict[int, list] = {}
    last: dict[int, object] = {}
    for step in run.perception.log:
        for tr, seen in zip(step.tracks, step.seen):
            paths.setdefault(tr.id, []).append(tr.position)
            last[tr.id] = seen
    for j, (tid, pts) in enumerate(sorted(paths.items())):
        xy = np.asarray(pts, float)
        ax.plot(xy[:, 0], xy[:, 1], color=_TRACKED, lw=0.9, zorder=2, label="perceived tracks" if j == 0 else None)
        ax.text(xy[-1, 0], xy[-1, 1], f"T{tid}", fontsize=6, color=_TRACKED, zorder=5)
        v = last[tid]
        ax.add_patch(PolygonPatch(_xy(traffic_ellipse(v, 0.0)), closed=True, fc="none", ec=_TRACKED,  # type: ignore[arg-type]
                                  ls="--", lw=0.7, zorder=2))


def _actual_nu(run: RunResult):
    """(K, 3) measured velocities of a run on a plant with its own dynamics, else None."""
    act = np.asarray(getattr(run, "nu_actual", ()), dtype=float)
    if run.plant == "kinematic" or act.ndim != 2 or act.shape != (len(run.t), 3):
        return None
    return act


def _plot_weather(ax, run: RunResult) -> None:
    """Wind (where it blows to, from the compass direction it comes from) and current arrows in
    the map's upper left corner, when the run's plant modelled them."""
    env = run.scenario.environment
    if env is None or env.calm or run.plant == "kinematic":
        return
    bx, by = _xy(run.scenario.harbor.boundary).T
    size = 0.08 * max(np.ptp(bx), np.ptp(by))
    x0, y0 = bx.min() + 1.2 * size, by.max() - 1.2 * size
    speed, frm = env.wind
    if speed > 0:
        d = np.array([-np.sin(frm), -np.cos(frm)])  # blowing towards
        ax.annotate("", xy=(x0 + size * d[0], y0 + size * d[1]), xytext=(x0, y0),
                    arrowprops=dict(arrowstyle="-|>", color="#6a3d9a", lw=2.0), zorder=7)
        ax.text(x0, y0, f"wind {speed:.3g} m/s from {np.degrees(frm) % 360:.0f}°"
                        + (" gusts" if env.gusts else ""), fontsize=7, color="#6a3d9a", zorder=7,
                ha="center", va="bottom")
    cur = np.asarray(env.current, float)
    if np.any(cur):
        c = cur / np.hypot(*cur)
        x1, y1 = x0, y0 - 1.6 * size
        ax.annotate("", xy=(x1 + size * c[0], y1 + size * c[1]), xytext=(x1, y1),
                    arrowprops=dict(arrowstyle="-|>", color="#1b9e77", lw=2.0), zorder=7)
        ax.text(x1, y1, f"current {np.hypot(*cur):.2g} m/s", fontsize=7, color="#1b9e77",
                zorder=7, ha="center", va="bottom")


def animate_run(run: RunResult, path, fps: int = 10, max_frames: int = 300) -> None:
    """Write an animated GIF of the run to ``path``.

    The hull moves along the track, traffic ellipses move with time and the MPC's predicted
    horizon (``run.predictions[k]``) is drawn as a thin line. At most ``max_frames`` rows,
    evenly spaced and always including the last, become frames so the file stays small.
    """
    sc = run.scenario
    t = np.asarray(run.t, dtype=float)
    eta = np.asarray(run.eta, dtype=float).reshape(len(t), 3)
    if len(t) == 0:
        raise ValueError("cannot animate a run with no rows")
    n_frames = max(1, min(len(t), int(max_frames)))
    frames = np.unique(np.linspace(0, len(t) - 1, n_frames).round().astype(int))

    # A fixed layout and no tick labels: every frame is a full redraw (PillowWriter saves the
    # figure), and layout and text measurement would otherwise dominate the time per frame.
    bx, by = _xy(sc.harbor.boundary).T
    pad = 0.03 * max(np.ptp(bx), np.ptp(by))
    xlim = (bx.min() - pad, bx.max() + pad)
    ylim = (by.min() - pad, by.max() + pad)
    width = 6.4  # in, at dpi 80: 512 px wide
    height = float(np.clip(width * (ylim[1] - ylim[0]) / (xlim[1] - xlim[0]) + 0.35, 2.5, 8.0))
    fig = _new_figure((width, height), layout=None)
    ax = fig.add_axes((0.01, 0.01, 0.98, 1.0 - 0.36 / height))
    plot_map(ax, sc, run.padded_obstacles, run.padded_boundary)
    ax.set_axis_off()
    path_xy = np.asarray(run.path, dtype=float).reshape(-1, 2)
    if len(path_xy):
        ax.plot(path_xy[:, 0], path_xy[:, 1], color=_PATH, lw=1.0, ls="-.", zorder=3)
    ax.plot(eta[:, 0], eta[:, 1], color=_TRACK, lw=0.6, alpha=0.3, zorder=3)
    (trail,) = ax.plot([], [], color=_TRACK, lw=1.4, zorder=4)
    (horizon,) = ax.plot([], [], color="crimson", lw=1.0, zorder=7)
    hull = PolygonPatch(_hull_xy(sc, eta[0]), closed=True, fc=_TRACK, ec="k", lw=0.8,
                        alpha=0.8, zorder=6)
    ax.add_patch(hull)
    ellipses = []
    for vessel in run.traffic_at(0):
        p = PolygonPatch(_xy(traffic_ellipse(vessel, 0.0)), closed=True, fc=_TRAFFIC,
                         ec=_TRAFFIC, alpha=0.5, zorder=5)
        ax.add_patch(p)
        ellipses.append(p)
    label = ax.text(0.01, 0.99, "", transform=ax.transAxes, ha="left", va="top", fontsize=8,
                    bbox=dict(fc="white", alpha=0.8, lw=0), zorder=8)
    fig.suptitle(f"{sc.name} — {run.solver} / {run.plant}", fontsize=9, y=0.995, va="top")
    # Fix the view on the boundary before animating so it does not rescale between frames.
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal", adjustable="box")
    ax.set_autoscale_on(False)

    predictions = list(run.predictions or ())
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(Path(path)), dpi=80):
        for k in frames:
            hull.set_xy(_hull_xy(sc, eta[k]))
            for p, vessel in zip(ellipses, run.traffic_at(k)):
                p.set_xy(_xy(traffic_ellipse(vessel, 0.0)))
            trail.set_data(eta[: k + 1, 0], eta[: k + 1, 1])
            pred = np.asarray(predictions[k], dtype=float) if k < len(predictions) else None
            if pred is not None and pred.ndim == 2 and pred.shape[0] and pred.shape[1] >= 2:
                horizon.set_data(pred[:, 0], pred[:, 1])
            else:
                horizon.set_data([], [])
            label.set_text(f"t = {t[k]:6.1f} s")
            writer.grab_frame()
