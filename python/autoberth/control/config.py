"""The supervisor's thresholds: every distance, time, angle and share its rules decide by.

Every threshold the supervisor's rules and targets decide by is a field here, with its unit and
the reason for it; a controller takes it as ``MpcConfig.supervisor``. What ``MpcConfig`` keeps
is what ``MpcConfig.for_plant`` changes per plant (the slow zone, the berthing speed, giving way,
the stop deceleration, the traffic lag), what the problem builder shares (``stopped_speed``), and
the cost weights the targets set (``transit_psi_weight``, ``point_weight``, ``leg_psi_weight``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

__all__ = ["SupervisorConfig"]


@dataclass(frozen=True)
class SupervisorConfig:
    """The supervisor's thresholds, each with its unit and reason (see the module docstring)."""

    # -- targets ----------------------------------------------------------------------------
    #: horizons' worth of cruise distance before the berth in which the berth heading rules
    final_approach: float = 2.0
    #: m/s^2: the velocity reference brakes to a stop at this rate, reaching zero at the point
    #: in finite time instead of creeping up to it
    approach_decel: float = 0.05
    #: m: the shortest terminal lookahead; a target closer than this gives the plan no direction
    min_lookahead: float = 2.0
    #: share of this step's speed cap the terminal target's reach is sized for: a target beyond
    #: what the boat can cover pins the plan to its bounds, where PANOC converges slowest
    reach_share: float = 0.9
    #: m before the staging point within which the boat stops there to turn
    stage_zone: float = 3.0
    #: m before the berth within which every stage of the window is pulled towards it
    point_zone: float = 2.0
    #: m from the staging point within which the turn there may begin: the footprint of the
    #: turn was checked there
    pivot_tolerance: float = 0.75
    #: m: the direct route's staging point is reached within this (then the boat backs in)
    direct_staged_distance: float = 2.0
    #: rad (20°): ... and with the berth heading within this
    direct_staged_heading: float = math.radians(20)
    #: rad (20°): turning round on the way to the staging point (``Route.s_astern``), the boat
    #: starts backing once its heading is within this of the path's heading reversed
    round_heading: float = math.radians(20)
    #: m: ... or once it is this far past the turn point (it is backing, whatever its heading)
    round_committed: float = 3.0
    #: m: a planned approach's staging pose is reached within this (then the leg begins)
    leg_staged_distance: float = 1.5
    #: rad (15°): ... and with the berth heading within this
    leg_staged_heading: float = math.radians(15)
    #: rad (20°): a bow leg whose turn at the staging point is smaller than this is sailed
    #: through without a stop; the path arrives lined up
    aligned_turn: float = math.radians(20)
    #: m before the staging point where a lined-up bow leg takes over from the path
    aligned_through: float = 0.5
    #: rad (20°): the path to the staging point runs within this of the berth heading: no corner
    #: is left, and the berth heading may take over
    lined_up_heading: float = math.radians(20)
    #: m between the path headings compared for ``lined_up_heading``
    lined_up_step: float = 1.0
    #: rad (30°): the staging turn goes the checked way round once it is more than this from
    #: the berth heading the short way
    turn_way: float = math.radians(30)
    #: rad (90°): the most of a turn given as one step's terminal target (so that the turn ends
    #: before it overshoots): at the staging point and in a turn back
    turn_step: float = math.pi / 2
    #: share of the sideways speed a sideways leg's target is sized for: a target too far
    #: sideways invites turning the boat to use surge instead of sway
    side_cap_share: float = 0.5
    #: share of the horizon's travel at the leg's speed that the leg's target lies ahead: within
    #: reach, with room for the lag of the plan behind it
    leg_reach_share: float = 0.8
    #: m: the least of it, so that the target still gives the leg a direction near the berth
    leg_min_reach: float = 1.0
    #: bisections of the path ahead for the farthest point the boat can see
    sight_bisections: int = 6
    #: m: a target hidden behind a corner is still at least this far ahead
    sight_min_ahead: float = 2.0

    # -- progress ---------------------------------------------------------------------------
    #: s without progress (of ``stuck_distance``) before a re-plan with another approach
    stuck_time: float = 30.0
    #: m of the distance to go (route left, a heading error counting L/2 per radian) that counts
    #: as progress
    stuck_distance: float = 1.0
    #: no-progress re-plans before the run ends "stuck"
    max_stuck: int = 3
    #: s of a hold (no way through) before the run ends "boxed_in"
    boxed_in_after: float = 150.0
    #: m of path left to the staging point within which the heading error counts as distance
    heading_counts_within: float = 3.0
    #: m from the berth within which settling is the sim's business (no progress supervision)
    near_berth: float = 1.0
    #: stuck_time's within 1 m of the berth without settling before the run ends "stuck"
    near_berth_stuck_times: float = 2.0

    # -- turn back --------------------------------------------------------------------------
    #: deg: in transit, a boat pointing more than this away from its path (after a hard dodge,
    #: say) stops and turns on the spot: left to itself it may run the rest of the way astern
    #: and reach the berth the wrong way round
    turn_back_deg: float = 120.0
    #: deg: the turn back ends within this of the path's heading
    turned_back_deg: float = 30.0
    #: s: a turn that cannot finish is given up, and not retried as long
    turn_back_timeout: float = 60.0
    #: s between the footprint checks of a turn back that has no room yet
    turn_room_every: float = 1.0
    #: turn_back_timeout's after a turn back began before another may begin
    turn_back_retry_timeouts: float = 2.0

    # -- traffic ----------------------------------------------------------------------------
    #: m of path ahead checked for crossing traffic
    give_way_lookahead: float = 60.0
    #: m between the path points checked for crossing traffic
    give_way_step: float = 1.0
    #: rad (45°): a vessel crosses when its track is this far off the path's direction
    give_way_crossing: float = math.radians(45.0)
    #: share of ``MpcConfig.stop_decel`` (surge) a yield brakes at: gentle, and room to spare
    give_way_decel_share: float = 0.5
    #: m the bow's reference point stops short of a crossing vessel's zone
    give_way_short: float = 1.0
    #: m/s: the least speed a yield's timing assumes (a boat at rest gets there eventually)
    give_way_min_speed: float = 0.1
    #: m/s: a vessel gaining on the boat (or closing head-on) slower than this is not kept clear of
    keep_clear_closing: float = 0.1
    #: s: a vessel on the boat's line this close in time is kept clear of
    keep_clear_time: float = 30.0
    #: rad (20°): a head-on vessel is met on a straight stretch of path (no bend sharper than this)
    head_on_bend: float = math.radians(20.0)
    #: m between the headings compared along the straight stretch
    head_on_step: float = 5.0
    #: m: a head-on vessel is passed to starboard unless port is this much less of a move
    head_on_starboard: float = 1.0
    #: bisections for the largest move over that the free water allows
    lane_bisections: int = 8
    #: points of the path window checked in free water when moving over
    lane_window_points: int = 8

    # -- re-planning ------------------------------------------------------------------------
    #: s between re-plans (rate limit), map changes excepted
    replan_min_interval: float = 5.0
    #: s a stopped vessel must block the path before a re-plan (not one passing by)
    blocked_persist: float = 2.0
    #: m of path ahead checked for blocking vessels
    blocked_lookahead: float = 60.0
    #: m off the path before a re-plan from where the boat is
    drift_limit: float = 8.0
    #: s between re-plan attempts while holding
    hold_retry: float = 3.0
    #: points along ``MpcConfig.blocked_lookahead`` checked against stopped vessels
    blocked_samples: int = 40
    #: m less than the hull padding by which a stopped vessel's ellipse is grown for the
    #: blocking check: a vessel the route was planned around just clear is not blocking it
    blocked_slack: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"SupervisorConfig.{f.name} must be a finite number >= 0, got {value!r}")
