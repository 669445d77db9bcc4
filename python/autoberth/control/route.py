"""The route a docking run follows and the supervisor's modes on it."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from ..planning.approach import DIRECT, Approach, ApproachPlan
from ..planning.planner import PathTracker
from ..scenario import Scenario

__all__ = ["Mode", "Route"]


class Mode(StrEnum):
    TRANSIT = "transit"
    APPROACH = "approach"
    STAGING = "staging"
    ASTERN = "astern"
    SIDEWAYS = "sideways"
    TURN = "turn"
    HOLD = "hold"


@dataclass(frozen=True, eq=False)
class Route:
    """A planned path and how it ends: an approach leg from a staging pose, or (the direct
    fallback) the path straight into the berth, stern first from a staging point on it when the
    berth heading opposes the arrival."""

    path: np.ndarray  # (M, 2): ... staging point, berth
    tracker: PathTracker
    astern: bool  # the leg into the berth is sailed astern
    s_stage: float  # m along the path: the staging point (the path's end when there is none)
    approach: Approach | None = None  # None: the direct route
    #: m along the path where the boat turns round, then sails the path astern to the staging
    #: point (``ApproachPlan.s_astern``; inf: none)
    s_astern: float = math.inf
    astern_turn: float = 0.0  # rad, the signed turn there (the way whose footprint was checked)
    #: m: the padding of the map the path was planned in when narrower than the planner's
    #: (``ApproachPlan.padding``); the supervisor's free water is that map's. None: the planner's
    padding: float | None = None

    @property
    def kind(self) -> str:
        return self.approach.kind if self.approach is not None else DIRECT

    @property
    def staged_leg(self) -> bool:
        """The route ends in a planned approach leg (not the direct fallback)."""
        return self.kind != DIRECT

    @classmethod
    def from_plan(cls, plan: ApproachPlan, scenario: Scenario) -> Route:
        if plan.approach.kind == DIRECT:
            return replace(cls.from_path(plan.path, scenario), padding=plan.padding)
        return cls(path=np.asarray(plan.path, float), tracker=PathTracker(plan.path),
                   astern=plan.approach.kind == "stern", s_stage=plan.s_stage, approach=plan.approach,
                   s_astern=plan.s_astern, astern_turn=plan.astern_turn, padding=plan.padding)

    @classmethod
    def from_path(cls, path, scenario: Scenario) -> Route:
        """The direct route along ``path`` (no approach planned)."""
        v = scenario.vessel
        path = np.asarray(path, float)
        tracker = PathTracker(path)
        # A berth entered stern first: the goal heading opposes the path's last leg. The boat
        # first stops at a staging pose on the path, one hull length before the last leg,
        # already turned to the berth heading; then it backs in.
        d = path[-1] - tracker.point_at(max(tracker.length - v.length, 0.0))
        astern = math.cos(scenario.goal.pose[2] - math.atan2(d[1], d[0])) < -0.5
        s_stage = tracker.length
        if astern:
            legs = np.linalg.norm(np.diff(path, axis=0), axis=1)
            s_stage = max(tracker.length - float(np.sum(legs[-2:])) - v.length, 0.0)
        return cls(path=path, tracker=tracker, astern=astern, s_stage=s_stage)

    @property
    def turns_round(self) -> bool:
        """The boat turns round on the way to the staging point and backs the rest of it."""
        return math.isfinite(self.s_astern)

    def astern_heading(self, s: float) -> float:
        """The heading that sails the path astern at ``s`` m (at least the turn point)."""
        return self.tracker.heading_at(max(s, self.s_astern) + 1e-6) + math.pi

    def leg_only(self, xy) -> Route:
        """The same approach, from ``xy`` straight along its leg (a re-plan once staged)."""
        path = np.array([np.asarray(xy, float)[:2], self.path[-1]])
        return Route(path=path, tracker=PathTracker(path), astern=self.astern, s_stage=0.0,
                     approach=self.approach, padding=self.padding)
