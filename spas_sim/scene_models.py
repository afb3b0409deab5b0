"""The analytic parts of the simulated scene: the joint speed servo, the port on the abdominal
wall (eq. 2, F_m = K_a·r_m, a massless port solved by backward Euler), the tissue surface with
grasping, and the F/T sensor's signal chain (`ft_wrench_map`, `FTSensorModel`: low-pass, bias,
noise).

Pure numpy, no pybullet and no rclpy: `spas_sim.scene` feeds these models with the link states
PyBullet integrates and applies the forces they return. Frames: `world` (z up). Units SI.
In: shaft origins and axes (m), tip positions and velocities (m, m/s), the gripper command.
Out: the forces on each instrument (N, world) and the port's displacement (m).

The equations (the channel's penalty force, the port's equilibrium and its convex energy, the
settled force K_a·k_c/(K_a + k_c)·(r − δ), the tissue's normal force, friction and grasp) and
why the port has no mass: docs/SIMULATOR.md "The baseline scene".
"""

from __future__ import annotations

import math

import numpy as np

PENETRATION_EPS_M = 0.0
"""Tissue contact starts when the penetration is strictly positive."""


def _finite(value, shape, field: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != tuple(shape):
        raise ValueError(f"{field}: expected shape {tuple(shape)}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{field}: must be finite (no NaN/Inf), got {arr.tolist()}")
    return arr


def first_order_alpha(dt_s: float, time_constant_s: float) -> float:
    """Gain α of the exact discretisation y ← y + α·(x − y) of τ·ẏ = x − y over dt (α = 1 for
    τ = 0: no lag)."""
    if time_constant_s <= 0.0:
        return 1.0
    return 1.0 - math.exp(-dt_s / time_constant_s)


class JointSpeedServo:
    """Speed control as on the PowerCube modules (paper section V.A): the applied joint
    velocity q̇ (rad/s) follows the command through first-order dynamics of time constant τ
    (s), is clamped to ±q̇_max, and is cut so that one step of dt never passes a position limit
    (zero at a limit in the direction of the limit).

    State in plain floats (`qdot`, `command` give and take arrays): the scene steps it every
    1 ms for six joints, where numpy calls and builtin min/max cost more than the arithmetic.
    """

    def __init__(self, dt_s, time_constant_s, qdot_max, q_lower, q_upper):
        self.dt_s = float(dt_s)
        self.alpha = first_order_alpha(self.dt_s, float(time_constant_s))
        self._inv_dt = 1.0 / self.dt_s
        self.qdot_max = np.asarray(qdot_max, dtype=float).copy()
        self.q_lower = np.asarray(q_lower, dtype=float).copy()
        self.q_upper = np.asarray(q_upper, dtype=float).copy()
        n = self.qdot_max.shape[0]
        self._limits = [(v, -v, lo, hi) for v, lo, hi in
                        zip(self.qdot_max.tolist(), self.q_lower.tolist(), self.q_upper.tolist())]
        self._v = [0.0] * n
        self._cmd = [0.0] * n

    @property
    def qdot(self) -> np.ndarray:
        """The velocity applied over the last step (rad/s), a copy."""
        return np.array(self._v)

    @qdot.setter
    def qdot(self, value) -> None:
        self._v = [float(x) for x in value]

    @property
    def command(self) -> np.ndarray:
        """The commanded velocity (rad/s), a copy; assign to change it."""
        return np.array(self._cmd)

    @command.setter
    def command(self, value) -> None:
        self._cmd = [float(x) for x in value]

    def reset(self) -> None:
        self._v = [0.0] * len(self._v)
        self._cmd = [0.0] * len(self._cmd)

    def step(self, q) -> np.ndarray:
        """The velocity (rad/s) to apply over the next step from joint positions q (rad)."""
        return np.array(self.step_floats(q))

    def step_floats(self, q) -> list:
        """`step` in plain floats: q a sequence of floats, returns a new list."""
        alpha, inv_dt = self.alpha, self._inv_dt
        out = []
        for v, cmd, (vmax, vmin, lo, hi), qi in zip(self._v, self._cmd, self._limits, q):
            v += alpha * (cmd - v)
            # v_hi = min(vmax, max((hi − q)/dt, 0)), v_lo = max(−vmax, min((lo − q)/dt, 0)),
            # v = min(max(v, v_lo), v_hi), spelt out with the same ties as min/max (the
            # builtin calls were most of the servo's cost).
            v_hi = (hi - qi) * inv_dt
            if 0.0 > v_hi:
                v_hi = 0.0
            if not v_hi < vmax:
                v_hi = vmax
            v_lo = (lo - qi) * inv_dt
            if 0.0 < v_lo:
                v_lo = 0.0
            if not v_lo > vmin:
                v_lo = vmin
            if v_lo > v:
                v = v_lo
            if v_hi < v:
                v = v_hi
            out.append(v)
        self._v = out
        return out


class PortModel:
    """The port on the abdominal wall, eq. (2), with one clearance channel per instrument
    (model and integration: module docstring).

    K_a: abdominal stiffness (N/m); c_a: abdominal damping (N·s/m); clearance_m: radial
    clearance δ_i per channel (m); k_c: channel wall stiffness (N/m); dt_s: step (s).
    """

    NEWTON_TOL_M = 1e-13
    NEWTON_FULL_STEP_M = 1e-9
    NEWTON_MAX_ITER = 30

    def __init__(self, K_a, c_a, clearance_m, k_c, dt_s):
        self.K_a = float(K_a)
        self.c_a = float(c_a)
        self.clearance_m = np.asarray(clearance_m, dtype=float).copy()
        self.k_c = float(k_c)
        self.dt_s = float(dt_s)
        self._damp = self.c_a / self.dt_s
        self._free_gain = self._damp / (self.K_a + self._damp)  # u = gain·u_n without contact
        self._one_channel_den = self.K_a + self._damp + self.k_c
        self._clearance = self.clearance_m.tolist()
        n = self.clearance_m.shape[0]
        # State and results in plain floats (the scene steps the port every 1 ms); the arrays
        # below are built from them when read.
        self._u = [0.0, 0.0, 0.0]
        self._u_prev = [0.0, 0.0, 0.0]
        self._force = [_ZERO3] * n
        self._point = [_ZERO3] * n
        self._inside = [False] * n

    @property
    def u(self) -> np.ndarray:
        """Port deflection p − F from the true fulcrum (m, world); assign to set it."""
        return np.array(self._u)

    @u.setter
    def u(self, value) -> None:
        self._u = [float(x) for x in value]

    @property
    def force_on_instrument(self) -> np.ndarray:
        """−f_i: the abdominal force on each instrument (n, 3) N, world, after the last step."""
        return np.array(self._force)

    @property
    def contact_point(self) -> np.ndarray:
        """q_i: the shaft point nearest the port centre (n, 3) m, world, where −f_i acts."""
        return np.array(self._point)

    @property
    def in_port(self) -> np.ndarray:
        """Whether the port centre projects inside the shaft segment of instrument i (n,)."""
        return np.array(self._inside, dtype=bool)

    def reset(self) -> None:
        self._u = [0.0, 0.0, 0.0]
        self._u_prev = [0.0, 0.0, 0.0]
        self._force = [_ZERO3] * len(self._force)

    def _contacts(self, u, F, s, a, length):
        """Per instrument at port centre p = F + u: (inside, q_i, d_i, ρ_i, ρ_i − δ_i or 0).
        Plain floats: a handful of 3-vectors is far cheaper than numpy calls."""
        return [_contact(F[0] + u[0], F[1] + u[1], F[2] + u[2], s[i], a[i], length[i],
                         self._clearance[i]) for i in range(len(s))]

    def _energy(self, u, u_n, contacts) -> float:
        e = 0.5 * self.K_a * (u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
        e += 0.5 * self._damp * ((u[0] - u_n[0]) ** 2 + (u[1] - u_n[1]) ** 2
                                 + (u[2] - u_n[2]) ** 2)
        for c in contacts:
            if c[4] > 0.0:
                e += 0.5 * self.k_c * c[4] * c[4]
        return e

    def step(self, F_m, shaft_origin_m, shaft_axis, shaft_length_m) -> np.ndarray:
        """One backward-Euler step to the true fulcrum F_m (m, world, at the end of the step),
        shafts given by origin (n, 3) m, unit axis (n, 3) and length (n,) m. Returns the
        abdominal force on each instrument (n, 3) N, world (also in `force_on_instrument`,
        applied at `contact_point`)."""
        self.step_floats([float(x) for x in F_m],
                         [tuple(float(x) for x in row) for row in shaft_origin_m],
                         [tuple(float(x) for x in row) for row in shaft_axis],
                         [float(x) for x in shaft_length_m])
        return self.force_on_instrument

    def step_floats(self, F, s, a, length) -> tuple[list, list]:
        """`step` in plain floats: F (3 floats), per channel origin and axis (3 floats each)
        and length. Returns (forces, points): per channel the abdominal force on the
        instrument and its point of action, 3-tuples (N, m, world); do not modify them."""
        if len(s) == 1:
            return self._step_one_channel(F, s[0], a[0], length[0])
        u_n = self._u
        K, damp, k_c = self.K_a, self._damp, self.k_c
        # Without channel contact the step is linear: u = c_a/dt·u_n / (K_a + c_a/dt). If no
        # channel is closed there, it is the minimum of the convex energy: done.
        g = self._free_gain
        u = [g * u_n[0], g * u_n[1], g * u_n[2]]
        contacts = self._contacts(u, F, s, a, length)
        if any(c[4] > 0.0 for c in contacts):
            # Newton from the last state extrapolated (the port moves smoothly with the shafts)
            u = [2.0 * u_n[i] - self._u_prev[i] for i in range(3)]
            contacts = self._contacts(u, F, s, a, length)
            for _ in range(self.NEWTON_MAX_ITER):
                gx = K * u[0] + damp * (u[0] - u_n[0])
                gy = K * u[1] + damp * (u[1] - u_n[1])
                gz = K * u[2] + damp * (u[2] - u_n[2])
                H = [[K + damp, 0.0, 0.0], [0.0, K + damp, 0.0], [0.0, 0.0, K + damp]]
                for i, (_inside, _q, d, rho, pen) in enumerate(contacts):
                    if pen <= 0.0:
                        continue
                    n = (d[0] / rho, d[1] / rho, d[2] / rho)
                    gx -= k_c * pen * n[0]
                    gy -= k_c * pen * n[1]
                    gz -= k_c * pen * n[2]
                    ratio = self._clearance[i] / rho
                    ai = a[i]
                    for r in range(3):
                        for col in range(3):
                            P = (1.0 if r == col else 0.0) - ai[r] * ai[col]
                            H[r][col] += k_c * ((1.0 - ratio) * P + ratio * n[r] * n[col])
                step = _solve3(H, (gx, gy, gz))
                size = math.sqrt(step[0] ** 2 + step[1] ** 2 + step[2] ** 2)
                if size < self.NEWTON_FULL_STEP_M:
                    # Quadratic convergence region: the full step, no line search (an energy
                    # decrease of ½·k_c·|step|² would drown in rounding).
                    u = [u[0] - step[0], u[1] - step[1], u[2] - step[2]]
                    contacts = self._contacts(u, F, s, a, length)
                    if size < self.NEWTON_TOL_M:
                        break
                    continue
                e0 = self._energy(u, u_n, contacts)
                lam = 1.0
                for _ls in range(30):
                    u_try = [u[0] - lam * step[0], u[1] - lam * step[1], u[2] - lam * step[2]]
                    c_try = self._contacts(u_try, F, s, a, length)
                    if self._energy(u_try, u_n, c_try) <= e0:
                        break
                    lam *= 0.5
                else:
                    break  # no descent left: at the minimum to rounding
                u, contacts = u_try, c_try
        self._u_prev = u_n
        self._u = u
        for i, (inside, q, d, rho, pen) in enumerate(contacts):
            self._inside[i] = inside
            self._point[i] = q
            if pen > 0.0:
                scale = -k_c * pen / rho  # −f_i: from the shaft towards the port centre
                self._force[i] = (scale * d[0], scale * d[1], scale * d[2])
            else:
                self._force[i] = _ZERO3
        return self._force, self._point

    def _step_one_channel(self, F, s, a, length) -> tuple[list, list]:
        """`step_floats` of a one-channel model (the scene's default). Without contact the
        step is u = c_a/dt·u_n / (K_a + c_a/dt) as in the generic step; with the channel
        closed there the minimum is in closed form: only the component along d (port centre →
        shaft) matters, u = u* + λ·d/ρ with λ = k_c·(ρ − δ)/(K_a + c_a/dt + k_c)."""
        k_c, clearance = self.k_c, self._clearance[0]
        u_n = self._u
        g = self._free_gain
        ux, uy, uz = g * u_n[0], g * u_n[1], g * u_n[2]
        inside, q, d, rho, pen = _contact(F[0] + ux, F[1] + uy, F[2] + uz, s, a, length,
                                          clearance)
        if pen > 0.0:
            lam = k_c * pen / self._one_channel_den / rho
            ux, uy, uz = ux + lam * d[0], uy + lam * d[1], uz + lam * d[2]
            inside, q, d, rho, pen = _contact(F[0] + ux, F[1] + uy, F[2] + uz, s, a, length,
                                              clearance)
        self._u_prev = u_n
        self._u = [ux, uy, uz]
        self._inside[0] = inside
        self._point[0] = q
        if pen > 0.0:
            scale = -k_c * pen / rho  # −f_i: from the shaft towards the port centre
            self._force[0] = (scale * d[0], scale * d[1], scale * d[2])
        else:
            self._force[0] = _ZERO3
        return self._force, self._point

    @property
    def port_centre_offset_m(self) -> np.ndarray:
        """p − F (m, world)."""
        return self.u


_ZERO3 = (0.0, 0.0, 0.0)


def _contact(px, py, pz, s, a, length, clearance):
    """One shaft (origin s, unit axis a, length) against the port centre p = (px, py, pz):
    (inside, q, d, ρ, ρ − δ or 0) with q the shaft point nearest p, d = q − p, ρ = |d|."""
    sx, sy, sz = s
    ax, ay, az = a
    t = (px - sx) * ax + (py - sy) * ay + (pz - sz) * az
    qx, qy, qz = sx + t * ax, sy + t * ay, sz + t * az
    dx, dy, dz = qx - px, qy - py, qz - pz
    rho = math.sqrt(dx * dx + dy * dy + dz * dz)
    inside = 0.0 <= t <= length
    pen = rho - clearance if inside else 0.0
    return inside, (qx, qy, qz), (dx, dy, dz), rho, pen


def _solve3(H, b):
    """x = H⁻¹·b for a 3x3 symmetric positive definite H (Cramer's rule; plain floats)."""
    (a, b_, c), (d, e, f), (g, h, i) = H
    A = e * i - f * h
    B = -(d * i - f * g)
    C = d * h - e * g
    det = a * A + b_ * B + c * C
    inv = (
        (A, -(b_ * i - c * h), b_ * f - c * e),
        (B, a * i - c * g, -(a * f - c * d)),
        (C, -(a * h - b_ * g), a * e - b_ * d),
    )
    return [(inv[r][0] * b[0] + inv[r][1] * b[1] + inv[r][2] * b[2]) / det for r in range(3)]


class TissueContact:
    """One instrument tip against the tissue surface z = surface_z_m (normal +z, world); model
    in the module docstring. stiffness k_t (N/m), damping c_t (N·s/m), friction μ (-),
    grasp_stiffness k_g (N/m), slip_velocity v_ε (m/s) of the regularised Coulomb law."""

    def __init__(self, surface_z_m, stiffness, damping, friction, grasp_stiffness,
                 slip_velocity_m_s=1e-3):
        self.surface_z_m = float(surface_z_m)
        self.k_t = float(stiffness)
        self.c_t = float(damping)
        self.mu = float(friction)
        self.k_g = float(grasp_stiffness)
        self.v_eps = float(slip_velocity_m_s)
        self.grasped = False
        self.was_closed = False
        self.penetrating = False
        # Grasp point and force in plain floats (the scene updates the contact every 1 ms).
        self._grasp = _ZERO3
        self._force = _ZERO3

    @property
    def grasp_point_m(self) -> np.ndarray:
        """The grasp point g (m, world) of the current or last grasp."""
        return np.array(self._grasp)

    @property
    def force(self) -> np.ndarray:
        """Force of the tissue ON the tip after the last update (N, world)."""
        return np.array(self._force)

    @property
    def contact(self) -> bool:
        """True contact: penetrating the surface or holding a grasp."""
        return self.penetrating or self.grasped

    def uses_velocity(self, tip_m) -> bool:
        """Whether `update` at tip position `tip_m` reads the velocity: in a grasp or below the
        surface (so a caller can skip computing it otherwise)."""
        return self.grasped or self.surface_z_m - tip_m[2] > PENETRATION_EPS_M

    def _surface_force(self, depth, v) -> tuple:
        if depth <= PENETRATION_EPS_M:
            return _ZERO3
        N = max(0.0, self.k_t * depth - self.c_t * v[2])
        fx = fy = 0.0
        if N > 0.0 and self.mu > 0.0:
            vx, vy = v[0], v[1]
            scale = -self.mu * N / math.sqrt(vx * vx + vy * vy + self.v_eps * self.v_eps)
            fx = scale * vx
            fy = scale * vy
        return fx, fy, N

    def update(self, tip_m, tip_velocity_m_s, gripper_closed: bool) -> np.ndarray:
        """Force ON the tip (N, world) for tip position (m) and velocity (m/s), world."""
        return np.array(self.update_floats([float(x) for x in tip_m],
                                           [float(x) for x in tip_velocity_m_s],
                                           gripper_closed))

    def update_floats(self, x, v, gripper_closed: bool) -> tuple:
        """`update` in plain floats: x, v sequences of 3 floats (v may be None when
        `uses_velocity(x)` is false); returns a 3-tuple."""
        depth = self.surface_z_m - x[2]
        self.penetrating = depth > PENETRATION_EPS_M
        closing = gripper_closed and not self.was_closed
        self.was_closed = gripper_closed
        if self.grasped and not gripper_closed:
            self.grasped = False
        if self.grasped:
            g, k_g, c_t = self._grasp, self.k_g, self.c_t
            f = (k_g * (g[0] - x[0]) - c_t * v[0], k_g * (g[1] - x[1]) - c_t * v[1],
                 k_g * (g[2] - x[2]) - c_t * v[2])
        else:
            f = self._surface_force(depth, v)
            if closing and self.penetrating:
                self.grasped = True
                k_g = self.k_g
                self._grasp = (x[0] + f[0] / k_g, x[1] + f[1] / k_g, x[2] + f[2] / k_g)
        self._force = f
        return f


def ft_wrench_map(R_sensor_com, p_sensor_com_m) -> np.ndarray:
    """6x6 matrix A with w_sensor = A·r, from PyBullet's joint reaction r on the sensing joint
    to the sensor convention (docs/CONVENTIONS.md).

    PyBullet (joint force/torque sensor, default jointFeedbackMode) reports r = [F; M]: the
    wrench the parent (`armN_ft_sensor`) exerts on the child (`armN_instrument`), expressed in
    the child's inertial (COM) frame C, moment about the child's COM (verified in
    test/test_scene_sensor.py). The convention wants the reaction (instrument ON sensor,
    [−F; −M] about the same point), expressed in the sensor frame S and moved to S's origin:

        F_S = −R_SC·F,   M_S = −R_SC·M + p_SC × F_S

    R_sensor_com: rotation of C in S; p_sensor_com_m: C's origin in S (m). Both constant (the
    joint is fixed), so the conversion is one 6x6 product per step.
    """
    R = _finite(R_sensor_com, (3, 3), "R_sensor_com")
    p = _finite(p_sensor_com_m, (3,), "p_sensor_com_m")
    px = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
    A = np.zeros((6, 6))
    A[:3, :3] = -R
    A[3:, :3] = -px @ R
    A[3:, 3:] = -R
    return A


class FTSensorModel:
    """The F/T sensor's signal chain: the physical wrench w (sensor convention) goes through the
    sensor's internal first-order low-pass (time constant τ, s), then the bias b (6-vector,
    N and N·m) and white Gaussian noise of standard deviation σ (6-vector; per output sample)
    are added:

        y_k = y_{k−1} + α·(w_k − y_{k−1}),   α = 1 − exp(−dt/τ)
        sample_k = y_k + b + σ·n_k,           n_k ~ N(0, I) from a seeded numpy Generator

    The noise of physics step k is fixed by the generator alone (drawn in blocks of
    `NOISE_BLOCK` steps, in order), so a sample does not depend on when or how often the sensor
    was read before. The filter starts at the first wrench (no power-on transient).
    """

    NOISE_BLOCK = 1024

    def __init__(self, dt_s, time_constant_s, bias, noise_std, rng: np.random.Generator):
        self.alpha = first_order_alpha(float(dt_s), float(time_constant_s))
        self.bias = _finite(bias, (6,), "bias").copy()
        self.noise_std = _finite(noise_std, (6,), "noise_std").copy()
        if np.any(self.noise_std < 0.0):
            raise ValueError(f"noise_std: must be >= 0, got {self.noise_std.tolist()}")
        self.rng = rng
        self._y = [0.0] * 6  # filter state in plain floats: updated every 1 ms, read per cycle
        self.started = False
        self._block_start = 0
        self._block = None
        self._has_noise = bool(np.any(self.noise_std > 0.0))

    @property
    def filtered(self) -> np.ndarray:
        """The low-pass output y_k (6-vector), a copy."""
        return np.array(self._y)

    def update(self, wrench) -> None:
        """Feed the physical wrench of one physics step (6 numbers, sensor convention)."""
        if not self.started:
            self._y = [float(x) for x in wrench]
            self.started = True
        else:
            alpha = self.alpha
            self._y = [y + alpha * (w - y) for w, y in zip(wrench, self._y)]

    def _noise(self, step: int) -> np.ndarray:
        if self._block is None:
            self._block = self.rng.standard_normal((self.NOISE_BLOCK, 6))
        while step >= self._block_start + self.NOISE_BLOCK:
            self._block = self.rng.standard_normal((self.NOISE_BLOCK, 6))
            self._block_start += self.NOISE_BLOCK
        return self._block[step - self._block_start]

    def sample(self, step: int) -> np.ndarray:
        """The sensor output at physics step `step` (≥ every earlier step asked for)."""
        out = np.array(self._y) + self.bias
        if self._has_noise:
            out = out + self.noise_std * self._noise(step)
        return out
