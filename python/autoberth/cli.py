"""autoberth command line: dock | plan | table | bench | suite | vessel | rig.

Every user error ends in one line on stderr and a non-zero exit status, never a traceback:
exit 1 = ran but did not dock (or made contact), exit 2 = bad input or no path.
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

from .scenario import PERCEPTION_MODES

EXIT_NOT_DOCKED = 1
EXIT_BAD_INPUT = 2


class CliError(Exception):
    """A user-facing error: printed as one line, exit status EXIT_BAD_INPUT."""


def _load(path: str):
    from .scenario import ScenarioError, load_scenario

    try:
        return load_scenario(path)
    except ScenarioError as exc:
        raise CliError(str(exc)) from None


def _progress():
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    return Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                    TextColumn("{task.completed:.0f}/{task.total:.0f} s simulated"),
                    TimeRemainingColumn(), transient=True, disable=not sys.stderr.isatty())


def _out_dir(text: str) -> Path:
    """The --out folder, created and proven writable before any simulation starts."""
    if not text.strip():
        raise CliError("--out: needs a folder, got an empty string")
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise CliError(f"--out: {text} is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise CliError(f"--out: cannot write into {text}: {exc.strerror or exc}") from None
    return out


ACADOS_SOLVERS = ("acados-sqp", "acados-rti")


def _check_solver(name: str, flag: str) -> None:
    from .solvers import SOLVER_NAMES

    if name not in SOLVER_NAMES:
        raise CliError(f"{flag}: unknown solver {name!r}; choose one of {', '.join(SOLVER_NAMES)}")
    if name in ACADOS_SOLVERS:  # a chosen acados solver must be set up: one line if it is not
        from .solvers.acados import AcadosUnavailable, acados_template

        try:
            acados_template()
        except AcadosUnavailable as exc:
            raise CliError(f"{flag} {name}: {exc}") from None


def _can_kwargs(args) -> dict:
    """``simulate``'s CAN settings from dock's ``--bus-*`` and ``--geodesy`` flags (they imply,
    and need, ``--plant can``); {} when none is given."""
    import math

    from .bus.rig import MAX_DELAY_S, BusFaults

    checks = (("--bus-drop", args.bus_drop, "a probability in [0, 1]", lambda x: 0 <= x <= 1),
              ("--bus-delay", args.bus_delay, f"in [0, {MAX_DELAY_S:g}] s", lambda x: 0 <= x <= MAX_DELAY_S),
              ("--bus-garbage", args.bus_garbage, "a probability in [0, 1]", lambda x: 0 <= x <= 1),
              ("--bus-silent-at", args.bus_silent_at, "a time >= 0 s", lambda x: x >= 0),
              ("--bus-seed", args.bus_seed, "an integer >= 0", lambda x: x >= 0))
    given = [flag for flag, value, _, _ in checks if value is not None]
    given += ["--geodesy"] if args.geodesy is not None else []
    if not given:
        return {}
    plant = getattr(args, "plant", None)
    if plant not in (None, "can"):
        raise CliError(f"{given[0]}: is a setting of the CAN plant; add --plant can (got --plant {plant})")
    for flag, value, need, ok in checks:
        if value is not None and not (math.isfinite(value) and ok(value)):
            raise CliError(f"{flag}: must be {need}, got {value:g}")
    faults = BusFaults(drop=args.bus_drop or 0.0, delay=args.bus_delay or 0.0, garbage=args.bus_garbage or 0.0,
                       silent_after=args.bus_silent_at, seed=args.bus_seed or 0)
    return {"plant": "can", "bus": faults, "geodesy": args.geodesy or "wgs84"}


def _bus_line(bus: dict) -> str:
    """One line of a CAN run's bus counts (metrics.json's "bus")."""
    return (f"bus: {sum(bus['sent'].values())} frames sent, {bus['dropped_total']} dropped, "
            f"{bus['delayed_total']} delayed (max {1000 * bus['max_delay_s']:.0f} ms), "
            f"{bus['garbage_ignored']} garbage ignored, {sum(bus['clipped'].values())} values clipped, "
            f"{bus['stale_state_episodes']} stale-state episodes, {bus['watchdog_stops']} watchdog stops"
            f"{'' if not bus['stop_reason'] else '; ended: ' + bus['stop_reason']}")


def _perception_line(p: dict) -> str:
    rms = p["rms_position_error_m"]
    return (f"perception {p['mode']}: {p['tracks']} tracks ({p['false_tracks']} false), track breaks "
            f"{p['track_breaks']}, RMS position error {'-' if rms is None else f'{rms:.2f} m'}; tracks in tracks.csv")


def cmd_rig(args) -> int:
    """The EVC rig side alone on a real bus (or python-can's virtual one), on the wall clock."""
    import can

    from .bus.plant import BusOpenError, run_rig
    from .plants.vessel_model import VesselError

    scenario = _load(args.scenario)
    if args.duration is not None and not args.duration > 0:
        raise CliError(f"--duration: must be > 0 s, got {args.duration:g}")
    try:
        counts = run_rig(scenario, interface=args.bus, channel=args.channel, underlying=args.underlying,
                         vessel=args.vessel, geodesy=args.geodesy, duration=args.duration,
                         log=lambda msg: print(msg, file=sys.stderr, flush=True))
    except BusOpenError as exc:
        raise CliError(f"--bus {args.bus} --channel {args.channel}: {exc}") from None
    except (can.CanError, OSError, ValueError, VesselError) as exc:  # a bad vessel, a failing bus
        raise CliError(f"rig: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    print(f"rig: sent {sum(counts['sent'].values())} state frames, received "
          f"{sum(counts['received'].values())} setpoint frames, ignored {counts['garbage_ignored']} others")
    return 0


def _plant_kwargs(args) -> dict:
    """``simulate``'s plant and vessel from dock's ``--plant`` and ``--vessel``, the vessel file
    loaded (and so checked) before any simulation starts."""
    from .plants import PLANTS
    from .plants.vessel_model import VesselError, load_vessel

    plant = args.plant or "kinematic"
    if plant not in PLANTS and plant != "can":
        raise CliError(f"--plant: unknown plant {plant!r}; choose one of "
                       f"{', '.join(dict.fromkeys([*PLANTS, 'can']))}")
    if args.vessel is None:
        return {"plant": plant}
    if plant == "kinematic":
        raise CliError("--vessel: the kinematic plant has no vessel (it is the MPC's own model); "
                       "add --plant dynamic")
    try:
        return {"plant": plant, "vessel": load_vessel(args.vessel)}
    except VesselError as exc:
        raise CliError(str(exc)) from None


def cmd_vessel(args) -> int:
    """Print what a vessel file's boat can do beside the MPC's kinematic bounds."""
    from .plants.report import capability, capability_table
    from .plants.vessel_model import VesselError, load_vessel

    try:
        vessel = load_vessel(args.file)
    except VesselError as exc:
        raise CliError(str(exc)) from None
    print(f"{vessel.name} ({vessel.source}): the dynamic plant, measured open loop on its model")
    print()
    from .control.mpc import MpcConfig

    print("\n".join(capability_table(capability(vessel), MpcConfig().stop_decel)))

    cfg = MpcConfig.for_plant("dynamic", vessel)
    w = cfg.full_weights()
    print()
    print(f"the MPC's settings for this plant (MpcConfig.for_plant): stop_decel "
          f"{', '.join(f'{a:.3g}' for a in cfg.stop_decel)}; acc_u, acc_v, acc_r {w['acc_u']:.3g}, "
          f"{w['acc_v']:.3g}, {w['acc_r']:.3g}; sway_acc {w['sway_acc']:.3g}; |v| <= {cfg.sway_max:.3g} m/s, "
          f"|r| <= {cfg.yaw_rate_max:.3g} rad/s")
    return 0


def cmd_dock(args) -> int:
    from .api import simulate
    from .outputs import write_outputs
    from .planning.planner import PlanningError
    from .plants import check_environment
    from .scenario import ScenarioError

    _check_solver(args.solver, "--solver")
    scenario = _load(args.scenario)
    can_kwargs = _can_kwargs(args)
    plant_kwargs = _plant_kwargs(args)
    try:
        check_environment(scenario, can_kwargs.get("plant", plant_kwargs["plant"]))
    except ScenarioError as exc:
        raise CliError(str(exc)) from None
    out = _out_dir(args.out)
    with _progress() as bar:
        task = bar.add_task(f"docking {scenario.name}", total=scenario.goal.time_limit)
        try:
            run = simulate(scenario, solver=args.solver, realtime=args.realtime, record_predictions=args.animate,
                           progress=lambda t, total: bar.update(task, completed=t),
                           perception=args.perception, **{**plant_kwargs, **can_kwargs})
        except PlanningError as exc:
            raise CliError(f"{args.scenario}: {exc}") from None
    m = write_outputs(run, out, animate=args.animate)
    sm = m["solve_ms"]
    print(f"{scenario.name}: {'DOCKED' if m['docked'] else 'NOT DOCKED'} ({m['reason']}) with {m['solver']}"
          f" in {m['time_to_dock_s'] if m['docked'] else run.t[-1]:.1f} s;"
          f" final error {m['final_position_error_m']:.3f} m / {m['final_heading_error_deg']:.2f} deg;"
          f" min clearance {m['min_clearance_m']:.2f} m;"
          f" solve median {sm['median']:.2f} ms, p95 {sm['p95']:.2f} ms, max {sm['max']:.2f} ms;"
          f" {m['solver_failures']} solver failures; outputs in {args.out}")
    if m.get("bus"):
        print(_bus_line(m["bus"]))
    if m.get("perception"):
        print(_perception_line(m["perception"]))
    if m.get("rig") and m.get("velocity_mismatch"):
        rms, env = m["velocity_mismatch"]["rms"], m["environment"]
        print(f"plant: wind {env['wind_speed_mps']:.3g} m/s from {env['wind_from_deg']:.0f} deg, current "
              f"({env['current_mps'][0]:.3g}, {env['current_mps'][1]:.3g}) m/s; command - actual velocity RMS "
              f"u {rms[0]:.3f} m/s, v {rms[1]:.3f} m/s, r {rms[2]:.3f} rad/s; rig saturated "
              f"{sum(m['rig']['saturated_ticks'].values())} of {m['rig']['ticks']} ticks")
    if m["collision"]:
        print(f"{scenario.name}: hull contact (min clearance {m['min_clearance_m']:.3f} m)", file=sys.stderr)
        return EXIT_NOT_DOCKED
    if not m["docked"]:
        print(f"{scenario.name}: not docked: {m['reason']}", file=sys.stderr)
        return EXIT_NOT_DOCKED
    return 0


def cmd_bench(args) -> int:
    from .bench import run_bench
    from .ocp import Sizes

    for name in args.solvers.split(","):
        if name.strip():
            _check_solver(name.strip(), "--solvers")
    scenarios = [_load(s) for s in args.scenarios]
    default = Sizes()
    if set(args.horizon) != {default.horizon} or set(args.static_slots) != {default.n_static}:
        from .bench.scaling import find_checkout, run_scaling

        try:
            root = find_checkout(args.source)
        except ValueError as exc:
            raise CliError(f"bench: {exc}") from None
        run_scaling(list(args.scenarios), args.horizon, args.static_slots, Path(args.out),
                    log=lambda msg: print(f"scaling: {msg}", file=sys.stderr, flush=True),
                    source=root, build=args.build)
        return 0
    solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
    return run_bench(scenarios, solvers, horizons=args.horizon, out=Path(args.out),
                     closed_loop=not args.no_closed_loop, realtime=not args.no_realtime)


def cmd_table(args) -> int:
    """Dock each scenario; print one markdown table (time lost = against the same run without
    traffic and events), then, for the scenarios with traffic or events, PANOC's solve times with
    them against the same scenario without them."""
    from dataclasses import replace

    from .api import simulate
    from .outputs.metrics import compute_metrics
    from .planning.planner import PlanningError
    from .scenario import ScenarioError

    _check_solver(args.solver, "--solver")
    rows = ["| scenario | docked | time s | time lost to traffic s | pos err m | heading err deg | "
            "min clearance m | min distance per vessel m | re-plans | held s | solve median / p95 ms |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    paired = []  # (name, run with traffic, run without)
    failed = 0
    for path in args.scenarios:
        sc = _load(path)
        try:
            run = simulate(sc, solver=args.solver, realtime=args.realtime)
            m = compute_metrics(run)
            lost = None
            if sc.traffic or sc.events:
                free_run = simulate(replace(sc, traffic=(), events=()), solver=args.solver,
                                    realtime=args.realtime)
                free = compute_metrics(free_run)
                paired.append((sc.name, run, free_run))
                if m["docked"] and free["docked"]:
                    lost = m["time_to_dock_s"] - free["time_to_dock_s"]
        except PlanningError as exc:
            raise CliError(f"{path}: {exc}") from None
        except ScenarioError as exc:
            raise CliError(str(exc)) from None
        failed += not m["docked"] or m["collision"]
        per = ", ".join(f"{d:.2f}" for d in m["min_clearance_per_vessel_m"]) or "—"
        rows.append(
            f"| {sc.name} | {m['docked']} | {m['time_to_dock_s'] or float('nan'):.1f} | "
            f"{'—' if lost is None else f'{lost:.1f}'} | {m['final_position_error_m']:.3f} | "
            f"{m['final_heading_error_deg']:.2f} | {m['min_clearance_m']:.2f} | {per} | {m['replans']} | "
            f"{m['time_held_s']:.1f} | {m['solve_ms']['median']:.2f} / {m['solve_ms']['p95']:.2f} |")
        print(f"  {sc.name}: {'docked' if m['docked'] else m['reason']}", file=sys.stderr)
    print("\n".join(rows))
    if paired:
        print()
        print("\n".join(solve_time_table(paired)))
    return EXIT_NOT_DOCKED if failed else 0


def solve_time_table(paired) -> list[str]:
    """Markdown rows: PANOC's solve-time median and p95 (and its iterations) with traffic against
    the same scenario without, per scenario and pooled over all their steps. ``paired`` is
    (name, run with traffic, run without)."""
    import numpy as np

    from .solvers import Status

    def stats(runs, what):
        x = np.concatenate([np.asarray(getattr(r, what), float) for r in runs])
        return len(x), np.median(x), np.percentile(x, 95)

    def capped(runs):
        status = [st for r in runs for st in r.solver_status]
        return sum(Status(st).capped for st in status) / max(len(status), 1)

    out = ["| scenario | steps with / without | solve ms with traffic, median / p95 | without | "
           "ratio median / p95 | iterations with, median / p95 | without | "
           "stopped by a cap (iterations; the clock with --realtime), with / without |",
           "|---|---|---|---|---|---|---|---|"]
    groups = [(name, [w], [f]) for name, w, f in paired]
    if len(groups) > 1:
        groups.append(("**pooled**", [w for _, w, _ in paired], [f for _, _, f in paired]))
    for name, with_runs, free_runs in groups:
        n_w, wm, wp = stats(with_runs, "solve_ms")
        n_f, fm, fp = stats(free_runs, "solve_ms")
        _, iwm, iwp = stats(with_runs, "solver_iterations")
        _, ifm, ifp = stats(free_runs, "solver_iterations")
        out.append(f"| {name} | {n_w} / {n_f} | {wm:.2f} / {wp:.2f} | {fm:.2f} / {fp:.2f} | "
                   f"{wm / fm:.2f}× / {wp / fp:.2f}× | {iwm:.0f} / {iwp:.0f} | {ifm:.0f} / {ifp:.0f} | "
                   f"{capped(with_runs) * 100:.1f} % / {capped(free_runs) * 100:.1f} % |")
    return out


PLAN_DESCRIPTION = """\
Plan a scenario's route exactly as `autoberth dock` plans it before its first step (the same
function, limits and refusals: a file that plan accepts is one that dock runs, and a file that
plan refuses, dock refuses with the same message). --plant and --vessel matter as for dock: the
dynamic boat's approach keeps a larger buffer from obstacles.

Output: a line with the route's length and its approach, a line on how the route ends, then one
row per point of the route's path:
  #        the point's index
  x_m y_m  its position (m, the harbor frame)
  s_m      the distance along the route to it (m)
  psi_deg  the boat's heading there (degrees; only where the route sets one: the start, the
           staging pose and the berth, else -)
  point    start, staging pose, berth (or blank: a turn of the path)
The approach is bow (ahead into the berth from a staging pose on its axis), stern (astern from
one), side (sideways from one beside it) or direct (no staging pose fits: the path straight
into the berth). --json prints the same as one JSON object.

A refusal is one line on stderr and exit status 2; it says whether the start or the berth is
the problem and names the obstacle."""

_LEG = {"bow": "ahead", "stern": "astern", "side": "sideways"}


def _plan_rows(r, scenario) -> list[tuple[float, float, float, float | None, str]]:
    """(x, y, s, heading in degrees or None, label) per point of route ``r``'s path."""
    import math

    import numpy as np

    path = np.asarray(r.path, float)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    rows = []
    for i, (x, y) in enumerate(path):
        psi, label = None, ""
        if i == 0:
            psi, label = scenario.start[2], "start"
        elif i == len(path) - 1:
            psi, label = scenario.goal.pose[2], "berth"
        elif r.approach is not None and i == len(path) - 2:
            psi, label = r.approach.staging[2], "staging pose"
        rows.append((float(x), float(y), float(s[i]), None if psi is None else math.degrees(psi), label))
    return rows


def _plan_ending(r) -> str:
    """How route ``r`` ends: the path to the staging pose, then the leg (or the direct way in)."""
    length = r.tracker.length
    if r.approach is not None:
        leg = f"{r.approach.distance:.1f} m {_LEG.get(r.kind, r.kind)} into the berth"
        if r.turns_round:
            return (f"{r.s_astern:.1f} m of path ahead, a turn round of {math.degrees(r.astern_turn):+.0f}°, "
                    f"{r.s_stage - r.s_astern:.1f} m of path astern to the staging pose, then {leg}")
        return f"{r.s_stage:.1f} m of path to the staging pose, then {leg}"
    if r.astern:
        return (f"the path straight into the berth; from {r.s_stage:.1f} m along it the last "
                f"{length - r.s_stage:.1f} m astern")
    return "the path straight into the berth"


def cmd_plan(args) -> int:
    """Plan as dock does before its first step (``autoberth.api.route``) and print the route."""
    import json

    from .api import route
    from .planning.planner import PlanningError
    from .scenario import ScenarioError

    scenario = _load(args.scenario)
    plant_kwargs = _plant_kwargs(args)
    try:
        r = route(scenario, **plant_kwargs)
    except ScenarioError as exc:
        raise CliError(str(exc)) from None
    except PlanningError as exc:
        raise CliError(f"{args.scenario}: {exc}") from None
    rows = _plan_rows(r, scenario)
    detail = r.approach.describe() if r.approach is not None else "direct (no staging pose fits)"
    if args.json:
        print(json.dumps({
            "scenario": scenario.name, "plant": plant_kwargs["plant"], "approach": r.kind,
            "approach_detail": detail, "length_m": round(r.tracker.length, 3),
            "staging_s_m": round(r.s_stage, 3), "astern": bool(r.astern),
            "turn_round_s_m": round(r.s_astern, 3) if r.turns_round else None,
            "padding_m": r.padding,
            "columns": ["x_m", "y_m", "s_m", "psi_deg", "point"],
            "path": [[round(x, 3), round(y, 3), round(s, 3), None if psi is None else round(psi, 3), label]
                     for x, y, s, psi, label in rows]}))
        return 0
    print(f"{scenario.name}: route of {r.tracker.length:.1f} m, {len(rows)} points; approach {r.kind}: {detail}")
    print(f"  {_plan_ending(r)}")
    if r.padding is not None:
        from .control.problem import padding_of
        print(f"  planned in the widest water that reaches the berth: padded {r.padding:.2f} m, less than "
              f"the {padding_of(scenario):.2f} m the hull needs to turn anywhere on the path")
    print(f"  {'#':>3} {'x_m':>9} {'y_m':>9} {'s_m':>8} {'psi_deg':>8}  point")
    for i, (x, y, s, psi, label) in enumerate(rows):
        heading = "-" if psi is None else f"{psi:.1f}"
        print(f"  {i:>3} {x:9.2f} {y:9.2f} {s:8.2f} {heading:>8}  {label}".rstrip())
    return 0


def cmd_suite(args) -> int:
    """Dock every scenario of PATH (and random variants), locally or on a Dask cluster; write
    suite.csv, suite.md, summary.json, report.html and each run's outputs (docs/suite.md)."""
    from . import suite

    _check_solver(args.solver, "--solver")
    for flag, value, bad, need in (("--random", args.random, args.random < 0, ">= 0"),
                                   ("--seed", args.seed, args.seed < 0, ">= 0"),
                                   ("--workers", args.workers, args.workers is not None and args.workers < 1, ">= 1"),
                                   ("--timeout", args.timeout, not args.timeout > 0, "> 0")):
        if bad:
            raise CliError(f"{flag}: must be {need}, got {value:g}")
    try:
        scenarios, errors = suite.collect(args.paths)
        client = suite.connect(args.scheduler) if args.scheduler else None
    except suite.SuiteError as exc:
        raise CliError(str(exc)) from None
    try:
        out = _out_dir(args.out)
        for _, message in errors:
            print(f"autoberth: warning: skipped {message}", file=sys.stderr)
        result = suite.run_suite(scenarios, out, errors=errors, random=args.random, seed=args.seed,
                                 workers=args.workers, client=client, solver=args.solver,
                                 timeout=args.timeout, progress=True, plant=args.plant,
                                 perception=args.perception, realtime=args.realtime)
    except suite.SuiteError as exc:
        raise CliError(str(exc)) from None
    finally:
        if client is not None:
            client.close()
    s = result.summary
    print(f"suite: {s['runs']} run{'s' * (s['runs'] != 1)}, {s['ok']} docked without contact "
          f"({100 * s['success_rate']:.1f} %), {s['failed']} failed; mean score {s['score_mean']:.1f}; "
          f"{result.wall_s:.1f} s; outputs in {args.out}")
    for row in result.failed:
        print(f"  {row['run']}: {row['failure']}", file=sys.stderr)
    return EXIT_NOT_DOCKED if result.failed else 0


PERCEPTION_HELP = ("what the controller knows of the traffic: truth (every vessel exactly), or the tracks of "
                   "ais, radar or fused (AIS, radar and lidar) sensors (default: the scenario's "
                   "[perception] traffic, itself truth by default)")
REALTIME_HELP = ("cap each PANOC solve at the real-time budget (wall clock): the run then depends on "
                 "the machine's load; off by default, so runs are reproducible")


def build_parser() -> argparse.ArgumentParser:
    from .bench import default_solvers
    from .solvers import SOLVER_NAMES

    ap = argparse.ArgumentParser(prog="autoberth", description="Dock a boat by itself.")
    sub = ap.add_subparsers(dest="command", required=True)
    d = sub.add_parser("dock", help="dock one scenario in closed loop and write its outputs")
    d.add_argument("scenario", help="scenario TOML file")
    d.add_argument("--out", default="out", help="output folder (default: out)")
    d.add_argument("--solver", default="panoc", help=f"one of {', '.join(SOLVER_NAMES)} (default panoc)")
    d.add_argument("--realtime", action="store_true", help=REALTIME_HELP)
    d.add_argument("--animate", action="store_true", help="also write run.gif")
    d.add_argument("--perception", default=None, choices=PERCEPTION_MODES, help=PERCEPTION_HELP)
    d.add_argument("--plant", default=None, metavar="NAME",
                   help="kinematic (default: the MPC's own model), dynamic (the boat in wind and "
                        "current behind the EVC rig) or can (the dynamic plant behind a CAN bus)")
    d.add_argument("--vessel", default=None, metavar="FILE",
                   help="vessel file of the dynamic plant (default: the shipped cranchi-e41)")
    bus = d.add_argument_group("the CAN plant (--plant can; docs/can.md)")
    bus.add_argument("--bus-drop", type=float, metavar="P", help="probability that a frame is lost")
    bus.add_argument("--bus-delay", type=float, metavar="S", help="largest extra latency of a frame (s, <= 0.2)")
    bus.add_argument("--bus-garbage", type=float, metavar="P", help="probability of a random frame after each frame")
    bus.add_argument("--bus-silent-at", type=float, metavar="T", help="simulated time (s) the state frames stop")
    bus.add_argument("--bus-seed", type=int, metavar="S", help="seed of the bus faults (default 0)")
    bus.add_argument("--geodesy", choices=("wgs84", "equirectangular"), default=None,
                     help="local frame <-> lat/lon: pymap3d's WGS-84 (default) or the thesis's formula")
    d.set_defaults(func=cmd_dock)
    r = sub.add_parser("rig", help="the EVC rig side alone on a CAN bus (hardware or another program)")
    r.add_argument("scenario", help="scenario TOML file (the harbor's origin and the start pose)")
    r.add_argument("--bus", default="socketcan", help="python-can interface (default socketcan)")
    r.add_argument("--channel", default="can0", help="interface channel (default can0)")
    r.add_argument("--underlying", default="auto", choices=("auto", "dynamic", "kinematic"),
                   help="the plant the rig drives (default: the dynamic plant)")
    r.add_argument("--vessel", default=None, help="vessel file of the dynamic plant")
    r.add_argument("--geodesy", choices=("wgs84", "equirectangular"), default="wgs84")
    r.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S s (default: Ctrl-C)")
    r.set_defaults(func=cmd_rig)
    b = sub.add_parser("bench", help="paired solver benchmark on the same problems")
    b.add_argument("scenarios", nargs="+", help="scenario TOML files")
    b.add_argument("--solvers", default=",".join(default_solvers()),
                   help=f"comma-separated, from {', '.join(SOLVER_NAMES)} (default: %(default)s)")
    b.add_argument("--horizon", type=int, nargs="+", default=[40],
                   help="horizon lengths N; other than 40 runs the scaling study (one solver built per size)")
    b.add_argument("--static-slots", type=int, nargs="+", default=[16],
                   help="static-obstacle slot counts; other than 16 runs the scaling study")
    b.add_argument("--out", default="bench-out")
    b.add_argument("--source", default=None, metavar="DIR",
                   help="scaling study: the source checkout to build each size from (codegen/, "
                        "rust/; default: the current directory)")
    b.add_argument("--build", default=None, metavar="DIR",
                   help="scaling study: the folder its per-size builds go into "
                        "(default: build/scaling of the checkout)")
    b.add_argument("--no-closed-loop", action="store_true", help="skip the closed loops driven by each baseline")
    b.add_argument("--no-realtime", action="store_true",
                   help="skip the real-time rows (PANOC with its 4.5 ms and 10 ms wall-clock caps)")
    b.set_defaults(func=cmd_bench)
    tb = sub.add_parser("table", help="dock several scenarios and print one markdown table")
    tb.add_argument("scenarios", nargs="+")
    tb.add_argument("--solver", default="panoc", help=f"one of {', '.join(SOLVER_NAMES)} (default panoc)")
    tb.add_argument("--realtime", action="store_true", help=REALTIME_HELP)
    tb.set_defaults(func=cmd_table)
    su = sub.add_parser("suite", help="a benchmark of harbors: dock many scenarios and random variants")
    su.add_argument("paths", nargs="*", default=["scenarios/"], metavar="PATH",
                    help="scenario files or folders of them (*.toml, recursively; default: scenarios/)")
    su.add_argument("--random", type=int, default=0, metavar="K", help="K random start poses per scenario")
    su.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the random variants (default 0)")
    su.add_argument("--workers", type=int, default=None, metavar="N", help="local worker processes (default: CPUs)")
    su.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run on the Dask cluster of this scheduler (tcp://HOST:PORT) instead")
    su.add_argument("--out", default="suite-out", help="output folder (default: suite-out)")
    su.add_argument("--solver", default="panoc", help=f"one of {', '.join(SOLVER_NAMES)} (default panoc)")
    su.add_argument("--plant", default="kinematic", choices=("kinematic", "dynamic", "can"),
                    help="the boat the runs dock (default kinematic); on dynamic or can every random "
                         "variant also gets random wind and current")
    su.add_argument("--perception", default=None, choices=PERCEPTION_MODES, help=PERCEPTION_HELP)
    su.add_argument("--realtime", action="store_true", help=REALTIME_HELP)
    su.add_argument("--timeout", type=float, default=600.0, metavar="S",
                    help="wall-clock seconds per run before it counts as failed (default 600)")
    su.set_defaults(func=cmd_suite)
    ve = sub.add_parser("vessel", help="what a vessel file's boat can do, beside the MPC's bounds")
    ve.add_argument("file", nargs="?", default=None, metavar="FILE",
                    help="vessel file (default: the shipped cranchi-e41)")
    ve.set_defaults(func=cmd_vessel)
    p = sub.add_parser("plan", help="plan a scenario's route as dock does and print it (no simulation)",
                       description=PLAN_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--plant", default=None, metavar="NAME",
                   help="the plant dock would drive: kinematic (default), dynamic or can")
    p.add_argument("--vessel", default=None, metavar="FILE",
                   help="vessel file of the dynamic plant (default: the shipped cranchi-e41)")
    p.add_argument("--json", action="store_true", help="print the route as one JSON object")
    p.set_defaults(func=cmd_plan)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except CliError as exc:
        print(f"autoberth: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("autoberth: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
