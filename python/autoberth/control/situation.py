"""The world as one supervisor step sees it, and the one owner of the harbor in force.

:class:`Waters` owns the harbor in force and everything derived from it: the planner's free
water (the terminal target's line of sight, the lane kept), the prepared obstacle outlines (the
speed caps) and the MPC's map (made by the ``build_map`` it is given: ``problem.build_map``). A
harbor event makes a new ``Harbor`` object; the derived data follow it once, when it comes into
force. Each step it builds one frozen :class:`Situation`.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from shapely.geometry import Polygon as ShapelyPolygon

from ..scenario import Harbor, Scenario, Traffic
from ..sim.world import Snapshot

if TYPE_CHECKING:
    from .rules import SpeedCaps

__all__ = ["Situation", "Waters", "free_water", "stopped_vessels"]


@dataclass(frozen=True, eq=False)
class Situation:
    """One step's world, as every rule of the supervisor reads it."""

    t: float  # s
    eta: np.ndarray  # (3,) the measured pose
    nu: np.ndarray  # (3,) the last command
    traffic: tuple[Traffic, ...]
    harbor: Harbor  # the harbor in force
    free: Any  # the planner's free water in it (prepared shapely geometry), None: no map
    stopped: tuple[int, ...]  # traffic slower than MpcConfig.stopped_speed (moored, stopped)
    speed_cap: float  # m/s: this step's bound on |u|, |v| and their norm (rules.SpeedCaps)

    @property
    def moving(self) -> tuple[int, ...]:
        """The traffic under way."""
        return tuple(i for i in range(len(self.traffic)) if i not in self.stopped)


def stopped_vessels(traffic: Sequence[Traffic], stopped_speed: float) -> tuple[int, ...]:
    """The indices of the vessels slower than ``stopped_speed`` m/s."""
    return tuple(i for i, tr in enumerate(traffic) if float(np.hypot(*tr.velocity)) < stopped_speed)


def free_water(harbor: Harbor, vessel, padding: float | None = None):
    """The planner's free water in ``harbor`` (prepared), or None: no map (a hand-built harbor
    the planner rejects), aim along the path. ``padding``: that of a narrower map the route was
    planned in (``Route.padding``); None: the planner's."""
    try:
        from ..planning.approach import narrow_map, route_maps
        free = (route_maps(harbor, vessel)[-1] if padding is None else narrow_map(harbor, vessel, padding)).free
        shapely.prepare(free)
        return free
    except Exception:  # noqa: BLE001 - no map (a hand-built harbor the planner rejects): aim along the path
        return None


class Waters:
    """The one owner of the harbor in force (the last snapshot's; None: the scenario's) and of
    what is derived from it, computed again only when the harbor changes."""

    def __init__(self, scenario: Scenario, stopped_speed: float,
                 build_map: Callable[[Harbor, Scenario], Any] | None = None):
        self.scenario, self.stopped_speed, self._build_map = scenario, stopped_speed, build_map
        self._take(scenario.harbor)

    def _take(self, harbor: Harbor) -> None:
        self.harbor = harbor
        self.free = free_water(harbor, self.scenario.vessel)
        self._narrow: dict[float, Any] = {}  # padding -> the free water of a narrower map
        self.obstacles = [ShapelyPolygon(o) for o in harbor.obstacles]
        shapely.prepare(self.obstacles)
        self._map: Any = None

    def take(self, snap: Snapshot) -> bool:
        """Take the snapshot's harbor as the one in force; whether it changed."""
        harbor = snap.harbor if snap.harbor is not None else self.scenario.harbor
        if harbor is self.harbor:
            return False
        self._take(harbor)
        return True

    @property
    def map(self) -> Any:
        """The MPC's map of the harbor in force (``build_map(harbor, scenario)``, once per harbor)."""
        if self._build_map is None:
            raise ValueError("these Waters were made without build_map: they keep no MPC map")
        if self._map is None:
            self._map = self._build_map(self.harbor, self.scenario)
        return self._map

    def free_for(self, padding: float | None):
        """The free water of the harbor in force for a route planned with ``padding``
        (``Route.padding``; None: the planner's map)."""
        if padding is None:
            return self.free
        if padding not in self._narrow:
            self._narrow[padding] = free_water(self.harbor, self.scenario.vessel, padding)
        return self._narrow[padding]

    def situation(self, snap: Snapshot, caps: SpeedCaps, closing_only: bool,
                  padding: float | None = None) -> Situation:
        """This step's :class:`Situation`, its speed cap from ``caps`` (``closing_only``: see
        :class:`autoberth.control.rules.SpeedCaps`), its free water that of the route's map
        (``padding``, :meth:`free_for`)."""
        self.take(snap)
        stopped = stopped_vessels(snap.traffic, self.stopped_speed)
        return Situation(t=float(snap.t), eta=snap.eta, nu=snap.nu, traffic=tuple(snap.traffic),
                         harbor=self.harbor, free=self.free_for(padding), stopped=stopped,
                         speed_cap=caps.cap(snap, self.harbor, self.obstacles, stopped, closing_only))
