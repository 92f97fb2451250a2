"""Aircraft definition: morph variables, joints, planforms, mass parts.

All geometry is given in body axes (x forward, y right, z down, metres) with
every morph variable at zero ("design pose", for the gull wing the flat wing).
Joints rotate their subtree about a hinge line; the hinge angle is
``sum_v gain_v * q_v`` over the morph variables that drive the joint
(docs/design.md sections 1 and 2). Angles are radians unless a name says ``_deg``.

Every constructor validates its arguments and raises ``ValueError`` whose
message reads ``<field>=<value>: <problem>; allowed: <what is allowed>``. The
bounds below are sanity limits (no aircraft is 10 km long); they keep absurd
numbers from overflowing later in the mass model and the lattice.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

BODY = "body"  # name of the root rigid part (the fixed airframe)
RESERVED_MORPH_NAMES = ("throttle",)  # command keys that are not morph variables

MAX_LENGTH = 1.0e4  # m: coordinates, chords, reference chord/span
MAX_AREA = 1.0e8  # m^2
MAX_MASS = 1.0e9  # kg
MAX_INERTIA = 1.0e15  # kg m^2
MAX_THRUST = 1.0e8  # N
MORPH_LIMIT = 2.0 * math.pi  # rad: |lower|, |upper| of a morph variable
MAX_GAIN = 100.0  # |drive gain|
MAX_TWIST_DEG = 45.0  # |section twist|, deg (open bound)
MAX_N_SPAN = 500  # spanwise panels per trapezoid
MAX_N_CHORD = 200  # chordwise panels
H_LOWER = 1.0e-3  # smallest allowed h_min (fraction of chord)
H_UPPER = 0.5  # largest allowed h_max (fraction of chord)
MAX_CD0 = 1.0
CHORD_SPACINGS = ("uniform", "cosine", "nonuniform")


# ---------------------------------------------------------------------- checks
def is_number(x: Any) -> bool:
    """True for real numbers (int, float, numpy scalars), False for bool and the rest."""
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(
        x, bool | np.bool_
    )


def _fmt(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class Range:
    """An allowed interval for a scalar field, with a human-readable description."""

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""
    integer: bool = False

    def describe(self) -> str:
        kind = "an integer" if self.integer else "a finite number"
        u = f" {self.unit}" if self.unit else ""
        if self.lo == -math.inf and self.hi == math.inf:
            return f"{kind}{f' ({self.unit})' if self.unit else ''}"
        if self.hi == math.inf:
            return f"{kind} {'>' if self.lo_open else '>='} {_fmt(self.lo)}{u}"
        if self.lo == -math.inf:
            return f"{kind} {'<' if self.hi_open else '<='} {_fmt(self.hi)}{u}"
        lb = "(" if self.lo_open else "["
        rb = ")" if self.hi_open else "]"
        return f"{kind} in {lb}{_fmt(self.lo)}, {_fmt(self.hi)}{rb}{u}"

    def contains(self, v: float) -> bool:
        lo_ok = v > self.lo if self.lo_open else v >= self.lo
        hi_ok = v < self.hi if self.hi_open else v <= self.hi
        return lo_ok and hi_ok


FINITE = Range()
POSITIVE = Range(0.0, lo_open=True)


def check_number(name: str, value: Any, rng: Range = FINITE) -> float:
    """Validate a scalar against ``rng``; return it as float (int if ``rng.integer``)."""
    if not is_number(value):
        problem = "not a number"
    elif rng.integer and not isinstance(value, int | np.integer):
        problem = "not an integer"
    elif not math.isfinite(float(value)):
        problem = "not finite"
    elif not rng.contains(float(value)):
        problem = "out of range"
    else:
        return int(value) if rng.integer else float(value)
    raise ValueError(f"{name}={value!r}: {problem}; allowed: {rng.describe()}")


def check_vec3(
    name: str, value: Any, max_abs: float = MAX_LENGTH, unit: str = "m", nonzero: bool = False
) -> np.ndarray:
    """Validate three finite numbers with |x_i| <= max_abs (and a non-zero norm if asked)."""
    if max_abs == math.inf:
        allowed = f"3 finite numbers{f' ({unit})' if unit else ''}"
    else:
        allowed = f"3 finite numbers with |x| <= {_fmt(max_abs)}{f' {unit}' if unit else ''}"
    if nonzero:
        allowed += ", not all zero"
    ok = (
        isinstance(value, Sequence | np.ndarray)
        and not isinstance(value, str)
        and len(value) == 3
        and all(is_number(x) for x in value)
    )
    if ok:
        arr = np.array([float(x) for x in value])
        ok = bool(np.all(np.isfinite(arr)) and np.all(np.abs(arr) <= max_abs))
        if ok and nonzero and not float(np.linalg.norm(arr)) > 1e-12 * max(1.0, max_abs):
            raise ValueError(f"{name}={list(value)!r}: zero vector; allowed: {allowed}")
    if not ok:
        shown = list(value) if isinstance(value, tuple) else value
        raise ValueError(f"{name}={shown!r}: not allowed; allowed: {allowed}")
    return arr


def check_name(name: str, value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise ValueError(f"{name}={value!r}: not allowed; allowed: a non-empty string")
    return value


def check_inertia(name: str, inertia: Any) -> np.ndarray:
    """Validate a 3x3 inertia tensor (kg m^2): symmetric, positive definite, triangle rule."""
    allowed = (
        f"a symmetric 3x3 matrix of finite numbers (|I| <= {_fmt(MAX_INERTIA)} kg m^2), "
        "positive definite, principal moments obeying I1 + I2 >= I3"
    )
    ok = (
        isinstance(inertia, Sequence | np.ndarray)
        and not isinstance(inertia, str)
        and len(inertia) == 3
        and all(
            isinstance(r, Sequence | np.ndarray)
            and not isinstance(r, str)
            and len(r) == 3
            and all(is_number(x) for x in r)
            for r in inertia
        )
    )
    if ok:
        J = np.array([[float(x) for x in r] for r in inertia])
        ok = bool(np.all(np.isfinite(J)) and np.all(np.abs(J) <= MAX_INERTIA))
    if not ok:
        raise ValueError(f"{name}={_as_list(inertia)!r}: not allowed; allowed: {allowed}")
    scale = max(float(np.max(np.abs(J))), 1e-300)
    if np.max(np.abs(J - J.T)) > 1e-9 * scale:
        raise ValueError(f"{name}={J.tolist()}: not symmetric; allowed: {allowed}")
    eig = np.linalg.eigvalsh(0.5 * (J + J.T))
    if not eig[0] > 1e-12 * max(eig[-1], 0.0):
        raise ValueError(
            f"{name}={J.tolist()}: not positive definite (principal moments "
            f"{[float(e) for e in eig]}); allowed: {allowed}"
        )
    tol = 1e-9 * eig[-1]
    if eig[0] + eig[1] < eig[2] - tol:
        raise ValueError(
            f"{name}={J.tolist()}: principal moments {[float(e) for e in eig]} violate the "
            f"triangle inequality I1 + I2 >= I3 (no real mass distribution has them); "
            f"allowed: {allowed}"
        )
    return 0.5 * (J + J.T)


def _as_list(x: Any) -> Any:
    if isinstance(x, tuple | np.ndarray):
        return [_as_list(v) for v in x]
    return x


# ---------------------------------------------------------------------- parts
@dataclass(frozen=True)
class MorphVariable:
    """One morph degree of freedom and its second-order actuator (paper eqs. 21-22).

    Attributes:
        name: identifier used in commands and ``morph`` dicts ("throttle" is reserved).
        lower, upper: position limits, rad, within [-2 pi, 2 pi], lower < upper.
        reference: value in the reference configuration, rad, within the limits.
        omega: actuator natural frequency, rad/s (paper: 20), in (0, 1e4].
        zeta: actuator damping ratio, -, in (0, 100].
        rate_limit: optional |qdot| limit, rad/s (None = unlimited).
    """

    name: str
    lower: float
    upper: float
    reference: float = 0.0
    omega: float = 20.0
    zeta: float = 0.7
    rate_limit: float | None = None

    def __post_init__(self) -> None:
        check_name("morph: variable name", self.name)
        if self.name in RESERVED_MORPH_NAMES:
            raise ValueError(
                f"morph.{self.name}: the name {self.name!r} is reserved for a command; "
                "allowed: any other name"
            )
        n = f"morph.{self.name}"
        lim = Range(-MORPH_LIMIT * (1 + 1e-12), MORPH_LIMIT * (1 + 1e-12), unit="rad")
        lo = check_number(f"{n}.lower", self.lower, lim)
        hi = check_number(f"{n}.upper", self.upper, lim)
        if not lo < hi:
            raise ValueError(
                f"{n}: limits inverted or empty (lower={lo!r}, upper={hi!r}) rad; "
                "allowed: lower < upper"
            )
        check_number(f"{n}.reference", self.reference, Range(lo, hi, unit="rad"))
        check_number(f"{n}.omega", self.omega, Range(0.0, 1e4, lo_open=True, unit="rad/s"))
        check_number(f"{n}.zeta", self.zeta, Range(0.0, 100.0, lo_open=True))
        if self.rate_limit is not None:
            check_number(
                f"{n}.rate_limit", self.rate_limit, Range(0.0, 1e5, lo_open=True, unit="rad/s")
            )
        for key in ("lower", "upper", "reference", "omega", "zeta"):
            object.__setattr__(self, key, float(getattr(self, key)))
        if self.rate_limit is not None:
            object.__setattr__(self, "rate_limit", float(self.rate_limit))


@dataclass(frozen=True)
class Joint:
    """A revolute hinge. ``hinge_b`` and ``axis_b`` are body-frame values at q = 0.

    The hinge angle is ``sum(gain * q[var] for var, gain in drive.items())`` and
    rotates the joint's subtree right-handedly about ``axis_b`` (unit vector).
    ``parent`` is another joint's name or ``"body"``. Gains lie in [-100, 100].
    """

    name: str
    parent: str
    hinge_b: tuple[float, float, float]
    axis_b: tuple[float, float, float]
    drive: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_name("joints: joint name", self.name)
        n = f"joints.{self.name}"
        if self.name == BODY:
            raise ValueError(
                f"{n}: the name '{BODY}' is reserved for the fixed airframe; "
                "allowed: any other name"
            )
        check_name(f"{n}.parent", self.parent)
        h = check_vec3(f"{n}.hinge", self.hinge_b)
        a = check_vec3(f"{n}.axis", self.axis_b, unit="", nonzero=True)
        norm = float(np.linalg.norm(a))
        object.__setattr__(self, "hinge_b", tuple(h.tolist()))
        object.__setattr__(self, "axis_b", tuple((a / norm).tolist()))
        if not isinstance(self.drive, Mapping):
            raise ValueError(
                f"{n}.drive={self.drive!r}: not allowed; allowed: a table "
                "{morph_variable = gain, ...}"
            )
        drive = {}
        for var, gain in self.drive.items():
            check_name(f"{n}.drive: morph variable name", var)
            drive[var] = check_number(f"{n}.drive.{var}", gain, Range(-MAX_GAIN, MAX_GAIN))
        object.__setattr__(self, "drive", drive)


@dataclass(frozen=True)
class Section:
    """A planform section: leading-edge point (body, m, at q = 0), chord (m), twist (deg).

    The chord runs from the leading edge towards -x_b; ``twist_deg`` rotates it
    nose-up about the section's spanwise direction. Validated by :class:`Planform`.
    """

    le_b: tuple[float, float, float]
    chord: float
    twist_deg: float = 0.0


@dataclass(frozen=True)
class Planform:
    """A lifting surface made of one or more trapezoids between consecutive sections.

    Attributes:
        name: identifier (per-planform loads are keyed by it).
        joint: the rigid part it hangs on (joint name or ``"body"``).
        sections: two or more sections, ordered along the span; consecutive
            leading-edge points must be apart in y-z (no zero-span trapezoid).
        camber: NACA 4-digit string ("0000" = flat plate).
        n_span: spanwise panels per trapezoid (int, or one int per trapezoid),
            each in [1, 500].
        n_chord: chordwise panels (``uniform`` and ``cosine`` spacing), [1, 200].
        chord_spacing: "uniform", "cosine" or "nonuniform" (paper section II:
            uniform with spacing ``h_max`` over the trailing half, geometric
            contraction with constant ratio to ``h_min`` at the leading edge).
        h_min, h_max: smallest/largest chordwise spacing as fractions of the
            local chord (``nonuniform`` only), 0.001 <= h_min <= h_max <= 0.5.
        cd0: parasite-drag coefficient on the planform area, in [0, 1].
    """

    name: str
    joint: str
    sections: tuple[Section, ...]
    camber: str = "0000"
    n_span: int | tuple[int, ...] = 4
    n_chord: int = 4
    chord_spacing: str = "uniform"
    h_min: float = 0.05
    h_max: float = 0.25
    cd0: float = 0.0

    def __post_init__(self) -> None:
        check_name("planforms: planform name", self.name)
        n = f"planforms.{self.name}"
        check_name(f"{n}.joint", self.joint)
        secs_in = self.sections
        if (
            not isinstance(secs_in, Sequence)
            or isinstance(secs_in, str)
            or len(secs_in) < 2
            or not all(isinstance(s, Section) for s in secs_in)
        ):
            raise ValueError(
                f"{n}.sections={_as_list(secs_in)!r}: not allowed; allowed: a list of at "
                "least 2 sections"
            )
        secs = []
        chord_rng = Range(0.0, MAX_LENGTH, lo_open=True, unit="m")
        twist_rng = Range(-MAX_TWIST_DEG, MAX_TWIST_DEG, True, True, unit="deg")
        for i, s in enumerate(secs_in):
            w = f"{n}.sections[{i}]"
            le = check_vec3(f"{w}.le", s.le_b)
            c = check_number(f"{w}.chord", s.chord, chord_rng)
            tw = check_number(f"{w}.twist_deg", s.twist_deg, twist_rng)
            secs.append(Section(tuple(le.tolist()), c, tw))
        for i in range(len(secs) - 1):
            d = np.subtract(secs[i + 1].le_b, secs[i].le_b)
            d_span = math.hypot(d[1], d[2])
            if d_span < 1e-9:
                raise ValueError(
                    f"{n}.sections[{i}].le={list(secs[i].le_b)} and "
                    f"{n}.sections[{i + 1}].le={list(secs[i + 1].le_b)}: degenerate trapezoid "
                    "(zero span: the leading-edge points differ only along x); allowed: "
                    "consecutive sections at least 1e-9 m apart in y-z"
                )
        object.__setattr__(self, "sections", tuple(secs))
        ntrap = len(secs) - 1
        ns = self.n_span
        ns_rng = Range(1, MAX_N_SPAN, unit="panels", integer=True)
        ns_allowed = f"{ns_rng.describe()}, or a list of 1 or {ntrap} of them (one per trapezoid)"
        if isinstance(ns, Sequence | np.ndarray) and not isinstance(ns, str):
            ns_t = tuple(ns)
            if len(ns_t) == 1:
                ns_t = ns_t * ntrap
            if len(ns_t) != ntrap:
                raise ValueError(
                    f"{n}.n_span={_as_list(ns)!r}: {len(ns)} values for {ntrap} trapezoid(s); "
                    f"allowed: {ns_allowed}"
                )
        else:
            ns_t = (ns,) * ntrap
        for v in ns_t:
            if not (
                isinstance(v, int | np.integer)
                and not isinstance(v, bool | np.bool_)
                and 1 <= v <= MAX_N_SPAN
            ):
                raise ValueError(
                    f"{n}.n_span={_as_list(ns)!r}: not allowed; allowed: {ns_allowed}"
                )
        object.__setattr__(self, "n_span", tuple(int(v) for v in ns_t))
        nc = check_number(
            f"{n}.n_chord", self.n_chord, Range(1, MAX_N_CHORD, unit="panels", integer=True)
        )
        object.__setattr__(self, "n_chord", nc)
        if not isinstance(self.chord_spacing, str) or self.chord_spacing not in CHORD_SPACINGS:
            raise ValueError(
                f"{n}.chord_spacing={self.chord_spacing!r}: unknown spacing; "
                f"allowed: {', '.join(CHORD_SPACINGS)}"
            )
        h_rng = Range(H_LOWER, H_UPPER, unit="(fraction of chord)")
        hmin = check_number(f"{n}.h_min", self.h_min, h_rng)
        hmax = check_number(f"{n}.h_max", self.h_max, h_rng)
        if not hmin <= hmax:
            raise ValueError(
                f"{n}.h_min={hmin!r} > {n}.h_max={hmax!r}: not allowed; allowed: "
                f"{_fmt(H_LOWER)} <= h_min <= h_max <= {_fmt(H_UPPER)} (fractions of chord)"
            )
        object.__setattr__(self, "h_min", hmin)
        object.__setattr__(self, "h_max", hmax)
        cd0 = check_number(f"{n}.cd0", self.cd0, Range(0.0, MAX_CD0))
        object.__setattr__(self, "cd0", cd0)
        from morphgym.geometry.camber import parse_naca4

        try:
            parse_naca4(self.camber)
        except ValueError as e:
            raise ValueError(
                f"{n}.camber={self.camber!r}: {e}; allowed: a NACA 4-digit string such as "
                "'0000' or '2412' (a non-zero first digit needs a second digit 1-9)"
            ) from None

    @property
    def n_trapezoids(self) -> int:
        return len(self.sections) - 1


@dataclass(frozen=True)
class MassPart:
    """A rigid mass: total mass (kg), CM (body, m, at q = 0), inertia about its CM (kg m^2).

    ``inertia_b`` is expressed in body axes at q = 0 and rotates with the part.
    """

    name: str
    joint: str
    mass: float
    cm_b: tuple[float, float, float]
    inertia_b: tuple[tuple[float, float, float], ...]

    def __post_init__(self) -> None:
        check_name("masses: part name", self.name)
        n = f"masses.{self.name}"
        check_name(f"{n}.joint", self.joint)
        m = check_number(f"{n}.mass", self.mass, Range(0.0, MAX_MASS, lo_open=True, unit="kg"))
        cm = check_vec3(f"{n}.cm", self.cm_b)
        J = check_inertia(f"{n}.inertia", self.inertia_b)
        object.__setattr__(self, "mass", m)
        object.__setattr__(self, "cm_b", tuple(cm.tolist()))
        object.__setattr__(self, "inertia_b", tuple(tuple(r) for r in J.tolist()))


@dataclass(frozen=True)
class Propulsion:
    """Thrust: maximum (N), first-order lag time constant (s), line of action (body, q = 0)."""

    thrust_max: float = 0.0
    tau: float = 0.5
    point_b: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direction_b: tuple[float, float, float] = (1.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        t = check_number(
            "propulsion.thrust_max", self.thrust_max, Range(0.0, MAX_THRUST, unit="N")
        )
        tau = check_number("propulsion.tau", self.tau, Range(0.0, 1e3, lo_open=True, unit="s"))
        p = check_vec3("propulsion.point", self.point_b)
        d = check_vec3("propulsion.direction", self.direction_b, unit="", nonzero=True)
        nd = float(np.linalg.norm(d))
        object.__setattr__(self, "thrust_max", t)
        object.__setattr__(self, "tau", tau)
        object.__setattr__(self, "point_b", tuple(p.tolist()))
        object.__setattr__(self, "direction_b", tuple((d / nd).tolist()))


@dataclass(frozen=True)
class Reference:
    """Reference area S (m^2), chord c (m) and span b (m) for coefficients."""

    S: float
    c: float
    b: float

    def __post_init__(self) -> None:
        S = check_number("reference.S", self.S, Range(0.0, MAX_AREA, lo_open=True, unit="m^2"))
        c = check_number("reference.c", self.c, Range(0.0, MAX_LENGTH, lo_open=True, unit="m"))
        b = check_number("reference.b", self.b, Range(0.0, MAX_LENGTH, lo_open=True, unit="m"))
        object.__setattr__(self, "S", S)
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "b", b)
