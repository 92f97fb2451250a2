"""The mass model's, the EOM's and the compiled control step's arrays as named records.

Each record is a :class:`typing.NamedTuple` of flat arrays and scalars: numba
compiles a kernel that takes them once per layout and caches it on disk (kernels
taking jitclass objects would not cache). The mass model
(:class:`morphgym.dynamics.mass.MassModel`: :class:`MassChain`, :class:`Lumps`) and
the Simulator's compiled path (:class:`morphgym.dynamics.fast.FastPath`) build them
once; every kernel reads them by name. Units SI, frame suffixes as in
docs/design.md (``_b`` body axes, ``_e`` earth axes).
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


class MassChain(NamedTuple):
    """The joint tree that carries the mass lumps (the arrays of
    :class:`~morphgym.geometry.kinematics.JointTree`): joint j turns body j + 1 on
    body ``parent[j]`` about its hinge by the angle ``sum_v gains[j, v] q_v``. Body
    axes at q = 0; body 0 is the fuselage."""

    parent: np.ndarray  # (nj,) int64, each joint's parent body (parent-first order)
    axis: np.ndarray  # (nj, 3) unit hinge axes
    hinge: np.ndarray  # (nj, 3) m, hinge points
    gains: np.ndarray  # (nj, n) rad/rad, joint angle per morph variable


class Lumps(NamedTuple):
    """The point-mass lumps of the mass parts (six per part,
    :func:`morphgym.dynamics.mass.part_lumps`; eqs. 23-24 as lump sums)."""

    X0: np.ndarray  # (L, 3) m, lump positions at the design pose q = 0
    body: np.ndarray  # (L,) int64, the rigid body each lump rides on
    m: np.ndarray  # (L,) kg, lump masses


class LumpDerivatives(NamedTuple):
    """The lump positions and the inertia about O at a shape q with their
    q-derivatives (eqs. 24-25, 28-29), filled by the derivative kernels of
    :mod:`morphgym.dynamics.mass`. Body axes; n morph variables, L lumps."""

    X: np.ndarray  # (L, 3) m, lump positions r_l
    dX: np.ndarray  # (n, L, 3) m/rad, dr_l/dq_k (eq. 25)
    HX: np.ndarray  # (n, n, L, 3) m/rad^2, d2 r_l / dq_j dq_k (the paper's [H_l], eq. 28)
    Jo: np.ndarray  # (3, 3) kg m^2, J about O (eq. 24)
    dJ: np.ndarray  # (n, 3, 3) kg m^2/rad, dJ/dq_k (eq. 29)
    HJ: np.ndarray  # (n, n, 3, 3) kg m^2/rad^2, d2 J / dq_j dq_k


class MassTerms(NamedTuple):
    """The mass side of the EOM's coupled 6x6 system (docs/design.md section 6;
    :mod:`morphgym.dynamics.eom`) at one (q, p, pdot): those of the model variant
    (inertia_only: d .. hdot zero; rigid: J the reference inertia, Jdot zero too).
    Body axes, about O."""

    m: float  # kg, total mass
    J: np.ndarray  # (3, 3) kg m^2, inertia about O (eq. 24)
    Jdot: np.ndarray  # (3, 3) kg m^2/s, body-frame dJ/dt (eq. 29)
    d: np.ndarray  # (3,) m, r_cm: the CM's offset from O (eq. 23)
    dd: np.ndarray  # (3,) m/s, body-frame d/dt of r_cm (eq. 26)
    ddd: np.ndarray  # (3,) m/s^2, body-frame d2/dt2 of r_cm (eq. 27)
    h: np.ndarray  # (3,) kg m^2/s, h_rel = sum m_l r_l x v'_l (eq. 30 without omega x)
    hdot: np.ndarray  # (3,) kg m^2/s^2, hdot_rel = sum m_l r_l x a'_l (eq. 31)


class MassArrays(NamedTuple):
    """The mass model (eqs. 25-31) as flat arrays; the layout of
    :func:`morphgym.dynamics.actuators.hard_stops` (its first 12 fields) plus the
    body moments of :func:`morphgym.dynamics.mass.body_moments`. Its first four
    fields are a :class:`MassChain`'s, the next three a :class:`Lumps`'s."""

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
