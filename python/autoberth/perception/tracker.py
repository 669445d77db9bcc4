"""Detections and AIS reports into tracks, with Stone Soup.

Why Stone Soup rather than filterpy: the detections here are of three kinds in one picture
(AIS in Cartesian position and velocity, radar in range and bearing from a moving boat, lidar
clusters in position), and Stone Soup gives a detection its own measurement model, so one
extended Kalman updater, one Mahalanobis hypothesiser and one global-nearest-neighbour
associator take them all; it also brings the track life cycle (multi-measurement initiation,
deletion). filterpy has the filters but no data association and no track management: those
would have been written here by hand.

The tracker
    State (x, vx, y, vy) in the local frame; a nearly-constant-velocity model per axis
    (``process_noise`` q, m^2/s^3). The extended Kalman predictor and updater (exact for the
    linear models). Association: AIS reports go to the track that carries their MMSI; the
    rest, and every radar and lidar detection, by GNN (``GNNWith2DAssignment``) over
    Mahalanobis distances gated at ``gate``.
Start, confirmation, deletion
    An AIS report that matches no track starts a confirmed track at once (a transponder's
    report is not clutter). Radar and lidar detections start tentative tracks, confirmed after
    ``confirm`` associated detections (``MultiMeasurementInitiator``); a tentative track not
    updated for 2.5 radar periods is forgotten. A confirmed track is predicted at every step
    and dropped when it has had no update for ``delete_after`` s (a track with AIS reports: a
    class B vessel at 2 kn or less reports every 3 minutes) or ``coast`` s (a track with none: a
    radar or lidar track that is not seen again is a vessel gone out of sight or a false one),
    or when its position's standard deviation passes ``max_sigma``.
"""
from __future__ import annotations

import datetime
import math
from dataclasses import dataclass

import numpy as np
from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
from stonesoup.deleter.time import UpdateTimeDeleter
from stonesoup.hypothesiser.distance import DistanceHypothesiser
from stonesoup.initiator.simple import MultiMeasurementInitiator, SimpleMeasurementInitiator
from stonesoup.measures import Mahalanobis
from stonesoup.models.measurement.linear import LinearGaussian
from stonesoup.models.measurement.nonlinear import CartesianToBearingRange
from stonesoup.models.transition.linear import CombinedLinearGaussianTransitionModel, ConstantVelocity
from stonesoup.predictor.kalman import ExtendedKalmanPredictor
from stonesoup.types.angle import Bearing
from stonesoup.types.array import CovarianceMatrix, StateVector
from stonesoup.types.detection import Detection
from stonesoup.types.hypothesis import SingleHypothesis
from stonesoup.types.state import GaussianState
from stonesoup.types.update import Update
from stonesoup.updater.kalman import ExtendedKalmanUpdater

__all__ = ["EPOCH", "Tracker", "TrackState"]

EPOCH = datetime.datetime(2026, 1, 1)  # t = 0 s of a run, for Stone Soup's timestamps
SOURCES = ("ais", "radar", "lidar")
VELOCITY_PRIOR = 2.0  # m/s, standard deviation of a new radar or lidar track's velocity


def stamp(t: float) -> datetime.datetime:
    return EPOCH + datetime.timedelta(microseconds=round(t * 1e6))


def seconds(ts: datetime.datetime) -> float:
    return (ts - EPOCH).total_seconds()


@dataclass(frozen=True)
class TrackState:
    """One confirmed track predicted to a time."""

    id: int
    mmsi: int | None
    position: tuple[float, float]  # m
    velocity: tuple[float, float]  # m/s
    covariance: np.ndarray  # (4, 4) over (x, vx, y, vy)
    age: float  # s since its last update
    heading: float | None  # rad: the last AIS true heading, if any

    @property
    def sigma(self) -> float:
        """m: the standard deviation of the position along its most uncertain direction."""
        p = self.covariance[np.ix_((0, 2), (0, 2))]
        return float(math.sqrt(max(float(np.linalg.eigvalsh(p)[-1]), 0.0)))


class Tracker:
    """``update(detections)`` then ``tracks_at(t)``; detections from :meth:`ais_detection`,
    :meth:`radar_detection` and :meth:`lidar_detection`."""

    def __init__(self, settings, radar_period: float = 2.5):
        self.s = settings
        q = settings.process_noise
        self.transition = CombinedLinearGaussianTransitionModel([ConstantVelocity(q), ConstantVelocity(q)])
        self.predictor = ExtendedKalmanPredictor(self.transition)
        self.updater = ExtendedKalmanUpdater(measurement_model=None)  # each detection's own model
        self.hypothesiser = DistanceHypothesiser(self.predictor, self.updater, measure=Mahalanobis(),
                                                 missed_distance=settings.gate)
        self.associator = GNNWith2DAssignment(self.hypothesiser)
        prior = GaussianState(StateVector([0.0, 0.0, 0.0, 0.0]),
                              CovarianceMatrix(np.diag([0.0, VELOCITY_PRIOR ** 2, 0.0, VELOCITY_PRIOR ** 2])))
        self.ais_initiator = SimpleMeasurementInitiator(prior)
        self.initiator = MultiMeasurementInitiator(
            prior, deleter=UpdateTimeDeleter(datetime.timedelta(seconds=2.5 * radar_period)),
            data_associator=GNNWith2DAssignment(self.hypothesiser), updater=self.updater,
            min_points=settings.confirm)
        self.tracks: list = []  # confirmed, in the order they were confirmed
        self.ids: dict[int, int] = {}  # id(track) -> its number
        self.mmsi: dict[int, int] = {}  # id(track) -> the MMSI of its AIS reports
        self.heading: dict[int, float | None] = {}
        self.first: dict[int, tuple[float, tuple[float, float]]] = {}  # id -> (t, position) when confirmed
        self._count = 0
        self.deleted = 0

    # -- detections -------------------------------------------------------------------------
    @staticmethod
    def ais_detection(report, position_noise: float, speed_noise: float) -> Detection:
        model = LinearGaussian(ndim_state=4, mapping=(0, 1, 2, 3),
                               noise_covar=CovarianceMatrix(np.diag([position_noise ** 2, speed_noise ** 2,
                                                                     position_noise ** 2, speed_noise ** 2])))
        x, y = report.position
        vx, vy = report.velocity
        return Detection(StateVector([x, vx, y, vy]), timestamp=stamp(report.t), measurement_model=model,
                         metadata={"source": "ais", "mmsi": report.mmsi, "heading": report.heading})

    @staticmethod
    def radar_detection(ret, range_noise: float, bearing_noise_deg: float) -> Detection:
        model = CartesianToBearingRange(
            ndim_state=4, mapping=(0, 2),
            noise_covar=CovarianceMatrix(np.diag([math.radians(bearing_noise_deg) ** 2, range_noise ** 2])),
            translation_offset=StateVector([ret.origin[0], ret.origin[1]]))
        return Detection(StateVector([Bearing(ret.bearing), ret.range]), timestamp=stamp(ret.t),
                         measurement_model=model, metadata={"source": "radar"})

    @staticmethod
    def lidar_detection(t: float, xy, sigma: float) -> Detection:
        model = LinearGaussian(ndim_state=4, mapping=(0, 2), noise_covar=CovarianceMatrix(np.eye(2) * sigma ** 2))
        return Detection(StateVector([xy[0], xy[1]]), timestamp=stamp(t), measurement_model=model,
                         metadata={"source": "lidar"})

    # -- the cycle --------------------------------------------------------------------------
    def update(self, detections) -> None:
        """Take detections in time order, a batch per time stamp and sensor (sensors that scan
        at the same moment update one after the other: each of their detections of one vessel
        meets that vessel's track, and neither starts a second one)."""
        by_time: dict[tuple[datetime.datetime, int], list] = {}
        for d in detections:
            by_time.setdefault((d.timestamp, SOURCES.index(d.metadata["source"])), []).append(d)
        for key in sorted(by_time):
            self._batch(key[0], by_time[key])

    def _batch(self, ts: datetime.datetime, batch: list) -> None:
        rest = []
        by_mmsi = {m: tr for tr in self.tracks if (m := self.mmsi.get(id(tr))) is not None}
        for d in batch:
            tr = by_mmsi.get(d.metadata.get("mmsi")) if d.metadata.get("source") == "ais" else None
            if tr is None:
                rest.append(d)
                continue
            pred = self.predictor.predict(tr[-1], timestamp=ts)
            tr.append(self.updater.update(SingleHypothesis(pred, d)))
            self.heading[id(tr)] = d.metadata.get("heading")
        unowned = [tr for tr in self.tracks if id(tr) not in self.mmsi]  # AIS-owned ones took theirs
        radar_like = [d for d in rest if d.metadata.get("source") != "ais"]
        ais_new = [d for d in rest if d.metadata.get("source") == "ais"]
        used = set()
        # radar and lidar may update any track; a new AIS report, a track with no MMSI yet
        for pool, dets in ((self.tracks, radar_like), (unowned, ais_new)):
            if not dets or not pool:
                continue
            assoc = self.associator.associate(set(pool), set(dets), ts)
            for tr in sorted(assoc, key=lambda tr: self.ids[id(tr)]):
                hyp = assoc[tr]
                if not hyp or hyp.measurement in used:
                    continue
                tr.append(self.updater.update(hyp))
                used.add(hyp.measurement)
                if hyp.measurement.metadata.get("source") == "ais":
                    self.mmsi[id(tr)] = hyp.measurement.metadata["mmsi"]
                    self.heading[id(tr)] = hyp.measurement.metadata.get("heading")
        new = [d for d in ais_new if d not in used]
        born = sorted(self.ais_initiator.initiate(set(new), ts), key=_order)
        for tr in born:
            self._confirm(tr)
            det = tr[-1].hypothesis.measurement
            self.mmsi[id(tr)] = det.metadata["mmsi"]
            self.heading[id(tr)] = det.metadata.get("heading")
        for tr in sorted(self.initiator.initiate({d for d in radar_like if d not in used}, ts), key=_order):
            self._confirm(tr)

    def _confirm(self, tr) -> None:
        self._count += 1
        self.ids[id(tr)] = self._count
        self.tracks.append(tr)
        sv = np.asarray(tr[0].state_vector, float).ravel()
        self.first[self._count] = (seconds(tr[0].timestamp), (float(sv[0]), float(sv[2])))

    def drop(self, number: int) -> None:
        """Forget the track of that number (it became a static obstacle)."""
        self.tracks = [tr for tr in self.tracks if self.ids[id(tr)] != number]

    def tracks_at(self, t: float) -> list[TrackState]:
        """The confirmed tracks predicted to ``t`` s, after dropping the lost ones."""
        ts = stamp(t)
        out, keep = [], []
        for tr in self.tracks:
            last = _last_update(tr)
            age = t - seconds(last.timestamp)
            state = tr[-1] if tr[-1].timestamp >= ts else self.predictor.predict(tr[-1], timestamp=ts)
            sv, cov = np.asarray(state.state_vector, float).ravel(), np.asarray(state.covar, float)
            ts_state = TrackState(id=self.ids[id(tr)], mmsi=self.mmsi.get(id(tr)), position=(sv[0], sv[2]),
                                  velocity=(sv[1], sv[3]), covariance=cov, age=age,
                                  heading=self.heading.get(id(tr)))
            limit = self.s.delete_after if ts_state.mmsi is not None else self.s.coast
            if age > limit or ts_state.sigma > self.s.max_sigma:
                self.deleted += 1
                continue
            keep.append(tr)
            out.append(ts_state)
        self.tracks = keep
        return out


def _last_update(track):
    for state in reversed(track.states):
        if isinstance(state, Update) and state.hypothesis:
            return state
    return track.states[0]


def _order(track) -> tuple:
    sv = np.asarray(track[-1].state_vector, float).ravel()
    return (float(sv[0]), float(sv[2]))
