"""The lattice kernels' arguments as named records (:mod:`morphgym.aero.kernels`).

Each record is a :class:`typing.NamedTuple` of flat arrays and scalars: numba
compiles a kernel that takes them once per layout and caches it on disk (kernels
taking jitclass objects would not cache). The solver
(:class:`morphgym.aero.vlm.VortexLattice`) builds them once per lattice (the
Factors once per factorization) and passes them as plain tuples
(``tuple(record)``; a solve's Flight and Loads it passes as plain tuples of their
fields): numba types a NamedTuple argument in Python on every call (~0.2-0.4 us
per field), a plain tuple in C (~0.1 us per field). Each kernel rebuilds the
records (``Panels(*panels)``, which takes either) and reads them by name.

Units SI; N panels, nv lattice vertices, P planforms; frame suffixes ``_b`` body
axes, ``_w`` the wake frame of :func:`~morphgym.aero.kernels.wake_setup` (trailing
legs along +x).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Panels(NamedTuple):
    """Panel points and normals (N, 3): the design pose (a PanelSet's) or posed."""

    A_b: np.ndarray  # m, bound-leg start
    B_b: np.ndarray  # m, bound-leg end
    C_b: np.ndarray  # m, control point
    M_b: np.ndarray  # m, bound-leg midpoint
    n_b: np.ndarray  # unit normal


class PanelProps(NamedTuple):
    """The mesh's per-panel constants (N,) the loads read."""

    area: np.ndarray  # m^2
    cd0: np.ndarray  # parasite drag coefficient (0: none)
    planform: np.ndarray  # int64, the panel's planform index (< P)


class WakeFrame(NamedTuple):
    """The lattice of the last AIC build in the wake frame, and the panel bases."""

    Q: np.ndarray  # (3, 3) rotation body -> wake frame, rows (d, e2, e3)
    C_w: np.ndarray  # (N, 3) m, control points
    n_w: np.ndarray  # (N, 3) unit normals
    M_w: np.ndarray  # (N, 3) m, bound-leg midpoints
    V_w: np.ndarray  # (3, nv) m, lattice vertices
    E_b: np.ndarray  # (N, 3, 3) panel i's orthonormal basis (e1, e2, l/|l|) in E_b[i, 0:3]
    E_w: np.ndarray  # (N, 3, 3) the same bases rotated into the wake frame


class Lattice(NamedTuple):
    """The solver's runs, core and induced-velocity matrices (see lattice_induced)."""

    rptr: np.ndarray  # (runs + 1,) int64, run r: panels rptr[r]:rptr[r + 1]
    rvtx: np.ndarray  # (runs,) int64, the vertex of each run's first panel's A
    eps: float  # m, vortex core radius
    ncomp: int  # induced components stored: 2 (e1, e2), 3 with Prandtl-Glauert (e3)
    W: np.ndarray  # (3, N, N) m^-1, W[r, i, j] = e_r(i) . v_j(M_i) per unit circulation
    work: np.ndarray  # (23, N + 2) scratch


class Factors(NamedTuple):
    """LU factors of AIC^T for the blocked solves (see lattice_solve)."""

    lu: np.ndarray  # (N, N) C order, float64 or float32: getrf factors of AIC^T
    Df: np.ndarray  # (N // 8, 8, 8) inverted diagonal blocks, lower factor
    Db: np.ndarray  # (N // 8, 8, 8) inverted diagonal blocks, unit upper factor
    piv: np.ndarray  # (N,) int32, 0-based pivots
    aic: np.ndarray  # (N, N) the double AIC to refine against (float32 lu), else (0, 0)
    anorm: float  # infinity norm of aic (float32 lu), else 0
    vec: np.ndarray  # (2, N) scratch


class Flight(NamedTuple):
    """The flight condition of one solve."""

    V_b: np.ndarray  # (3,) m/s, velocity of O over ground
    omega_b: np.ndarray  # (3,) rad/s, body rates
    wind_b: np.ndarray  # (3,) m/s, wind (air velocity over ground)
    rho: float  # kg/m^3
    pg_k: float  # Prandtl-Glauert: 1/sqrt(1 - Mach^2) - 1 (0: off)
    d_pg: np.ndarray  # (3,) unit freestream direction the correction scales along


class Loads(NamedTuple):
    """The outputs of one solve."""

    gamma: np.ndarray  # (N,) m^2/s, circulations
    F_b: np.ndarray  # (N, 3) N, panel forces (Kutta-Joukowski + parasite)
    dp: np.ndarray  # (N,) Pa, pressure jumps (normal KJ force / area)
    Fp_b: np.ndarray  # (P, 3) N, per-planform force
    Mp_b: np.ndarray  # (P, 3) N m, per-planform moment about O
    FM_b: np.ndarray  # (2, 3) totals: force (N), moment about O (N m)
