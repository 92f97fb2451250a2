"""Exact quadratic load basis of a frozen lattice geometry.

For a fixed shape and wake direction the vortex lattice is linear in the
boundary-condition inputs ``x = [u_b (3), omega_b (3), p (n)]`` (air-relative
velocity of O ``u_b = V_b - wind_b`` in m/s, body rates in rad/s, morph rates
in rad/s): the circulations are linear in x, and the Kutta-Joukowski loads
``F_j = rho Gamma_j (v_loc_j x l_j)`` are then a quadratic form in x,

    F_b = x^T QF x,    M_b = x^T QM x   (QF, QM: (3, K, K), K = 6 + n),

plus the parasite drag ``0.5 rho cd0_j A_j |v_j| v_j`` (not quadratic; it is
evaluated per panel from its own linear velocity map). :func:`direct_basis`
builds it from the influence matrices (K circulation solves and the induced
velocities they cause); it reproduces
:meth:`~morphgym.aero.vlm.VortexLattice.solve` to round-off (the tests check
1e-9 relative, and against an identification by polarisation of ordinary
solves) for every x, at a few microseconds per evaluation instead of an
O(N^2) back-substitution and induced-velocity product.

Valid only while the shape (and, for ``wake="freestream"``, the wake
direction) is the one it was built for: :class:`AeroBasisCache` tracks that.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.linalg import lu_factor, lu_solve

from morphgym.aero import kernels as K
from morphgym.aero.vlm import blas_threads
from morphgym.geometry import kinematics as kin


@njit(cache=True)
def basis_loads(QF, QM, x, Jp, cA, Mp):
    """Loads (F_b, M_b) from the quadratic basis plus per-panel parasite drag.

    QF, QM: (3, K, K) symmetric; x: (K,) = [u_b, omega_b, p]; Jp: (3, n, P) maps
    p -> morphing part of v_air at the parasite panels' midpoints Mp (3, P), where
    v_air = -u_b + Mp x omega_b + Jp p; cA: (P,) 0.5 rho cd0 area. Coordinates
    first (3, P) so that the per-panel loop vectorises.
    """
    F = np.empty(3)
    M = np.empty(3)
    basis_loads_into(QF, QM, x, Jp, cA, Mp, F, M)
    return F, M


@njit(cache=True)
def basis_loads_into(QF, QM, x, Jp, cA, Mp, F, M):
    """:func:`basis_loads` writing F_b, M_b (3,) in place."""
    basis_loads_ws(QF, QM, x, Jp, cA, Mp, F, M, np.empty((4, cA.shape[0])))


@njit(cache=True)
def basis_loads_ws(QF, QM, x, Jp, cA, Mp, F, M, f):
    """:func:`basis_loads_into` with the panels' scratch f (4, P) passed in: no heap
    allocation (the compiled path's right-hand side calls it at every stage). Reads
    only the upper triangles (a <= b) of QF and QM."""
    K = x.shape[0]
    # half of the symmetric form, over the non-zero inputs only (a held shape has no
    # morph rates)
    F0 = F1 = F2 = 0.0
    M0 = M1 = M2 = 0.0
    for a in range(K):
        xa = x[a]
        if xa == 0.0:
            continue
        r0 = 0.5 * QF[0, a, a] * xa
        r1 = 0.5 * QF[1, a, a] * xa
        r2 = 0.5 * QF[2, a, a] * xa
        s0 = 0.5 * QM[0, a, a] * xa
        s1 = 0.5 * QM[1, a, a] * xa
        s2 = 0.5 * QM[2, a, a] * xa
        for b in range(a + 1, K):
            xb = x[b]
            if xb == 0.0:
                continue
            r0 += QF[0, a, b] * xb
            r1 += QF[1, a, b] * xb
            r2 += QF[2, a, b] * xb
            s0 += QM[0, a, b] * xb
            s1 += QM[1, a, b] * xb
            s2 += QM[2, a, b] * xb
        F0 += xa * r0
        F1 += xa * r1
        F2 += xa * r2
        M0 += xa * s0
        M1 += xa * s1
        M2 += xa * s2
    P0, P1, P2, P3, P4, P5 = _parasite(x, Mp, cA, Jp, f)
    F[0] = 2.0 * F0 + P0
    F[1] = 2.0 * F1 + P1
    F[2] = 2.0 * F2 + P2
    M[0] = 2.0 * M0 + P3
    M[1] = 2.0 * M1 + P4
    M[2] = 2.0 * M2 + P5


@njit(cache=True)
def _parasite(x, Mp, cA, Jp, f):
    """Parasite drag 0.5 rho cd0 A |v| v and its moment about O at the panels Mp (3, P),
    v = -u_b + Mp x omega_b + Jp p (the Jp pass only for morph rates that are not 0).

    The panel velocities are formed in passes without reductions (they vectorise) and
    the drag is summed in one serial pass. No fastmath: a reassociated (vectorised)
    sum would depend on where the compiler inlines this, and the batched env's rows
    must equal single steps bit for bit. f (4, P): scratch, rows the panel velocity,
    then its drag scale cA |v|."""
    P = cA.shape[0]
    n = Jp.shape[1]
    u0, u1, u2 = x[0], x[1], x[2]
    w0, w1, w2 = x[3], x[4], x[5]
    X, Y, Z = Mp[0], Mp[1], Mp[2]
    for j in range(P):
        f[0, j] = Y[j] * w2 - Z[j] * w1 - u0
        f[1, j] = Z[j] * w0 - X[j] * w2 - u1
        f[2, j] = X[j] * w1 - Y[j] * w0 - u2
    for i in range(n):
        pi = x[6 + i]
        if pi == 0.0:
            continue
        for c in range(3):
            for j in range(P):
                f[c, j] += Jp[c, i, j] * pi
    # the square roots in a pass of their own: it vectorises, the summing pass cannot
    for j in range(P):
        a, b, c = f[0, j], f[1, j], f[2, j]
        f[3, j] = cA[j] * np.sqrt(a * a + b * b + c * c)
    F0 = F1 = F2 = 0.0
    M0 = M1 = M2 = 0.0
    for j in range(P):
        s = f[3, j]
        a = f[0, j] * s
        b = f[1, j] * s
        c = f[2, j] * s
        F0 += a
        F1 += b
        F2 += c
        M0 += Y[j] * c - Z[j] * b
        M1 += Z[j] * a - X[j] * c
        M2 += X[j] * b - Y[j] * a
    return F0, F1, F2, M0, M1, M2


@njit(cache=True)
def _basis_rhs(C, nrm, JC):
    """(N, K) right-hand sides of eq. 1 per unit input: rhs_i = -n_i . v_air(C_i) with
    v_air = -u + C x omega - J_C p, i.e. [n, C x n, J_C^T n]."""
    N = C.shape[0]
    n = JC.shape[2]
    R = np.empty((N, 6 + n))
    for i in range(N):
        n0, n1, n2 = nrm[i, 0], nrm[i, 1], nrm[i, 2]
        c0, c1, c2 = C[i, 0], C[i, 1], C[i, 2]
        R[i, 0], R[i, 1], R[i, 2] = n0, n1, n2
        R[i, 3] = c1 * n2 - c2 * n1
        R[i, 4] = c2 * n0 - c0 * n2
        R[i, 5] = c0 * n1 - c1 * n0
        for k in range(n):
            R[i, 6 + k] = n0 * JC[i, 0, k] + n1 * JC[i, 1, k] + n2 * JC[i, 2, k]
    return R


@njit(cache=True)
def _air_maps(M, JM):
    """(N, 3, K) maps GM with v_air(M_j) = -GM_j x: [I, -[M]x, J_M]."""
    N = M.shape[0]
    n = JM.shape[2]
    GM = np.zeros((N, 3, 6 + n))
    for j in range(N):
        GM[j, 0, 0] = 1.0
        GM[j, 1, 1] = 1.0
        GM[j, 2, 2] = 1.0
        GM[j, 0, 4] = M[j, 2]
        GM[j, 0, 5] = -M[j, 1]
        GM[j, 1, 3] = -M[j, 2]
        GM[j, 1, 5] = M[j, 0]
        GM[j, 2, 3] = M[j, 1]
        GM[j, 2, 4] = -M[j, 0]
        for a in range(3):
            for k in range(n):
                GM[j, a, 6 + k] = JM[j, a, k]
    return GM


@njit(cache=True)
def _kj_quadratic(G, WG, GM, A, B, M, rho):
    """Symmetric Kutta-Joukowski quadratic forms QF, QM (3, K, K):
    F = rho sum_j (G_j . x) ((WG_j - GM_j) x) x l_j, M = sum_j m_j x F_j."""
    N, K = G.shape
    QF = np.zeros((3, K, K))
    QM = np.zeros((3, K, K))
    T = np.empty((3, K))
    S = np.empty((3, K))
    for j in range(N):
        l0, l1, l2 = B[j, 0] - A[j, 0], B[j, 1] - A[j, 1], B[j, 2] - A[j, 2]
        m0, m1, m2 = M[j, 0], M[j, 1], M[j, 2]
        for b in range(K):
            v0 = WG[j, 0, b] - GM[j, 0, b]
            v1 = WG[j, 1, b] - GM[j, 1, b]
            v2 = WG[j, 2, b] - GM[j, 2, b]
            t0 = v1 * l2 - v2 * l1
            t1 = v2 * l0 - v0 * l2
            t2 = v0 * l1 - v1 * l0
            T[0, b], T[1, b], T[2, b] = t0, t1, t2
            S[0, b] = m1 * t2 - m2 * t1
            S[1, b] = m2 * t0 - m0 * t2
            S[2, b] = m0 * t1 - m1 * t0
        for a in range(K):
            ga = rho * G[j, a]
            if ga == 0.0:
                continue
            for c in range(3):
                for b in range(K):
                    QF[c, a, b] += ga * T[c, b]
                    QM[c, a, b] += ga * S[c, b]
    for c in range(3):
        for a in range(K):
            for b in range(a + 1, K):
                f = 0.5 * (QF[c, a, b] + QF[c, b, a])
                QF[c, a, b] = f
                QF[c, b, a] = f
                g = 0.5 * (QM[c, a, b] + QM[c, b, a])
                QM[c, a, b] = g
                QM[c, b, a] = g
    return QF, QM


def direct_basis(vlm, q, rho):
    """Quadratic load basis (QF, QM, Jp, cA, Mp) of ``vlm`` at shape q, body wake.

    Built from the influence matrices: circulations G = AIC^-1 R for the K unit
    inputs, local velocities (W G - G_M) at the bound midpoints, and the
    Kutta-Joukowski quadratic forms. Agrees to round-off with an identification
    from ordinary lattice solves (``tests/validation/test_fast_path.py``).
    """
    n = vlm.aircraft.n_morph
    vlm.set_shape(q, np.zeros(n))
    C, M, A, B, nrm = vlm.C, vlm.M, vlm.A, vlm.B, vlm.normal
    N = C.shape[0]
    d = np.array([-1.0, 0.0, 0.0])
    aic = np.empty((N, N))
    K.aic_matrix(C, nrm, A, B, d, vlm.core, aic)
    Wx, Wy, Wz = np.empty((N, N)), np.empty((N, N)), np.empty((N, N))
    K.velocity_matrices(M, A, B, d, vlm.core, Wx, Wy, Wz)
    body = vlm.panels.body
    JC = kin.point_jacobian(C, body, vlm.tree.Om, vlm.tree.c)  # (N, 3, n)
    JM = kin.point_jacobian(M, body, vlm.tree.Om, vlm.tree.c)
    R = _basis_rhs(C, nrm, JC)
    with blas_threads(vlm.blas_threads):  # OpenBLAS threads cost more than they save here
        G = lu_solve(lu_factor(aic, overwrite_a=True, check_finite=False), R, check_finite=False)
        WG = np.stack((Wx @ G, Wy @ G, Wz @ G), axis=1)  # induced velocities per input (N, 3, K)
    GM = _air_maps(M, JM)
    QF, QM = _kj_quadratic(G, WG, GM, A, B, M, rho)
    ps = vlm.panels
    sel = ps.cd0 > 0.0
    Jp = np.ascontiguousarray(-JM[sel].transpose(1, 2, 0))  # (3, n, P)
    cA = np.ascontiguousarray(0.5 * rho * ps.cd0[sel] * ps.area[sel])
    Mp = np.ascontiguousarray(M[sel].T)  # (3, P)
    return QF, QM, Jp, cA, Mp


class AeroBasis:
    """The quadratic basis of ``vlm`` at a frozen shape (see module docstring)."""

    def __init__(self, vlm, rho: float):
        self.vlm = vlm
        self.rho = float(rho)
        self.q = None

    def build(self, q) -> None:
        """Build QF, QM and the parasite maps at morph shape q (rad); body wake, mach 0."""
        q = np.asarray(q, dtype=float)
        self.QF, self.QM, self.Jp, self.cA, self.Mp = direct_basis(self.vlm, q, self.rho)
        self.q = q.copy()

    def loads(self, x: np.ndarray):
        return basis_loads(self.QF, self.QM, x, self.Jp, self.cA, self.Mp)


class AeroBasisCache:
    """Chooses between an ordinary lattice solve and the frozen-shape basis.

    A basis is built once the same shape has been asked for ``patience``
    times in a row (it costs about as much as a lattice rebuild, so it is not
    built while the wings move or settle), and used while the shape stays
    bit-for-bit the same. Body wake only (the matrices
    then depend on the shape alone); with a freestream wake every call goes
    to the lattice.
    """

    def __init__(self, vlm, rho: float, patience: int = 4):
        self.vlm = vlm
        self.patience = int(patience)
        self._repeats = 0
        self.enabled = vlm.wake == "body" and vlm.mach == 0.0  # direct_basis assumes both
        self.basis = AeroBasis(vlm, rho) if self.enabled else None
        self._last_qb = None  # bytes of the last shape asked for, and of the basis' shape
        self._basis_qb = None
        self.n_basis_builds = 0
        self.n_basis_evals = 0

    def loads(self, q, p, u_b, omega_b):
        """(F_b, M_b) for shape q, rates p, air-relative velocity u_b and body rates."""
        if self.enabled:
            qb = q.tobytes()  # exact shape match (cheaper than np.array_equal)
            if self._basis_qb == qb:
                self.n_basis_evals += 1
                return self.basis.loads(np.concatenate((u_b, omega_b, p)))
            if self._last_qb == qb:
                self._repeats += 1
                if self._repeats >= self.patience:
                    self.basis.build(q)
                    self._basis_qb = qb
                    self.n_basis_builds += 1
                    self.n_basis_evals += 1
                    return self.basis.loads(np.concatenate((u_b, omega_b, p)))
            else:
                self._last_qb = qb
                self._repeats = 0
        L = self.vlm.solve(u_b, omega_b, q, p, rho=self.basis.rho if self.basis else None)
        return L.F_b, L.M_b
