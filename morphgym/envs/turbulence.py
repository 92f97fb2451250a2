"""Dryden turbulence (MIL-F-8785C, low-altitude forms), sampled exactly at the control rate.

Spectra (MIL-F-8785C section 3.7, Dryden form), with ``V`` the airspeed and ``L``
the scale lengths::

    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u / V) s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) (L_v / V) s) / (1 + (L_v / V) s)^2
    H_w(s) = sigma_w sqrt(L_w / (pi V)) (1 + sqrt(3) (L_w / V) s) / (1 + (L_w / V) s)^2

Low altitude (h in ft, clamped to [10, 1000] ft, i.e. 3 m to 305 m; above
1000 ft the 1000 ft values are used, where MIL-HDBK-1797 would blend towards
its medium/high-altitude model)::

    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2
    sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4

with ``W20`` the wind speed at 20 ft: 15 kt (light), 30 kt (moderate), 45 kt
(severe). The gust components are taken in the heading frame (u along the
aircraft's horizontal heading, v to its right, w down), the low-altitude
convention; rotary gusts are not modelled.

Each filter is sampled *exactly* at the control step ``dt`` (zero-order-hold
state transition ``expm(A dt)`` and the matching process-noise covariance by
Van Loan's method), so that the sampled sequence has the Dryden autocorrelation
at the sample times whatever ``dt`` is: ``R_u(tau) = sigma_u^2 exp(-V tau / L_u)``
and ``R_w(tau) = sigma_w^2 (1 - V tau / (2 L_w)) exp(-V tau / L_w)``
(tests/env/test_turbulence.py checks both). The filter starts from its
stationary distribution. ``V`` and ``h`` are frozen for an episode (the
reference airspeed and the initial altitude): Taylor's frozen-field hypothesis
at a nominal speed.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov

FT = 0.3048  # m
KT = 0.514444  # m/s
W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
LEVELS = ("none", *W20_KT)


def low_altitude_params(altitude_m: float, w20: float) -> tuple[np.ndarray, np.ndarray]:
    """(sigma_u, sigma_v, sigma_w) in m/s and (L_u, L_v, L_w) in m, MIL-F-8785C low altitude.

    ``w20`` is the wind speed at 20 ft, m/s; ``altitude_m`` is clamped to [10, 1000] ft.
    """
    h = min(max(altitude_m / FT, 10.0), 1000.0)
    f = 0.177 + 0.000823 * h
    L_w = h * FT
    L_uv = h / f**1.2 * FT
    s_w = 0.1 * w20
    s_uv = s_w / f**0.4
    return np.array([s_uv, s_uv, s_w]), np.array([L_uv, L_uv, L_w])


def w20_of(turbulence) -> float:
    """W20 (m/s) for a level name or a number (m/s); ValueError otherwise."""
    if isinstance(turbulence, str):
        if turbulence == "none":
            return 0.0
        if turbulence in W20_KT:
            return W20_KT[turbulence] * KT
        raise ValueError(
            f"turbulence={turbulence!r}; allowed: {', '.join(LEVELS)}, or W20 in m/s (>= 0)"
        )
    if (
        isinstance(turbulence, int | float)
        and not isinstance(turbulence, bool)
        and math.isfinite(turbulence)
        and 0.0 <= turbulence <= 50.0
    ):
        return float(turbulence)
    raise ValueError(
        f"turbulence={turbulence!r}; allowed: {', '.join(LEVELS)}, or W20 in m/s in [0, 50]"
    )


def _van_loan(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of x' = A x + B n (n unit white noise): (Ad, Qd)."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = B @ B.T
    M[n:, n:] = A.T
    E = expm(M * dt)
    Ad = E[n:, n:].T
    Qd = Ad @ E[:n, n:]
    return Ad, 0.5 * (Qd + Qd.T)


class DrydenTurbulence:
    """Dryden gusts (u, v, w) in m/s, one sample per control step of ``dt`` seconds.

    Args:
        sigma: (3,) rms intensities, m/s. scale: (3,) scale lengths L, m.
        airspeed: nominal airspeed V, m/s. dt: sample interval, s.
        rng: numpy Generator (the only source of randomness).
    """

    def __init__(self, sigma, scale, airspeed: float, dt: float, rng: np.random.Generator):
        self.sigma = np.asarray(sigma, float)
        self.scale = np.asarray(scale, float)
        self.airspeed = float(airspeed)
        self.dt = float(dt)
        self.rng = rng
        blocks = []
        for k in range(3):
            T = self.scale[k] / self.airspeed
            if k == 0:  # first order: 1 / (1 + T s)
                A = np.array([[-1.0 / T]])
                B = np.array([[1.0 / T]])
                C = np.array([1.0])
            else:  # (1 + sqrt3 T s) / (1 + T s)^2, controllable form
                A = np.array([[0.0, 1.0], [-1.0 / T**2, -2.0 / T]])
                B = np.array([[0.0], [1.0 / T**2]])
                C = np.array([1.0, math.sqrt(3.0) * T])
            blocks.append((A, B, C))
        n = sum(b[0].shape[0] for b in blocks)
        self.Ad = np.zeros((n, n))
        self.Ld = np.zeros((n, n))
        self.C = np.zeros((3, n))
        self.P0 = np.zeros((n, n))
        i = 0
        for k, (A, B, C) in enumerate(blocks):
            m = A.shape[0]
            Ad, Qd = _van_loan(A, B, self.dt)
            P = solve_continuous_lyapunov(A, -B @ B.T)  # stationary covariance
            var = float(C @ P @ C)
            # the spectrum's gain is fixed by its stationary variance sigma^2, which
            # sidesteps the one- versus two-sided PSD conventions of the standards
            c = C * (self.sigma[k] / math.sqrt(var)) if var > 0 else C * 0.0
            sl = slice(i, i + m)
            self.Ad[sl, sl] = Ad
            self.Ld[sl, sl] = np.linalg.cholesky(Qd + 1e-300 * np.eye(m))
            self.P0[sl, sl] = np.linalg.cholesky(P + 1e-300 * np.eye(m))
            self.C[k, sl] = c
            i += m
        self.x = self.P0 @ self.rng.standard_normal(n)

    def sample(self) -> np.ndarray:
        """The current gust (u, v, w), m/s; advances the filter by one step afterwards."""
        g = self.C @ self.x
        self.x = self.Ad @ self.x + self.Ld @ self.rng.standard_normal(self.x.shape[0])
        return g
