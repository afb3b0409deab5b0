"""The metrics of a recorded run (docs/ARCHITECTURE.md "Metrics"; the paper's Table III and
Fig. 10), computed from arrays (pure numpy; `run_metrics` reads them out of a `bag.Bag`).

In: per-sample streams keyed by integer-ns stamps (the bag's `/clock`, `/sim/` truth, the
compensated wrenches, the fulcrum measurements and estimate, the tissue states, `/diagnostics`).
Out, per arm: `peak_force_n` and `steady_force_n` (|true abdominal force| and |F_H|, N; steady =
mean over the last 0.5 s), `est_error_mm` (|estimate − true fulcrum| at the end and its RMS over
the hold, mm), `pivot_error_mm` (the arm's pivot against its channel's true pivot, when the
bag has `/sim/armN/channel_pivot`), `tissue` (frame accuracy, precision/recall/F1 of touching,
onset/release latency, ms); fused `est_error_mm`; loop (cycles, deadline misses, sample →
command latency p50/p99, ms); safety (protective stops); teleop (per teleoperated arm, None
without: analysis.teleop). Scored up to t_start + `scenario.duration` when known; the hold
starts at the end of the last commanded motion. A metric that does not apply is None (JSON
null), never left out. The exact definitions (time base, hold, edges, nulls): docs/metrics.md.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from spas_control.analysis.bag import command_latency_topic
from spas_control.analysis.teleop import teleop_metrics
from spas_msgs_py import topics

NS_PER_S = 1_000_000_000
STEADY_WINDOW_S = 0.5
BRIDGE_LOOP_STATUS = "sim_bridge: loop"

# ----------------------------------------------------------------------------- array metrics


def _as_int64(t, field: str) -> np.ndarray:
    a = np.asarray(t)
    if a.ndim != 1:
        raise ValueError(f"{field}: expected a 1-D array of integer ns stamps, got {a.shape}")
    if a.size and not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"{field}: stamps must be integer ns, got {a.dtype}")
    return a.astype(np.int64)


def _finite(values, field: str) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    if not np.isfinite(a).all():
        raise ValueError(f"{field}: contains NaN or Inf")
    return a


def magnitudes(vectors, field: str = "vectors") -> np.ndarray:
    """|v| of each row of an (n, 3) array (an (n, 6) wrench: of its force part), N."""
    a = _finite(vectors, field)
    if a.ndim != 2 or a.shape[1] not in (3, 6):
        raise ValueError(f"{field}: expected (n, 3) or (n, 6), got {a.shape}")
    return np.linalg.norm(a[:, :3], axis=1)


def peak(values) -> float | None:
    """max of the values; None if there are none."""
    a = _finite(values, "values")
    return float(a.max()) if a.size else None


def steady_mean(t_ns, values, t_end_ns: int, window_s: float = STEADY_WINDOW_S) -> float | None:
    """Mean of the values with t_end - window <= t <= t_end; None if there are none."""
    t = _as_int64(t_ns, "t_ns")
    a = _finite(values, "values")
    if a.shape[:1] != t.shape:
        raise ValueError(f"values: {a.shape[0] if a.ndim else 0} values for {t.size} stamps")
    sel = (t >= t_end_ns - round(window_s * NS_PER_S)) & (t <= t_end_ns)
    return float(a[sel].mean()) if sel.any() else None


def held(t_query_ns, t_ns, values) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order hold: for each query stamp, the value stamped at or before it, and whether
    there is one (`t_ns` sorted ascending)."""
    tq = _as_int64(t_query_ns, "t_query_ns")
    t = _as_int64(t_ns, "t_ns")
    a = np.asarray(values, dtype=float)
    if a.shape[:1] != t.shape:
        raise ValueError(f"values: {a.shape[0] if a.ndim else 0} rows for {t.size} stamps")
    if t.size == 0:
        return np.zeros((tq.size, *a.shape[1:])), np.zeros(tq.size, dtype=bool)
    idx = np.searchsorted(t, tq, side="right") - 1
    return a[np.clip(idx, 0, None)], idx >= 0


def estimate_error_m(t_true_ns, p_true, t_est_ns, p_est) -> tuple[np.ndarray, np.ndarray]:
    """(stamps, |held estimate - true|) on the true-fulcrum samples that have an estimate, m."""
    t_true = _as_int64(t_true_ns, "t_true_ns")
    truth = _finite(p_true, "p_true").reshape(-1, 3)
    estimate = _finite(p_est, "p_est").reshape(-1, 3)
    value, valid = held(t_true, t_est_ns, estimate)
    error = np.linalg.norm(value - truth, axis=1)
    return t_true[valid], error[valid]


def error_summary_mm(t_ns, error_m, hold_start_ns: int) -> dict:
    """{"end": error at the last sample, "rms_hold": RMS over t >= hold_start}, mm (None if no
    sample)."""
    t = _as_int64(t_ns, "t_ns")
    e = _finite(error_m, "error_m")
    if t.size == 0:
        return {"end": None, "rms_hold": None}
    sel = t >= hold_start_ns
    rms = float(np.sqrt(np.mean(e[sel] ** 2)) * 1e3) if sel.any() else None
    return {"end": float(e[-1] * 1e3), "rms_hold": rms}


_NO_TISSUE = {"accuracy": None, "precision": None, "recall": None, "f1": None,
              "onset_latency_ms": None, "release_latency_ms": None}


def detection_metrics(t_true_ns, contact_true, t_pred_ns, contact_pred) -> dict:
    """Frame accuracy, precision/recall/F1 of touching, onset/release latency (ms) of a contact
    detector against the true contact, on the stamps both streams have (module docstring)."""
    t_true = _as_int64(t_true_ns, "t_true_ns")
    t_pred = _as_int64(t_pred_ns, "t_pred_ns")
    truth = np.asarray(contact_true, dtype=bool)
    pred = np.asarray(contact_pred, dtype=bool)
    if truth.shape != t_true.shape or pred.shape != t_pred.shape:
        raise ValueError("contact: one flag per stamp expected")
    t, i, j = np.intersect1d(t_true, t_pred, assume_unique=False, return_indices=True)
    if t.size == 0:
        return dict(_NO_TISSUE)
    y, p = truth[i], pred[j]
    out = dict(_NO_TISSUE, accuracy=float(np.mean(y == p)))
    if not y.any():
        return out  # no true contact: the touching-class metrics do not apply
    tp = int(np.sum(y & p))
    fp = int(np.sum(~y & p))
    fn = int(np.sum(y & ~p))
    precision = tp / (tp + fp) if tp + fp else None
    recall = tp / (tp + fn)
    f1 = None
    if precision is not None:
        f1 = 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)
    out.update(precision=precision, recall=recall, f1=f1,
               onset_latency_ms=_edge_latency_ms(t, y, p, True),
               release_latency_ms=_edge_latency_ms(t, y, p, False))
    return out


def _edge_latency_ms(t: np.ndarray, y: np.ndarray, p: np.ndarray, rising: bool) -> float | None:
    """Mean time from each truth edge into `rising` to the detector's first agreeing sample
    before the next such edge; None if none agrees."""
    edges = np.flatnonzero((y[1:] != y[:-1]) & (y[1:] == rising)) + 1
    latencies = []
    for n, k in enumerate(edges):
        stop = edges[n + 1] if n + 1 < len(edges) else len(t)
        hit = np.flatnonzero(p[k:stop] == rising)
        if hit.size:
            latencies.append(int(t[k + hit[0]] - t[k]))
    return float(np.mean(latencies) / 1e6) if latencies else None


def latency_percentiles_ms(latency_s) -> dict:
    """{"p50", "p99"} of latencies given in s, as ms (None if there are none)."""
    a = _finite(latency_s, "latency_s").ravel()
    if a.size == 0:
        return {"p50": None, "p99": None}
    p50, p99 = np.percentile(a, [50, 99])
    return {"p50": float(p50 * 1e3), "p99": float(p99 * 1e3)}


def deadline_misses(diagnostics: list) -> int | None:
    """The bridge's last reported deadline-miss count from decoded DiagnosticArray messages (the
    count is cumulative, so the maximum is the last); None if the bridge reported none."""
    counts = []
    for msg in diagnostics:
        for status in msg.status:
            if status.name != BRIDGE_LOOP_STATUS:
                continue
            for kv in status.values:
                if kv.key == "deadline_misses":
                    try:
                        counts.append(int(kv.value))
                    except ValueError:
                        pass
    return max(counts) if counts else None


SAFETY_STATUS = "safety_monitor"
_STOP = "protective stop: "
_ACTIVE = "protective stop active since "
_CAUSE = re.compile(r"^(\w+) \(([^)]*)\)")


def _stop_cause(message: str) -> str | None:
    """The cause of a safety_monitor entry about a stop ("protective stop: C" once, then
    "protective stop active since T s: C"), None for any other entry."""
    if message.startswith(_STOP):
        return message[len(_STOP):]
    if message.startswith(_ACTIVE) and ": " in message:
        return message.split(": ", 1)[1]
    return None


def protective_stops(diagnostics: list | None, estop) -> list[dict] | None:
    """[{"t_s", "cause"}] of every protective stop of a run, in time order: the safety
    monitor's /diagnostics entries (t = its `since_ns`, the tripping sample; a stop whose first
    entry is not in the bag is still found from its "active since" repeats), else rising edges
    of the latched /estop (bag timestamp; cause None). None when the bag has neither the
    monitor's entries nor /estop (no monitor: nothing to say)."""
    stops: dict[int, dict] = {}
    monitor = False
    for msg in diagnostics or []:
        stamp = int(msg.header.stamp.sec) * NS_PER_S + int(msg.header.stamp.nanosec)
        for status in msg.status:
            if status.name != SAFETY_STATUS:
                continue
            monitor = True
            cause = _stop_cause(status.message)
            if cause is None:
                continue
            values = {kv.key: kv.value for kv in status.values}
            try:
                since = int(values.get("since_ns") or stamp)
            except ValueError:
                since = stamp
            stops.setdefault(since, {"t_s": since / NS_PER_S, "cause": cause})
    if not stops and estop is not None and len(estop):
        on = np.asarray(estop.values.get("data", []), dtype=bool)
        rising = on & ~np.concatenate([[False], on[:-1]])
        for t in estop.log_ns[rising].tolist():
            stops.setdefault(int(t), {"t_s": int(t) / NS_PER_S, "cause": None})
    if not monitor and estop is None:
        return None
    return [stops[k] for k in sorted(stops)]


def short_cause(cause: str | None) -> str:
    """"force_limit /arm2/ft_sensor/wrench" of "force_limit (/arm2/ft_sensor/wrench): ..."."""
    if not cause:
        return "cause not recorded"
    match = _CAUSE.match(cause)
    return f"{match.group(1)} {match.group(2)}" if match else cause


def hold_start_ns(goal_end_ns, scenario: dict | None, t_start_ns: int) -> int:
    """The latest goal end (recorded goals, and `scenario.motion` start + duration); t_start when
    there is neither (module docstring)."""
    ends = [int(e) for e in np.asarray(goal_end_ns, dtype=np.int64).ravel()]
    motion = ((scenario or {}).get("scenario") or {}).get("motion")
    if isinstance(motion, dict) and "duration" in motion:
        try:
            start = float(motion.get("start", 0.0) or 0.0)
            ends.append(round((start + float(motion["duration"])) * NS_PER_S))
        except (TypeError, ValueError):
            pass
    return max(ends) if ends else int(t_start_ns)


# ----------------------------------------------------------------------------- one run


@dataclass
class RunResult:
    """The metrics of one bag (`metrics`: the object `spas-analyze --json` prints per run) and
    what they were taken over."""

    bag: object  # bag.Bag
    metrics: dict
    t_start_ns: int
    t_end_ns: int
    hold_start_ns: int
    score_end_ns: int | None = None  # t_score of the module docstring

    @property
    def scenario(self) -> dict | None:
        return self.bag.scenario


def _run_span(bag) -> tuple[int, int]:
    clock = bag.get(topics.CLOCK)
    if clock is not None:
        return int(clock.stamp_ns[0]), int(clock.stamp_ns[-1])
    stamps = [d.stamp_ns for d in bag.topics.values() if len(d)]
    if not stamps:
        raise ValueError(f"bag {bag.path}: no messages")
    allst = np.concatenate(stamps)
    return int(allst.min()), int(allst.max())


def score_end_ns(scenario: dict | None, t_start_ns: int, t_end_ns: int) -> int:
    """t_score of the module docstring: t_start + scenario.duration, if that is before t_end."""
    try:
        duration_s = float(((scenario or {}).get("scenario") or {})["duration"])
    except (KeyError, TypeError, ValueError):
        return int(t_end_ns)
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        return int(t_end_ns)
    return min(int(t_end_ns), int(t_start_ns) + round(duration_s * NS_PER_S))


def _force(bag, name: str, field: str, t_score_ns: int):
    data = bag.get(name)
    if data is None:
        return None
    keep = data.stamp_ns <= t_score_ns
    return data.stamp_ns[keep], magnitudes(data.values[field][keep], name)


def _error_of(bag, name: str, field: str, truth, hold_ns: int, t_score_ns: int) -> dict:
    data = bag.get(name)
    if data is None or truth is None:
        return {"end": None, "rms_hold": None}
    t, e = estimate_error_m(truth.stamp_ns, truth.values["point"], data.stamp_ns,
                            data.values[field])
    keep = t <= t_score_ns
    return error_summary_mm(t[keep], e[keep], hold_ns)


def estimate_error_series(bag, arm: int | None) -> tuple[np.ndarray, np.ndarray] | None:
    """(stamps, error m) of arm N's per-arm estimate (arm None: the fused one), for plots."""
    truth = bag.get(topics.SIM_FULCRUM)
    name, field = ((topics.FULCRUM_ESTIMATE, "position") if arm is None
                   else (topics.fulcrum_measurement(arm), "point"))
    data = bag.get(name)
    if truth is None or data is None:
        return None
    return estimate_error_m(truth.stamp_ns, truth.values["point"], data.stamp_ns,
                            data.values[field])


def channel_offsets(scenario: dict | None, n: int) -> np.ndarray | None:
    """(3,) offset o_n of arm n's channel from the port centre (m, world) when the run's
    estimator used the `channels` model (its pivot is the fused estimate + o_n), else None (the
    paper's model: every arm pivots about the fused point)."""
    sc = scenario or {}
    if (sc.get("estimator") or {}).get("model") != "channels":
        return None
    flat = ((sc.get("scenario") or {}).get("port") or {}).get("channel_offsets") or [0.0, 0.0]
    xy = np.asarray(flat, dtype=float).reshape(-1, 2)
    x, y = xy[0] if len(xy) == 1 else xy[n - 1]  # one [x, y] for all arms, or one per arm
    return np.array([x, y, 0.0])


def arm_pivot_series(bag, n: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(stamps, points m) of the point arm n pivots about: the fused estimate (+ its channel's
    offset with the `channels` model), or with Kalman estimation disabled its own eq. (3)-(4)
    measurements; None without them."""
    kalman = ((bag.scenario or {}).get("estimator") or {}).get("kalman", True)
    if kalman is False:
        data = bag.get(topics.fulcrum_measurement(n))
        return None if data is None else (data.stamp_ns, data.values["point"])
    data = bag.get(topics.FULCRUM_ESTIMATE)
    if data is None:
        return None
    offset = channel_offsets(bag.scenario, n)
    points = data.values["position"]
    return data.stamp_ns, points if offset is None else points + offset


def pivot_error(bag, n: int, hold_ns: int, t_score_ns: int) -> dict:
    """{"end", "rms_hold"} mm: arm n's pivot (`arm_pivot_series`) against its channel's true
    pivot `/sim/armN/channel_pivot` (only with the simulator's port body; else None)."""
    truth, series = bag.get(topics.sim_channel_pivot(n)), arm_pivot_series(bag, n)
    if truth is None or series is None:
        return {"end": None, "rms_hold": None}
    t, e = estimate_error_m(truth.stamp_ns, truth.values["point"], *series)
    keep = t <= t_score_ns
    return error_summary_mm(t[keep], e[keep], hold_ns)


def run_metrics(bag, hold_start_s: float | None = None) -> RunResult:
    """Every metric of one bag (module docstring)."""
    t_start, t_end = _run_span(bag)
    goals = [d.values["end_ns"] for n in bag.arms
             if (d := bag.get(topics.trajectory_goal(n))) is not None]
    hold_ns = (round(hold_start_s * NS_PER_S) if hold_start_s is not None
               else hold_start_ns(np.concatenate(goals) if goals else [], bag.scenario, t_start))
    truth = bag.get(topics.SIM_FULCRUM)
    t_score = score_end_ns(bag.scenario, t_start, t_end)
    arms = {}
    for n in bag.arms:
        true_f = _force(bag, topics.sim_abdominal_force(n), "vector", t_score)
        sensor_f = _force(bag, topics.wrench(n), "wrench", t_score)
        peak_f = {"true": None if true_f is None else peak(true_f[1]),
                  "sensor": None if sensor_f is None else peak(sensor_f[1])}
        steady_f = {"true": None if true_f is None else steady_mean(*true_f, t_score),
                    "sensor": None if sensor_f is None else steady_mean(*sensor_f, t_score)}
        contact = bag.get(topics.sim_tip_contact(n))
        state = bag.get(topics.tissue_state(n))
        if contact is None or state is None:
            tissue = dict(_NO_TISSUE)
        else:
            tissue = detection_metrics(contact.stamp_ns, contact.values["position"][:, 0] > 0.5,
                                       state.stamp_ns, state.values["effort"][:, 0] > 0.5)
        arms[topics.arm_name(n)] = {
            "peak_force_n": peak_f,
            "steady_force_n": steady_f,
            "est_error_mm": _error_of(bag, topics.fulcrum_measurement(n), "point", truth,
                                      hold_ns, t_score),
            "tissue": tissue,
            "pivot_error_mm": pivot_error(bag, n, hold_ns, t_score),
        }
    clock = bag.get(topics.CLOCK)
    diagnostics = bag.get(topics.DIAGNOSTICS)
    misses = None if diagnostics is None else deadline_misses(diagnostics.messages)
    latencies = [d.values["position"][:, 0] for n in bag.arms
                 if (d := bag.get(command_latency_topic(n))) is not None]
    if bag.mode == "lockstep" or not latencies:
        latency_ms = {"p50": None, "p99": None}
    else:
        latency_ms = latency_percentiles_ms(np.concatenate(latencies))
    metrics = {
        "bag": str(bag.path),
        "scenario": bag.scenario_name,
        "sim_duration_s": (t_end - t_start) / NS_PER_S,
        "truncated": bag.truncated,
        "arms": arms,
        "fused": {"est_error_mm": _error_of(bag, topics.FULCRUM_ESTIMATE, "position", truth,
                                            hold_ns, t_score)},
        "loop": {
            "cycles": None if clock is None else int(len(clock)),
            "deadline_misses": misses,
            "latency_ms": latency_ms,
        },
        "safety": {
            "stops": protective_stops(None if diagnostics is None else diagnostics.messages,
                                      bag.get(topics.ESTOP)),
            "deadline_misses": misses,
        },
        "teleop": teleop_metrics(bag, t_end_ns=t_score),
    }
    return RunResult(bag, metrics, t_start, t_end, hold_ns, t_score)


__all__ = [
    "magnitudes", "peak", "steady_mean", "held", "estimate_error_m", "error_summary_mm",
    "detection_metrics", "latency_percentiles_ms", "deadline_misses", "hold_start_ns",
    "run_metrics", "estimate_error_series", "score_end_ns", "RunResult", "STEADY_WINDOW_S",
    "protective_stops", "short_cause", "channel_offsets", "arm_pivot_series", "pivot_error",
]
