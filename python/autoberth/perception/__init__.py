"""Traffic as the boat perceives it: AIS, radar and lidar into Stone Soup tracks, and the tracks
as the vessels the controller sees.

Modes (``--perception``): ``truth`` (no sensors: the controller sees the true vessels, as
always), ``ais`` (AIS reports only), ``radar`` (radar only), ``fused`` (AIS, radar and lidar).
:class:`Perceiver` runs the sensors against the true world at each control step, feeds the
tracker and hands the controller one ``Traffic`` per confirmed track:

- centre and velocity: the track's, predicted to now;
- semi-axes: the vessel's from its AIS static report (to bow and stern, port and starboard),
  else ``tracker.semi_axes``; each grown by ``n_sigma`` times the position's standard
  deviation along its most uncertain direction. The prediction grows that deviation with the
  age of the last update (the constant-velocity model's process noise and the velocity's
  uncertainty), so a 30 s old class B report is a big ellipse; a track not updated for
  ``delete_after`` s (``coast`` s if no AIS report reached it), or grown past ``max_sigma``, is
  dropped;
- heading: the last AIS true heading; else the track's course when it moves faster than
  0.5 m/s; else none, and the ellipse is a circle of the larger semi-axis.

Detections that fall on the chart (inside an obstacle, outside the shore line, or within
``CHART_MASK`` m of either) are dropped before the tracker, as a radar overlay masks land: the
chart is known, the sensors look for what moves. A radar return is the chart's also within
``RADAR_MASK`` times its own position's standard deviation of it. Metrics and contacts stay against the truth.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import shapely
from shapely.geometry import Polygon as ShapelyPolygon

from .. import geometry
from ..bus.geodesy import frame_for
from ..scenario import PERCEPTION_MODES, Scenario, Traffic
from .ais import AisReceiver
from .sensors import Lidar, Radar
from .tracker import Tracker, TrackState

__all__ = ["CHART_MASK", "PERCEPTION_MODES", "Perceiver", "StepLog", "check_mode"]

CHART_MASK = 1.5  # m: detections this close to the chart's obstacles or shore are the chart's
LIDAR_GAP = 1.5  # m between neighbouring lidar returns of one cluster
LIDAR_MIN_POINTS = 3
RADAR_MASK = 3.0  # standard deviations of a radar return within which the chart claims it
MAP_AFTER = 5.0  # s a track must have been stationary before it is a static obstacle
MAP_DRIFT = 3.0  # m it may have moved since it began (a radar-started track begins 2 m off)
MAP_SPEED = 0.5  # m/s its speed must stay under
MAP_CLEAR = 15.0  # m from every AIS track (a vessel's own duplicate track is no obstacle)
MAP_MATCH = 3.0  # m between a lidar cluster and the track it belongs to
MAP_SCANS = 3  # lidar scans of a track needed, and kept, for its rectangle
MAP_MIN_SIDE = 0.5  # m
#: m a sensed obstacle must grow by, seen from elsewhere, before the chart takes the larger
#: one (the lidar sees the near faces only; noise alone must not re-plan every scan)
MAP_GROW = 0.3
MOVING_SPEED = 0.5  # m/s: a track this fast has a course for its ellipse


def check_mode(mode: str) -> str:
    if mode not in PERCEPTION_MODES:
        raise ValueError(f"unknown perception {mode!r}; choose one of {', '.join(PERCEPTION_MODES)}")
    return mode


@dataclass
class StepLog:
    t: float
    tracks: list[TrackState]
    seen: tuple[Traffic, ...]  # what the controller was given


@dataclass
class Perceiver:
    """The sensors and the tracker of one run (``mode`` one of ais, radar, fused)."""

    scenario: Scenario
    mode: str
    log: list[StepLog] = field(default_factory=list)

    def __post_init__(self) -> None:
        check_mode(self.mode)
        if self.mode == "truth":
            raise ValueError("perception 'truth' has no sensors: run without a Perceiver")
        p = self.scenario.perception
        seeds = np.random.SeedSequence(p.seed).spawn(3)
        frame = frame_for(self.scenario.harbor)
        self.ais = (AisReceiver(self.scenario.traffic, p.ais, frame, np.random.default_rng(seeds[0]))
                    if self.mode in ("ais", "fused") else None)
        self.radar = Radar(p.radar, np.random.default_rng(seeds[1])) if self.mode in ("radar", "fused") else None
        self.lidar = Lidar(p.lidar, np.random.default_rng(seeds[2])) if self.mode == "fused" else None
        self.tracker = Tracker(p.tracker, p.radar.period)
        self.counts = {"ais_reports": 0, "radar_returns": 0, "radar_clutter": 0, "radar_masked": 0,
                       "lidar_scans": 0, "lidar_clusters": 0}
        self._water_for: object = None
        self._water = None
        self.uncharted = set(p.uncharted)
        self.sensed: list[np.ndarray] = []  # the obstacles the lidar found, in order
        self.events: list[dict] = []  # {"t", "event": "sensed_obstacle", "detail"}
        self._chart_of: tuple = (None, -1, None)  # (the true harbor, len(sensed), its chart)
        self._points: dict[int, list[np.ndarray]] = {}  # track id -> its lidar clusters' points
        self._sensed_points: list[np.ndarray] = []  # per sensed obstacle, every return of it
        self._version = 0  # counts the changes of the sensed obstacles (the chart's cache key)
        self._lidar_water: tuple = (None, -1, None)  # (harbor, version, the lidar's water mask)

    def _water_mask(self, harbor):
        if self._water_for is not harbor:
            water = ShapelyPolygon(harbor.boundary).difference(
                shapely.union_all([ShapelyPolygon(p) for p in harbor.obstacles]))
            self._shore = water.boundary
            shapely.prepare(self._shore)
            self._water = water.buffer(-CHART_MASK)
            shapely.prepare(self._water)
            self._water_for = harbor
        return self._water

    def chart(self, harbor):
        """The harbor as the boat's chart has it: the true ``harbor`` without the uncharted
        obstacles, with every obstacle the lidar found (``sensed-1``, ...). The same object
        while neither changes (the controller rebuilds its map when the harbor object
        changes); ``harbor`` itself when there is nothing to take out or add."""
        if not self.uncharted and not self.sensed:
            return harbor
        if self._chart_of[0] is harbor and self._chart_of[1] == self._version:
            return self._chart_of[2]
        names = harbor.obstacle_names or (None,) * len(harbor.obstacles)
        keep = [(n, o) for n, o in zip(names, harbor.obstacles) if n is None or n not in self.uncharted]
        keep += [(f"sensed-{i + 1}", tuple((float(x), float(y)) for x, y in poly))
                 for i, poly in enumerate(self.sensed)]
        chart = replace(harbor, obstacles=tuple(o for _, o in keep), obstacle_names=tuple(n for n, _ in keep))
        self._chart_of = (harbor, self._version, chart)
        return chart

    def _lidar_mask(self, harbor):
        """The water the lidar's clusters are looked for in: the chart's, with the sensed
        obstacles and their surroundings given back (their returns refine them)."""
        if self._lidar_water[0] is harbor and self._lidar_water[1] == self._version:
            return self._lidar_water[2]
        water = self._water_mask(self.chart(harbor))
        if self.sensed:
            seen = shapely.union_all([ShapelyPolygon(p).buffer(CHART_MASK + MAP_MATCH) for p in self.sensed])
            bare = ShapelyPolygon(harbor.boundary).difference(shapely.union_all(
                [ShapelyPolygon(o) for n, o in zip(harbor.obstacle_names or (None,) * len(harbor.obstacles),
                                                   harbor.obstacles) if n is None or n not in self.uncharted]))
            water = water.union(seen.intersection(bare.buffer(-CHART_MASK)))
            shapely.prepare(water)
        self._lidar_water = (harbor, self._version, water)
        return water

    def _refine(self, t: float, clusters) -> list:
        """The lidar clusters that belong to no sensed obstacle; those that do (within
        ``MAP_MATCH`` of it) add their returns to it, and it grows to the rectangle of all of
        them once that reaches ``MAP_GROW`` m beyond it (a ``sensed_obstacle`` event)."""
        rest = []
        for centre, sigma, pts in clusters:
            near = [i for i, p in enumerate(self.sensed)
                    if ShapelyPolygon(p).distance(shapely.MultiPoint(pts)) <= MAP_MATCH]
            if not near:
                rest.append((centre, sigma, pts))
                continue
            i = near[0]
            self._sensed_points[i] = _hull_points(np.vstack([self._sensed_points[i], pts]))
            grown = _rectangle(self._sensed_points[i])
            if not ShapelyPolygon(self.sensed[i]).buffer(MAP_GROW).covers(ShapelyPolygon(grown)):
                self.sensed[i] = grown
                self._version += 1
                self.events.append({"t": float(t), "event": "sensed_obstacle",
                                    "detail": f"sensed-{i + 1} grown: {_describe(grown)}, from the lidar"})
        return rest

    def observe(self, t: float, own_eta, traffic: tuple[Traffic, ...], harbor) -> tuple[Traffic, ...]:
        """The traffic the controller sees at ``t``: the sensors of this step against the true
        ``traffic`` and ``harbor``, the tracker, the tracks as vessels. Detections are masked
        with the chart (:meth:`chart`), not with the true harbor."""
        s, tk = self.scenario.perception, self.tracker
        own = np.asarray(own_eta, float)[:2]
        water = self._water_mask(self.chart(harbor))
        dets = []
        if self.ais is not None:
            for rep in self.ais.receive(t, traffic):
                self.counts["ais_reports"] += 1
                dets.append(tk.ais_detection(rep, max(s.ais.position_noise, 0.2), max(s.ais.speed_noise, 0.05)))
        if self.radar is not None and self.radar.due(t):
            rets = self.radar.scan(t, own, traffic, harbor)
            self.counts["radar_returns"] += len(rets)
            self.counts["radar_clutter"] += sum(r.source == "clutter" for r in rets)
            if rets:
                xy = np.array([[r.origin[0] + r.range * math.cos(r.bearing),
                                r.origin[1] + r.range * math.sin(r.bearing)] for r in rets])
                # on the chart: within CHART_MASK of it, or within RADAR_MASK of the return's
                # own standard deviation (a 1 degree bearing error is 3.5 m at 200 m)
                rng_ = np.array([r.range for r in rets])
                sd = np.hypot(s.radar.range_noise, rng_ * math.radians(s.radar.bearing_noise))
                wet = (shapely.contains_xy(water, xy[:, 0], xy[:, 1])
                       & (shapely.distance(self._shore, shapely.points(xy)) > RADAR_MASK * sd))
                self.counts["radar_masked"] += int((~wet).sum())
                dets += [tk.radar_detection(r, max(s.radar.range_noise, 0.1), max(s.radar.bearing_noise, 0.05))
                         for r, w in zip(rets, wet) if w]
        clusters = []
        if self.lidar is not None and self.lidar.due(t):
            scan = self.lidar.scan(t, own, traffic, harbor)
            self.counts["lidar_scans"] += 1
            clusters = self._refine(t, lidar_clusters(scan.points(), self._lidar_mask(harbor), with_points=True))
            for centre, sigma, _pts in clusters:
                self.counts["lidar_clusters"] += 1
                dets.append(tk.lidar_detection(t, centre, sigma))
        tk.update(dets)
        tracks = tk.tracks_at(t)
        if clusters:
            tracks = self._map(t, tracks, clusters)
        seen = tuple(self.as_traffic(tr) for tr in tracks)
        self.log.append(StepLog(t, tracks, seen))
        return seen

    def _map(self, t: float, tracks: list[TrackState], clusters) -> list[TrackState]:
        """Tracks that are static obstacles: no AIS report, stationary since they began
        (``MAP_AFTER`` s, within ``MAP_DRIFT`` m, slower than ``MAP_SPEED``), ``MAP_CLEAR`` m
        from every AIS track, seen by the lidar. Each becomes an obstacle of the chart, the
        rectangle of its lidar returns (at least ``MAP_MIN_SIDE`` a side), and leaves the
        tracker; its returns are the chart's from then on."""
        for centre, _sigma, pts in clusters:
            near = [tr for tr in tracks if math.dist(tr.position, centre) <= MAP_MATCH]
            if near:
                tr = min(near, key=lambda tr: math.dist(tr.position, centre))
                self._points.setdefault(tr.id, []).append(pts)
                del self._points[tr.id][:-MAP_SCANS]
        ais = [tr for tr in tracks if tr.mmsi is not None]
        out = []
        for tr in tracks:
            first = self.tracker.first.get(tr.id)
            pts = self._points.get(tr.id)
            if (tr.mmsi is None and first is not None and pts and len(pts) >= MAP_SCANS
                    and t - first[0] >= MAP_AFTER and math.dist(first[1], tr.position) <= MAP_DRIFT
                    and math.hypot(*tr.velocity) < MAP_SPEED
                    and all(math.dist(a.position, tr.position) > MAP_CLEAR for a in ais)):
                poly = _rectangle(np.vstack(pts))
                self.sensed.append(poly)
                self._sensed_points.append(_hull_points(np.vstack(pts)))
                self._version += 1
                self.tracker.drop(tr.id)
                self._points.pop(tr.id, None)
                self.events.append({"t": float(t), "event": "sensed_obstacle",
                                    "detail": f"sensed-{len(self.sensed)}: {_describe(poly)}, from the lidar "
                                              f"(track {tr.id})"})
                continue
            out.append(tr)
        return out

    def as_traffic(self, tr: TrackState) -> Traffic:
        """A track as a vessel for the controller (its ellipse grown with its uncertainty)."""
        ts = self.scenario.perception.tracker
        dims = self.ais.dimensions.get(tr.mmsi) if (self.ais is not None and tr.mmsi is not None) else None
        a, b = ((0.5 * (dims[0] + dims[1]), 0.5 * (dims[2] + dims[3])) if dims is not None else ts.semi_axes)
        a, b = max(a, 0.5), max(b, 0.5)
        speed = math.hypot(*tr.velocity)
        if tr.heading is not None:
            heading = tr.heading
        elif speed >= MOVING_SPEED:
            heading = math.atan2(tr.velocity[1], tr.velocity[0])
        else:
            heading, a, b = 0.0, max(a, b), max(a, b)
        grow = ts.n_sigma * tr.sigma
        vel = tr.velocity
        if speed > 99.0:  # Traffic's bound; a wild track cannot be faster than that
            vel = (vel[0] * 99.0 / speed, vel[1] * 99.0 / speed)
        name = f"track {tr.id}" + (f" (MMSI {tr.mmsi})" if tr.mmsi is not None else "")
        return Traffic(center=(float(tr.position[0]), float(tr.position[1])), velocity=(float(vel[0]), float(vel[1])),
                       semi_axes=(float(a + grow), float(b + grow)), heading=float(heading), name=name)

    def stats(self) -> dict:
        out = dict(self.counts)
        if self.ais is not None:
            out["ais_sent"], out["ais_lost"] = self.ais.sent, self.ais.lost
        out["tracks_started"] = self.tracker._count
        out["tracks_dropped"] = self.tracker.deleted
        return out


def _hull_points(points: np.ndarray) -> np.ndarray:
    """The vertices of the convex hull of ``points`` (the same rectangle, and few points to keep)."""
    hull = shapely.MultiPoint(points).convex_hull
    coords = hull.exterior.coords[:-1] if hull.geom_type == "Polygon" else hull.coords
    return np.asarray(coords, float).reshape(-1, 2)


def _describe(poly: np.ndarray) -> str:
    """'1.6 m x 3.0 m at (34.3, 17.7)' for a sensed rectangle."""
    w, h = float(np.hypot(*(poly[1] - poly[0]))), float(np.hypot(*(poly[2] - poly[1])))
    c = poly.mean(axis=0)
    return f"{w:.1f} m x {h:.1f} m at ({c[0]:.1f}, {c[1]:.1f})"


def _rectangle(points: np.ndarray) -> np.ndarray:
    """(4, 2) the smallest rotated rectangle round ``points``, each side at least
    ``MAP_MIN_SIDE``, counter-clockwise."""
    shape = shapely.MultiPoint(points).buffer(MAP_MIN_SIDE / 2, quad_segs=2).minimum_rotated_rectangle
    xy = np.asarray(shape.exterior.coords, float)[:-1]
    return geometry.orient_ccw(xy)


def lidar_clusters(points: np.ndarray, water, with_points: bool = False) -> list:
    """Clusters of the lidar returns off the chart: neighbours in beam order closer than
    ``LIDAR_GAP``, at least ``LIDAR_MIN_POINTS``; each as its centroid and a standard deviation
    of half its extent (at least 0.5 m: a lidar sees the near side of a hull, not its middle),
    and with ``with_points`` the cluster's points."""
    if len(points) == 0:
        return []
    pts = points[shapely.contains_xy(water, points[:, 0], points[:, 1])]
    if len(pts) == 0:
        return []
    groups: list[list[int]] = [[0]]
    for i in range(1, len(pts)):
        if np.hypot(*(pts[i] - pts[i - 1])) <= LIDAR_GAP:
            groups[-1].append(i)
        else:
            groups.append([i])
    if len(groups) > 1 and np.hypot(*(pts[0] - pts[-1])) <= LIDAR_GAP:  # the scan's seam
        groups[0] = groups.pop() + groups[0]
    out = []
    for g in groups:
        if len(g) < LIDAR_MIN_POINTS:
            continue
        c = pts[g].mean(axis=0)
        extent = float(np.max(np.hypot(*(pts[g] - c).T)))
        item = ((float(c[0]), float(c[1])), max(0.5, 0.5 * extent))
        out.append((*item, pts[g]) if with_points else item)
    return out


def with_ais_class(scenario: Scenario, ais_class: str) -> Scenario:
    """The scenario with every vessel's transponder of ``ais_class`` (for ``--ais-class``)."""
    p = scenario.perception
    return replace(scenario, perception=replace(p, ais=replace(p.ais, default_class=ais_class, classes=())))
