"""Kalman measurement fusion of the arms' fulcrum measurements (eqs. 6–7) and the three cases of
Fig. 3.

Model: state x = p_F (the fulcrum in `world`, m), random walk (eq. 6)
    x_{k+1} = x_k + w_k,   w_k ~ N(0, Q)
measurement (eq. 7) of N arms, z = [p_F1; …; p_FN] (each eq. (4) of one arm, m)
    z_k = H x_k + v_k,     H = [I; …; I] (3N x 3),   v_k ~ N(0, R = blockdiag(R_1 … R_N)).
With N = 2 this is the paper's KalmanFilter(dim_x=3, dim_z=6), H = [I; I].

Cases (Fig. 3), from the tissue detector (`touching`) and the measurements: every arm free with
a valid measurement: fuse all ("fuse"); some touching or without one: update with the others
("single:<i>", "subset:<i>,<j>", 1-based); none usable: predict only, the mean kept bit for bit
and the covariance grown by Q ("hold"). R_i may be scaled per step (`r_scale`).

`KalmanFilter` is filterpy 2.0.0's KalmanFilter written out (the same products in the same
order; test_fusion.py checks it bit for bit), so the online process does not import filterpy
and with it scipy (~1 s, ~70 MB RSS of start-up): docs/ARCHITECTURE.md "Kalman fusion".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FusionResult:
    """One fusion step: mean (m) and covariance (m²) of p_F, and which case of Fig. 3.

    used[i]: arm i's measurement went into the update. rejected[i]: arm i gave a measurement
    that was not finite and was treated as no measurement.
    """

    mean_m: np.ndarray
    covariance: np.ndarray
    case: str
    used: tuple[bool, ...]
    rejected: tuple[bool, ...]


def _covariance(value, name: str) -> np.ndarray:
    try:
        C = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a 3x3 covariance (m²) or a variance") from None
    if C.ndim == 0:
        C = float(C) * np.eye(3)
    if C.shape != (3, 3) or not np.all(np.isfinite(C)):
        raise ValueError(f"{name}: expected a finite 3x3 covariance (m²) or a variance, got "
                         f"{value!r}")
    if not np.allclose(C, C.T, rtol=0.0, atol=1e-15 + 1e-9 * np.max(np.abs(C))):
        raise ValueError(f"{name}: covariance must be symmetric")
    return C


def _positive_definite(C: np.ndarray, name: str) -> np.ndarray:
    try:
        np.linalg.cholesky(C)
    except np.linalg.LinAlgError:
        raise ValueError(f"{name}: covariance must be positive definite") from None
    return C


class KalmanFilter:
    """Linear Kalman filter with filterpy's attribute names and arithmetic (eqs. 6–7).

    x (dim_x, 1) mean, P covariance, F transition, Q process noise (eq. 6), H measurement
    matrix, R measurement noise (eq. 7); `predict()` and `update(z, R, H)` are filterpy 2.0.0's
    `KalmanFilter.predict` and `.update` without the control input, the fading memory (its
    factor 1.0 multiplies exactly) and the saved copies (x_prior, x_post, …). Bit-identical to
    filterpy on the same inputs (test_fusion.py).
    """

    def __init__(self, dim_x: int, dim_z: int):
        if dim_x < 1 or dim_z < 1:
            raise ValueError(f"dim_x, dim_z: expected >= 1, got {dim_x}, {dim_z}")
        self.dim_x, self.dim_z = dim_x, dim_z
        self.x = np.zeros((dim_x, 1))
        self.P = np.eye(dim_x)
        self.Q = np.eye(dim_x)
        self.F = np.eye(dim_x)
        self.H = np.zeros((dim_z, dim_x))
        self.R = np.eye(dim_z)
        self.K = np.zeros((dim_x, dim_z))  # gain, residual and innovation covariance of the
        self.y = np.zeros((dim_z, 1))      # last update, kept for inspection as in filterpy
        self.S = np.zeros((dim_z, dim_z))
        self._I = np.eye(dim_x)

    def predict(self) -> None:
        """Eq. (6): x = F x, P = F P Fᵀ + Q."""
        F = self.F
        self.x = np.dot(F, self.x)
        self.P = np.dot(np.dot(F, self.P), F.T) + self.Q

    def update(self, z: np.ndarray, R: np.ndarray | None = None,
               H: np.ndarray | None = None) -> None:
        """Eq. (7) with the measurement z (m, 1) — m = dim_z unless H (m, dim_x) is given, with
        R (m, m) for this call: K = P Hᵀ (H P Hᵀ + R)⁻¹, x += K (z − H x), and the Joseph form
        P = (I − K H) P (I − K H)ᵀ + K R Kᵀ."""
        R = self.R if R is None else R
        H = self.H if H is None else H
        self.y = z - np.dot(H, self.x)
        PHT = np.dot(self.P, H.T)
        self.S = np.dot(H, PHT) + R
        self.K = K = np.dot(PHT, np.linalg.inv(self.S))
        self.x = self.x + np.dot(K, self.y)
        I_KH = self._I - np.dot(K, H)
        self.P = np.dot(np.dot(I_KH, self.P), I_KH.T) + np.dot(np.dot(K, R), K.T)


class FulcrumFusion:
    """Kalman fusion of N arms' fulcrum points (eqs. 6–7, Fig. 3).

    x0_m: prior fulcrum (3,), m. P0: prior covariance (3x3 or a variance), m².
    Q: random-walk covariance per step (3x3 or a variance), m² (eq. 6; may be 0).
    R: measurement covariance R_i of one arm's point, m² — a 3x3 (or a variance) shared by all
    arms, or a list with one 3x3 (or variance) per arm (eq. 7).
    n_arms: arm count (default: len(R) if R is a list, else 2).
    """

    def __init__(self, x0_m, P0, Q, R, n_arms: int | None = None):
        x0 = np.asarray(x0_m, dtype=float)
        if x0.shape != (3,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"x0_m: expected 3 finite numbers (m), got {x0_m!r}")
        P0 = _positive_definite(_covariance(P0, "P0"), "P0")
        Q = _covariance(Q, "Q")
        if np.any(np.linalg.eigvalsh(Q) < 0.0):
            raise ValueError("Q: covariance must be positive semi-definite")
        if n_arms is not None and (
            isinstance(n_arms, bool) or not isinstance(n_arms, (int, np.integer)) or n_arms < 1
        ):
            raise ValueError(f"n_arms: expected a positive integer, got {n_arms!r}")
        per_arm = isinstance(R, (list, tuple)) or (isinstance(R, np.ndarray) and R.ndim == 3)
        if per_arm:
            R_list = [_positive_definite(_covariance(r, f"R[{i}]"), f"R[{i}]")
                      for i, r in enumerate(R)]
            if not R_list or (n_arms is not None and n_arms != len(R_list)):
                raise ValueError(f"R: {len(R_list)} per-arm covariances but n_arms = {n_arms}")
        else:
            R_list = [_positive_definite(_covariance(R, "R"), "R")] * (n_arms or 2)
        self.n_arms = len(R_list)
        self.R_arms = [r.copy() for r in R_list]
        n = self.n_arms

        self.kf = KalmanFilter(dim_x=3, dim_z=3 * n)
        self.kf.x = x0.reshape(3, 1).copy()
        self.kf.P = P0.copy()
        self.kf.Q = Q.copy()
        self.kf.F = np.eye(3)
        self.kf.H = np.tile(np.eye(3), (n, 1))
        self.kf.R = np.zeros((3 * n, 3 * n))
        for i, r in enumerate(self.R_arms):
            self.kf.R[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = r
        self._H_by_count = {k: np.tile(np.eye(3), (k, 1)) for k in range(1, n + 1)}

    def _R(self, arms: list[int], scales: list[float] | None) -> np.ndarray:
        """blockdiag(R_i · scale_i) of the used arms (eq. 7), from the R_i of now (the estimator
        sets them per step)."""
        k = len(arms)
        R = np.zeros((3 * k, 3 * k))
        for j, i in enumerate(arms):
            R[3 * j : 3 * j + 3, 3 * j : 3 * j + 3] = self.R_arms[i] * (
                1.0 if scales is None else scales[i])
        return R

    @property
    def mean_m(self) -> np.ndarray:
        return self.kf.x[:, 0].copy()

    @property
    def covariance(self) -> np.ndarray:
        return self.kf.P.copy()

    def step(self, measurements, touching, r_scale=None) -> FusionResult:
        """One cycle: predict (eq. 6), then update (eq. 7) with the usable arms (Fig. 3).

        measurements: one entry per arm, a fulcrum point (3,) in `world` (m) or None for
        "no measurement". A non-finite point is treated as None and flagged in `rejected`.
        touching: one bool per arm, the tissue detector's "touching tissue" (Table I, S3).
        r_scale: optional per-arm factor (> 0) on R_i for this step (measurement quality).
        """
        n = self.n_arms
        if len(measurements) != n:
            raise ValueError(f"measurements: expected {n} entries (one per arm), got "
                             f"{len(measurements)}")
        if len(touching) != n:
            raise ValueError(f"touching: expected {n} entries (one per arm), got {len(touching)}")
        if r_scale is None:
            scales = None
        else:
            scales = [float(s) for s in r_scale]
            if len(scales) != n or not all(np.isfinite(s) and s > 0.0 for s in scales):
                raise ValueError(f"r_scale: expected {n} finite factors > 0, got {r_scale!r}")

        used, rejected, points = [], [], []
        for i, (z_i, t_i) in enumerate(zip(measurements, touching)):
            ok = False
            if z_i is not None:
                z_i = np.asarray(z_i, dtype=float)
                if z_i.shape != (3,):
                    raise ValueError(f"measurements[{i}]: expected a 3-vector (m) or None, "
                                     f"got shape {z_i.shape}")
                if not all(map(math.isfinite, z_i.tolist())):
                    rejected.append(True)
                else:
                    rejected.append(False)
                    ok = not bool(t_i)
            else:
                rejected.append(False)
            used.append(ok)
            if ok:
                points.append(z_i)

        self.kf.predict()
        arms = [i for i in range(n) if used[i]]
        k = len(arms)
        if k == 0:
            case = "hold"
        else:
            if k == n:
                case = "fuse"
            elif k == 1:
                case = f"single:{arms[0] + 1}"
            else:
                case = "subset:" + ",".join(str(i + 1) for i in arms)
            z = np.concatenate(points).reshape(3 * k, 1)
            self.kf.update(z, R=self._R(arms, scales), H=self._H_by_count[k])
        return FusionResult(self.mean_m, self.covariance, case, tuple(used), tuple(rejected))
