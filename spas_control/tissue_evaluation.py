"""Scoring a tissue-contact detector against the simulator's true contact ("Must show"):
frame accuracy, precision / recall / F1 of the touching class, onset and release latency per
contact, and false touching on runs without contact.

The definitions are docs/ARCHITECTURE.md "Metrics"
(spas_control.analysis.metrics.detection_metrics),
kept per contact edge here so that they can be pooled over many runs and reported as medians:

- onset latency of a true onset (contact rises at cycle i): cycles from i to the first cycle
  >= i at which the detector says touching, before the next true onset (None: never);
- release latency of a true release (contact falls at cycle i): cycles from i to the first cycle
  >= i at which the detector says not touching, before the next true release (None: never);
- a contact already true on cycle 0 counts as an onset at cycle 0 (none in the shipped
  scenarios: the tissue is clear of the start poses).

Pure numpy; no rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _flags(value, name: str) -> np.ndarray:
    a = np.asarray(value)
    if a.ndim != 1 or not np.all(np.isin(a, (0, 1))):
        raise ValueError(f"{name}: expected a 1-D boolean array, got dtype {a.dtype} shape "
                         f"{a.shape}")
    return a.astype(bool)


def edge_latencies(contact, touching) -> tuple[list, list]:
    """(onset latencies, release latencies) in cycles, one entry per true edge (None when the
    detector never agrees before the next edge of the same kind); see the module docstring."""
    y = _flags(contact, "contact")
    p = _flags(touching, "touching")
    if y.shape != p.shape:
        raise ValueError(f"touching: {p.size} flags for {y.size} contact flags")
    edges = np.diff(y.astype(np.int8), prepend=0)
    out = []
    for rising in (True, False):
        starts = np.flatnonzero(edges == (1 if rising else -1))
        delays = []
        for n, i in enumerate(starts):
            stop = starts[n + 1] if n + 1 < starts.size else y.size
            hit = np.flatnonzero(p[i:stop] == rising)
            delays.append(int(hit[0]) if hit.size else None)
        out.append(delays)
    return out[0], out[1]


@dataclass
class Tally:
    """Frame counts and edge latencies pooled over runs (one detector, one group of runs)."""

    tp: int = 0
    fp: int = 0
    fn: int = 0
    tn: int = 0
    onsets: list = field(default_factory=list)  # cycles, None = missed onset
    releases: list = field(default_factory=list)  # cycles, None = release never seen
    free_runs: int = 0  # runs (arms) with no true contact at all
    free_runs_touched: int = 0  # of those, runs where the detector said touching at least once

    def add(self, contact, touching) -> None:
        y = _flags(contact, "contact")
        p = _flags(touching, "touching")
        if y.shape != p.shape:
            raise ValueError(f"touching: {p.size} flags for {y.size} contact flags")
        self.tp += int(np.sum(y & p))
        self.fp += int(np.sum(~y & p))
        self.fn += int(np.sum(y & ~p))
        self.tn += int(np.sum(~y & ~p))
        onsets, releases = edge_latencies(y, p)
        self.onsets += onsets
        self.releases += releases
        if not y.any():
            self.free_runs += 1
            self.free_runs_touched += int(p.any())

    @property
    def frames(self) -> int:
        return self.tp + self.fp + self.fn + self.tn

    def scores(self, period_s: float) -> dict:
        """accuracy, precision, recall, f1 (None where undefined), onset/release latency median
        and max in ms (missed edges excluded, counted in *_missed), false-touching frames."""
        detected, true = self.tp + self.fp, self.tp + self.fn

        def stats(delays):
            seen = [d for d in delays if d is not None]
            if not seen:
                return None, None
            return (float(np.median(seen)) * period_s * 1e3, float(max(seen)) * period_s * 1e3)

        onset_median, onset_max = stats(self.onsets)
        release_median, release_max = stats(self.releases)
        return {
            "frames": self.frames,
            "accuracy": (self.tp + self.tn) / self.frames if self.frames else None,
            "precision": self.tp / detected if detected else None,
            "recall": self.tp / true if true else None,
            "f1": 2 * self.tp / (detected + true) if detected + true else None,
            "onsets": len(self.onsets),
            "onset_latency_ms_median": onset_median,
            "onset_latency_ms_max": onset_max,
            "onsets_missed": sum(d is None for d in self.onsets),
            "releases": len(self.releases),
            "release_latency_ms_median": release_median,
            "release_latency_ms_max": release_max,
            "releases_missed": sum(d is None for d in self.releases),
            "false_touching_frames": self.fp,
            "free_runs": self.free_runs,
            "free_runs_touched": self.free_runs_touched,
        }
