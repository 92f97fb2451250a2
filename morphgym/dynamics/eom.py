"""Morphing-aircraft equations of motion (paper eqs. 4-20, corrected: docs/design.md section 6).

State vector ``y`` (float64), n morph variables:

====================  =========  ===========================================
slice                 size       meaning
====================  =========  ===========================================
``R``                 3          position of O, earth (NED), m
``quat``              4          attitude, scalar first, body -> earth
``V``                 3          velocity of O over ground, body axes, m/s
``w``                 3          body rates omega_b, rad/s
``q``                 n          morph positions, rad
``p``                 n          morph rates, rad/s
``T``                 1          thrust, N (first-order lag)
====================  =========  ===========================================

With ``d = r_cm(q)`` and its body-frame rates ``dd``, ``ddd``, ``h_rel`` and
``hdot_rel`` (lump sums, eqs. 26-31), V̇ and ω̇ solve the coupled 6x6 system::

    [ m I     -m [d]x ] [Vdot]   [F_ext + m g_b - m w x V - m (ddd + 2 w x dd + w x (w x d))]
    [ m [d]x   J      ] [wdot] = [tau_ext - w x J w - Jdot w - hdot - w x h - m d x (w x V)]

(h = h_rel, hdot = hdot_rel). The mass-side terms m, J, Jdot, d, dd, ddd, h, hdot
travel together as one :class:`~morphgym.dynamics.records.MassTerms` record.

``tau_ext`` is about O and includes the gravity moment ``d x m g_b``. Model
variants (docs/design.md section 6): ``full``; ``inertia_only`` (J(q) and Jdot w
only; CM held at O, no h_rel terms); ``rigid`` (J frozen at the reference
configuration). The aerodynamics always see the current shape and its
morphing velocity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from morphgym.aero.basis import AeroBasisCache
from morphgym.dynamics.actuators import MorphActuators, ThrustLag
from morphgym.dynamics.records import MassTerms

MODELS = ("full", "inertia_only", "rigid")
G0 = 9.80665


@dataclass(frozen=True)
class Layout:
    """Index slices of the state vector for n morph variables."""

    n: int

    @property
    def size(self) -> int:
        return 14 + 2 * self.n

    R = slice(0, 3)
    quat = slice(3, 7)
    V = slice(7, 10)
    w = slice(10, 13)

    @property
    def q(self) -> slice:
        return slice(13, 13 + self.n)

    @property
    def p(self) -> slice:
        return slice(13 + self.n, 13 + 2 * self.n)

    @property
    def T(self) -> int:
        return 13 + 2 * self.n


def quat_to_dcm(qt: np.ndarray) -> np.ndarray:
    """C_eb (3, 3): body -> earth rotation of the unit quaternion (scalar first)."""
    w, x, y, z = qt
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def dcm_to_euler(C: np.ndarray) -> np.ndarray:
    """3-2-1 Euler angles (roll phi, pitch theta, yaw psi), rad, of C_eb."""
    phi = np.arctan2(C[2, 1], C[2, 2])
    theta = -np.arcsin(np.clip(C[2, 0], -1.0, 1.0))
    psi = np.arctan2(C[1, 0], C[0, 0])
    return np.array([phi, theta, psi])


def euler_to_quat(phi: float, theta: float, psi: float) -> np.ndarray:
    """Unit quaternion (scalar first) of 3-2-1 Euler angles, rad."""
    cr, sr = np.cos(phi / 2), np.sin(phi / 2)
    cp, sp = np.cos(theta / 2), np.sin(theta / 2)
    cy, sy = np.cos(psi / 2), np.sin(psi / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


@njit(cache=True)
def _cross(a, b):
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


@njit(cache=True)
def dcm_entries(w, x, y, z):
    """The nine entries of C_eb (row-major) of quaternion (w, x, y, z) as given (not
    normalised here), as scalars: no allocation."""
    return (
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    )  # fmt: skip


@njit(cache=True)
def air_data(u, v, w):
    """Airspeed V (m/s), angle of attack alpha and sideslip beta (rad) of the
    air-relative velocity (u, v, w) in body axes (m/s): V = |v_b|, alpha =
    atan2(w, u), beta = asin(v / V) (0 at V = 0). The one definition, for the
    envelope checks, the observation and the history."""
    V = math.sqrt(u * u + v * v + w * w)
    alpha = math.atan2(w, u)
    beta = math.asin(max(-1.0, min(1.0, v / V))) if V > 0.0 else 0.0
    return V, alpha, beta


@njit(cache=True)
def air_data_rows(v):
    """:func:`air_data` of each row of v (K, 3): (V, alpha, beta), each (K,)."""
    K = v.shape[0]
    V = np.empty(K)
    alpha = np.empty(K)
    beta = np.empty(K)
    for k in range(K):
        V[k], alpha[k], beta[k] = air_data(v[k, 0], v[k, 1], v[k, 2])
    return V, alpha, beta


@njit(cache=True)
def quat_unit(qt):
    """The scalars of quaternion qt (4,) normalised."""
    n = np.sqrt(qt[0] * qt[0] + qt[1] * qt[1] + qt[2] * qt[2] + qt[3] * qt[3])
    return qt[0] / n, qt[1] / n, qt[2] / n, qt[3] / n


@njit(cache=True)
def quat_dcm_into(qt, C):
    """Fills C (3, 3) = C_eb of qt normalised; returns the unit quaternion's scalars."""
    w, x, y, z = quat_unit(qt)
    c = dcm_entries(w, x, y, z)
    for k in range(9):
        C[k // 3, k % 3] = c[k]
    return w, x, y, z


@njit(cache=True)
def quat_dcm_kernel(qt):
    """C_eb of a (not necessarily unit) quaternion, normalised first; returns (C, unit q)."""
    C = np.empty((3, 3))
    w, x, y, z = quat_dcm_into(qt, C)
    return C, np.array([w, x, y, z])


@njit(cache=True)
def _kinematic_terms(Jdot, d, dd, V, w):
    """The cross products the EOM and its diagnostics share, as scalars:
    w x V (3), w x (w x d) (3), w x dd (3), Jdot w (3)."""
    d0, d1, d2 = d[0], d[1], d[2]
    w0, w1, w2 = w[0], w[1], w[2]
    V0, V1, V2 = V[0], V[1], V[2]
    wd0 = w1 * d2 - w2 * d1
    wd1 = w2 * d0 - w0 * d2
    wd2 = w0 * d1 - w1 * d0
    return (
        w1 * V2 - w2 * V1, w2 * V0 - w0 * V2, w0 * V1 - w1 * V0,
        w1 * wd2 - w2 * wd1, w2 * wd0 - w0 * wd2, w0 * wd1 - w1 * wd0,
        w1 * dd[2] - w2 * dd[1], w2 * dd[0] - w0 * dd[2], w0 * dd[1] - w1 * dd[0],
        Jdot[0, 0] * w0 + Jdot[0, 1] * w1 + Jdot[0, 2] * w2,
        Jdot[1, 0] * w0 + Jdot[1, 1] * w1 + Jdot[1, 2] * w2,
        Jdot[2, 0] * w0 + Jdot[2, 1] * w1 + Jdot[2, 2] * w2,
    )  # fmt: skip


@njit(cache=True)
def eom_solve(terms, V, w, F_ext, tau_ext, g_b):
    """Solve the coupled 6x6 system of docs/design.md section 6 (see module docstring).

    terms: the mass side, a :class:`~morphgym.dynamics.records.MassTerms` (m, J,
    Jdot, d, dd, ddd, h, hdot); V, w: velocity of O (m/s) and body rates (rad/s);
    F_ext (N), tau_ext (N m, about O), g_b (m/s^2): body axes. ``tau_ext`` must not
    contain the gravity moment; it is added here as ``d x m g_b``. Returns the
    scalars (Vdot_x, Vdot_y, Vdot_z, wdot_x, wdot_y, wdot_z): no arrays, as this
    runs at every stage of every step.
    """
    m, J, Jdot, d, dd, ddd, h, hdot = terms
    d0, d1, d2 = d[0], d[1], d[2]
    w0, w1, w2 = w[0], w[1], w[2]
    c0, c1, c2, wwd0, wwd1, wwd2, wdd0, wdd1, wdd2, Jd0, Jd1, Jd2 = _kinematic_terms(
        Jdot, d, dd, V, w
    )
    # translational right-hand side: F + m g - m w x V - m (ddd + 2 w x dd + w x (w x d))
    g0, g1, g2 = m * g_b[0], m * g_b[1], m * g_b[2]
    rt0 = F_ext[0] + g0 - m * c0 - m * (ddd[0] + 2.0 * wdd0 + wwd0)
    rt1 = F_ext[1] + g1 - m * c1 - m * (ddd[1] + 2.0 * wdd1 + wwd1)
    rt2 = F_ext[2] + g2 - m * c2 - m * (ddd[2] + 2.0 * wdd2 + wwd2)
    # rotational: tau + d x m g - w x J w - Jdot w - hdot - w x h - m d x (w x V)
    Jw0 = J[0, 0] * w0 + J[0, 1] * w1 + J[0, 2] * w2
    Jw1 = J[1, 0] * w0 + J[1, 1] * w1 + J[1, 2] * w2
    Jw2 = J[2, 0] * w0 + J[2, 1] * w1 + J[2, 2] * w2
    h0, h1, h2 = h[0], h[1], h[2]
    rr0 = (tau_ext[0] + (d1 * g2 - d2 * g1) - (w1 * Jw2 - w2 * Jw1) - Jd0 - hdot[0]
           - (w1 * h2 - w2 * h1) - m * (d1 * c2 - d2 * c1))  # fmt: skip
    rr1 = (tau_ext[1] + (d2 * g0 - d0 * g2) - (w2 * Jw0 - w0 * Jw2) - Jd1 - hdot[1]
           - (w2 * h0 - w0 * h2) - m * (d2 * c0 - d0 * c2))  # fmt: skip
    rr2 = (tau_ext[2] + (d0 * g1 - d1 * g0) - (w0 * Jw1 - w1 * Jw0) - Jd2 - hdot[2]
           - (w0 * h1 - w1 * h0) - m * (d0 * c1 - d1 * c0))  # fmt: skip
    # block elimination of the 6x6 system (same solution, no LAPACK call):
    #   Vdot = r_t / m + d x wdot,   (J + m [d]x [d]x) wdot = r_r - d x r_t,
    # where J + m [d]x [d]x is the inertia about the current CM
    dd2 = d0 * d0 + d1 * d1 + d2 * d2
    a00 = J[0, 0] + m * (d0 * d0 - dd2)
    a01 = J[0, 1] + m * d0 * d1
    a02 = J[0, 2] + m * d0 * d2
    a10 = J[1, 0] + m * d1 * d0
    a11 = J[1, 1] + m * (d1 * d1 - dd2)
    a12 = J[1, 2] + m * d1 * d2
    a20 = J[2, 0] + m * d2 * d0
    a21 = J[2, 1] + m * d2 * d1
    a22 = J[2, 2] + m * (d2 * d2 - dd2)
    b0 = rr0 - (d1 * rt2 - d2 * rt1)
    b1 = rr1 - (d2 * rt0 - d0 * rt2)
    b2 = rr2 - (d0 * rt1 - d1 * rt0)
    k00 = a11 * a22 - a12 * a21
    k01 = a02 * a21 - a01 * a22
    k02 = a01 * a12 - a02 * a11
    k10 = a12 * a20 - a10 * a22
    k11 = a00 * a22 - a02 * a20
    k12 = a02 * a10 - a00 * a12
    k20 = a10 * a21 - a11 * a20
    k21 = a01 * a20 - a00 * a21
    k22 = a00 * a11 - a01 * a10
    det = a00 * k00 + a01 * k10 + a02 * k20
    e0 = (k00 * b0 + k01 * b1 + k02 * b2) / det
    e1 = (k10 * b0 + k11 * b1 + k12 * b2) / det
    e2 = (k20 * b0 + k21 * b1 + k22 * b2) / det
    v0 = rt0 / m + (d1 * e2 - d2 * e1)
    v1 = rt1 / m + (d2 * e0 - d0 * e2)
    v2 = rt2 / m + (d0 * e1 - d1 * e0)
    return v0, v1, v2, e0, e1, e2


@njit(cache=True)
def eom_diag(terms, V, w, Vdot, wdot):
    """The paper's morphing moments and forces (docs/design.md section 6) after the solve
    of :func:`eom_solve` (terms: its :class:`~morphgym.dynamics.records.MassTerms`, J
    unused here; Vdot, wdot its solution): (8, 3) rows M1..M4, F1..F4 (N m, N), body
    axes."""
    diag = np.empty((8, 3))
    eom_diag_into(terms, V, w, Vdot, wdot, diag)
    return diag


@njit(cache=True)
def eom_diag_into(terms, V, w, Vdot, wdot, diag):
    """:func:`eom_diag` into diag (at least 8 rows, 3): no heap allocation."""
    m, _, Jdot, d, dd, ddd, h, hdot = terms
    d0, d1, d2 = d[0], d[1], d[2]
    w0, w1, w2 = w[0], w[1], w[2]
    c0, c1, c2, wwd0, wwd1, wwd2, wdd0, wdd1, wdd2, Jd0, Jd1, Jd2 = _kinematic_terms(
        Jdot, d, dd, V, w
    )
    h0, h1, h2 = h[0], h[1], h[2]
    e0, e1, e2 = wdot[0], wdot[1], wdot[2]
    s0, s1, s2 = Vdot[0] + c0, Vdot[1] + c1, Vdot[2] + c2
    diag[0, 0], diag[0, 1], diag[0, 2] = -Jd0, -Jd1, -Jd2
    diag[1, 0] = -m * (d1 * s2 - d2 * s1)
    diag[1, 1] = -m * (d2 * s0 - d0 * s2)
    diag[1, 2] = -m * (d0 * s1 - d1 * s0)
    diag[2, 0] = -(w1 * h2 - w2 * h1)
    diag[2, 1] = -(w2 * h0 - w0 * h2)
    diag[2, 2] = -(w0 * h1 - w1 * h0)
    for k in range(3):
        diag[3, k] = -hdot[k]
        diag[4, k] = -m * ddd[k]
    diag[5, 0], diag[5, 1], diag[5, 2] = -2.0 * m * wdd0, -2.0 * m * wdd1, -2.0 * m * wdd2
    diag[6, 0] = -m * (e1 * d2 - e2 * d1)
    diag[6, 1] = -m * (e2 * d0 - e0 * d2)
    diag[6, 2] = -m * (e0 * d1 - e1 * d0)
    diag[7, 0], diag[7, 1], diag[7, 2] = -m * wwd0, -m * wwd1, -m * wwd2


@njit(cache=True)
def quat_rate(quat, w, out):
    """out (4,) = quaternion derivative 0.5 q (x) (0, omega_b)."""
    qw, qx, qy, qz = quat[0], quat[1], quat[2], quat[3]
    w0, w1, w2 = w[0], w[1], w[2]
    out[0] = 0.5 * (-qx * w0 - qy * w1 - qz * w2)
    out[1] = 0.5 * (qw * w0 + qy * w2 - qz * w1)
    out[2] = 0.5 * (qw * w1 + qz * w0 - qx * w2)
    out[3] = 0.5 * (qw * w2 + qx * w1 - qy * w0)


@njit(cache=True)
def eom_kernel(terms, quat, V, w, F_ext, tau_ext, g_b):
    """:func:`eom_solve` (same arguments, and the attitude quaternion quat (4,)) with
    arrays out: (Vdot, wdot, quat_dot, diag (8, 3) = M1..M4, F1..F4)."""
    v0, v1, v2, e0, e1, e2 = eom_solve(terms, V, w, F_ext, tau_ext, g_b)
    wdot = np.empty(3)
    wdot[0], wdot[1], wdot[2] = e0, e1, e2
    Vdot = np.empty(3)
    Vdot[0], Vdot[1], Vdot[2] = v0, v1, v2
    qd = np.empty(4)
    quat_rate(quat, w, qd)
    diag = eom_diag(terms, V, w, Vdot, wdot)
    return Vdot, wdot, qd, diag


MORPH_TERMS = ("M1", "M2", "M3", "M4", "F1", "F2", "F3", "F4")


def diagnostics_dict(pdot, F_a, M_a, J, Jdot, d, dd, ddd, h, terms, C) -> dict:
    """The right-hand side's diagnostics by name (``terms``: (8, 3) rows M1..M4, F1..F4)."""
    out = {
        "pdot": pdot,
        "F_aero_b": F_a,
        "M_aero_b": M_a,
        "J": J,
        "Jdot": Jdot,
        "r_cm": d,
        "r_cm_dot": dd,
        "r_cm_ddot": ddd,
        "h_rel": h,
        "C_eb": C,
    }
    for k, name in enumerate(MORPH_TERMS):
        out[name] = terms[k]
    return out


@dataclass
class DynamicsConfig:
    """Switches and constants of the equations of motion.

    Attributes:
        model: "full" | "inertia_only" | "rigid".
        aero, gravity, thrust: include these external loads.
        rho: air density, kg/m^3. wind_e: wind over ground, NED, m/s.
        g: gravitational acceleration, m/s^2.
        geom_tol: morph change (rad) below which the lattice keeps its posed
            geometry (and its factorised matrices and exact load basis, see
            :mod:`morphgym.aero.basis`); the aerodynamic error is of that
            order, far below the integrator tolerance.
    """

    model: str = "full"
    aero: bool = True
    gravity: bool = True
    thrust: bool = True
    rho: float = 1.225
    # the simulator's one wind array: the exact right-hand side, the compiled path's
    # environment record and the envelope checks all read it (Simulator.set_wind)
    wind_e: np.ndarray = (0.0, 0.0, 0.0)
    g: float = G0
    geom_tol: float = 1e-8

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"model={self.model!r}; allowed: {', '.join(MODELS)}")
        for k in ("aero", "gravity", "thrust"):
            if not isinstance(getattr(self, k), bool):
                raise ValueError(f"{k}={getattr(self, k)!r}: expected True or False")
        if not (np.isfinite(self.rho) and self.rho > 0):
            raise ValueError(f"rho={self.rho!r}: must be finite and > 0 kg/m^3")
        self.wind_e = check_wind_e(self.wind_e)


def check_wind_e(wind_e) -> np.ndarray:
    """``wind_e`` (NED, m/s) as a new float array of 3 finite numbers, else ValueError."""
    try:
        w = np.array(wind_e, dtype=float)
    except (TypeError, ValueError):
        w = None
    if w is None or w.shape != (3,) or not np.all(np.isfinite(w)):
        raise ValueError(f"wind_e={wind_e!r}: expected 3 finite numbers (m/s, NED)")
    return w


class MorphingEOM:
    """Right-hand side of the morphing 6-DOF+ equations for one aircraft.

    Args:
        aircraft: the :class:`~morphgym.aircraft.Aircraft` (needs mass parts).
        vlm: a :class:`~morphgym.aero.vlm.VortexLattice` (None when aero is off).
        mass_model: a :class:`~morphgym.dynamics.mass.MassModel`.
        actuators: :class:`MorphActuators`; thrust: :class:`ThrustLag`.
        config: :class:`DynamicsConfig`.
    """

    def __init__(
        self,
        aircraft,
        vlm,
        mass_model,
        actuators: MorphActuators,
        thrust: ThrustLag,
        config: DynamicsConfig,
    ):
        self.ac = aircraft
        self.vlm = vlm
        self.mass = mass_model
        self.act = actuators
        self.thr = thrust
        self.cfg = config
        self.layout = Layout(aircraft.n_morph)
        self.m = float(sum(mp.mass for mp in aircraft.masses))
        self.J_ref = aircraft.mass_properties(None).inertia_b
        prop = aircraft.propulsion
        self.thrust_dir_b = np.asarray(prop.direction_b)
        self.thrust_point_b = np.asarray(prop.point_b)
        self.g_e = np.array([0.0, 0.0, config.g])
        self.wind_e = config.wind_e  # the config's array itself (Simulator.set_wind)
        self._q_aero = None
        self._mass_memo = None
        self._aero_cache = AeroBasisCache(vlm, config.rho) if vlm is not None else None
        self._zero3 = np.zeros(3)
        self._zero33 = np.zeros((3, 3))
        self.n_evals = 0

    def _aero(self, q, p, V_b, w_b, wind_b):
        if self._q_aero is None or np.max(np.abs(q - self._q_aero)) > self.cfg.geom_tol:
            self._q_aero = q.copy()
        return self._aero_cache.loads(self._q_aero, p, V_b - wind_b, w_b)

    def _mass_state(self, q, p, pdot):
        """Mass terms; reused while (q, p, pdot) are unchanged (a held shape)."""
        c = self._mass_memo
        key = q.tobytes() + p.tobytes() + pdot.tobytes()  # exact match (cheaper than numpy)
        if c is not None and key == c[0]:
            return c[1]
        ms = self.mass.evaluate(q, p, pdot)
        self._mass_memo = (key, ms)
        return ms

    def evaluate(
        self,
        t: float,
        y: np.ndarray,
        q_cmd: np.ndarray,
        throttle: float,
        diagnostics: bool = False,
    ):
        """ydot (and, with ``diagnostics``, a dict of the paper's terms) at (t, y)."""
        L = self.layout
        cfg = self.cfg
        self.n_evals += 1
        V = y[L.V]
        w = y[L.w]
        q = y[L.q]
        p = y[L.p]
        T = y[L.T]
        pdot = self.act.derivative(q, p, q_cmd)
        Tdot = self.thr.derivative(T, throttle)
        m = self.m
        if cfg.model == "rigid":
            J, Jdot = self.J_ref, self._zero33
            d = dd = ddd = h = hdot = self._zero3
        else:
            ms = self._mass_state(q, p, pdot)
            J, Jdot = ms.J, ms.Jdot
            if cfg.model == "full":
                d, dd, ddd, h, hdot = ms.d, ms.dd, ms.ddd, ms.h_rel, ms.hdot_rel
            else:
                d = dd = ddd = h = hdot = self._zero3
        C, quat = quat_dcm_kernel(y[L.quat])
        g_b = C.T @ self.g_e if cfg.gravity else self._zero3
        wind_b = C.T @ self.wind_e
        if cfg.aero:
            F_a, M_a = self._aero(q, p, V, w, wind_b)
        else:
            F_a = M_a = self._zero3
        if cfg.thrust:
            F_t = T * self.thrust_dir_b
            M_t = _cross(self.thrust_point_b, F_t)
        else:
            F_t = M_t = self._zero3
        terms = MassTerms(m, J, Jdot, d, dd, ddd, h, hdot)
        Vdot, wdot, qd, dg = eom_kernel(terms, quat, V, w, F_a + F_t, M_a + M_t, g_b)
        ydot = np.empty_like(y)
        ydot[L.R] = C @ V
        ydot[L.quat] = qd
        ydot[L.V] = Vdot
        ydot[L.w] = wdot
        ydot[L.q] = p
        ydot[L.p] = pdot
        ydot[L.T] = Tdot
        if not diagnostics:
            return ydot
        diag = diagnostics_dict(pdot, F_a, M_a, J, Jdot, d, dd, ddd, h, dg, C)
        diag.update(F_thrust_b=F_t, v_rel_b=V - wind_b, Vdot=Vdot, wdot=wdot)
        return ydot, diag
