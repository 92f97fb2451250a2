"""The compiled control step's model and scratch as named records.

Each record is a :class:`typing.NamedTuple` of flat arrays and scalars: numba
compiles a kernel that takes them once per layout and caches it on disk (kernels
taking jitclass objects would not cache). The Simulator's compiled path
(:class:`morphgym.dynamics.fast.FastPath`) builds them once; every kernel of the
step reads them by name. Units SI, frame suffixes as in docs/design.md (``_b``
body axes, ``_e`` earth axes).
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np


class Actuators(NamedTuple):
    """Second-order morph actuators (eqs. 21-22), per morph variable (n,)."""

    omega: np.ndarray  # natural frequency (rad/s)
    zeta: np.ndarray  # damping ratio
    lower: np.ndarray  # hard stops (rad)
    upper: np.ndarray
    rate_limit: np.ndarray  # (rad/s)


class Thrust(NamedTuple):
    """First-order thrust lag along a fixed line."""

    T_max: float  # N
    tau: float  # s
    dir_b: np.ndarray  # (3,) unit direction
    point_b: np.ndarray  # (3,) m, application point


class MassArrays(NamedTuple):
    """The mass model (eqs. 25-31) as flat arrays; the layout of
    :func:`morphgym.dynamics.actuators.hard_stops` (its first 12 fields) plus the
    body moments of :func:`morphgym.dynamics.mass.body_moments`."""

    parent: np.ndarray  # (nj,) int64 joint tree
    axis: np.ndarray  # (nj, 3)
    hinge: np.ndarray  # (nj, 3) m
    gains: np.ndarray  # (nj, n)
    X0: np.ndarray  # (L, 3) m lump positions at the reference shape
    body: np.ndarray  # (L,) int64
    m: np.ndarray  # (L,) kg
    coupled: np.ndarray  # uint8
    delta: float  # 0: analytic mass derivatives
    m_tot: float  # kg
    J_ref: np.ndarray  # (3, 3) kg m^2, the rigid model's inertia
    model: int  # 0 full, 1 inertia_only, 2 rigid
    bm: tuple  # body moments (m (nb,), first (nb, 3), second (nb, 3, 3))


class Environment(NamedTuple):
    g_e: np.ndarray  # (3,) m/s^2
    wind_e: np.ndarray  # (3,) m/s
    gravity_on: bool
    thrust_on: bool


class Limits(NamedTuple):
    """The validity envelope checked after every substep (sim.Envelope)."""

    omega_max: float  # rad/s
    airspeed_min: float  # m/s
    airspeed_max: float
    alpha_max_deg: float
    beta_max_deg: float
    aero_on: bool


class StepModel(NamedTuple):
    """Everything of the aircraft a control step reads (no aero)."""

    act: Actuators
    thrust: Thrust
    mass: MassArrays
    env: Environment
    limits: Limits


class Basis(NamedTuple):
    """A frozen-shape load basis (:mod:`morphgym.aero.basis`): QF, QM (3, K, K), Jp
    (3, n, P), cA (P,), Mp (3, P); on False: no aerodynamic loads."""

    QF: np.ndarray
    QM: np.ndarray
    Jp: np.ndarray
    cA: np.ndarray
    Mp: np.ndarray
    on: bool


class Table(NamedTuple):
    """The load-basis table's flat arrays (:attr:`morphgym.aero.table.AeroTable.arrays`)."""

    nodes: np.ndarray
    noff: np.ndarray
    T: np.ndarray  # float32 pair tables
    pairs: np.ndarray
    poff: np.ndarray
    umap: np.ndarray
    pptr: np.ndarray
    PT: np.ndarray
    ptoff: np.ndarray
    Mp0: np.ndarray


class Segment(NamedTuple):
    """Knot bases on a straight segment of the shape's path (1 or 3 knots)."""

    kq: np.ndarray  # (nk, n) rad
    QF3: np.ndarray  # (nk, 3, K, K)
    QM3: np.ndarray
    Jp3: np.ndarray  # (nk, 3, n, P)
    cA: np.ndarray  # (P,)
    Mp3: np.ndarray  # (nk, 3, P)


class AeroKind(IntEnum):
    """Where a substep's load basis comes from (:class:`AeroSource`)."""

    HELD = 0  # basis as given, for every substep
    KNOTS = 1  # interpolated on seg at the mid-step shape
    TABLE = 2  # the table's at the mid-step shape


HELD = int(AeroKind.HELD)
KNOTS = int(AeroKind.KNOTS)
TABLE = int(AeroKind.TABLE)


class AeroSource(NamedTuple):
    """The pluggable aero of :func:`morphgym.dynamics.fast.control_step`."""

    kind: int  # AeroKind
    basis: Basis  # the loads used; overwritten per substep unless kind is HELD
    table: Table  # kind TABLE (a placeholder otherwise)
    rho: float  # kg/m^3, the table's density
    last: np.ndarray  # (n + 1,) the shape whose table basis ``basis`` holds, valid flag
    seg: Segment  # kind KNOTS (a placeholder otherwise)
    tol: float  # rad, how far a shape may lie off seg


class Workspace(NamedTuple):
    """Scratch of :func:`morphgym.dynamics.fast.rhs_into` (see
    :func:`morphgym.dynamics.fast.workspace`)."""

    pdot: np.ndarray
    vec: np.ndarray
    Jdot: np.ndarray
    C: np.ndarray
    x: np.ndarray
    loads: np.ndarray
    mscr: np.ndarray
    pscr: np.ndarray
    need: np.ndarray


class Scratch(NamedTuple):
    """Scratch of one control step: nothing in it carries over between steps."""

    ws: Workspace
    ks: np.ndarray  # (5, ny) RK4 stages and the stage state
    y_new: np.ndarray  # (ny,)
    tws: tuple  # the table evaluation's workspace (morphgym.aero.table.table_workspace)
    qmid: np.ndarray  # (n,) rad, the mid-step shape
    pd: np.ndarray  # (n,) rad/s^2, pdot
    X: np.ndarray  # (L, 3) the mass cache
    Jo: np.ndarray  # (3, 3) the inertia about O


EMPTY_TABLE = Table(
    np.zeros(4), np.zeros(2, dtype=np.int64), np.zeros((0, 1), dtype=np.float32),
    np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64),
    np.zeros(1, dtype=np.int64), np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros((3, 0)),
)  # fmt: skip


def empty_segment(basis: Basis, n: int) -> Segment:
    """A one-knot placeholder segment with basis's array layout (kinds HELD, TABLE)."""
    return Segment(np.zeros((1, n)), basis.QF[None], basis.QM[None], basis.Jp[None], basis.cA,
                   basis.Mp[None])  # fmt: skip
