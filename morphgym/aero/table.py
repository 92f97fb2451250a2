"""Precomputed load-basis table over the morph box (moving-shape aero at table cost).

The exact quadratic load basis of a frozen lattice (:func:`~morphgym.aero.basis.
direct_basis`, ~0.65 ms per shape at 148 panels) is tabulated once per aircraft
and mesh, so that a moving shape costs an interpolation instead of a lattice
factorisation.

Structure (measured on the bundled gull wing, mesh "coarse"):

- A full 4-D tensor table at the spacing the gulls need (a few degrees, finer
  near a narrow feature where the knee folds) would hold ~10^5 bases.
  Instead the basis Q(q) is written as its second-order *cut* (anchored ANOVA)
  expansion around the aircraft's reference shape a::

      Q(q) ~ sum_{i<j} Q(q_i, q_j; a) - (n - 2) sum_i Q(q_i; a) + C(n-1, 2) Q(a)

  where Q(q_i, q_j; a) has every other variable at a. What it leaves out are
  the three- and four-variable interactions (left wing x right wing x
  ruddervon), 2e-3 of the peak loads over random shapes of the whole box
  (``bench/aero_table.py`` measures it). The one- and zero-variable terms are
  folded into the six two-variable tables, which are interpolated with tensor
  cubic Lagrange polynomials on per-variable node sets.
- The node set of each variable is refined adaptively: an interval is halved
  while the cubic interpolant at its midpoint departs from the exact basis
  there by more than ``tol`` of the peak loads along the cut (measured on
  flight-like inputs normalised by the span, see :func:`_probe_inputs`), and
  neighbouring intervals differ at most twofold. Nothing about the vehicle is
  fixed here: grids come from the aircraft's own basis.
- Parasite-drag maps (panel midpoints Mp and morph-rate Jacobian Jp) of a panel
  depend only on the morph variable that moves its planform, so they are
  exact one-variable tables; the build refuses an aircraft whose panels are
  moved by more than one morph variable.
- Q is linear in the air density, so the table is built at rho = 1 and
  scaled.

Limits (measured, ``bench/aero_table.py`` and ``tests/validation/test_aero_table.py``):
the lattice's own loads are not smooth everywhere. Where a wing's trailing legs
sweep through the ruddervon's control points (on the current gull-wing design:
gull below about -37 deg with that side's ruddervon near -15 deg) they are
jagged on a 0.25 deg scale, by ~5% of the moment, and no smooth table
follows them: there the table is off by up to 6% of the moment (random shapes
of the whole box: 95% within 1e-2, median ~1e-4). Along random-action
episodes from trim the gulls stay out of that corner and the error is ~2e-3.

The table is cached on disk (:func:`cache_dir`: ``$MORPHGYM_CACHE_DIR`` or the
user cache directory) under a key of everything the bases depend on: the
panel geometry and joint tree the aircraft file produces for that mesh, the
morph limits and reference shape, the vortex core, the table options and the
source of the modules that compute the bases. A stale table has another key
and is rebuilt; so is a damaged one (truncated, random bytes, an older format), with a
one-line notice naming the file (:func:`morphgym._cache.load_or_rebuild`); writes are
atomic and processes starting together build it once (a file lock).

The default aircraft's table ships with the package (:data:`BUNDLED`, in
``morphgym/aero/tables``), so that a first start loads it instead of building it:
:meth:`AeroTable.for_aircraft` takes the bundled file when the cache has none of the
same name, and only if its key is this code's. ``python -m morphgym.aero.table
--bundle`` writes the bundled files anew after a change to the code in the key.

:func:`table_basis_into` is the compiled, allocation-free evaluation used
inside the RK4 right-hand side.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from itertools import combinations
from pathlib import Path

import numpy as np
from numba import njit

from morphgym._cache import Stale, atomic_write, load_or_rebuild
from morphgym.aero.basis import direct_basis

FORMAT = 2  # bump when the file layout changes (2: the file records its format)
# modules whose source decides the bases (a change there invalidates every table)
_CODE_FILES = ("aero/basis.py", "aero/kernels.py", "aero/records.py", "aero/vlm.py",
               "geometry/kinematics.py", "aero/table.py")  # fmt: skip
# the tables that ship with the package, (aircraft name, mesh), in BUNDLED_DIR
BUNDLED = (("gull_wing", "coarse"),)
BUNDLED_DIR = Path(__file__).resolve().parent / "tables"


# ----------------------------------------------------------------- compiled kernels
def packed_size(K: int) -> int:
    """Length of the packed symmetric (QF, QM) pair: 2 x 3 x K (K + 1) / 2."""
    return 3 * K * (K + 1)


@njit(cache=True)
def pack_basis(QF, QM, out):
    """Upper triangles of QF, QM (3, K, K) into out (3 K (K + 1),): QF first."""
    K = QF.shape[1]
    r = 0
    for Q in (QF, QM):
        for c in range(3):
            for a in range(K):
                for b in range(a, K):
                    out[r] = Q[c, a, b]
                    r += 1


@njit(cache=True)
def _stencil(nodes, start, m, t, w):
    """Cubic Lagrange weights w (4,) at t on the m nodes nodes[start:start + m]
    (ascending, m >= 4), t clipped to their range; returns the stencil's first node."""
    lo = nodes[start]
    hi = nodes[start + m - 1]
    t = min(max(t, lo), hi)
    a = 0
    b = m - 1
    while b - a > 1:
        c = (a + b) // 2
        if nodes[start + c] <= t:
            a = c
        else:
            b = c
    j0 = min(max(a - 1, 0), m - 4)
    x0 = nodes[start + j0]
    x1 = nodes[start + j0 + 1]
    x2 = nodes[start + j0 + 2]
    x3 = nodes[start + j0 + 3]
    d0, d1, d2, d3 = t - x0, t - x1, t - x2, t - x3
    w[0] = d1 * d2 * d3 / ((x0 - x1) * (x0 - x2) * (x0 - x3))
    w[1] = d0 * d2 * d3 / ((x1 - x0) * (x1 - x2) * (x1 - x3))
    w[2] = d0 * d1 * d3 / ((x2 - x0) * (x2 - x1) * (x2 - x3))
    w[3] = d0 * d1 * d2 / ((x3 - x0) * (x3 - x1) * (x3 - x2))
    return j0


@njit(cache=True)
def table_basis_into(q, rho, tab, QF, QM, Jp, Mp, ws):
    """The tabulated basis at shape q (rad) and density rho into QF, QM (3, K, K),
    Jp (3, n, P), Mp (3, P), in the table's own panel order (:attr:`AeroTable.perm`).
    No heap allocation.

    tab = :attr:`AeroTable.arrays`; ws = :func:`table_workspace`. Only the upper
    triangles (a <= b) of QF and QM are written: they are symmetric, and the loads
    (:func:`~morphgym.aero.basis.basis_loads_into`) read only those
    (:meth:`AeroTable.basis` returns them whole). Jp must be zero on entry where no
    morph variable moves a panel (only the moving entries are written). q outside the
    box is clipped to it (the hard stops keep it inside).

    The pair tables are summed in float32, as they are stored: twice the lanes per
    vector instruction, and half the bytes of a float64 accumulator to load and
    store per pass. The rounding this adds (~1e-7 of the peak loads) is three orders
    below the table's interpolation error (``tol``). No fastmath: a reassociated sum
    would depend on where the compiler inlines the kernel, and the batched rows must
    equal single steps bit for bit.
    """
    nodes, noff, T, pairs, poff, umap, pptr, PT, ptoff, Mp0 = tab
    W, J0, acc = ws
    n = q.shape[0]
    for i in range(n):
        J0[i] = _stencil(nodes, noff[i], noff[i + 1] - noff[i], q[i], W[i])
    L = acc.shape[0]
    for r in range(L):
        acc[r] = 0.0
    for k in range(pairs.shape[0]):
        i = pairs[k, 0]
        j = pairs[k, 1]
        mj = noff[j + 1] - noff[j]
        # the pair's 16 stencil rows in one pass over acc (fewer loads and stores of
        # acc per product than four rows per pass)
        r0 = poff[k] + J0[i] * mj + J0[j]
        r1 = r0 + mj
        r2 = r1 + mj
        r3 = r2 + mj
        a0, a1, a2, a3 = W[i, 0], W[i, 1], W[i, 2], W[i, 3]
        b0, b1, b2, b3 = W[j, 0], W[j, 1], W[j, 2], W[j, 3]
        w00, w01 = np.float32(a0 * b0), np.float32(a0 * b1)
        w02, w03 = np.float32(a0 * b2), np.float32(a0 * b3)
        w10, w11 = np.float32(a1 * b0), np.float32(a1 * b1)
        w12, w13 = np.float32(a1 * b2), np.float32(a1 * b3)
        w20, w21 = np.float32(a2 * b0), np.float32(a2 * b1)
        w22, w23 = np.float32(a2 * b2), np.float32(a2 * b3)
        w30, w31 = np.float32(a3 * b0), np.float32(a3 * b1)
        w32, w33 = np.float32(a3 * b2), np.float32(a3 * b3)
        for r in range(L):
            s0 = w00 * T[r0, r] + w01 * T[r0 + 1, r] + w02 * T[r0 + 2, r] + w03 * T[r0 + 3, r]
            s1 = w10 * T[r1, r] + w11 * T[r1 + 1, r] + w12 * T[r1 + 2, r] + w13 * T[r1 + 3, r]
            s2 = w20 * T[r2, r] + w21 * T[r2 + 1, r] + w22 * T[r2 + 2, r] + w23 * T[r2 + 3, r]
            s3 = w30 * T[r3, r] + w31 * T[r3 + 1, r] + w32 * T[r3 + 2, r] + w33 * T[r3 + 3, r]
            acc[r] += (s0 + s1) + (s2 + s3)
    # the upper triangles through a flat map (a nested triangle loop costs twice this)
    F = QF.reshape(-1)
    M = QM.reshape(-1)
    h = umap.shape[0]
    for r in range(h):
        F[umap[r]] = rho * acc[r]
    for r in range(h):
        M[umap[r]] = rho * acc[h + r]
    # the moving panels' maps: variable i moves panels pptr[i]:pptr[i + 1] of the
    # table's order, contiguous, so the combination writes them in place (slices:
    # loops over offset indices into PT do not vectorise)
    for i in range(n):
        s0 = pptr[i]
        ns = pptr[i + 1] - s0
        if ns == 0:
            continue
        # PT block of variable i: (nodes_i, 6, ns), rows Mp xyz then Jp[:, i] xyz
        st = 6 * ns
        o0 = ptoff[i] + J0[i] * st
        w0, w1, w2, w3 = W[i, 0], W[i, 1], W[i, 2], W[i, 3]
        for c in range(6):
            o = o0 + c * ns
            p0 = PT[o : o + ns]
            p1 = PT[o + st : o + st + ns]
            p2 = PT[o + 2 * st : o + 2 * st + ns]
            p3 = PT[o + 3 * st : o + 3 * st + ns]
            out = Mp[c, s0 : s0 + ns] if c < 3 else Jp[c - 3, i, s0 : s0 + ns]
            for e in range(ns):
                out[e] = w0 * p0[e] + w1 * p1[e] + w2 * p2[e] + w3 * p3[e]
    for c in range(3):  # the panels no variable moves
        for j in range(pptr[n], Mp.shape[1]):
            Mp[c, j] = Mp0[c, j]


@njit(cache=True)
def table_workspace(n, L):
    """Scratch of :func:`table_basis_into`: weights (n, 4), stencil starts (n,), the
    packed accumulator (L,) float32."""
    return np.empty((n, 4)), np.empty(n, dtype=np.int64), np.empty(L, dtype=np.float32)


# ----------------------------------------------------------------- cache location
def cache_dir() -> Path:
    """Where tables are cached: ``$MORPHGYM_CACHE_DIR``, else the platform's user cache
    (``$XDG_CACHE_HOME`` or ~/.cache on Linux, ~/Library/Caches on macOS,
    %LOCALAPPDATA% on Windows) + ``/morphgym``."""
    env = os.environ.get("MORPHGYM_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    if sys.platform == "win32":
        root = Path(os.environ.get("LOCALAPPDATA", Path.home() / "AppData" / "Local"))
    elif sys.platform == "darwin":
        root = Path.home() / "Library" / "Caches"
    else:
        root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return root / "morphgym"


# ----------------------------------------------------------------- build helpers
def _probe(b_ref: float, n: int, m: int = 64) -> np.ndarray:
    """(m, 6 + n) flight-like unit-speed inputs x = [u_b, omega_b, p]: alpha -4..12 deg,
    beta +-5 deg, body rates up to omega b / 2V = 0.02, morph rates up to p b / 2V
    = 0.03 (the tip speed of a folding wing). Loads scale with V^2, so relative errors
    do not depend on the speed; only the span sets the rate scale."""
    rng = np.random.default_rng(12345)
    al = np.radians(rng.uniform(-4.0, 12.0, m))
    be = np.radians(rng.uniform(-5.0, 5.0, m))
    X = np.empty((m, 6 + n))
    X[:, 0] = np.cos(al) * np.cos(be)
    X[:, 1] = np.sin(be)
    X[:, 2] = np.sin(al) * np.cos(be)
    X[:, 3:6] = rng.uniform(-1.0, 1.0, (m, 3)) * (0.04 / b_ref)
    X[:, 6:] = rng.uniform(-1.0, 1.0, (m, n)) * (0.06 / b_ref)
    return X


def _loads(P, X):
    """Loads (m, 6) of packed bases P (..., L) at inputs X (m, K): F then M."""
    K = X.shape[1]
    iu = np.triu_indices(K)
    # x^T Q x over the upper triangle: diagonal once, off-diagonal twice
    mult = np.where(iu[0] == iu[1], 1.0, 2.0)
    Z = X[:, iu[0]] * X[:, iu[1]] * mult  # (m, K(K+1)/2)
    h = Z.shape[1]
    P = np.asarray(P)
    out = np.empty(P.shape[:-1] + (X.shape[0], 6))
    for c in range(6):
        out[..., c] = P[..., c * h : (c + 1) * h] @ Z.T
    return out


def _rel_err(approx, exact):
    """max over inputs of |dF|, |dM| relative to the peak |F|, |M| of exact (..., m, 6)."""
    pF = np.linalg.norm(exact[..., :3], axis=-1).max()
    pM = np.linalg.norm(exact[..., 3:], axis=-1).max()
    d = approx - exact
    eF = np.linalg.norm(d[..., :3], axis=-1) / pF
    eM = np.linalg.norm(d[..., 3:], axis=-1) / pM
    return np.maximum(eF, eM)


def _lagrange_weights(nodes, t):
    """Rows of cubic weights and stencil starts for points t on the ascending nodes."""
    W = np.empty((len(t), 4))
    J = np.empty(len(t), dtype=np.int64)
    for k, tk in enumerate(t):
        J[k] = _stencil(nodes, 0, len(nodes), float(tk), W[k])
    return W, J


def _interp_1d(nodes, vals, t):
    W, J = _lagrange_weights(nodes, t)
    return np.einsum("ka,ka...->k...", W, np.stack([vals[J + a] for a in range(4)], axis=1))


# worker state: each process keeps its own lattice (a fork inherits the parent's)
_WORKER = {}


def _worker_init(aircraft, mesh):
    from threadpoolctl import threadpool_limits

    from morphgym.aero.vlm import VortexLattice

    # BLAS threads of several workers on a few cores only fight each other
    _WORKER["limits"] = threadpool_limits(1)
    _WORKER["vlm"] = VortexLattice(aircraft, mesh=mesh, wake="body")


def _worker_bases(Q):
    """Packed bases (m, L) and parasite maps (m, 6, P) at the shapes Q (m, n), rho = 1."""
    vlm = _WORKER["vlm"]
    n = Q.shape[1]
    K = 6 + n
    out = np.empty((Q.shape[0], packed_size(K)))
    par = None
    for k, q in enumerate(Q):
        QF, QM, Jp, cA, Mp = direct_basis(vlm, np.ascontiguousarray(q), 1.0)
        pack_basis(QF, QM, out[k])
        if par is None:
            par = np.empty((Q.shape[0], 3 + 3 * n, Mp.shape[1]))
        par[k, :3] = Mp
        par[k, 3:] = Jp.reshape(3 * n, -1)
    return out, par


class _Pool:
    """Bases of many shapes over worker processes (one in-process if workers == 1),
    with a progress bar."""

    def __init__(self, aircraft, mesh, workers, progress, label):
        import multiprocessing as mp

        # a daemonic process may not start children: the workers of SubprocVecEnv and
        # gymnasium's AsyncVectorEnv are daemons, and on a new machine their first env
        # builds the table, so they build it in-process
        daemon = mp.current_process().daemon
        self.workers = 1 if daemon else max(1, int(workers))
        self.progress = progress
        self.label = label
        self.n_bases = 0
        if self.workers == 1:
            _worker_init(aircraft, mesh)
            self.pool = None
        else:
            ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
            self.pool = ctx.Pool(self.workers, _worker_init, (aircraft, mesh))

    def close(self):
        if self.pool is not None:
            self.pool.close()
            self.pool.join()

    def bases(self, Q, desc):
        Q = np.ascontiguousarray(Q, dtype=float)
        chunks = [Q[i : i + 16] for i in range(0, Q.shape[0], 16)]
        bar = None
        if self.progress and Q.shape[0] >= 64:
            try:
                from tqdm import tqdm

                bar = tqdm(total=Q.shape[0], desc=f"{self.label}: {desc}", unit="basis",
                           file=sys.stderr, leave=False)  # fmt: skip
            except ImportError:
                print(f"{self.label}: {desc}, {Q.shape[0]} bases", file=sys.stderr)
        it = (
            map(_worker_bases, chunks)
            if self.pool is None
            else self.pool.imap(_worker_bases, chunks)
        )
        res = []
        for r in it:
            res.append(r)
            if bar is not None:
                bar.update(r[0].shape[0])
        if bar is not None:
            bar.close()
        self.n_bases += Q.shape[0]
        return np.concatenate([r[0] for r in res]), np.concatenate([r[1] for r in res])


def _panel_dependence(vlm) -> np.ndarray:
    """(P, n) bool: which morph variables move each parasite-drag panel."""
    tr = vlm.tree
    nb = tr.parent.shape[0] + 1
    dep = np.zeros((nb, tr.nv), dtype=bool)
    for j in range(nb - 1):  # joints are sorted parent-first
        dep[j + 1] = dep[tr.parent[j]] | (tr.gains[j] != 0.0)
    ps = vlm.panels
    return dep[ps.body[ps.cd0 > 0.0]]


def _refine_grid(pool, i, lo, hi, anchor, slices, X, tol, min_step, n0):
    """Adaptive node set of variable i (see the module docstring). The anchor is a
    node, so that the table is exact at the nodes of every plane through it."""
    h = (hi - lo) / n0
    nodes = [t for t in np.linspace(lo, hi, n0 + 1) if abs(t - anchor) > 0.25 * h or t in (lo, hi)]
    if anchor not in nodes:
        nodes = sorted(nodes + [anchor])
    vals = {}

    def eval_at(ts):
        new = [t for t in ts if t not in vals]
        if new:
            Q = np.repeat(slices, len(new), axis=0)
            Q[:, i] = np.tile(new, slices.shape[0])
            P, _ = pool.bases(Q, f"grid of variable {i}")
            P = P.reshape(slices.shape[0], len(new), -1)
            for k, t in enumerate(new):
                vals[t] = P[:, k]
        return np.stack([vals[t] for t in ts], axis=1)  # (slices, len(ts), L)

    for _ in range(12):
        x = np.array(nodes)
        mids = 0.5 * (x[1:] + x[:-1])
        V = eval_at(list(x))
        E = eval_at(list(mids))
        Lex = _loads(E, X)  # (s, mids, m, 6)
        Lall = _loads(V, X)
        pF = max(np.linalg.norm(Lall[..., :3], axis=-1).max(),
                 np.linalg.norm(Lex[..., :3], axis=-1).max())  # fmt: skip
        pM = max(np.linalg.norm(Lall[..., 3:], axis=-1).max(),
                 np.linalg.norm(Lex[..., 3:], axis=-1).max())  # fmt: skip
        err = np.zeros(len(mids))
        for s in range(slices.shape[0]):
            Li = _loads(_interp_1d(x, V[s], mids), X)
            d = Li - Lex[s]
            e = np.maximum(np.linalg.norm(d[..., :3], axis=-1) / pF,
                           np.linalg.norm(d[..., 3:], axis=-1) / pM).max(axis=-1)  # fmt: skip
            err = np.maximum(err, e)
        split = (err > tol) & (np.diff(x) > 2.0 * min_step)
        # grading: no interval more than twice as long as a neighbour
        h = np.diff(x)
        for k in range(len(h)):
            hk = h[k] / (2.0 if split[k] else 1.0)
            for nb in (k - 1, k + 1):
                if 0 <= nb < len(h) and h[nb] / (2.0 if split[nb] else 1.0) > 2.0 * hk:
                    split[nb] = True
        if not split.any():
            return x, float(err.max())
        nodes = sorted(set(nodes) | set(mids[split].tolist()))
    return np.array(nodes), float(err.max())


# ----------------------------------------------------------------- the table
class AeroTable:
    """The load-basis table of one aircraft and mesh (see the module docstring).

    Build or load with :meth:`for_aircraft` (cached); evaluate with :meth:`basis` or,
    compiled, :func:`table_basis_into` on :attr:`arrays`.

    Attributes:
        nodes: list of (m_i,) node sets per morph variable, rad.
        anchor: (n,) reference shape of the cut expansion, rad.
        arrays: the flat arrays :func:`table_basis_into` takes (the pair tables T
            in float32; the panels in the order ``perm``).
        perm: (P,) int, the evaluation's panel order: its panel j is the lattice's
            panel ``perm[j]`` (each variable's moving panels contiguous).
        cA1: (P,) parasite 0.5 cd0 A at rho = 1 (multiply by rho), lattice order;
            ``cA1_eval`` the same in the order ``perm``.
        meta: build facts (bases built, build time s, grid errors, key).
    """

    def __init__(self, arrays, cA1, anchor, K, meta):
        # the pair tables in float32: their evaluation streams ~100 rows of them per
        # call, and single precision (relative rounding 6e-8) is far below the
        # interpolation error (~3e-4) while it halves the bytes read
        T = np.ascontiguousarray(arrays[2], dtype=np.float32)
        self._stored = stored = (*arrays[:2], T, *arrays[3:])  # the file's layout
        nodes, noff, _, pairs, poff, pidx, pptr, PT, ptoff, Mp0 = stored
        P = cA1.shape[0]
        # the evaluation's panel order: each variable's moving panels contiguous (in
        # pidx order, as PT holds them), then the panels no variable moves
        perm = np.concatenate([pidx, np.setdiff1d(np.arange(P), pidx)]).astype(np.int64)
        # flat offsets of the packed upper triangles in a (3, K, K) array
        umap = np.array([(c * K + a) * K + b for c in range(3) for a in range(K)
                         for b in range(a, K)], dtype=np.int64)  # fmt: skip
        self.arrays = (nodes, noff, T, pairs, poff, umap, pptr, PT, ptoff,
                       np.ascontiguousarray(Mp0[:, perm]))  # fmt: skip
        self.perm = perm
        self.cA1 = cA1
        self.cA1_eval = np.ascontiguousarray(cA1[perm])
        self.anchor = anchor
        self.K = K
        self.n = K - 6
        self.meta = meta
        self.nodes = [nodes[noff[i] : noff[i + 1]] for i in range(self.n)]
        self._ws = table_workspace(self.n, packed_size(K))

    @property
    def nbytes(self) -> int:
        return int(sum(a.nbytes for a in self.arrays) + self.cA1.nbytes)

    def basis_eval(self, q, rho):
        """(QF, QM, Jp, cA, Mp) at shape q (rad) and density rho (kg/m^3) as the
        compiled evaluation leaves them: QF, QM upper triangles only (zero below), the
        panels in the order :attr:`perm` (what the compiled step's right-hand side
        uses, so that a path built on these equals it bit for bit)."""
        q = np.ascontiguousarray(q, dtype=float)
        if q.shape != (self.n,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q={q!r}: expected {self.n} finite morph values (rad)")
        P = self.cA1.shape[0]
        QF = np.zeros((3, self.K, self.K))
        QM = np.zeros((3, self.K, self.K))
        Jp = np.zeros((3, self.n, P))
        Mp = np.empty((3, P))
        table_basis_into(q, float(rho), self.arrays, QF, QM, Jp, Mp, self._ws)
        return QF, QM, Jp, rho * self.cA1_eval, Mp

    def basis(self, q, rho):
        """(QF, QM, Jp, cA, Mp) at shape q (rad) and density rho (kg/m^3), as
        :func:`~morphgym.aero.basis.direct_basis` returns them (whole symmetric QF,
        QM; the lattice's panel order)."""
        QF, QM, Jk, _, Mk = self.basis_eval(q, rho)
        QF += np.triu(QF, 1).transpose(0, 2, 1)
        QM += np.triu(QM, 1).transpose(0, 2, 1)
        Jp = np.zeros_like(Jk)
        Jp[:, :, self.perm] = Jk
        Mp = np.empty_like(Mk)
        Mp[:, self.perm] = Mk
        return QF, QM, Jp, rho * self.cA1, Mp

    # ------------------------------------------------------------- building
    @staticmethod
    def key(vlm, tol=3e-4, n0=8) -> str:
        """Digest of everything the table depends on (see the module docstring): its
        lattice inputs (:meth:`lattice_digest`) and the source of the code."""
        h = hashlib.sha256(AeroTable.lattice_digest(vlm, tol, n0).encode())
        root = Path(__file__).resolve().parent.parent
        for f in _CODE_FILES:
            h.update((root / f).read_bytes())
        return h.hexdigest()[:24]

    @staticmethod
    def lattice_digest(vlm, tol=3e-4, n0=8) -> str:
        """Digest of the lattice inputs alone (panels, joint tree, morph box and
        reference shape, vortex core, table options): a table fits a lattice when
        these agree."""
        ac = vlm.aircraft
        h = hashlib.sha256()
        h.update(f"format={FORMAT};tol={tol!r};n0={n0};core={vlm.core!r}".encode())
        ps = vlm.panels
        for name in ("A", "B", "C", "M", "normal", "corners", "area", "body", "cd0"):
            h.update(name.encode())
            h.update(np.ascontiguousarray(getattr(ps, name)).tobytes())
        tr = vlm.tree
        for a in (tr.parent, tr.axis, tr.hinge, tr.gains, ac.q_lower, ac.q_upper,
                  ac.morph_vector(None)):  # fmt: skip
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()[:24]

    @classmethod
    def build(cls, vlm, mesh, tol=3e-4, n0=8, workers=None, progress=True):
        """Build the table for ``vlm``'s aircraft and mesh (no cache; see for_aircraft).

        mesh: the mesh argument ``vlm`` was made with (the workers build their own).

        tol: grid refinement tolerance (loads error at interval midpoints relative to
        the peak along the cut); n0: initial intervals per variable; workers:
        processes (default: the CPUs this process may use).
        """
        if vlm.wake != "body" or vlm.mach != 0.0:
            raise ValueError("AeroTable needs a lattice with wake='body' and mach=0")
        ac = vlm.aircraft
        n = ac.n_morph
        if n < 2:
            raise ValueError(f"AeroTable needs at least 2 morph variables, got {n}")
        if not (isinstance(tol, float | int) and 0.0 < tol < 0.1):
            raise ValueError(f"tol={tol!r}: allowed range (0, 0.1)")
        if not (isinstance(n0, int) and 3 <= n0 <= 100):
            raise ValueError(f"n0={n0!r}: allowed range 3..100 (integer)")
        dep = _panel_dependence(vlm)
        if np.any(dep.sum(axis=1) > 1):
            raise ValueError(
                "AeroTable: some panels are moved by more than one morph variable; "
                "use aero='exact'"
            )
        if workers is None:
            workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
                os.cpu_count() or 1
            )  # fmt: skip
        t0 = time.perf_counter()
        K = 6 + n
        L = packed_size(K)
        lo, hi = ac.q_lower.astype(float), ac.q_upper.astype(float)
        a = np.clip(ac.morph_vector(None).astype(float), lo, hi)
        X = _probe(ac.reference.b, n)
        pool = _Pool(ac, mesh, workers, progress, f"aero table ({ac.name})")
        try:
            # grids along cuts through the anchor and through the box centre
            slices = np.unique(np.stack((a, 0.5 * (lo + hi))), axis=0)
            grids, gerr = [], []
            for i in range(n):
                min_step = (hi[i] - lo[i]) / 1024.0
                x, e = _refine_grid(pool, i, lo[i], hi[i], a[i], slices, X, tol, min_step, n0)
                grids.append(x)
                gerr.append(e)
            # every shape the cut expansion needs: anchor, one-variable cuts, pair planes
            pairs = list(combinations(range(n), 2))
            shapes = [a[None, :]]
            for i in range(n):
                Q = np.repeat(a[None, :], len(grids[i]), axis=0)
                Q[:, i] = grids[i]
                shapes.append(Q)
            for i, j in pairs:
                gi, gj = np.meshgrid(grids[i], grids[j], indexing="ij")
                Q = np.repeat(a[None, :], gi.size, axis=0)
                Q[:, i] = gi.ravel()
                Q[:, j] = gj.ravel()
                shapes.append(Q)
            P, par = pool.bases(np.concatenate(shapes), "pair tables")
            n_built = pool.n_bases
        finally:
            pool.close()
        f0 = P[0]
        r = 1
        f1 = []
        p1 = []
        for i in range(n):
            m = len(grids[i])
            f1.append(P[r : r + m])
            p1.append(par[r : r + m])
            r += m
        c1 = (n - 2) / (n - 1)
        c0 = (n - 2) / n
        blocks = []
        for i, j in pairs:
            mi, mj = len(grids[i]), len(grids[j])
            F = P[r : r + mi * mj].reshape(mi, mj, L)
            r += mi * mj
            G = F - c1 * (f1[i][:, None, :] + f1[j][None, :, :]) + c0 * f0
            blocks.append(G.reshape(mi * mj, L))
        poff = np.cumsum([0] + [b.shape[0] for b in blocks])[:-1].astype(np.int64)
        T = np.ascontiguousarray(np.concatenate(blocks))
        nodes = np.concatenate(grids)
        noff = np.cumsum([0] + [len(g) for g in grids]).astype(np.int64)
        # parasite maps: exact one-variable tables over the panels each variable moves
        Mp0 = np.ascontiguousarray(par[0, :3])
        pidx, pptr, PT, ptoff = [], [0], [], [0]
        for i in range(n):
            S = np.flatnonzero(dep[:, i])
            pidx.append(S)
            pptr.append(pptr[-1] + S.size)
            blk = np.empty((len(grids[i]), 6, S.size))
            blk[:, :3] = p1[i][:, :3][:, :, S]
            blk[:, 3:] = p1[i][:, 3 + np.arange(3) * n + i][:, :, S]
            PT.append(blk.ravel())
            ptoff.append(ptoff[-1] + blk.size)
        arrays = (
            nodes, noff, T, np.array(pairs, dtype=np.int64).reshape(-1, 2), poff,
            np.concatenate(pidx).astype(np.int64), np.array(pptr, dtype=np.int64),
            np.concatenate(PT), np.array(ptoff[:-1], dtype=np.int64), Mp0,
        )  # fmt: skip
        ps = vlm.panels
        sel = ps.cd0 > 0.0
        cA1 = np.ascontiguousarray(0.5 * ps.cd0[sel] * ps.area[sel])
        meta = {
            "aircraft": ac.name,
            "mesh": repr(mesh),
            "n_bases": int(n_built),
            "build_s": time.perf_counter() - t0,
            "workers": pool.workers,  # in-process (1) in a daemonic process
            "pid": os.getpid(),
            "grid_nodes": [len(g) for g in grids],
            "grid_err": gerr,
            "tol": float(tol),
            "n0": int(n0),
        }
        return cls(arrays, cA1, a, K, meta)

    _NAMES = ("nodes", "noff", "T", "pairs", "poff", "pidx", "pptr", "PT", "ptoff", "Mp0")

    def save(self, path: Path) -> None:
        """Write the table atomically (a reader never sees half a file)."""
        atomic_write(Path(path), self._write)

    def _write(self, fh) -> None:
        meta = {k: v for k, v in self.meta.items() if k != "path"}
        np.savez(
            fh, cA1=self.cA1, anchor=self.anchor, K=np.array(self.K),
            meta=np.array(json.dumps({**meta, "format": FORMAT})),
            **dict(zip(self._NAMES, self._stored, strict=True)),
        )  # fmt: skip

    @classmethod
    def load(cls, path: Path) -> AeroTable:
        with np.load(path, allow_pickle=False) as z:
            arrays = tuple(np.ascontiguousarray(z[k]) for k in cls._NAMES)
            return cls(arrays, z["cA1"], z["anchor"], int(z["K"]), json.loads(str(z["meta"])))

    @classmethod
    def for_aircraft(cls, aircraft, mesh="coarse", tol=3e-4, n0=8, workers=None,
                     progress=True, cache=True):  # fmt: skip
        """The cached table of ``aircraft`` on ``mesh`` (a VortexLattice mesh argument),
        built (once, under a file lock shared by every process) when missing or stale."""
        from morphgym.aero.vlm import VortexLattice

        vlm = VortexLattice(aircraft, mesh=mesh, wake="body")
        key = cls.key(vlm, tol, n0)
        if not cache:
            t = cls.build(vlm, mesh, tol, n0, workers, progress)
            t.meta["key"] = key
            t.meta["lattice"] = cls.lattice_digest(vlm, tol, n0)
            return t
        d = cache_dir() / "aero_tables"
        stem = _stem(aircraft.name, mesh)
        path = d / f"{stem}-{key}.npz"
        t = _LOADED.get((str(path), key))
        if t is None and not path.exists():  # the package's own copy, if it has this key
            t = _bundled(path.name, key)
        if t is not None:  # already in this process (tables are read-only), or bundled
            _LOADED[(str(path), key)] = t
            return t

        def build():
            t = cls.build(vlm, mesh, tol, n0, workers, progress)
            t.meta["key"] = key
            t.meta["lattice"] = cls.lattice_digest(vlm, tol, n0)
            return t

        # a missing, damaged or stale file is rebuilt under a lock shared by every
        # process (one builds, the others wait and load it); the tables of this
        # aircraft and mesh under other keys are removed once the new one is written
        t, _ = load_or_rebuild(
            path, lambda p: _load_entry(p, key), build, AeroTable._write, "aero table",
            lock=d / f"{stem}.lock", replaces=lambda: d.glob(f"{stem}-*.npz"),
        )  # fmt: skip
        t.meta["path"] = str(path)
        _LOADED[(str(path), key)] = t
        return t


_LOADED: dict = {}  # (path, key) -> AeroTable already loaded in this process


def _stem(name: str, mesh) -> str:
    """The start of a table file's name: aircraft and mesh (the key follows)."""
    return f"{name}-{_mesh_label(mesh)}"


def _mesh_label(mesh) -> str:
    s = str(mesh)
    ok = "".join(ch if ch.isalnum() or ch in "._" else "_" for ch in s)
    return ok[:40] or "mesh"


def _load_entry(path: Path, key: str) -> AeroTable:
    """The table in the cache file ``path`` if it is of this format and key; raises
    (:class:`~morphgym._cache.Stale` with the reason when it reads but is out of date,
    anything when it is damaged: the caller rebuilds it)."""
    t = AeroTable.load(path)
    fmt = t.meta.get("format", 1)
    if fmt != FORMAT:
        raise Stale(f"of an older format ({fmt}; this code writes {FORMAT})")
    if t.meta.get("key") != key:
        raise Stale(
            f"written by another version of the code or for other inputs (key "
            f"{t.meta.get('key')!r}, this code's {key!r})"
        )
    return t


def _bundled(name: str, key: str) -> AeroTable | None:
    """The bundled table file ``name`` (:data:`BUNDLED_DIR`) if the package has it under
    this key, else None (a bundled file of another key is never used)."""
    path = BUNDLED_DIR / name
    if not path.is_file():
        return None
    try:
        t = _load_entry(path, key)
    except Exception:  # damaged or stale: the cache path builds it instead
        return None
    t.meta["path"] = str(path)
    t.meta["bundled"] = True
    return t


def bundle(out_dir: Path = BUNDLED_DIR) -> list[Path]:
    """Build the tables of :data:`BUNDLED` anew (no cache) into ``out_dir``, replacing
    the files of other keys there; returns the paths written."""
    from morphgym.aircraft import load_aircraft

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, mesh in BUNDLED:
        t = AeroTable.for_aircraft(load_aircraft(name), mesh, cache=False)
        stem = _stem(name, mesh)
        for old in out_dir.glob(f"{stem}-*.npz"):
            old.unlink()
        path = out_dir / f"{stem}-{t.meta['key']}.npz"
        t.save(path)
        written.append(path)
    return written


def table_for(aircraft, mesh="coarse", **kw) -> AeroTable:
    """:meth:`AeroTable.for_aircraft` (the cached table of an aircraft and mesh)."""
    return AeroTable.for_aircraft(aircraft, mesh, **kw)


__all__ = ["AeroTable", "cache_dir", "table_basis_into", "table_for", "table_workspace"]


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description="The package's bundled aero tables.")
    ap.add_argument("--bundle", action="store_true",
                    help=f"build the tables of {BUNDLED} into {BUNDLED_DIR}")  # fmt: skip
    if ap.parse_args().bundle:
        from morphgym.aero.table import bundle as _bundle  # the module the env imports

        for p in _bundle():
            print(f"wrote {p} ({p.stat().st_size / 1e6:.2f} MB)")
    else:
        ap.print_help()
