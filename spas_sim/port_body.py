"""A multiport body on a nonlinear, viscoelastic abdominal wall (docs/SIMULATOR.md eqs. (S5)-(S8)).

Pure numpy. The massless body's state is x = (u, θ): the displacement u of its centre from
the true fulcrum F and a small rotation θ (rad). Channel i is centred at
    c_i = F + o_i + u + θ × o_i                                        (S5)
(o_i its offset from the port axis, world, at rest) with radial clearance δ_i. The wall holds
the centre (eq. (2) made nonlinear and viscoelastic) and the rotation (K_r, N·m/rad):
    F_wall = (1 − β)·K_a·r_0·(exp(|u|/r_0) − 1)·û + β·K_a·(u − v),  τ·v̇ = u − v      (S6)
(r_0 = 0: linear, K_a·u; β the relaxing fraction of K_a, τ its time constant), plus damping
c_a·u̇ and (K_r·c_a/K_a)·θ̇. A channel either sits rigidly in the body or in foam of stiffness
k_f, in series with the wall penalty k_c: the shaft meets k = k_c·k_f/(k_c + k_f) and the
channel gives way by f/k_f                                                          (S7)
Friction loads of the shafts act on the body at their channels (S8). Each step minimises the
convex energy of a backward-Euler step (the Maxwell branch exactly: a spring β·K_a·e^(−dt/τ)
anchored at the v of the last step) by Newton's method with a line search, as `PortModel`
(spas_sim.scene_models) does for a translating port; with no offsets, r_0 = β = 0, no foam and
no friction one channel is that model.
"""

from __future__ import annotations

import math

import numpy as np


def wall_force(r_m, K_a, stiffening_length_m):
    """Elastic wall force magnitude (N) at displacement r (m), (S6) without relaxation:
    K_a·r_0·(exp(r/r_0) − 1), K_a·r for r_0 = 0."""
    r = np.asarray(r_m, dtype=float)
    if stiffening_length_m <= 0.0:
        return K_a * r
    return K_a * stiffening_length_m * np.expm1(r / stiffening_length_m)


_I3 = np.eye(3)


def _skew(o):
    return np.array([[0.0, -o[2], o[1]], [o[2], 0.0, -o[0]], [-o[1], o[0], 0.0]])


class PortBody:
    """The port body of (S5)-(S8) (module docstring). offsets_m (n, 3) world at rest;
    clearance_m (n,); K_a (N/m), c_a (N·s/m), K_r (N·m/rad), k_c and k_f (N/m; k_f = 0:
    rigid channels), stiffening_length_m (m, 0: linear), relaxation_fraction β in [0, 1),
    relaxation_time_s τ (s), dt_s (s)."""

    TOL = 1e-13
    MAX_ITER = 40

    def __init__(self, offsets_m, clearance_m, K_a, c_a, K_r, k_c, k_f, stiffening_length_m,
                 relaxation_fraction, relaxation_time_s, dt_s):
        self.offsets = np.asarray(offsets_m, dtype=float).reshape(-1, 3).copy()
        n = len(self.offsets)
        self.clearance = np.broadcast_to(np.asarray(clearance_m, dtype=float), (n,)).copy()
        self.K_a, self.c_a, self.K_r = float(K_a), float(c_a), float(K_r)
        self.k_c, self.k_f = float(k_c), float(k_f)
        self.k = self.k_c if self.k_f <= 0.0 else self.k_c * self.k_f / (self.k_c + self.k_f)
        self.r0 = float(stiffening_length_m)
        self.beta = float(relaxation_fraction)
        self.tau = float(relaxation_time_s)
        self.dt = float(dt_s)
        self.decay = math.exp(-self.dt / self.tau) if self.beta > 0.0 else 0.0
        self.k_m = self.beta * self.K_a * self.decay  # the Maxwell branch over one step
        self.J = np.array([np.hstack([_I3, -_skew(o)]) for o in self.offsets])  # ∂c_i/∂x
        self.x = np.zeros(6)
        self.v = np.zeros(3)  # the Maxwell damper's position
        self.force = np.zeros((n, 3))  # ON each instrument, N, world
        self.point = np.zeros((n, 3))  # where it acts (shaft point nearest c_i), m
        self.pivot = np.zeros((n, 3))  # channel centre where the shaft meets it (truth), m
        self.inside = np.zeros(n, dtype=bool)
        self.wall = np.zeros(3)  # force of the wall ON the body, N

    @property
    def u(self) -> np.ndarray:
        return self.x[:3].copy()

    @property
    def theta(self) -> np.ndarray:
        return self.x[3:].copy()

    def centres(self, F_m, x=None) -> np.ndarray:
        """c_i (n, 3) of (S5) for state x (default the current one)."""
        x = self.x if x is None else x
        return np.asarray(F_m, dtype=float) + self.offsets + self.J @ x

    # -- energy of one step ------------------------------------------------------------
    def _elastic(self, u):
        """(energy, gradient, Hessian) of the relaxed elastic part (1 − β)·φ(|u|)."""
        K = (1.0 - self.beta) * self.K_a
        if self.r0 <= 0.0:
            return 0.5 * K * u @ u, K * u, K * _I3
        r = math.sqrt(u @ u)
        r0 = self.r0
        if r < 1e-12:
            return 0.5 * K * r * r, K * u, K * _I3
        e = math.expm1(r / r0)
        n = u / r
        f = K * r0 * e  # φ'(r)
        nn = n[:, None] * n[None, :]
        H = K * (e + 1.0) * nn + f / r * (_I3 - nn)
        return K * r0 * r0 * (e - r / r0), f * n, H

    def _contacts(self, x, F, s, a, length):
        c = self.centres(F, x)
        out = []
        for i in range(len(c)):
            t = (c[i] - s[i]) @ a[i]
            q = s[i] + t * a[i]
            d = q - c[i]
            rho = math.sqrt(d @ d)
            inside = 0.0 <= t <= length[i]
            pen = rho - self.clearance[i] if inside else 0.0
            out.append((inside, q, d, rho, max(pen, 0.0)))
        return out

    def _energy(self, x, x_n, contacts, g_ext):
        u, th = x[:3], x[3:]
        e = self._elastic(u)[0] + 0.5 * self.k_m * (u - self.v) @ (u - self.v)
        e += 0.5 * self.c_a / self.dt * (u - x_n[:3]) @ (u - x_n[:3])
        e += 0.5 * self.K_r * th @ th
        e += 0.5 * self.K_r * self.c_a / self.K_a / self.dt * (th - x_n[3:]) @ (th - x_n[3:])
        e += sum(0.5 * self.k * c[4] ** 2 for c in contacts)
        return e - g_ext @ x

    def step(self, F_m, shaft_origin_m, shaft_axis, shaft_length_m, load_force=None,
             load_torque=None) -> np.ndarray:
        """One step to the true fulcrum F_m (m, world): shafts by origin (n, 3) m, unit axis
        (n, 3), length (n,) m; load_force / load_torque (n, 3): friction loads ON the body at
        each channel (N, N·m, world). Returns the force ON each instrument (n, 3) N, world."""
        F = np.asarray(F_m, dtype=float)
        s = np.asarray(shaft_origin_m, dtype=float).reshape(-1, 3)
        a = np.asarray(shaft_axis, dtype=float).reshape(-1, 3)
        n = len(self.offsets)
        g_ext = np.zeros(6)
        if load_force is not None:
            for Ji, f in zip(self.J, np.asarray(load_force, dtype=float).reshape(n, 3)):
                g_ext += Ji.T @ f
        if load_torque is not None:
            g_ext[3:] += np.asarray(load_torque, dtype=float).reshape(n, 3).sum(axis=0)
        x_n = self.x.copy()
        damp_u = self.c_a / self.dt
        damp_t = self.K_r * self.c_a / self.K_a / self.dt
        x = x_n.copy()
        contacts = self._contacts(x, F, s, a, shaft_length_m)
        for _ in range(self.MAX_ITER):
            u, th = x[:3], x[3:]
            _e, grad_e, H_e = self._elastic(u)
            g = np.zeros(6)
            H = np.zeros((6, 6))
            g[:3] = grad_e + self.k_m * (u - self.v) + damp_u * (u - x_n[:3])
            H[:3, :3] = H_e + (self.k_m + damp_u) * _I3
            g[3:] = self.K_r * th + damp_t * (th - x_n[3:])
            H[3:, 3:] = (self.K_r + damp_t) * _I3
            g -= g_ext
            for i, (_inside, _q, d, rho, pen) in enumerate(contacts):
                if pen <= 0.0:
                    continue
                nd = d / rho
                P = _I3 - a[i][:, None] * a[i][None, :]
                ratio = self.clearance[i] / rho
                g -= self.k * pen * (self.J[i].T @ nd)
                K_i = (1.0 - ratio) * P + ratio * nd[:, None] * nd[None, :]
                H += self.k * self.J[i].T @ K_i @ self.J[i]
            step = np.linalg.solve(H, g)
            size = math.sqrt(step @ step)
            if size < 1e-9:
                x = x - step
                contacts = self._contacts(x, F, s, a, shaft_length_m)
                if size < self.TOL:
                    break
                continue
            e0 = self._energy(x, x_n, contacts, g_ext)
            lam = 1.0
            for _ls in range(30):
                x_try = x - lam * step
                c_try = self._contacts(x_try, F, s, a, shaft_length_m)
                if self._energy(x_try, x_n, c_try, g_ext) <= e0:
                    break
                lam *= 0.5
            else:
                break
            x, contacts = x_try, c_try
        self.x = x
        u = x[:3]
        self.wall = -(self._elastic(u)[1] + self.k_m * (u - self.v))
        if self.beta > 0.0:  # the Maxwell damper over the step, exactly for u held
            self.v = u + (self.v - u) * self.decay
        c = self.centres(F, x)
        for i, (inside, q, d, rho, pen) in enumerate(contacts):
            self.inside[i] = inside
            self.point[i] = q
            f = -self.k * pen / rho * d if pen > 0.0 else np.zeros(3)
            self.force[i] = f
            # foam gives way by |f|/k_f towards the shaft: the channel's true centre
            self.pivot[i] = c[i] - f / self.k_f if self.k_f > 0.0 else c[i]
        return self.force.copy()
