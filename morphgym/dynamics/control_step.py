"""A whole control step in one compiled call, with the tabulated moving-shape aero.

Each RK4 substep takes the load basis at its predicted mid-step shape
``q + h/2 p + h^2/8 pdot`` (as :mod:`morphgym.dynamics.fast`) from the
precomputed table of :mod:`morphgym.aero.table` instead of building it, so
the cost of a step does not depend on how the wings move. The equations of
motion, the RK4 stages, the hard stops and the envelope check are those of
:mod:`morphgym.dynamics.fast` (its kernels are called, not copied).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import get_thread_id, njit, prange

from morphgym.aero.table import packed_size
from morphgym.dynamics.eom import eom_diag_into
from morphgym.dynamics.fast import (
    FastPath,
    _table_basis_at,
    control_step,
    rhs_into,
    step_scratch,
)
from morphgym.dynamics.mass import mass_scratch_rows
from morphgym.dynamics.records import (
    EMPTY_TABLE,
    TABLE,
    Actuators,
    AeroSource,
    Basis,
    Environment,
    Limits,
    MassArrays,
    MassTerms,
    Scratch,
    Segment,
    StepModel,
    Table,
    Thrust,
    Workspace,
    empty_segment,
)


@njit(cache=True)
def table_diag_into(y, qc, thr, model, src, scr, out):
    """The diagnostics of state y from the table's basis at y's own shape: out (10, 3)
    rows M1..M4, F1..F4 (N m, N, body axes), F_aero_b (N), M_aero_b (N m).

    The basis is left in src.basis and marked as that of y's shape, so that a held
    shape's next step reuses it (:func:`~morphgym.dynamics.fast.control_step`)."""
    n = qc.shape[0]
    basis = src.basis
    if basis.on:
        for i in range(n):
            scr.qmid[i] = y[13 + i]
        _table_basis_at(scr.qmid, src, scr)
    ydot = scr.ks[0]
    ws = scr.ws
    J = rhs_into(y, qc, thr, model.act, model.thrust, model.mass, basis, model.env,
                 (scr.X, scr.Jo), ws, ydot)  # fmt: skip
    vec = ws.vec
    terms = MassTerms(model.mass.m_tot, J, ws.Jdot, vec[0], vec[1], vec[2], vec[3], vec[4])
    eom_diag_into(terms, y[7:10], y[10:13], ydot[7:10], ydot[10:13], out)
    for a in range(3):
        out[8, a] = ws.loads[0, a]
        out[9, a] = ws.loads[1, a]


@njit(cache=True, inline="always")
def control_step_diag(y, qc, thr, h, n_sub, model, src, scr, diag_on, out):
    """:func:`~morphgym.dynamics.fast.control_step`, then (diag_on) :func:`table_diag_into`
    at the state reached: the env's physics in one compiled call. Returns (status,
    substeps done)."""
    code, done = control_step(y, qc, thr, h, n_sub, model, src, scr)
    if diag_on:
        table_diag_into(y, qc, thr, model, src, scr, out)
    return code, done


class TableStepper:
    """The compiled control step of one Simulator (integrator="rk4") with table aero.

    Args:
        sim: a :class:`~morphgym.sim.Simulator` with ``integrator="rk4"`` (its dt is
            the RK4 substep; the compiled path's flat arrays are taken from it).
        table: an :class:`~morphgym.aero.table.AeroTable` of the same aircraft and
            mesh (default: the cached one for ``mesh``).
    """

    def __init__(self, sim, table=None, mesh="coarse", fp=None):
        from morphgym.aero.table import AeroTable

        fp = sim.fast if fp is None else fp
        if fp is None:
            raise ValueError("TableStepper needs Simulator(integrator='rk4', fast=True)")
        self.sim = sim
        self.fp = fp
        self.n = sim.ac.n_morph
        self.h = float(sim.dt)
        K = 6 + self.n
        if fp.aero_on:
            self.table = table or AeroTable.for_aircraft(sim.ac, mesh)
            if self.table.meta.get("lattice") != AeroTable.lattice_digest(
                sim.vlm, self.table.meta["tol"], self.table.meta["n0"]
            ):
                raise ValueError(
                    f"mesh={mesh!r}: the table is not that of the Simulator's lattice (pass "
                    "the mesh the Simulator was made with)"
                )
            self.rho = float(sim.config.rho)
            P = self.table.cA1.shape[0]
            # the table's own panel order (AeroTable.perm); QF, QM: upper triangles
            self.aero = Basis(
                np.zeros((3, K, K)), np.zeros((3, K, K)), np.zeros((3, self.n, P)),
                self.rho * self.table.cA1_eval, np.zeros((3, P)), True,
            )  # fmt: skip
            self.tab = Table(*self.table.arrays)
        else:
            self.table = None
            self.rho = 0.0
            self.aero = fp._aero
            self.tab = EMPTY_TABLE
        # the table's aero source: its basis and the shape it holds (kept between calls)
        self.src = AeroSource(TABLE, self.aero, self.tab, self.rho, np.zeros(self.n + 1),
                              empty_segment(self.aero, self.n), 0.0)  # fmt: skip
        self.scr = step_scratch(self.n, fp.mass.parent.shape[0] + 1, self.aero.cA.shape[0],
                                fp.mass.X0.shape[0], packed_size(K))  # fmt: skip

    def step_diag(self, y, qc, thr, n_sub, out, diag_on=True):
        """:meth:`step` and, with ``diag_on``, the diagnostics at the state reached into
        out (10, 3) (:func:`table_diag_into`); returns (status, steps done)."""
        return control_step_diag(y, qc, float(thr), self.h, int(n_sub), self.fp.model, self.src,
                                 self.scr, bool(diag_on), out)  # fmt: skip

    def step(self, y, qc, thr, n_sub, h=None):
        """Advance y (ny,) in place by n_sub RK4 steps of h (default: the Simulator's
        dt); returns (status, steps done)."""
        h = self.h if h is None else float(h)
        return control_step(y, qc, float(thr), h, int(n_sub), self.fp.model, self.src, self.scr)


@njit(cache=True, parallel=True)
def table_steps_batch(Y, QC, THR, h, n_sub, model, src, B, out, diag_on, D):
    """:func:`control_step_diag` for N aircraft at once (rows of Y (N, ny), QC (N, n), THR
    (N,)), in parallel over the rows; out (N, 2) int64 receives each row's (status,
    substeps done), D (N, 10, 3) its diagnostics (diag_on).

    model, src: the single step's records (src of kind TABLE); B = :func:`batch_buffers`:
    the scratch (aero basis, mass cache, RK4 stages) of each numba thread, which runs
    its rows one after another. A row's arithmetic is exactly that of a single
    :class:`TableStepper`: no scratch carries anything from one row to the next but the
    basis of the last shape, which is that shape's."""
    # a parallel loop captures plain tuples of arrays and scalars, not records: the
    # records travel as such and each row builds its own from them
    act, thrust, m12, env, limits = model.act[:], model.thrust[:], model.mass[:12], \
        model.env[:], model.limits[:]  # fmt: skip
    bm0, bm1, bm2 = model.mass.bm
    table, rho, cA, seg = src.table[:], src.rho, src.basis.cA, src.seg[:]
    for k in prange(Y.shape[0]):
        model_k = model_of(act, thrust, m12, bm0, bm1, bm2, env, limits)
        src_k, scr_k = thread_scratch(B, get_thread_id(), table, rho, cA, seg)
        c, d = control_step_diag(Y[k], QC[k], THR[k], h, n_sub, model_k, src_k, scr_k, diag_on,
                                 D[k])  # fmt: skip
        out[k, 0] = c
        out[k, 1] = d


def batch_buffers(N, n, L, ny, K, P, nb):
    """The scratch of :func:`table_steps_batch` and the batched env's kernel for N numba
    threads (:func:`thread_scratch` picks a thread's; nb bodies). Per thread, not per
    row: the rows' arithmetic needs no memory of its own between steps, and 64 rows'
    scratch (~30 KB each) would not stay in the cores' caches between vector steps."""
    z = np.zeros
    return (
        z((N, 3, K, K)), z((N, 3, K, K)), z((N, 3, n, P)), z((N, 3, P)),
        z((N, L, 3)), z((N, 3, 3)), z((N, n)), z((N, 5, 3)), z((N, 3, 3)), z((N, 3, 3)),
        z((N, 6 + n)), z((N, 4, 3)),
        z((N, mass_scratch_rows(nb), 3)), z((N, 4, P)),
        z((N, n), dtype=np.uint8),
        z((N, 5, ny)), z((N, ny)), z((N, n, 4)), z((N, n), dtype=np.int64),
        z((N, packed_size(K)), dtype=np.float32), z((N, n)), z((N, n + 1)), z((N, n)),
    )  # fmt: skip


@njit(cache=True)
def model_of(act, thrust, m12, bm0, bm1, bm2, env, limits):
    """The StepModel of its records' fields as plain tuples (m12: MassArrays but its body
    moments bm0, bm1, bm2), inside a parallel loop."""
    mass = MassArrays(m12[0], m12[1], m12[2], m12[3], m12[4], m12[5], m12[6], m12[7], m12[8],
                      m12[9], m12[10], m12[11], (bm0, bm1, bm2))  # fmt: skip
    return StepModel(
        Actuators(act[0], act[1], act[2], act[3], act[4]),
        Thrust(thrust[0], thrust[1], thrust[2], thrust[3]), mass,
        Environment(env[0], env[1], env[2], env[3]),
        Limits(limits[0], limits[1], limits[2], limits[3], limits[4], limits[5]),
    )  # fmt: skip


@njit(cache=True)
def thread_scratch(B, t, table, rho, cA, seg):
    """(src, scr) of :func:`control_step_diag` from row t of the :func:`batch_buffers` B
    (thread t's scratch): the TABLE source with thread t's basis, and its Scratch; table
    and seg: the Table's and the Segment's fields as plain tuples."""
    table = Table(table[0], table[1], table[2], table[3], table[4], table[5], table[6], table[7],
                  table[8], table[9])  # fmt: skip
    seg = Segment(seg[0], seg[1], seg[2], seg[3], seg[4], seg[5])
    (QF, QM, Jp, Mp, X, Jo, pd0, vec, Jdot, C, x, loads, mscr, pscr, need, ks, yn, W, J0, acc,
     qmid, last, pd) = B  # fmt: skip
    src = AeroSource(TABLE, Basis(QF[t], QM[t], Jp[t], cA, Mp[t], True), table, rho, last[t], seg,
                     0.0)  # fmt: skip
    ws = Workspace(pd0[t], vec[t], Jdot[t], C[t], x[t], loads[t], mscr[t], pscr[t], need[t])
    scr = Scratch(ws, ks[t], yn[t], (W[t], J0[t], acc[t]), qmid[t], pd[t], X[t], Jo[t])
    return src, scr


class BatchTableStepper:
    """N aircraft of one Simulator's model stepped together (numba threads over rows).

    Row k's trajectory is bit for bit that of a single :class:`TableStepper` given
    the same inputs (the scratch is per numba thread, see :func:`batch_buffers`).
    Shared: the model, the table, the wind (no per-row turbulence) and the envelope.
    """

    def __init__(self, sim, n_envs, table=None, mesh="coarse"):
        single = TableStepper(sim, table, mesh)
        if not single.aero[5]:
            raise ValueError("BatchTableStepper needs aero on")
        self.single = single
        self.N = int(n_envs)
        if self.N < 1:
            raise ValueError(f"n_envs={n_envs!r}: must be >= 1")
        fp = single.fp
        n = single.n
        K = 6 + n
        L, P, nb = fp.mass.X0.shape[0], single.table.cA1.shape[0], fp.mass.parent.shape[0] + 1
        # one scratch per numba thread (thread ids stay below NUMBA_NUM_THREADS)
        self.B = batch_buffers(numba.config.NUMBA_NUM_THREADS, n, L, 14 + 2 * n, K, P, nb)
        self.out = np.zeros((self.N, 2), dtype=np.int64)
        self.diag = np.zeros((self.N, 10, 3))

    def step(self, Y, QC, THR, n_sub, diag_on=False):
        """Advance the rows of Y (N, ny) in place; returns (codes, steps done) (N,).
        With ``diag_on``, :attr:`diag` (N, 10, 3) receives each row's diagnostics
        (:func:`table_diag_into`)."""
        s = self.single
        table_steps_batch(Y, QC, THR, s.h, int(n_sub), s.fp.model, s.src, self.B, self.out,
                          bool(diag_on), self.diag)  # fmt: skip
        return self.out[:, 0], self.out[:, 1]


class TableFastPath(FastPath):
    """The compiled RK4 path with the tabulated aero (``aero="table"``).

    Every step, held or moving, takes the table's basis at its mid-step shape
    (:func:`~morphgym.dynamics.fast.control_step`); no lattice basis is built after the
    table exists.
    The diagnostics use the table's basis at the state's own shape. The parent
    :class:`~morphgym.dynamics.fast.FastPath` (exact bases at knots) is the
    ``aero="exact"`` path.
    """

    def __init__(self, sim, table=None, mesh="coarse"):
        super().__init__(sim)
        self.stepper = TableStepper(sim, table, mesh, fp=self)
        self.table = self.stepper.table
        self.n_table_evals = 0

    def _build(self, q):
        if not self.aero_on:
            return self._aero
        # the compiled step's layout (panel order, upper triangles): sim.step on this
        # path equals the env's compiled step bit for bit
        QF, QM, Jp, cA, Mp = self.table.basis_eval(q, self.rho)
        return Basis(QF, QM, Jp, cA, Mp, True)

    def advance(self, y, qc, thr, h, n_steps):
        """As :meth:`FastPath.advance`: (y, steps done, code 0 / 3 / 4)."""
        y = np.array(y, dtype=float)
        # h differs from dt when a run's output interval is not a multiple of dt
        code, done = self.stepper.step(y, np.asarray(qc, dtype=float), thr, n_steps, h)
        return y, done, code


# ------------------------------------------------------------------ packed arguments
# Calling a compiled function from Python type-checks and unboxes every array it is
# given (about 0.3 us each on this machine); the control step's model is ~37 arrays.
# Packed, it is five: float64, int64, uint8 and float32 data and an int64 layout, from
# which pack_unpack rebuilds the same tuples inside the compiled code (views, no copies).
def pack_step_model(stepper) -> tuple:
    """(F, Ix, U8, T32, meta, S): the compiled step's model of a :class:`TableStepper`
    (the StepModel, the table and a basis scratch of its own, the last-shape record,
    and the step's Scratch) packed
    for :func:`unpack_step_model`. The wind is not in it: the callers pass their own
    (so that a changed wind needs no repacking)."""
    fp = stepper.fp
    act, thrust, mass, env, envl = fp.model
    parent, axis, hinge, gains, X0, body, m, coupled, delta, m_tot, J_ref, model, bm = mass
    nodes, noff, T, pairs, poff, umap, pptr, PT, ptoff, Mp0 = stepper.tab
    QF, QM, Jp, cA, Mp, on = stepper.aero
    n = stepper.n
    L, P, ny = X0.shape[0], cA.shape[0], 14 + 2 * n
    fparts = [*act, thrust[2], thrust[3], axis, hinge, gains, X0, m, J_ref, bm[0], bm[1],
              bm[2], nodes, PT, Mp0, QF, QM, Jp, cA, Mp, env[0],
              np.zeros(n + 1), np.zeros(_scratch_floats(n, L, bm[0].shape[0], P, ny))]  # fmt: skip
    F = np.concatenate([np.ascontiguousarray(a, dtype=np.float64).ravel() for a in fparts])
    ints = (parent, body, noff, pairs, poff, umap, pptr, ptoff, np.zeros(n))
    Ix = np.concatenate([np.asarray(a, dtype=np.int64).ravel() for a in ints])
    U8 = np.concatenate([np.ascontiguousarray(coupled, dtype=np.uint8).ravel(),
                         np.zeros(n, dtype=np.uint8)])  # fmt: skip
    T32 = np.ascontiguousarray(T, dtype=np.float32)
    meta = np.array([n, parent.shape[0], L, bm[0].shape[0], QF.shape[1], P, nodes.shape[0],
                     pairs.shape[0], umap.shape[0], PT.shape[0], int(model), int(bool(on)),
                     *np.shape(coupled)], dtype=np.int64)  # fmt: skip
    S = np.array([thrust[0], thrust[1], delta, m_tot, float(env[2]), float(env[3]),
                  *[float(v) for v in envl], stepper.rho])  # fmt: skip
    return F, Ix, U8, T32, meta, S


def _scratch_floats(n, L, nb, P, ny):
    """Float64 scratch of the packed step: fast.workspace, RK4 stages, the new state,
    stencil weights, mid-step shape, pdot, and the mass cache (X, Jo)."""
    ws = n + 15 + 9 + 9 + (6 + n) + 12 + 3 * mass_scratch_rows(nb) + 4 * P
    return ws + 5 * ny + ny + 4 * n + n + n + 3 * L + 9


@njit(cache=True)
def _cut(F, o, k):
    return F[o : o + k], o + k


@njit(cache=True)
def unpack_step_model(F, Ix, U8, T32, meta, S, wind_e):
    """The records of :func:`pack_step_model` rebuilt as views: (StepModel with the
    given wind_e, the TABLE AeroSource, the Scratch of :func:`control_step_diag`; one
    stencil accumulator allocated here)."""
    n, nj, L, nb, K, P, nn, npair, numap, nPT, model, on, cr, cc = (
        meta[0], meta[1], meta[2], meta[3], meta[4], meta[5], meta[6], meta[7], meta[8],
        meta[9], meta[10], meta[11], meta[12], meta[13],
    )  # fmt: skip
    o = 0
    a0, o = _cut(F, o, n)
    a1, o = _cut(F, o, n)
    a2, o = _cut(F, o, n)
    a3, o = _cut(F, o, n)
    a4, o = _cut(F, o, n)
    dir_b, o = _cut(F, o, 3)
    point_b, o = _cut(F, o, 3)
    x, o = _cut(F, o, 3 * nj)
    axis = x.reshape((nj, 3))
    x, o = _cut(F, o, 3 * nj)
    hinge = x.reshape((nj, 3))
    x, o = _cut(F, o, nj * n)
    gains = x.reshape((nj, n))
    x, o = _cut(F, o, 3 * L)
    X0 = x.reshape((L, 3))
    m, o = _cut(F, o, L)
    x, o = _cut(F, o, 9)
    J_ref = x.reshape((3, 3))
    bm0, o = _cut(F, o, nb)
    x, o = _cut(F, o, 3 * nb)
    bm1 = x.reshape((nb, 3))
    x, o = _cut(F, o, 9 * nb)
    bm2 = x.reshape((nb, 3, 3))
    nodes, o = _cut(F, o, nn)
    PT, o = _cut(F, o, nPT)
    x, o = _cut(F, o, 3 * P)
    Mp0 = x.reshape((3, P))
    x, o = _cut(F, o, 3 * K * K)
    QF = x.reshape((3, K, K))
    x, o = _cut(F, o, 3 * K * K)
    QM = x.reshape((3, K, K))
    x, o = _cut(F, o, 3 * n * P)
    Jp = x.reshape((3, n, P))
    cA, o = _cut(F, o, P)
    x, o = _cut(F, o, 3 * P)
    Mp = x.reshape((3, P))
    g_e, o = _cut(F, o, 3)
    last, o = _cut(F, o, n + 1)
    # the step's scratch (_scratch_floats), views into F
    ny = 14 + 2 * n
    pdot, o = _cut(F, o, n)
    x, o = _cut(F, o, 15)
    vec = x.reshape((5, 3))
    x, o = _cut(F, o, 9)
    Jdot = x.reshape((3, 3))
    x, o = _cut(F, o, 9)
    C = x.reshape((3, 3))
    xin, o = _cut(F, o, 6 + n)
    x, o = _cut(F, o, 12)
    loads = x.reshape((4, 3))
    nm = mass_scratch_rows(nb)
    x, o = _cut(F, o, 3 * nm)
    mscr = x.reshape((nm, 3))
    x, o = _cut(F, o, 4 * P)
    pscr = x.reshape((4, P))
    x, o = _cut(F, o, 5 * ny)
    ks = x.reshape((5, ny))
    y_new, o = _cut(F, o, ny)
    x, o = _cut(F, o, 4 * n)
    W = x.reshape((n, 4))
    qmid, o = _cut(F, o, n)
    pd, o = _cut(F, o, n)
    x, o = _cut(F, o, 3 * L)
    Xc = x.reshape((L, 3))
    x, o = _cut(F, o, 9)
    Jo = x.reshape((3, 3))
    i = 0
    parent, i = _cut(Ix, i, nj)
    body, i = _cut(Ix, i, L)
    noff, i = _cut(Ix, i, n + 1)
    x, i = _cut(Ix, i, 2 * npair)
    pairs = x.reshape((npair, 2))
    poff, i = _cut(Ix, i, npair)
    umap, i = _cut(Ix, i, numap)
    pptr, i = _cut(Ix, i, n + 1)
    ptoff, i = _cut(Ix, i, n)
    J0, i = _cut(Ix, i, n)
    coupled = U8[: cr * cc].reshape((cr, cc))
    need = U8[cr * cc : cr * cc + n]
    ws = Workspace(pdot, vec, Jdot, C, xin, loads, mscr, pscr, need)
    tws = (W, J0, np.empty(3 * K * (K + 1), dtype=np.float32))
    scr = Scratch(ws, ks, y_new, tws, qmid, pd, Xc, Jo)
    act = Actuators(a0, a1, a2, a3, a4)
    thrust = Thrust(S[0], S[1], dir_b, point_b)
    mass = MassArrays(parent, axis, hinge, gains, X0, body, m, coupled, S[2], S[3], J_ref, model,
                      (bm0, bm1, bm2))  # fmt: skip
    env = Environment(g_e, wind_e, S[4] != 0.0, S[5] != 0.0)
    limits = Limits(S[6], S[7], S[8], S[9], S[10], S[11] != 0.0)
    basis = Basis(QF, QM, Jp, cA, Mp, on != 0)
    # the knot segment is not read by a TABLE source: views of the basis stand in for it
    seg = Segment(pd.reshape((1, n)), QF.reshape((1, 3, K, K)), QM.reshape((1, 3, K, K)),
                  Jp.reshape((1, 3, n, P)), cA, Mp.reshape((1, 3, P)))  # fmt: skip
    table = Table(nodes, noff, T32, pairs, poff, umap, pptr, PT, ptoff, Mp0)
    src = AeroSource(TABLE, basis, table, S[12], last, seg, 0.0)
    return StepModel(act, thrust, mass, env, limits), src, scr
