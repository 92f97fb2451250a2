"""Actuator models (paper eqs. 21-22; DESIGN.md section 4).

Small components in the PyFlyt style (``reset`` / ``state`` / ``update``) that
also expose their continuous-time derivative, because the simulator integrates
actuator states together with the rigid-body states.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def pdot_into(q, p, qc, omega, zeta, lower, upper, rate_limit, out):
    """Eqs. 21-22 for every morph variable into out (n,), rad/s^2: the command is
    clipped to the hard stops, and an acceleration that would push a rate beyond its
    rate limit is zeroed. One kernel for the exact and the compiled paths."""
    for i in range(q.shape[0]):
        c = min(max(qc[i], lower[i]), upper[i])
        a = -2.0 * zeta[i] * omega[i] * p[i] - omega[i] * omega[i] * (q[i] - c)
        if abs(p[i]) >= rate_limit[i] and a * p[i] > 0.0:
            a = 0.0
        out[i] = a


class MorphActuators:
    """Second-order model per morph variable: ``pdot = -2 xi w p - w^2 (q - q_c)``, ``qdot = p``.

    Commands are clipped to each variable's position limits (documented, not
    an error: a controller may ask for more than the hinge allows). Position
    limits are hard stops: :meth:`enforce_limits` puts q back on the limit and
    zeroes an outward rate (the simulator calls it after every accepted step).
    An optional rate limit caps |p|: the acceleration that would push |p| past
    it is removed.

    Args:
        omega: (n,) natural frequencies, rad/s. zeta: (n,) damping ratios.
        lower, upper: (n,) position limits, rad. rate_limit: (n,) rad/s (inf = none).
    """

    def __init__(self, omega, zeta, lower, upper, rate_limit=None):
        self.omega = np.asarray(omega, dtype=float)
        self.zeta = np.asarray(zeta, dtype=float)
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        n = self.omega.shape[0]
        self.rate_limit = (
            np.full(n, np.inf) if rate_limit is None else np.asarray(rate_limit, dtype=float)
        )
        self.q = np.zeros(n)
        self.p = np.zeros(n)

    @classmethod
    def for_aircraft(cls, aircraft, omega_override=None) -> MorphActuators:
        mv = aircraft.morph_vars
        omega = [v.omega for v in mv] if omega_override is None else omega_override
        rl = [np.inf if v.rate_limit is None else v.rate_limit for v in mv]
        return cls(omega, [v.zeta for v in mv], aircraft.q_lower, aircraft.q_upper, rl)

    @property
    def n(self) -> int:
        return self.omega.shape[0]

    def clip(self, q_c: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(q_c, self.lower), self.upper)

    def derivative(self, q: np.ndarray, p: np.ndarray, q_c: np.ndarray) -> np.ndarray:
        """pdot (n,), rad/s^2, for positions q, rates p and (unclipped) commands q_c."""
        out = np.empty(self.omega.shape[0])
        pdot_into(q, p, q_c, self.omega, self.zeta, self.lower, self.upper, self.rate_limit, out)
        return out

    def enforce_limits(self, q: np.ndarray, p: np.ndarray) -> bool:
        """Clamp q to its limits in place, zero outward rates; True if anything changed."""
        lo = q < self.lower
        hi = q > self.upper
        if not (lo.any() or hi.any()):
            return False
        q[lo] = self.lower[lo]
        q[hi] = self.upper[hi]
        p[lo & (p < 0.0)] = 0.0
        p[hi & (p > 0.0)] = 0.0
        return True

    # PyFlyt-style component interface, for stepping an actuator on its own
    def reset(self, q0) -> None:
        self.q = np.array(q0, dtype=float)
        self.p = np.zeros(self.n)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q.copy(), self.p.copy()

    def update(self, q_c, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance by dt with a constant command (exact RK4 substeps of 1 ms)."""
        n_sub = max(1, int(np.ceil(dt / 1e-3)))
        h = dt / n_sub
        q_c = np.asarray(q_c, dtype=float)
        for _ in range(n_sub):
            q, p = self.q, self.p
            k1q, k1p = p, self.derivative(q, p, q_c)
            k2q, k2p = (
                p + 0.5 * h * k1p,
                self.derivative(q + 0.5 * h * k1q, p + 0.5 * h * k1p, q_c),
            )
            k3q, k3p = (
                p + 0.5 * h * k2p,
                self.derivative(q + 0.5 * h * k2q, p + 0.5 * h * k2p, q_c),
            )
            k4q, k4p = p + h * k3p, self.derivative(q + h * k3q, p + h * k3p, q_c)
            self.q = q + h / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
            self.p = p + h / 6.0 * (k1p + 2 * k2p + 2 * k3p + k4p)
            self.enforce_limits(self.q, self.p)
        return self.state()


class ThrustLag:
    """First-order thrust lag: ``Tdot = (throttle * T_max - T) / tau``; throttle in [0, 1]."""

    def __init__(self, thrust_max: float, tau: float):
        self.thrust_max = float(thrust_max)
        self.tau = float(tau)
        self.T = 0.0

    def derivative(self, T: float, throttle: float) -> float:
        u = min(max(throttle, 0.0), 1.0)
        return (u * self.thrust_max - T) / self.tau

    def reset(self, T0: float = 0.0) -> None:
        self.T = float(T0)

    def state(self) -> float:
        return self.T

    def update(self, throttle: float, dt: float) -> float:
        target = min(max(throttle, 0.0), 1.0) * self.thrust_max
        self.T = target + (self.T - target) * np.exp(-dt / self.tau)
        return self.T
