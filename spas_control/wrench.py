"""Bias and gravity compensation of a 6-axis F/T sensor, and the least-squares calibration of
bias, instrument mass and centre of mass from static poses (the paper's "gravity filter", ref.
[21], section V.A).

In: a raw reading w = [F; M] (N, N·m), the wrench the instrument exerts ON the sensor in the
sensor frame `armN_ft_sensor`, moment about its origin (docs/CONVENTIONS.md); R_world_sensor;
`CompensationParams` (bias b, mass m, centre of mass c in the sensor frame). Model of a static
reading, with g_s = Rᵀ·g the gravity in the sensor frame:

    w = b + [m·g_s ; c × (m·g_s)] + w_ext

Out: `compensate` returns w − b − gravity wrench = w_ext, the external wrench on the instrument
(abdominal wall, tissue): a force F at d·z gives M = d·(z × F), the input of eq. (3).
`calibrate` solves the ten unknowns (b_F, b_M, m, m·c), linear in w_k − b = [m·g_k ; (m·c) ×
g_k], by least squares over static poses (at least three gravity directions; refused when rank
deficient or ill-conditioned). Not compensated: the instrument's inertia, the sensor's filter,
cable forces. The calibration matrix: docs/ARCHITECTURE.md "Bias and gravity compensation".
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from spas_control.geometry import cross3, is_proper_rotation

GRAVITY_WORLD = (0.0, 0.0, -9.81)
"""Gravity in `world` (m/s²), z up (docs/CONVENTIONS.md)."""

_G_WORLD = np.array(GRAVITY_WORLD)
_G_WORLD.flags.writeable = False

N_UNKNOWNS = 10
"""b_F (3), b_M (3), m (1), m·c (3)."""


# --------------------------------------------------------------------------- validation helpers


def _vector(value, shape, field: str, source: str = "") -> np.ndarray:
    where = f" in {source}" if source else ""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{field}{where}: expected numbers of shape {shape}, got {value!r}") from None
    if arr.shape != tuple(shape):
        raise ValueError(f"{field}{where}: expected shape {tuple(shape)}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{field}{where}: must be finite (no NaN/Inf), got {arr.tolist()}")
    return arr


def _rotations(R_world_sensor, field: str = "R_world_sensor") -> np.ndarray:
    """(3, 3) or (N, 3, 3) proper rotations, checked to 1e-6."""
    R = np.asarray(R_world_sensor, dtype=float)
    if R.shape[-2:] != (3, 3) or R.ndim not in (2, 3):
        raise ValueError(f"{field}: expected shape (3, 3) or (N, 3, 3), got {R.shape}")
    if not np.isfinite(R).all():
        raise ValueError(f"{field}: must be finite (no NaN/Inf)")
    if R.ndim == 2:  # one rotation, the per-sample case: the cheaper check of geometry.py
        if not is_proper_rotation(R):
            raise ValueError(f"{field}: not a rotation matrix (|RᵀR - I| = "
                             f"{np.abs(R.T @ R - np.eye(3)).max():.2e} at index 0, or det < 0)")
        return R
    Rs = R.reshape(-1, 3, 3)
    ortho = np.abs(np.einsum("nji,njk->nik", Rs, Rs) - np.eye(3)).max(axis=(1, 2))
    if np.any(ortho > 1e-6) or np.any(np.linalg.det(Rs) < 0.0):
        bad = int(np.argmax(ortho))
        raise ValueError(f"{field}: not a rotation matrix (|RᵀR - I| = {ortho[bad]:.2e}"
                         f" at index {bad}, or det < 0)")
    return R


def _rotation(R_world_sensor) -> np.ndarray:
    """One (3, 3) proper rotation, checked (`_rotations`)."""
    R = _rotations(R_world_sensor)
    if R.ndim != 2:
        raise ValueError(f"R_world_sensor: expected shape (3, 3), got {R.shape}")
    return R


def skew(v) -> np.ndarray:
    """[v]×, the 3x3 matrix with [v]× a = v × a."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


# --------------------------------------------------------------------------- parameters


@dataclasses.dataclass(frozen=True)
class CompensationParams:
    """What compensation needs: bias [Fx, Fy, Fz, Mx, My, Mz] (N, N·m) in the sensor frame,
    instrument mass (kg) and its centre of mass in the sensor frame (m)."""

    bias: np.ndarray
    mass_kg: float
    com_sensor_m: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "bias", _vector(self.bias, (6,), "bias"))
        object.__setattr__(self, "com_sensor_m", _vector(self.com_sensor_m, (3,), "com_sensor_m"))
        mass = _vector(self.mass_kg, (), "mass_kg")
        if mass < 0.0:
            raise ValueError(f"mass_kg: must be >= 0, got {float(mass)}")
        object.__setattr__(self, "mass_kg", float(mass))

    @classmethod
    def nominal(cls, mass_kg: float, com_sensor_m) -> CompensationParams:
        """Zero bias and the instrument's nominal inertial data (e.g. from config/platform.yaml)."""
        return cls(bias=np.zeros(6), mass_kg=mass_kg, com_sensor_m=com_sensor_m)

    def to_dict(self) -> dict:
        return {
            "bias": [float(v) for v in self.bias],
            "mass_kg": float(self.mass_kg),
            "com_sensor_m": [float(v) for v in self.com_sensor_m],
        }

    @classmethod
    def from_dict(cls, data, source: str = "") -> CompensationParams:
        """Build from a mapping with keys bias, mass_kg, com_sensor_m (other keys ignored, e.g.
        the `fit` block `save` writes). ValueError names the field and `source`."""
        where = f" in {source}" if source else ""
        if not isinstance(data, dict):
            raise ValueError(f"calibration{where}: expected a mapping with keys bias, mass_kg,"
                             f" com_sensor_m, got {type(data).__name__}")
        for key in ("bias", "mass_kg", "com_sensor_m"):
            if key not in data:
                raise ValueError(f"{key}{where}: missing")
        bias = _vector(data["bias"], (6,), "bias", source)
        com = _vector(data["com_sensor_m"], (3,), "com_sensor_m", source)
        mass = _vector(data["mass_kg"], (), "mass_kg", source)
        if mass < 0.0:
            raise ValueError(f"mass_kg{where}: must be >= 0, got {float(mass)}")
        return cls(bias=bias, mass_kg=float(mass), com_sensor_m=com)

    def save(self, path, extra: dict | None = None, comment: str = "") -> Path:
        """Write the YAML the wrench_compensator loads; `extra` (e.g. fit figures) is stored
        beside the parameters and ignored on load; `comment` lines go first, as # comments."""
        import yaml

        path = Path(path)
        data = self.to_dict()
        if extra:
            data.update(extra)
        path.parent.mkdir(parents=True, exist_ok=True)
        header = "".join(f"# {line}\n" for line in comment.splitlines())
        path.write_text(header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
        return path

    @classmethod
    def load(cls, path) -> CompensationParams:
        """Read a calibration YAML. ValueError naming the file (and field) on any problem."""
        import yaml

        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ValueError(f"calibration file {path}: cannot read ({exc.strerror})") from exc
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ValueError(f"calibration file {path}: malformed YAML ({exc})") from exc
        return cls.from_dict(data, source=str(path))


# --------------------------------------------------------------------------- compensation


def gravity_wrench(R_world_sensor, mass_kg: float, com_sensor_m, g=GRAVITY_WORLD) -> np.ndarray:
    """The instrument's weight as the sensor reads it: [m·g_s ; c × (m·g_s)], g_s = Rᵀ·g.

    R_world_sensor: 3x3 orientation of `armN_ft_sensor` in `world`; mass_kg; com_sensor_m:
    centre of mass in the sensor frame (m); g: gravity in `world` (m/s²). Returns the 6-vector
    [Fx, Fy, Fz, Mx, My, Mz] in N, N·m (sensor frame, moment about the sensor origin).
    """
    R = _rotation(R_world_sensor)
    c = _vector(com_sensor_m, (3,), "com_sensor_m")
    m = float(_vector(mass_kg, (), "mass_kg"))
    return _gravity_wrench(R, m, c, _vector(g, (3,), "g"))


def _gravity_wrench(R, m: float, c, g) -> np.ndarray:
    """gravity_wrench of checked inputs (R a 3x3 rotation, m a float, c and g 3-vectors)."""
    F = m * (R.T @ g)
    return np.concatenate([F, cross3(c, F)])


def compensate(raw, R_world_sensor, params: CompensationParams, g=GRAVITY_WORLD) -> np.ndarray:
    """raw − bias − gravity wrench = the external wrench on the instrument (module docstring).

    raw: 6-vector (N, N·m) as read, sensor frame; R_world_sensor: 3x3 sensor orientation in
    `world` at the same instant. The instrument's inertia is NOT compensated (see module
    docstring), so during fast motion the result carries m·a.
    """
    w = _vector(raw, (6,), "raw")
    R = _rotation(R_world_sensor)
    g = _G_WORLD if g is GRAVITY_WORLD else _vector(g, (3,), "g")
    # params were checked when built (CompensationParams.__post_init__)
    return w - params.bias - _gravity_wrench(R, params.mass_kg, params.com_sensor_m, g)


# --------------------------------------------------------------------------- calibration


@dataclasses.dataclass(frozen=True)
class FitQuality:
    """How well parameters explain static samples: RMS and max of the force residual norm (N)
    and moment residual norm (N·m) over the poses, and the per-pose residuals (N, 6)."""

    rms_force_n: float
    max_force_n: float
    rms_moment_nm: float
    max_moment_nm: float
    residuals: np.ndarray

    def to_dict(self) -> dict:
        return {
            "rms_force_n": float(self.rms_force_n),
            "max_force_n": float(self.max_force_n),
            "rms_moment_nm": float(self.rms_moment_nm),
            "max_moment_nm": float(self.max_moment_nm),
        }


@dataclasses.dataclass(frozen=True)
class CalibrationResult:
    """`calibrate` output: the fitted parameters, their fit quality on the samples used, the
    condition number of the (column-scaled) design matrix and the number of poses."""

    params: CompensationParams
    quality: FitQuality
    condition_number: float
    n_poses: int

    def summary(self) -> dict:
        """Plain numbers for printing and for the YAML's `fit` block."""
        return {"n_poses": self.n_poses, "condition_number": float(self.condition_number),
                **self.quality.to_dict()}


def _samples(raw_wrenches, R_world_sensor):
    W = np.asarray(raw_wrenches, dtype=float)
    if W.ndim != 2 or W.shape[1] != 6:
        raise ValueError(f"raw_wrenches: expected shape (N, 6), got {W.shape}")
    if not np.all(np.isfinite(W)):
        raise ValueError("raw_wrenches: must be finite (no NaN/Inf)")
    R = _rotations(R_world_sensor)
    if R.ndim != 3 or R.shape[0] != W.shape[0]:
        raise ValueError(f"R_world_sensor: expected shape ({W.shape[0]}, 3, 3) to match"
                         f" raw_wrenches, got {R.shape}")
    return W, R


def design_matrix(R_world_sensor, g=GRAVITY_WORLD) -> np.ndarray:
    """The (6N, 10) matrix A of the module docstring, unknowns x = (b_F, b_M, m, m·c)."""
    R = _rotations(R_world_sensor).reshape(-1, 3, 3)
    g_w = _vector(g, (3,), "g")
    A = np.zeros((6 * len(R), N_UNKNOWNS))
    for k, R_k in enumerate(R):
        g_k = R_k.T @ g_w
        A[6 * k:6 * k + 3, 0:3] = np.eye(3)
        A[6 * k:6 * k + 3, 6] = g_k
        A[6 * k + 3:6 * k + 6, 3:6] = np.eye(3)
        A[6 * k + 3:6 * k + 6, 7:10] = -skew(g_k)
    return A


def fit_quality(params: CompensationParams, raw_wrenches, R_world_sensor,
                g=GRAVITY_WORLD) -> FitQuality:
    """Residuals raw_k − b − gravity wrench(R_k) of static samples (N, 6) under `params`:
    zero for a perfect calibration, sensor noise (÷ √samples averaged) for a good one."""
    W, R = _samples(raw_wrenches, R_world_sensor)
    res = np.array([compensate(w, R_k, params, g) for w, R_k in zip(W, R)])
    f = np.linalg.norm(res[:, :3], axis=1)
    m = np.linalg.norm(res[:, 3:], axis=1)
    return FitQuality(rms_force_n=float(np.sqrt(np.mean(f ** 2))), max_force_n=float(f.max()),
                      rms_moment_nm=float(np.sqrt(np.mean(m ** 2))),
                      max_moment_nm=float(m.max()), residuals=res)


def calibrate(raw_wrenches, R_world_sensor, g=GRAVITY_WORLD,
              max_condition: float = 100.0) -> CalibrationResult:
    """Least-squares fit of bias, mass and COM from N static poses (module docstring).

    raw_wrenches: (N, 6) readings at rest (N, N·m; average several samples per pose);
    R_world_sensor: (N, 3, 3) sensor orientations. Raises ValueError when the poses do not
    determine the ten unknowns: fewer than 3 poses, rank < 10 (e.g. all with the same gravity
    direction, or two directions only), or a condition number above `max_condition` (the
    orientations differ too little for the noise to be averaged out: at cond κ a force noise
    σ becomes an error of about κ·σ in the fit).
    """
    W, R = _samples(raw_wrenches, R_world_sensor)
    n = W.shape[0]
    if n < 3:
        raise ValueError(f"poses: need at least 3 static poses with different gravity"
                         f" directions to fit bias, mass and COM, got {n}")
    if not np.any(_vector(g, (3,), "g")):
        raise ValueError("g: gravity must be non-zero to fit mass and COM")
    A = design_matrix(R, g)
    # Scale columns to unit norm so the condition number compares orientations, not units
    # (a column that is all zero stays zero and shows up as a rank deficiency).
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0.0] = 1.0
    A_s = A / scale
    y = W.reshape(-1)
    x_s, _res, rank, sv = np.linalg.lstsq(A_s, y, rcond=None)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0.0 else math.inf
    if rank < N_UNKNOWNS:
        raise ValueError(f"poses: the {n} orientations do not determine bias, mass and COM"
                         f" (rank {rank} < {N_UNKNOWNS}); use at least 3 poses with different"
                         f" gravity directions in the sensor frame")
    if cond > max_condition:
        raise ValueError(f"poses: the {n} orientations are nearly degenerate (condition number"
                         f" {cond:.3g} > {max_condition:g}); spread the orientations wider")
    x = x_s / scale
    m = float(x[6])
    if m <= 0.0:
        raise ValueError(f"mass_kg: fitted {m:.4g} kg <= 0; the samples are not static readings"
                         f" of an instrument's weight (sign convention: docs/CONVENTIONS.md)")
    params = CompensationParams(bias=x[0:6], mass_kg=m, com_sensor_m=x[7:10] / m)
    return CalibrationResult(params=params, quality=fit_quality(params, W, R, g),
                             condition_number=cond, n_poses=n)


__all__ = [
    "GRAVITY_WORLD",
    "CompensationParams",
    "CalibrationResult",
    "FitQuality",
    "gravity_wrench",
    "compensate",
    "calibrate",
    "fit_quality",
    "design_matrix",
    "skew",
]
