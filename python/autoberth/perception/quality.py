"""How good the tracks of a run were, against the true vessels.

At each step every confirmed track is matched to the nearest true vessel whose centre is within
``MATCH_DISTANCE`` m of it (each vessel to one track at most, nearest pairs first); a track
matched to none is false at that step. Reported:

- ``rms_position_error_m``: over every matched (track, step), the track's centre against the
  vessel's;
- ``track_breaks``: per vessel, how many times its matched track changed or it went from
  tracked to untracked (a vessel out of every sensor's sight counts as a break once);
- ``false_tracks``: tracks that were never matched to a vessel;
- ``tracked_fraction``: per vessel, the fraction of steps it had a track.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["MATCH_DISTANCE", "track_quality"]

MATCH_DISTANCE = 10.0  # m


def track_quality(log, traffic_log) -> dict:
    n = len(traffic_log[0]) if traffic_log else 0
    sq: list[float] = []
    matched_ids: set[int] = set()
    all_ids: set[int] = set()
    last: list[int | None] = [None] * n
    breaks = [0] * n
    tracked = [0] * n
    steps = min(len(log), len(traffic_log))
    for k in range(steps):
        tracks, truth = log[k].tracks, traffic_log[k]
        all_ids.update(tr.id for tr in tracks)
        pairs = sorted((math.dist(tr.position, v.center), i, j) for i, tr in enumerate(tracks)
                       for j, v in enumerate(truth))
        took_t: set[int] = set()
        took_v: set[int] = set()
        now: dict[int, int] = {}
        for d, i, j in pairs:
            if d > MATCH_DISTANCE or i in took_t or j in took_v:
                continue
            took_t.add(i)
            took_v.add(j)
            now[j] = tracks[i].id
            sq.append(d * d)
            matched_ids.add(tracks[i].id)
        for j in range(n):
            cur = now.get(j)
            if cur is not None:
                tracked[j] += 1
            if last[j] is not None and cur != last[j]:
                breaks[j] += 1
            last[j] = cur
    return {
        "rms_position_error_m": float(math.sqrt(np.mean(sq))) if sq else None,
        "track_breaks": breaks,
        "false_tracks": len(all_ids - matched_ids),
        "tracks": len(all_ids),
        "tracked_fraction": [round(c / steps, 4) if steps else None for c in tracked],
    }
