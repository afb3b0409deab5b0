"""Per-cycle logic of the fulcrum estimator (section IV, Fig. 3, eqs. (3)-(4), (6)-(7)), pure
of rclpy: what `spas_control.nodes.fulcrum_estimator` does with one sample of every arm, and its
stamp matching (`input_sync`, `arm_samples`), testable with arrays.

One cycle (`FulcrumEstimator.step`), for the sample stamped t_k of every arm i (`ArmSample`):

1. FK of the joint state: T_world_sensor (kinematics.ArmModel.sensor_pose).
2. Eqs. (3)-(4) on the compensated wrench: the arm's raw measurement p_Fi = T·[0, 0, d, 1]
   (fulcrum.measure_fulcrum), not used while the arm touches tissue (T_i = 1, Table I); gated
   by the lateral force |z × F| (`measurement_min_lateral_force_n` to publish it,
   `min_lateral_force_n` to fuse it, weighted by its R_i).
3. Fig. 3 case from the tissue states: (a) no arm touching, (b) some, (c) all.
4. `kalman: true`: Kalman measurement fusion (fusion.FulcrumFusion, eqs. 6-7) of the usable
   arms; `kalman: false` (Table III): each arm pivots about its own latest raw measurement.
   Fusion model: `paper` (one fulcrum shared by all arms) or `channels` (each arm pivots in its
   own channel c + o_i of a port centred at c: arm i enters the fusion as p_i − o_i, the state
   is c, and arm i pivots about c + o_i; `offsets_m` o_i, world, m; docs/SIMULATOR.md).

    R_i = (R_scale·σ_d² + R_floor)·z zᵀ + (R_lateral + R_floor)·(I − z zᵀ)   (m²)
    σ_d² = (σ_M² + d²·σ_F²) / |z × F|²,    Q = Q_m2·I per cycle (n·Q after a gap of n)
    with `lateral_dynamic_noise`: R_lateral + (σ_F,dyn / K_a)² across the shaft

`tip_force_gate_n` > 0 (kalman): the tissue detector's state is not the only touching cue; an
arm whose wrench, split into wall and tip force about its current pivot (eq. (3) with F_P,
tip_force.py), loads the tip with more than the gate is left out like a touching one (counted
in `tip_gated`): it covers the samples the detector calls free while the tip presses. Armed
`tip_force_gate_after_s` after the first sample (about a pivot δ off along the shaft, ~|F_m|·δ/
(L − d) of the wall's force reads as tip force, and gating it would hold the prior).

Out (`EstimatorOutput`): the measurements, the published points, the case, the fused mean and
covariance, each arm's pivot. Parameters: `EstimatorParams` (tuned Q, R: config/
kalman_tuning.yaml). Why R_i has these terms, the noise and wall corrections, and the prior:
docs/ARCHITECTURE.md "The fulcrum estimator".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from spas_control.fulcrum import FulcrumMeasurement, fulcrum_point, measure_fulcrum
from spas_control.fusion import FulcrumFusion
from spas_control.params import ParamSpec, parameter_table, ranged, validate_ranged_fields
from spas_control.streams import StampSync
from spas_control.tip_force import estimate_tip_force
from spas_msgs_py.enums import FusionCase

TUNING_FILE = "kalman_tuning.yaml"
"""config/ file written by spas-tune-kalman: Q_m2, R_scale, R_lateral_m2, min_lateral_force_n."""
TUNED_FIELDS = ("Q_m2", "R_scale", "R_lateral_m2", "min_lateral_force_n")
_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class EstimatorParams:
    """Parameters of the estimator (module docstring); validated on construction, ValueError
    naming the field and its range. `PARAMETER_SPEC` lists them for the node."""

    kalman: bool = ranged(True, None, None, "", "Kalman measurement fusion of the arms (eqs. 6-7); "
                          "false: each arm pivots about its own latest raw measurement (Table III)")
    Q_m2: float = ranged(1e-9, 0.0, 1e-2, "m²", "random-walk variance of the fulcrum per cycle and "
                         "axis, Q of eq. (6)")
    R_scale: float = ranged(1.0, 1e-3, 1e4, "", "factor on the eq. (3) noise variance σ_d² along "
                            "the shaft")
    R_lateral_m2: float = ranged(4e-6, 1e-10, 1e-2, "m²", "measurement variance across the shaft "
                                 "(port deflection and clearance)")
    R_floor_m2: float = ranged(1e-8, 1e-12, 1e-4, "m²", "added to both R variances (keeps R "
                               "positive definite with sensor noise off)")
    sensor_noise_force_n: float = ranged(0.05, 0.0, 10.0, "N", "F/T force noise σ_F per axis and "
                                         "sample")
    sensor_noise_torque_nm: float = ranged(0.002, 0.0, 1.0, "N·m", "F/T torque noise σ_M per axis "
                                           "and sample")
    min_lateral_force_n: float = ranged(0.5, 0.0, 100.0, "N", "no eq. (3) measurement enters the "
                                        "fusion below this lateral force |z × F|")
    measurement_min_lateral_force_n: float = ranged(0.5, 0.0, 100.0, "N", "no published eq. "
                                                    "(3)-(4) measurement (nor pivot without "
                                                    "Kalman) below this lateral force")
    max_distance_m: float = ranged(0.3, 1e-3, 10.0, "m", "eq. (3) plausibility: 0 <= d <= this "
                                   "(sensor to fulcrum along the shaft)")
    abdomen_stiffness_n_m: float = ranged(350.0, 0.0, 1e5, "N/m", "nominal K_a of eq. (2): the "
                                          "fused point is moved by F_lat/K_a towards the fulcrum "
                                          "(0: no correction)")
    prior_error_m: float = ranged(0.035, -0.5, 0.5, "m", "size of the prior's error: P0 = "
                                  "max(prior_error², R_floor)·I (a scenario's launcher also "
                                  "moves the prior points by it along each start shaft, +: into "
                                  "the body)")
    control_period_s: float = ranged(0.015, 1e-4, 1.0, "s", "control cycle (the stamps' spacing)")
    tip_force_gate_n: float = ranged(0.0, 0.0, 100.0, "N", "a second touching cue: an arm "
                                     "whose wrench, split by the tip-force solve about its "
                                     "current pivot (tip_force.solve_tip_force), puts more than "
                                     "this on the tip is neither published nor fused; 0: off")
    tip_force_gate_after_s: float = ranged(0.3, 0.0, 60.0, "s", "the tip-force cue is armed "
                                           "this long after the first sample (it needs a "
                                           "settled pivot: about the prior, the wall's force "
                                           "reads as a tip force)")
    lateral_dynamic_noise: bool = ranged(False, None, None, "", "add (σ_F,dyn / K_a)² to the "
                                         "variance across the shaft: the wall-deflection "
                                         "correction F_lat/K_a is as uncertain as the "
                                         "un-compensated inertial force (false: the paper's R)")

    def __post_init__(self):
        validate_ranged_fields(self)

    @classmethod
    def from_mapping(cls, values) -> EstimatorParams:
        """From {name: value}; unknown names are refused naming them."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown estimator parameter(s) {unknown}; known: {sorted(known)}")
        return cls(**dict(values))

    @classmethod
    def tuned(cls, path=None, **overrides) -> EstimatorParams:
        """The defaults with TUNED_FIELDS from the tuning file (config/kalman_tuning.yaml
        unless `path`; the built-in defaults if it does not exist), then `overrides`."""
        return cls.from_mapping({**load_tuning(path), **overrides})

    @property
    def period_ns(self) -> int:
        return int(round(self.control_period_s * 1e9))


def parameter_spec(params: EstimatorParams | None = None) -> tuple[ParamSpec, ...]:
    """(name, default, min, max, unit, description) of every field, defaults from `params`
    (default: `EstimatorParams.tuned()`)."""
    return parameter_table(params if params is not None else EstimatorParams.tuned())


def load_tuning(path=None) -> dict:
    """{field: value} of TUNED_FIELDS from a spas-tune-kalman YAML ({} if the default file is
    missing; a missing explicit `path` or a malformed file raises ValueError)."""
    import yaml

    from spas_msgs_py.paths import config_path

    explicit = path is not None
    path = Path(path) if explicit else config_path(TUNING_FILE)
    if not path.is_file():
        if explicit:
            raise ValueError(f"tuning file {path}: no such file")
        return {}
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"tuning file {path}: malformed YAML ({exc})") from exc
    values = data.get("values") if isinstance(data, dict) else None
    if not isinstance(values, dict):
        raise ValueError(f"tuning file {path}: expected a mapping `values:` with "
                         f"{list(TUNED_FIELDS)}")
    unknown = sorted(set(values) - set(TUNED_FIELDS))
    if unknown:
        raise ValueError(f"tuning file {path}: unknown key(s) {unknown} under `values`")
    return dict(values)


# ------------------------------------------------------------------------------- prior


def prior_points(fulcrum_true_m, shaft_axes, prior_error_m: float) -> np.ndarray:
    """(n, 3) prior points (m, world) of a simulated scenario: F_true + prior_error·z_i for each
    arm's start shaft axis z_i (unit 3-vectors, e.g. `ArmModel.sensor_pose(q_start)[:3, 2]`).
    For a launcher: the estimator itself is given the points, never the true fulcrum."""
    F = np.asarray(fulcrum_true_m, dtype=float)
    if F.shape != (3,) or not np.all(np.isfinite(F)):
        raise ValueError(f"fulcrum_true_m: expected 3 finite numbers (m), got {fulcrum_true_m!r}")
    Z = np.asarray(shaft_axes, dtype=float)
    if Z.ndim != 2 or Z.shape[1] != 3 or len(Z) == 0 or not np.all(np.isfinite(Z)):
        raise ValueError(f"shaft_axes: expected one finite 3-vector per arm, got shape {Z.shape}")
    norms = np.linalg.norm(Z, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-6):
        raise ValueError(f"shaft_axes: expected unit vectors, got norms {norms.tolist()}")
    e = float(prior_error_m)
    if not math.isfinite(e):
        raise ValueError(f"prior_error_m: expected a finite number (m), got {prior_error_m!r}")
    return F + e * Z


def start_prior_points(fulcrum_true_m, prior_error_m: float, start_q=None,
                       offsets_m=None) -> np.ndarray:
    """(n, 3) `prior_points` with the shaft axes from FK of the platform's start configuration
    (config/platform.yaml) or of `start_q` (one 6-vector per arm): what a launcher gives the
    estimator as `start_pivots_m`, and their mean as `fulcrum_prior_m` (`prior_mean`).
    offsets_m (n, 3), the `channels` model: each arm's point is its channel's pivot F + o_i
    displaced along its start shaft (None: the paper's, F for every arm)."""
    from spas_description.platform import load_platform

    setups = list(load_platform().arms.values())
    qs = [s.q_start for s in setups] if start_q is None else start_q
    axes = [s.model.sensor_pose(q)[:3, 2] for s, q in zip(setups, qs)]
    points = prior_points(fulcrum_true_m, axes, prior_error_m)
    return points if offsets_m is None else points + np.asarray(offsets_m, dtype=float)


def prior_mean(points, offsets_m=None) -> np.ndarray:
    """(3,) x0 of the fusion: the mean of the arms' prior points (n, 3), each moved back by
    its channel offset with `offsets_m` (the `channels` model: x0 is the port centre)."""
    points = np.asarray(points, dtype=float)
    if offsets_m is not None:
        points = points - np.asarray(offsets_m, dtype=float)
    return points.mean(axis=0)


def start_pivots(fulcrum_true_m, prior_error_m: float, kalman: bool,
                 start_q=None, offsets_m=None) -> np.ndarray:
    """(n, 3) the point each arm starts pivoting about (m, world) — what a launcher gives the
    controllers and trajectory generators as `fulcrum_prior_m`: the fused prior x0 for every
    arm with `kalman` (x0 + o_i with `offsets_m`), else each arm's own prior point
    (`start_prior_points`)."""
    points = start_prior_points(fulcrum_true_m, prior_error_m, start_q, offsets_m)
    return fused_start_pivots(points, offsets_m) if kalman else points


def fused_start_pivots(points, offsets_m=None) -> np.ndarray:
    """(n, 3) with the Kalman fusion: x0 = `prior_mean` for every arm, + o_i with
    `offsets_m` (the `channels` model)."""
    x0 = prior_mean(points, offsets_m)
    pivots = np.tile(x0, (len(points), 1))
    return pivots if offsets_m is None else pivots + np.asarray(offsets_m, dtype=float)


# ------------------------------------------------------------------------------- one cycle


@dataclass(frozen=True)
class EstimatorArm:
    """What the estimator needs of one arm: its model (FK, Jacobians), the instrument's mass
    (kg), COM distance along the shaft from the sensor origin (m) and length to the tip (m)."""

    model: Any  # spas_control.kinematics.ArmModel
    mass_kg: float
    com_z_m: float
    length_m: float

    @classmethod
    def from_setup(cls, setup) -> EstimatorArm:
        """From a `spas_description.platform.ArmSetup`."""
        inst = setup.instrument
        return cls(setup.model, float(inst.mass_kg), float(inst.com_m[2]),
                   float(inst.tip_distance_m))


class ArmSample(NamedTuple):
    """One arm's inputs of a sample; None = missing or rejected (non-finite, wrong frame).

    q_rad, qdot_rad_s: the six arm joints. wrench: compensated [F; M] in the sensor frame.
    touching: the tissue state's T_i; None = unknown, treated as touching (not trusted).
    """

    q_rad: np.ndarray | None
    qdot_rad_s: np.ndarray | None
    wrench: np.ndarray | None
    touching: bool | None = False


@dataclass(frozen=True)
class EstimatorOutput:
    """One cycle's result. Arrays are fresh copies; every number is finite.

    measurements[i]: arm i's raw eq. (3)-(4) result (None without wrench or joint state).
    published[i]: the point for `/armN/fulcrum/measurement`: valid and not touching, else None.
    touching[i]: T_i as used (unknown → True). case: Fig. 3. used[i]: arm i entered the update
    (kalman) or moved its pivot (no kalman). mean_m, covariance_m2: `/fulcrum/estimate` (with
    kalman off: the mean of the pivots and the prior covariance, no confidence claimed).
    pivots_m[i]: the point arm i pivots about. R_m2[i]: the R_i of a fused arm, else None.
    """

    stamp_ns: int
    measurements: tuple
    published: tuple
    touching: tuple[bool, ...]
    case: FusionCase
    used: tuple[bool, ...]
    mean_m: np.ndarray
    covariance_m2: np.ndarray
    pivots_m: np.ndarray
    R_m2: tuple
    gap_cycles: int


def _finite(value, shape) -> np.ndarray | None:
    if value is None:
        return None
    a = np.asarray(value, dtype=float)
    if a.shape != shape or not np.all(np.isfinite(a)):
        return None
    return a


class FulcrumEstimator:
    """The fulcrum estimator of N arms (module docstring), one `step` per sample.

    arms: one `EstimatorArm` per arm (arm i + 1 is arms[i]). params: `EstimatorParams`.
    prior_m: the prior fulcrum x0 (m, world), where the fusion starts. start_pivots_m: (n, 3)
    where each arm pivots before its first measurement with `kalman: false`; None: prior_m.
    offsets_m: (n, 3) each arm's channel offset o_i from the port centre (m, world), the
    `channels` model; None: the paper's single fulcrum (x0 and the state are then the port
    centre c, arm i pivots about c + o_i).
    """

    def __init__(self, arms: Sequence[EstimatorArm], params: EstimatorParams, prior_m,
                 start_pivots_m=None, offsets_m=None):
        if len(arms) == 0:
            raise ValueError("arms: expected at least one arm")
        if not isinstance(params, EstimatorParams):
            raise ValueError(f"params: expected EstimatorParams, got {type(params).__name__}")
        self.arms = list(arms)
        self.params = params
        self.n = len(self.arms)
        x0 = _finite(prior_m, (3,))
        if x0 is None:
            raise ValueError(f"prior_m: expected 3 finite numbers (m), got {prior_m!r}")
        pivots = (np.tile(x0, (self.n, 1)) if start_pivots_m is None
                  else _finite(start_pivots_m, (self.n, 3)))
        if pivots is None:
            raise ValueError(f"start_pivots_m: expected {self.n} points of 3 finite numbers "
                             f"(m), got {start_pivots_m!r}")
        offsets = None if offsets_m is None else _finite(offsets_m, (self.n, 3))
        if offsets_m is not None and offsets is None:
            raise ValueError(f"offsets_m: expected {self.n} offsets of 3 finite numbers (m), "
                             f"got {offsets_m!r}")
        self.offsets_m = offsets
        self.prior_m = x0.copy()
        self.start_pivots_m = pivots.copy()
        p = params
        self.P0 = max(p.prior_error_m ** 2, p.R_floor_m2) * np.eye(3)
        self._Q = p.Q_m2 * np.eye(3)
        R0 = (p.R_lateral_m2 + p.R_floor_m2) * np.eye(3)
        self.fusion = FulcrumFusion(x0, self.P0, self._Q, [R0] * self.n, n_arms=self.n)
        self.pivots_m = pivots.copy() if not p.kalman else self._arm_pivots(x0)
        self.last_stamp_ns: int | None = None
        self._v_com = [None] * self.n  # last COM twist J_com·q̇ (6,) per arm
        self.tip_gated = [0] * self.n  # samples left out by tip_force_gate_n, per arm
        self._tip_armed_ns: int | None = None  # stamp from which the tip-force cue acts

    def _arm_pivots(self, centre) -> np.ndarray:
        """(n, 3) the point each arm pivots about for the fused `centre`: the centre itself
        (paper), or its channel's c + o_i (channels)."""
        pivots = np.tile(centre, (self.n, 1))
        return pivots if self.offsets_m is None else pivots + self.offsets_m

    def measurement_covariance(self, z, distance_m: float, lateral_force_n: float,
                               sigma_dyn_f_n: float = 0.0,
                               sigma_dyn_m_nm: float = 0.0) -> np.ndarray:
        """R_i (3x3, m²) of a measurement on the shaft z at distance d (module docstring)."""
        p = self.params
        s_F2 = p.sensor_noise_force_n ** 2 + sigma_dyn_f_n ** 2
        s_M2 = p.sensor_noise_torque_nm ** 2 + sigma_dyn_m_nm ** 2
        sigma_d2 = (s_M2 + distance_m ** 2 * s_F2) / lateral_force_n ** 2
        lateral = p.R_lateral_m2 + p.R_floor_m2
        if p.lateral_dynamic_noise and p.abdomen_stiffness_n_m > 0.0:
            lateral += (sigma_dyn_f_n / p.abdomen_stiffness_n_m) ** 2
        zz = np.outer(z, z)
        return ((p.R_scale * sigma_d2 + p.R_floor_m2) * zz + lateral * (np.eye(3) - zz))

    def _dynamic_sigmas(self, i: int, q, qdot, gap_cycles: int) -> tuple[float, float]:
        """(σ_F,dyn N, σ_M,dyn N·m) of arm i's un-compensated inertial wrench (docstring)."""
        arm = self.arms[i]
        if q is None or qdot is None:
            self._v_com[i] = None
            return 0.0, 0.0
        v = arm.model.shaft_point_jacobian(q, arm.com_z_m) @ qdot
        previous, self._v_com[i] = self._v_com[i], v
        if previous is None or gap_cycles != 1:
            return 0.0, 0.0
        a = (v - previous) / self.params.control_period_s
        a_lin, alpha = float(np.linalg.norm(a[:3])), float(np.linalg.norm(a[3:]))
        m = arm.mass_kg
        return m * a_lin, m * (abs(arm.com_z_m) * a_lin + arm.length_m ** 2 / 12.0 * alpha)

    def step(self, stamp_ns: int, samples: Sequence[ArmSample]) -> EstimatorOutput:
        """One cycle for the sample stamped `stamp_ns` (> the previous one), one ArmSample per
        arm (module docstring)."""
        if len(samples) != self.n:
            raise ValueError(f"samples: expected {self.n} (one per arm), got {len(samples)}")
        stamp_ns = int(stamp_ns)
        if self.last_stamp_ns is not None and stamp_ns <= self.last_stamp_ns:
            raise ValueError(f"stamp_ns: {stamp_ns} is not after the previous sample "
                             f"{self.last_stamp_ns}")
        qs = [_finite(s.q_rad, (6,)) for s in samples]
        p = self.params
        gap = 1 if self.last_stamp_ns is None else max(
            1, round((stamp_ns - self.last_stamp_ns) / p.period_ns))
        self.last_stamp_ns = stamp_ns
        if self._tip_armed_ns is None:
            self._tip_armed_ns = stamp_ns + int(round(p.tip_force_gate_after_s * 1e9))

        measurements, published, touching, fused, R_used = [], [], [], [], []
        for i, (sample, q) in enumerate(zip(samples, qs)):
            arm = self.arms[i]
            w = _finite(sample.wrench, (6,))
            qdot = _finite(sample.qdot_rad_s, (6,))
            t_i = True if sample.touching is None else bool(sample.touching)
            touching.append(t_i)
            s_dyn_f, s_dyn_m = self._dynamic_sigmas(i, q, qdot, gap)
            if q is None or w is None:
                measurements.append(None)
                published.append(None)
                fused.append(None)
                R_used.append(None)
                continue
            T = arm.model.sensor_pose(q)
            m = measure_fulcrum(w, T, min(p.min_lateral_force_n,
                                          p.measurement_min_lateral_force_n), p.max_distance_m)
            measurements.append(m)
            ok = m.valid and not t_i and not self._tip_loaded(i, T, w)
            publish = ok and m.lateral_force_n >= p.measurement_min_lateral_force_n
            published.append(m.point_world_m.copy() if publish else None)
            fuse = ok and m.lateral_force_n >= p.min_lateral_force_n
            point, R = self._for_fusion(m, T, w, s_dyn_f, s_dyn_m) if fuse else (None, None)
            if point is not None and self.offsets_m is not None:
                point = point - self.offsets_m[i]  # channels: arm i's view of the centre
            fused.append(point)
            R_used.append(R)

        case = FusionCase.from_touching(touching)
        if p.kalman:
            kf = self.fusion.kf
            if gap > 1:  # the predictions of the cycles without a processed sample (F = I)
                kf.P = kf.P + (gap - 1) * self._Q
            for i, R in enumerate(R_used):
                if R is not None:
                    self.fusion.R_arms[i] = R
            result = self.fusion.step(fused, touching)
            # the update's round-off leaves P slightly asymmetric, and it grows over the cycles
            # with a strongly anisotropic R_i (R_lateral_m2 << the along-shaft variance), until
            # /fulcrum/estimate is refused as not symmetric and the lockstep graph stalls:
            # keep P = (P + P^T)/2
            kf.P = 0.5 * (kf.P + kf.P.T)
            used = result.used
            mean, cov = result.mean_m, kf.P.copy()
            self.pivots_m = self._arm_pivots(mean)
        else:
            used = tuple(point is not None for point in published)
            for i, point in enumerate(published):
                if point is not None:
                    self.pivots_m[i] = point
            centres = (self.pivots_m if self.offsets_m is None
                       else self.pivots_m - self.offsets_m)
            mean, cov = centres.mean(axis=0), self.P0.copy()
        return EstimatorOutput(stamp_ns, tuple(measurements), tuple(published), tuple(touching),
                               case, tuple(used), mean, cov, self.pivots_m.copy(),
                               tuple(R_used), gap)

    def _tip_loaded(self, i: int, T, w) -> bool:
        """`tip_force_gate_n` (module docstring): |F_P| about arm i's current pivot > gate."""
        p = self.params
        if not (p.kalman and p.tip_force_gate_n > 0.0) or self.last_stamp_ns < self._tip_armed_ns:
            return False
        p_tip = T[:3, 3] + self.arms[i].length_m * T[:3, 2]  # the tip is on the shaft axis
        solved = estimate_tip_force(w, T, self.pivots_m[i], p_tip,
                                    max(p.sensor_noise_force_n, 1e-6),
                                    max(p.sensor_noise_torque_nm, 1e-6)).solution
        loaded = solved.valid and float(np.linalg.norm(solved.tip_force_sensor_n)) > \
            p.tip_force_gate_n
        self.tip_gated[i] += loaded
        return loaded

    def _for_fusion(self, m: FulcrumMeasurement, T, w, s_dyn_f: float, s_dyn_m: float):
        """(point, R_i) of a valid measurement for the fusion: d noise-corrected, the point
        moved by the wall's deflection F_lat/K_a (module docstring); or (None, None)."""
        p = self.params
        corrected = noise_corrected_distance(m.distance_m, m.lateral_force_n,
                                             p.sensor_noise_force_n)
        if corrected is None or not 0.0 <= corrected[0] <= p.max_distance_m:
            return None, None
        d, f_c = corrected
        z = T[:3, 2]
        point = fulcrum_point(T, d)
        if p.abdomen_stiffness_n_m > 0.0:
            F = T[:3, :3] @ w[:3]
            point = point + (F - (F @ z) * z) / p.abdomen_stiffness_n_m
        return point, self.measurement_covariance(z, d, f_c, s_dyn_f, s_dyn_m)


def noise_corrected_distance(distance_m: float, lateral_force_n: float,
                             sigma_force_n: float) -> tuple[float, float] | None:
    """(d', f_c) for the fusion's weighted average (module docstring): f_c² = f² − 2σ_F², the
    weight, and d' = d·f²/f_c², the value. None when f_c² < f²/2 (the force is mostly noise)."""
    f2 = float(lateral_force_n) ** 2
    fc2 = f2 - 2.0 * float(sigma_force_n) ** 2
    if fc2 <= 0.0 or fc2 < 0.5 * f2:
        return None
    return float(distance_m) * f2 / fc2, math.sqrt(fc2)


# ------------------------------------------------------------------------------- protocol

JOINT_STATE, WRENCH, TISSUE = "joint_state", "wrench", "tissue"
"""The kinds of input of one arm; a channel of the estimator's stamp matching is (arm 0-based,
kind)."""


def input_sync(n_arms: int, use_tissue: bool, period_ns: int, keep_cycles: int = 10,
               stale_cycles: int | None = None) -> StampSync:
    """The estimator's stamp matching (docs/ARCHITECTURE.md "Stamp matching and bursts"): a
    sample is ready once every arm has its joint state and wrench (and tissue state with
    `use_tissue`); the bridge's re-sent sample is a repeat once all of them came again;
    realtime (`stale_cycles`, None in lockstep): a sample still incomplete that many cycles
    after a newer input is released as it is, so one silent arm cannot stop the estimate."""
    kinds = (JOINT_STATE, WRENCH) + ((TISSUE,) if use_tissue else ())
    return StampSync([(i, k) for i in range(n_arms) for k in kinds],
                     keep_ns=keep_cycles * period_ns,
                     stale_ns=None if stale_cycles is None else stale_cycles * period_ns)


def arm_samples(values: dict, n_arms: int, use_tissue: bool) -> list[ArmSample]:
    """One ArmSample per arm from a match's {(arm, kind): value}; a missing input is None (an
    unknown tissue state counts as touching), without `use_tissue` the tips are free."""
    samples = []
    for i in range(n_arms):
        q, qdot = values.get((i, JOINT_STATE)) or (None, None)
        touching = values.get((i, TISSUE)) if use_tissue else False
        samples.append(ArmSample(q, qdot, values.get((i, WRENCH)), touching))
    return samples
