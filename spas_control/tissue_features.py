"""Table II quantizer inputs from the graph's signals (section III): per control cycle k, the
compensated wrench w_k (N, N·m, `armN_ft_sensor`), the joint state (q_k rad, q̇_k rad/s) and the
gripper command (0 open … 1 closed) become (v_axial, v_lateral, F_v, F_h, F_t, gripper event),
the arguments of `tissue_quantizer.quantize` / `quantize_array`.

Table II's movement classes are the tip's (along the shaft: vertical; across it: horizontal):
- the tip velocity v_P (m/s, `world`) is J_P(q_k)·q̇_k ("jacobian": pinocchio's tip Jacobian,
  LOCAL_WORLD_ALIGNED, at sample k alone) or the finite difference of p_P(q) over the cycle
  ("difference": no joint velocities needed, lags half a cycle; v = 0 on the first sample);
- the shaft axis is the sensor z axis in `world`; `tissue_quantizer.shaft_components` splits
  v_P into v_axial and v_lateral, `force_components` the force into F_v, F_h, F_t;
- the gripper event (`gripper_events` offline, `GripperEventDetector` online) is C on the cycle
  the command held at the sample first reaches >= 0.5, O on the cycle it first falls below.
The command "held at sample k" is, online, the latest one received when sample k is processed
and, offline, the latest whose bag log time is not later than that of the wrench of sample k
(`closure_at`): the same rule replayed from a recording.

Offline (`tip_motion`, `table_ii_inputs`, `closure_at`, `observation_symbols`): arrays, one row
per cycle; online (`OnlineTableIIInputs.update`): one cycle at a time, the same results. The
kinematic model: `tip_pose(q)`, `sensor_pose(q)` (4x4, `world`), `frame_jacobian(q, "tip")`
(6x6, [v; ω]), as `spas_control.kinematics.ArmModel`. Pure numpy; no rclpy, no hmmlearn.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from spas_control.tissue_quantizer import (
    DEFAULT_THRESHOLDS,
    GRIPPER_NONE,
    GripperEventDetector,
    QuantizerThresholds,
    force_components,
    gripper_events,
    quantize,
    quantize_array,
    shaft_components,
)

JACOBIAN, DIFFERENCE = "jacobian", "difference"
VELOCITY_METHODS = (JACOBIAN, DIFFERENCE)
GRIPPER_THRESHOLD = 0.5
"""Gripper command (0 open … 1 closed) at which the gripper counts as closed (O/C events)."""
ARM_DOF = 6


class TableIIInputs(NamedTuple):
    """The quantizer's inputs for one cycle (floats) or a sequence (arrays of one entry per
    cycle): see `tissue_quantizer.quantize` for their meaning and units."""

    v_axial_m_s: object
    v_lateral_m_s: object
    F_v_n: object
    F_h_n: object
    F_t_n: object
    gripper_event: object

    def symbols(self, thresholds: QuantizerThresholds = DEFAULT_THRESHOLDS) -> np.ndarray:
        """Table II symbols (0..10) of a sequence (`tissue_quantizer.quantize_array`)."""
        return quantize_array(*self, thresholds=thresholds)

    def symbol(self, thresholds: QuantizerThresholds = DEFAULT_THRESHOLDS) -> int:
        """Table II symbol (0..10) of one cycle (`tissue_quantizer.quantize`)."""
        return quantize(*self, thresholds=thresholds)


def _check_method(method: str) -> str:
    if method not in VELOCITY_METHODS:
        raise ValueError(f"method: expected one of {VELOCITY_METHODS} (tip velocity), got "
                         f"{method!r}")
    return method


def _rows(value, name: str, width: int) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected numbers, got {value!r}") from None
    if a.ndim != 2 or a.shape[1] < width or a.shape[0] == 0:
        raise ValueError(f"{name}: expected shape (T, {width}) with T >= 1, got {a.shape}")
    if not np.all(np.isfinite(a)):
        row = int(np.argwhere(~np.isfinite(a))[0][0])
        raise ValueError(f"{name}: NaN/Inf in row {row}")
    return a[:, :width]


def _stamps(stamps_ns, T: int) -> np.ndarray:
    s = np.asarray(stamps_ns)
    if s.shape != (T,) or not np.issubdtype(s.dtype, np.integer):
        raise ValueError(f"stamps_ns: expected {T} integer nanosecond stamps, got dtype {s.dtype} "
                         f"shape {s.shape}")
    if T > 1 and np.any(np.diff(s) <= 0):
        k = int(np.flatnonzero(np.diff(s) <= 0)[0]) + 1
        raise ValueError(f"stamps_ns: must increase strictly, stamp {k} ({int(s[k])} ns) follows "
                         f"{int(s[k - 1])} ns")
    return s.astype(np.int64)


def tip_motion(model, q, qd=None, stamps_ns=None, method: str = JACOBIAN) -> tuple:
    """Joint states of T cycles → (v_P (T, 3) m/s, shaft axis (T, 3) unit, both `world`).

    q (T, 6+) rad (a 7th gripper column is ignored); "jacobian" needs qd (T, 6+) rad/s,
    "difference" needs stamps_ns (T,) integer ns, strictly increasing (v_P = 0 on row 0).
    """
    _check_method(method)
    q = _rows(q, "q", ARM_DOF)
    T = q.shape[0]
    axis = np.empty((T, 3))
    v = np.zeros((T, 3))
    if method == JACOBIAN:
        if qd is None:
            raise ValueError("qd: the 'jacobian' tip velocity needs the joint velocities")
        qd = _rows(qd, "qd", ARM_DOF)
        if qd.shape[0] != T:
            raise ValueError(f"qd: {qd.shape[0]} rows for {T} rows of q")
        for k in range(T):
            axis[k] = model.sensor_pose(q[k])[:3, 2]
            v[k] = model.frame_jacobian(q[k], "tip")[:3] @ qd[k]
        return v, axis
    if stamps_ns is None:
        raise ValueError("stamps_ns: the 'difference' tip velocity needs the sample stamps")
    s = _stamps(stamps_ns, T)
    p = np.empty((T, 3))
    for k in range(T):
        axis[k] = model.sensor_pose(q[k])[:3, 2]
        p[k] = model.tip_pose(q[k])[:3, 3]
    v[1:] = np.diff(p, axis=0) / (np.diff(s).astype(float) * 1e-9)[:, None]
    return v, axis


def table_ii_inputs(wrench, v_tip_m_s, shaft_axis, gripper_event=None) -> TableIIInputs:
    """Compensated wrenches (T, 6) or forces (T, 3) in the sensor frame, tip velocities (T, 3)
    and shaft axes (T, 3) in `world`, gripper events (T,) or None → `TableIIInputs` arrays."""
    F_v, F_h, F_t = force_components(wrench)
    v_axial, v_lateral = shaft_components(v_tip_m_s, shaft_axis)
    if gripper_event is None:
        gripper_event = np.full(np.shape(F_t), GRIPPER_NONE, dtype=np.int64)
    return TableIIInputs(v_axial, v_lateral, F_v, F_h, F_t, np.asarray(gripper_event))


def closure_at(sample_times_ns, command_times_ns, command_values,
               initial: float = 0.0) -> np.ndarray:
    """Zero-order hold of the gripper command: for each sample time, the value of the latest
    command at or before it (ties count as before); `initial` (open) before the first command.
    All times in one clock (e.g. bag log times), ns; commands in time order."""
    t = np.asarray(sample_times_ns)
    c = np.asarray(command_times_ns)
    values = np.asarray(command_values, dtype=float)
    if t.ndim != 1 or c.ndim != 1 or values.shape != c.shape:
        raise ValueError(f"closure_at: expected 1-D sample times and equal-length command times "
                         f"and values, got shapes {t.shape}, {c.shape}, {values.shape}")
    if not np.all(np.isfinite(values)) or not math.isfinite(initial):
        raise ValueError("closure_at: command_values must be finite")
    if c.size > 1 and np.any(np.diff(c) < 0):
        raise ValueError("closure_at: command_times_ns must be in time order")
    index = np.searchsorted(c, t, side="right") - 1
    held = np.full(t.shape, float(initial))
    known = index >= 0
    held[known] = values[index[known]]
    return held


def observation_symbols(model, q, qd, wrench, closure, stamps_ns=None, *,
                        method: str = JACOBIAN,
                        thresholds: QuantizerThresholds = DEFAULT_THRESHOLDS) -> np.ndarray:
    """The whole offline chain for one arm's run of T cycles: joint states, compensated wrenches
    and the held gripper command per cycle → Table II symbols (T,), int64 0..10."""
    v, axis = tip_motion(model, q, qd, stamps_ns, method)
    events = gripper_events(closure, GRIPPER_THRESHOLD)
    if events.shape[0] != v.shape[0]:
        raise ValueError(f"closure: {events.shape[0]} values for {v.shape[0]} cycles")
    w = np.asarray(wrench, dtype=float)
    if w.ndim != 2 or w.shape[0] != v.shape[0]:
        raise ValueError(f"wrench: expected ({v.shape[0]}, 6), got {w.shape}")
    return table_ii_inputs(w, v, axis, events).symbols(thresholds)


class OnlineTableIIInputs:
    """`observation_symbols` one cycle at a time, for the tissue_detector node.

    `update(stamp_ns, q, qd, wrench, closure)` → `TableIIInputs` of plain floats/int, in stamp
    order. A repeated stamp returns the previous result unchanged (the cycle protocol's re-sent
    sample is never counted twice: no second gripper event, no zero-length difference); an older
    stamp raises ValueError. `reset()` forgets the history (start of a run).
    """

    def __init__(self, model, method: str = JACOBIAN):
        self.model = model
        self.method = _check_method(method)
        self.reset()

    def reset(self) -> None:
        self.gripper = GripperEventDetector(GRIPPER_THRESHOLD)
        self.last_stamp_ns: int | None = None
        self.last: TableIIInputs | None = None
        self._p_prev: np.ndarray | None = None

    def update(self, stamp_ns: int, q, qd, wrench, closure: float) -> TableIIInputs:
        stamp_ns = int(stamp_ns)
        if self.last_stamp_ns is not None:
            if stamp_ns == self.last_stamp_ns:
                return self.last
            if stamp_ns < self.last_stamp_ns:
                raise ValueError(f"stamp_ns: {stamp_ns} ns is older than the last sample "
                                 f"({self.last_stamp_ns} ns)")
        q = _rows(np.reshape(q, (1, -1)), "q", ARM_DOF)[0]
        w = np.asarray(wrench, dtype=float)
        if w.shape not in ((3,), (6,)) or not np.all(np.isfinite(w)):
            raise ValueError(f"wrench: expected 6 finite numbers, got {wrench!r}")
        if not math.isfinite(closure):
            raise ValueError(f"closure: expected a finite gripper command, got {closure!r}")
        axis = self.model.sensor_pose(q)[:3, 2]
        if self.method == JACOBIAN:
            qd = _rows(np.reshape(qd, (1, -1)), "qd", ARM_DOF)[0]
            v = self.model.frame_jacobian(q, "tip")[:3] @ qd
        else:
            p = self.model.tip_pose(q)[:3, 3].copy()
            if self._p_prev is None:
                v = np.zeros(3)
            else:
                v = (p - self._p_prev) / ((stamp_ns - self.last_stamp_ns) * 1e-9)
            self._p_prev = p
        F_v, F_h, F_t = force_components(w)
        v_axial, v_lateral = shaft_components(v, axis)
        event = self.gripper.update(float(closure))
        self.last = TableIIInputs(float(v_axial), float(v_lateral), float(F_v), float(F_h),
                                  float(F_t), int(event))
        self.last_stamp_ns = stamp_ns
        return self.last
