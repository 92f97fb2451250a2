"""A whole control step in one compiled call, with the tabulated moving-shape aero.

Each RK4 substep takes the load basis at its predicted mid-step shape
``q + h/2 p + h^2/8 pdot`` (as :mod:`morphgym.dynamics.fast`) from the
precomputed table of :mod:`morphgym.aero.table` instead of building it, so
the cost of a step does not depend on how the wings move. The equations of
motion, the RK4 stages, the hard stops and the envelope check are those of
:mod:`morphgym.dynamics.fast` (its kernels are called, not copied).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from morphgym.aero.table import packed_size, table_basis_into, table_workspace
from morphgym.dynamics.actuators import pdot_into
from morphgym.dynamics.fast import FastPath, _checked_step, _mid_into, workspace


@njit(cache=True)
def table_steps(y, qc, thr, h, n_sub, act, thrust, mass, tab, rho, aero, env, cache, envl,
                bufs):  # fmt: skip
    """n_sub RK4 steps of y (in place) with commands qc, throttle thr, step h (s).

    aero = (QF, QM, Jp, cA, Mp, on) whose QF, QM, Jp, Mp are overwritten with the
    table's basis at each substep's mid-step shape; bufs = :func:`step_buffers`.
    Returns (code, steps done): 0 all done; 3 a non-finite state (y the last finite
    one); 4 y left the envelope (envl) at the last step done.
    """
    n = qc.shape[0]
    QF, QM, Jp, cA, Mp, on = aero
    ws, ks, y_new, tws, qmid, last, pd = bufs
    for j in range(n_sub):
        if on:
            q = y[13 : 13 + n]
            p = y[13 + n : 13 + 2 * n]
            pdot_into(q, p, qc, act[0], act[1], act[2], act[3], act[4], pd)
            _mid_into(q, p, pd, h, act[2], act[3], qmid)
            same = last[n] == 1.0
            for i in range(n):
                if qmid[i] != last[i]:
                    same = False
            if not same:  # a held shape keeps its basis
                table_basis_into(qmid, rho, tab, QF, QM, Jp, Mp, tws)
                for i in range(n):
                    last[i] = qmid[i]
                last[n] = 1.0
        c = _checked_step(y, qc, thr, h, act, thrust, mass, aero, env, cache, envl, ws, ks,
                          y_new)  # fmt: skip
        if c == 3:
            return 3, j
        if c == 4:
            return 4, j + 1
    return 0, n_sub


def step_buffers(n, L, ny, K):
    """Scratch of :func:`table_steps` (fast.workspace, RK4 stages, the new state, table
    workspace, mid-step shape, last tabulated shape + valid flag, pdot)."""
    return (
        workspace(n, L), np.empty((5, ny)), np.empty(ny), table_workspace(n, packed_size(K)),
        np.empty(n), np.zeros(n + 1), np.empty(n),
    )  # fmt: skip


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
            if self.table.meta.get("key") != AeroTable.key(
                sim.vlm, self.table.meta["tol"], self.table.meta["n0"]
            ):
                raise ValueError(
                    f"mesh={mesh!r}: the table is not that of the Simulator's lattice (pass "
                    "the mesh the Simulator was made with)"
                )
            self.rho = float(sim.config.rho)
            P = self.table.cA1.shape[0]
            self.aero = (
                np.empty((3, K, K)), np.empty((3, K, K)), np.zeros((3, self.n, P)),
                self.rho * self.table.cA1, np.empty((3, P)), True,
            )  # fmt: skip
            self.tab = self.table.arrays
        else:
            self.table = None
            self.rho = 0.0
            self.aero = fp._aero
            self.tab = _EMPTY_TAB
        ny = 14 + 2 * self.n
        self.bufs = step_buffers(self.n, fp.mass[4].shape[0], ny, K)

    def step(self, y, qc, thr, n_sub):
        """Advance y (ny,) in place by n_sub RK4 steps; returns (code, steps done)."""
        fp = self.fp
        return table_steps(
            y, qc, float(thr), self.h, int(n_sub), fp.act, fp.thrust, fp.mass, self.tab,
            self.rho, self.aero, fp.env, fp.cache, fp.envl, self.bufs,
        )  # fmt: skip


class TableFastPath(FastPath):
    """The compiled RK4 path with the tabulated aero (``aero="table"``).

    Every step, held or moving, takes the table's basis at its mid-step shape
    (:func:`table_steps`); no lattice basis is built after the table exists.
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
        QF, QM, Jp, cA, Mp = self.table.basis(q, self.rho)
        return (QF, QM, Jp, cA, Mp, True)

    def advance(self, y, qc, thr, h, n_steps):
        """As :meth:`FastPath.advance`: (y, steps done, code 0 / 3 / 4)."""
        if h != self.stepper.h:
            raise ValueError(f"h={h!r}: the table stepper runs at the Simulator's dt")
        y = np.array(y, dtype=float)
        code, done = self.stepper.step(y, np.asarray(qc, dtype=float), thr, n_steps)
        return y, done, code


_EMPTY_TAB = (
    np.zeros(4), np.zeros(2, dtype=np.int64), np.zeros((0, 1)), np.zeros((0, 2), dtype=np.int64),
    np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(1, dtype=np.int64),
    np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros((3, 0)),
)  # fmt: skip
