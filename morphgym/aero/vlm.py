"""The :class:`VortexLattice` solver object: owns the mesh, buffers and caches.

One solve (paper section II, docs/design.md section 3):

1. pose the panels for morph vector q (joint-tree recursive rotation) and
   their morphing velocities for rates p (exact twists, dx/dq p);
2. if the geometry or the wake direction (with Prandtl-Glauert also the
   freestream direction) changed: rebuild the influence matrix (AIC) in the
   wake frame and LU-factor it in place (LAPACK getrf on its transpose, no
   copy, on one BLAS thread: :func:`blas_threads`; single precision plus
   iterative refinement from ``mixed_min_n`` panels on), then the
   induced-velocity matrices at the bound-leg midpoints (the cost centre,
   O(N^2) and O(N^3));
3. one kernel (:func:`~morphgym.aero.kernels.lattice_solve`): right-hand
   side ``-n . v_air`` with freestream, ``omega x r`` and morphing velocity
   (eq. 1), blocked triangular solves for the circulations; Kutta-Joukowski
   loads at the bound midpoints with the full local velocity, plus parasite
   drag; moments about O; per-planform sums.

A solve at cached matrices (same shape and wake direction) is O(N^2): two
triangular solves and two matrix-vector products (the induced velocity is
stored only across each bound leg, which is all that v x l needs), no
allocation but the returned arrays. See ``bench/vlm.py`` for timings.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgWarning
from scipy.linalg.lapack import dgetrf, sgetrf
from threadpoolctl import ThreadpoolController

from morphgym.aero import kernels as K
from morphgym.aero.records import Factors, Lattice, PanelProps, Panels, WakeFrame
from morphgym.geometry import kinematics as kin

WAKES = ("freestream", "body")
_ZERO3 = np.zeros(3)  # never written; writable so that kernels see one array type
_EMPTY2 = np.empty((0, 0))
_BLAS = []  # [the BLAS libraries' threadpoolctl controller], made on first use


def blas_threads(n_threads: int | None = 1):
    """Context manager: BLAS/LAPACK calls inside use at most ``n_threads`` threads
    (None: leave the process's setting); the previous setting is restored on exit.

    The lattice's dense algebra (an LU factorization of a few hundred to a few
    thousand unknowns) is too small for OpenBLAS threads to pay off: with its
    default thread count the factorization of a 245-panel AIC took 3x longer
    and the paper's 60 s turn 1.5x longer than with one thread (2-core machine;
    README, Benchmarks). Costs about 25 us per use.
    """
    if n_threads is None:
        return contextlib.nullcontext()
    if not _BLAS:
        _BLAS.append(ThreadpoolController().select(user_api="blas"))
    return _BLAS[0].limit(limits=n_threads)


@dataclass
class AeroLoads:
    """Loads of one solve. Body axes, SI. N panels, P planforms.

    Attributes:
        F_b, M_b: (3,) total force (N) and moment about O (N m).
        gamma: (N,) circulations, m^2/s.
        F_panel: (N, 3) panel forces (Kutta-Joukowski + parasite), N.
        dp: (N,) pressure jump across each panel (normal KJ force / area), Pa.
        F_planform, M_planform: (P, 3) per-planform force and moment about O.
        v_air_O: (3,) air-relative velocity at O, m/s.
    """

    F_b: np.ndarray
    M_b: np.ndarray
    gamma: np.ndarray
    F_panel: np.ndarray
    dp: np.ndarray
    F_planform: np.ndarray
    M_planform: np.ndarray
    v_air_O: np.ndarray


class VortexLattice:
    """Vortex-lattice model of an aircraft at any morph state.

    Args:
        aircraft: the :class:`~morphgym.aircraft.Aircraft`.
        mesh: preset name ("coarse", "paper", "fine", "converged"), a refinement
            factor, or (chordwise, spanwise) factors.
        wake: "freestream" (trailing legs along the air-relative velocity at O,
            the paper) or "body" (along -x_b, AVL style; the matrices then depend
            on the shape only).
        rho: air density, kg/m^3.
        mach: freestream Mach number for the Prandtl-Glauert correction (0 = off;
            allowed [0, 0.7)).
        core_radius: vortex core radius, m (default 1e-4 b_ref).
        wake_tol: largest change of the wake direction (rad) for which the cached
            matrices are reused (default 0: rebuild on any change).
        panels: the design-pose :class:`~morphgym.geometry.mesh.PanelSet` of
            ``aircraft`` for ``mesh``, to share one mesh between lattices (it is
            only read); None builds it.

    Attributes:
        mixed_min_n: from this many panels on (class default 1024) the AIC is
            factored in single precision and every solve refined against the
            double AIC to double-precision backward error (as LAPACK dsgesv;
            falls back to double factors if that fails): about half the cost
            of a rebuild, but a solve at cached matrices costs a few O(N^2)
            sweeps more. Set it (before the first solve) to a huge number to
            always factor in double.
        blas_threads: BLAS threads for the LU factorization (class default 1,
            see :func:`blas_threads`; None keeps the process's setting).
    """

    mixed_min_n = 1024
    blas_threads: int | None = 1

    def __init__(
        self,
        aircraft,
        mesh="paper",
        wake: str = "freestream",
        rho: float = 1.225,
        mach: float = 0.0,
        core_radius: float | None = None,
        wake_tol: float = 0.0,
        panels=None,
    ):
        if wake not in WAKES:
            raise ValueError(f"wake={wake!r}; allowed: {', '.join(WAKES)}")
        self.aircraft = aircraft
        self.wake = wake
        self.rho = _check_rho(rho)
        self.mach = _check_mach(mach)
        self.panels = aircraft.panels(mesh) if panels is None else panels
        self.tree = aircraft.joint_tree()
        self.core = 1e-4 * aircraft.reference.b if core_radius is None else float(core_radius)
        if not (np.isfinite(self.core) and self.core > 0.0):
            raise ValueError(f"core_radius={core_radius!r}: must be finite and > 0")
        self.wake_tol = float(wake_tol)
        n = self.panels.n
        self.n = n
        self.n_planforms = len(self.panels.planform_names)
        # posed geometry buffers
        self.A = np.empty((n, 3))
        self.B = np.empty((n, 3))
        self.C = np.empty((n, 3))
        self.M = np.empty((n, 3))
        self.normal = np.empty((n, 3))
        self.vm_C = np.zeros((n, 3))
        self.vm_M = np.zeros((n, 3))
        self._vm_zero = True
        # the kernels' records (morphgym.aero.records), made once; the kernels get them
        # as plain tuples (``tuple(record)``), which numba dispatches faster than NamedTuples
        ps = self.panels
        self._design = Panels(ps.A, ps.B, ps.C, ps.M, ps.normal)
        self._posed = Panels(self.A, self.B, self.C, self.M, self.normal)
        self._props = PanelProps(ps.area, ps.cd0, ps.planform)
        self._aic = np.empty((n, n))  # AIC, then (in place) the LU factors of its transpose
        self._init_lattice()
        self._lu = None
        self._piv = None
        self._q_geom = None
        self._d_mat = None
        self._dinf_mat = None
        self._mach_mat = None
        self.n_geometry_updates = 0
        self.n_matrix_builds = 0
        self.n_solves = 0

    # ------------------------------------------------------------------ geometry
    def _init_lattice(self) -> None:
        """Runs of panels sharing bound-leg end points, and the vertex/scratch buffers.

        Panel j continues the run of panel j - 1 when its A is (bit for bit, same
        rigid body) that panel's B; posed, the two then stay equal. See the
        lattice kernels in :mod:`morphgym.aero.kernels`.
        """
        ps = self.panels
        n = self.n
        new_run = np.ones(n, dtype=bool)
        new_run[1:] = np.any(ps.B[:-1] != ps.A[1:], axis=1) | (ps.body[:-1] != ps.body[1:])
        starts = np.flatnonzero(new_run).astype(np.int64)
        self._rptr = np.append(starts, n).astype(np.int64)
        self._rvtx = starts + np.arange(starts.size, dtype=np.int64)
        nv = n + starts.size
        self.V = np.empty((3, nv))  # posed lattice vertices
        self._work = np.empty((23, n + 2))
        # induced-velocity matrices at the bound midpoints, projected on the panel bases
        # (e1, e2 across the bound leg, e3 along it; e3 only for Prandtl-Glauert)
        self._W = np.empty((3, n, n))
        self._lat = Lattice(self._rptr, self._rvtx, self.core, 2, self._W, self._work)
        self._Df = np.empty((n // 8, 8, 8))  # inverted diagonal blocks of the LU factors
        self._Db = np.empty((n // 8, 8, 8))
        self._vec = np.empty((2, n))
        self._lu32 = None  # single-precision factors (n >= mixed_min_n)
        self._fac = self._aic  # the factors the solve kernel uses (float64 or float32)
        self._ref = _EMPTY2  # the double AIC to refine against (mixed precision only)
        self._anorm = 0.0
        self._factors = None  # the Factors of _fac, made by _factor
        self.n_refinements = 0  # refinement steps of the last solve (mixed precision)
        # wake-frame copies (trailing legs along +x) of targets, normals and vertices, and
        # the panel bases
        self._frame = WakeFrame(
            np.eye(3), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((3, nv)),
            np.empty((n, 3, 3)), np.empty((n, 3, 3)),
        )  # fmt: skip
        self._w_pending = True  # W* stale: the next solve fills them

    def set_shape(self, q, p=None) -> None:
        """Pose the panels for morph positions q (rad) and rates p (rad/s)."""
        q = np.ascontiguousarray(q, dtype=float)
        if self._q_geom is None or not np.array_equal(q, self._q_geom):
            ps = self.panels
            tr = self.tree
            tr.pose(q)
            K.pose_lattice(
                tuple(self._design), ps.body, tr.R, tr.t, self._rptr, self._rvtx,
                tuple(self._posed), self.V,
            )  # fmt: skip
            self._q_geom = q.copy()
            self._d_mat = None  # geometry changed: matrices stale
            self.n_geometry_updates += 1
        self._set_rates(p)

    def _set_rates(self, p) -> None:
        """Morphing velocities of control points and bound midpoints for rates p (None: 0)."""
        if p is None:
            if not self._vm_zero:
                self.vm_C[:] = 0.0
                self.vm_M[:] = 0.0
                self._vm_zero = True
        else:
            self.tree.rates(p)
            kin.point_velocities(self.C, self.panels.body, self.tree.w, self.tree.u, self.vm_C)
            kin.point_velocities(self.M, self.panels.body, self.tree.w, self.tree.u, self.vm_M)
            self._vm_zero = False

    def wake_direction(self, v_air_O: np.ndarray) -> np.ndarray:
        if self.wake == "body":
            return np.array([-1.0, 0.0, 0.0])
        return v_air_O / np.linalg.norm(v_air_O)

    def _pg(self, d_inf: np.ndarray) -> float:
        return 0.0 if self.mach == 0.0 else 1.0 / np.sqrt(1.0 - self.mach**2) - 1.0

    def _build_aic(self, d_wake: np.ndarray, d_inf: np.ndarray) -> None:
        """AIC and its LU factors; marks the induced-velocity matrices stale."""
        k = self._pg(d_inf)
        if k == 0.0:
            C, nrm, M, V, dw = self.C, self.normal, self.M, self.V, d_wake
        else:
            # Prandtl-Glauert: incompressible problem on the geometry stretched by 1/beta
            # along the freestream; normals transform covariantly (n' = n + k (n.d) d).
            def st(X):
                return X + k * (X @ d_inf)[:, None] * d_inf[None, :]

            C, nrm, M = st(self.C), st(self.normal), st(self.M)
            V = np.ascontiguousarray(st(self.V.T).T)
            dw = d_wake + k * (d_wake @ d_inf) * d_inf
            dw = dw / np.linalg.norm(dw)
        self._w_pending = True
        fr = self._frame
        K.wake_setup(
            np.ascontiguousarray(dw, dtype=float), C, nrm, M, V, self.A, self.B, tuple(fr)
        )
        self._lat = self._lat._replace(ncomp=2 if k == 0.0 else 3)
        K.lattice_aic(
            fr.C_w, fr.n_w, fr.V_w, self._rptr, self._rvtx, self.core, self._aic, self._work
        )
        if self.n >= self.mixed_min_n:
            if self._lu32 is None:
                self._lu32 = np.empty((self.n, self.n), dtype=np.float32)
            self._anorm = K.aic_to_single(self._aic, self._lu32)
            if not self._factor(self._lu32, sgetrf):
                self._factor(self._aic, dgetrf)  # exactly singular in single precision
        else:
            self._factor(self._aic, dgetrf)
        self._d_mat = d_wake.copy()
        self._dinf_mat = d_inf.copy()
        self._mach_mat = self.mach
        self.n_matrix_builds += 1

    def _pg_current(self, d_inf: np.ndarray) -> bool:
        """With Prandtl-Glauert the matrices also depend on the freestream direction
        (the stretch), not only on the wake direction: same test as for the wake."""
        if self.mach == 0.0:
            return True
        if self.wake_tol == 0.0:
            return bool(np.array_equal(d_inf, self._dinf_mat))
        return float(np.linalg.norm(d_inf - self._dinf_mat)) <= self.wake_tol

    def _factor(self, a: np.ndarray, getrf) -> bool:
        """LU factors of AIC^T in place in the C-order AIC copy ``a``; False if singular.

        The column-major view of ``a`` is AIC^T, so LAPACK works in place (no
        copy); the solve kernel solves with the transpose. Also fills the
        inverted 8 x 8 diagonal blocks for the blocked triangular solves.
        """
        with blas_threads(self.blas_threads):
            lu, self._piv, info = getrf(a.T, overwrite_a=1)
        if info < 0:
            raise RuntimeError(f"LAPACK getrf: illegal argument {-info}")
        if not np.may_share_memory(lu, a):  # the LAPACK wrapper copied: keep its result
            a[...] = lu.T
        # with single-precision factors the solve refines against the double AIC
        self._fac, self._lu = a, a.T
        self._ref = self._aic if a.dtype == np.float32 else _EMPTY2
        self._factors = Factors(
            a, self._Df, self._Db, self._piv, self._ref, self._anorm, self._vec
        )
        K.lu_block_inverses(a, self._Df, self._Db)
        if info > 0 and a.dtype == np.float64:
            warnings.warn(
                f"Diagonal number {info} is exactly zero. Singular AIC matrix.",
                LinAlgWarning,
                stacklevel=4,
            )
        return info == 0

    def _build_matrices(self, d_wake: np.ndarray, d_inf: np.ndarray) -> None:
        """AIC, its LU factors and the induced-velocity matrices at the bound midpoints."""
        self._build_aic(d_wake, d_inf)
        self._kernel(2, np.empty(self.n), _ZERO3, _ZERO3, _ZERO3, self.rho, d_inf)

    def _kernel(self, mode, gamma, V_b, omega_b, wind_b, rho, d_inf):
        """Run :func:`~morphgym.aero.kernels.lattice_solve` (mode 0, 1 or 2, see there)."""
        n = self.n
        F = np.empty((n, 3))
        dp = np.empty(n)
        Fp = np.empty((self.n_planforms, 3))
        Mp = np.empty((self.n_planforms, 3))
        FM = np.empty((2, 3))
        # the fields of a Flight and a Loads (plain tuples: see __init__)
        flight = (V_b, omega_b, wind_b, rho, self._pg(d_inf), d_inf)
        loads = (gamma, F, dp, Fp, Mp, FM)

        def run(mode):
            return K.lattice_solve(
                mode, tuple(self._lat), tuple(self._frame), tuple(self._factors),
                tuple(self._posed), tuple(self._props), self.vm_C, self.vm_M, flight, loads,
            )  # fmt: skip

        status = run(mode)
        if status < 0:  # mixed-precision refinement failed: refactor in double, redo
            self._factor(self._aic, dgetrf)
            run(0)
        self.n_refinements = max(status, 0)
        self._w_pending = False
        return F, dp, Fp, Mp, FM

    def matrices_current(self, d_wake: np.ndarray) -> bool:
        if self._d_mat is None or self._mach_mat != self.mach:
            return False
        if self.wake_tol == 0.0:
            return bool(np.array_equal(d_wake, self._d_mat))
        return float(np.linalg.norm(d_wake - self._d_mat)) <= self.wake_tol

    # ------------------------------------------------------------------ solve
    def solve(self, V_b, omega_b, q=None, p=None, wind_b=None, rho=None) -> AeroLoads:
        """Loads for body velocity V_b (m/s), rates omega_b (rad/s), morph q, p.

        ``q`` None keeps the current shape (the reference shape on the first call);
        ``p`` None means zero morphing rates. ``wind_b`` is the wind (air velocity
        over ground) in body axes, m/s.
        """
        if q is not None:
            self.set_shape(q, p)
        elif self._q_geom is None:
            self.set_shape(self.aircraft.q_reference, p)
        else:
            self._set_rates(p)  # current shape; rates p (None: at rest)
        V_b = np.asarray(V_b, dtype=float)
        omega_b = np.asarray(omega_b, dtype=float)
        wind_b = _ZERO3 if wind_b is None else np.asarray(wind_b, dtype=float)
        rho = self.rho if rho is None else _check_rho(rho)
        v_air_O = wind_b - V_b
        speed = math.sqrt(v_air_O @ v_air_O)
        if not speed > 0.0:
            raise ValueError("airspeed at O is zero: the lattice needs a freestream")
        d_inf = v_air_O / speed
        d_wake = self.wake_direction(v_air_O)
        if not self.matrices_current(d_wake) or not self._pg_current(d_inf):
            self._build_aic(d_wake, d_inf)
        gamma = np.empty(self.n)
        F, dp, Fp, Mp, FM = self._kernel(
            1 if self._w_pending else 0, gamma, V_b, omega_b, wind_b, rho, d_inf
        )
        self.n_solves += 1
        return AeroLoads(
            F_b=FM[0],
            M_b=FM[1],
            gamma=gamma,
            F_panel=F,
            dp=dp,
            F_planform=Fp,
            M_planform=Mp,
            v_air_O=v_air_O,
        )


def _check_rho(rho) -> float:
    r = float(rho)
    if not (np.isfinite(r) and 0.0 < r <= 10.0):
        raise ValueError(f"rho={rho!r} kg/m^3: must be finite and in (0, 10]")
    return r


def _check_mach(mach) -> float:
    m = float(mach)
    if not (np.isfinite(m) and 0.0 <= m < 0.7):
        raise ValueError(
            f"mach={mach!r}: Prandtl-Glauert correction valid for 0 <= mach < 0.7 only"
        )
    return m
