"""``wind_tunnel``: one steady VLM solve at a flow condition, with coefficients.

The flow condition is a :class:`~morphgym.aero.flow.FlowCondition` (airspeed,
alpha, beta, body rates, density, Mach number)::

    wind_tunnel(aircraft, FlowCondition(airspeed=60.0, alpha_deg=2.0), morph={...})

Lattices are reused between calls. Without ``vlm=``, ``wind_tunnel`` keeps
the design-pose mesh per (aircraft, mesh) and the posed, factored lattice per
(aircraft, mesh, wake, Mach number, shape) in a bounded LRU cache
(:data:`LATTICE_CACHE_SIZE` lattices, at most :data:`LATTICE_CACHE_MAX_BYTES`
of lattice buffers; a lattice larger than that alone is not kept). A sweep in
alpha, beta, airspeed or rates at one shape therefore poses the geometry once;
with ``wake="body"`` (or the same flow direction) it also factors the lattice
once. The cache does not change results: a hit returns the same numbers, bit
for bit, as a cold computation (tests/unit/test_tunnel_cache.py).

The aircraft is keyed by identity plus a check of everything the lattice is
built from (reference, morph variables, joints with their drive gains,
planforms, mesh presets): assigning a new value to any of these attributes, or
changing a drive gain or preset in place, retires the aircraft's lattices.
:func:`clear_lattice_cache` empties the cache; :func:`lattice_cache_info`
reports its use.
"""

from __future__ import annotations

import copy
import itertools
import math
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from morphgym.aero.flow import FlowCondition, finite_vec3
from morphgym.aero.vlm import WAKES, VortexLattice
from morphgym.geometry import kinematics as kin
from morphgym.geometry.mesh import mesh_scales


def wind_axes(alpha: float, beta: float) -> np.ndarray:
    """Rows: x_w (along the flight velocity), y_w, z_w in body axes (alpha, beta in rad)."""
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    return np.array(
        [[ca * cb, sb, sa * cb], [-ca * sb, cb, -sa * sb], [-sa, 0.0, ca]],
    )


def body_velocity(airspeed: float, alpha: float, beta: float) -> np.ndarray:
    """Velocity of O relative to the air in body axes for alpha, beta (rad), m/s."""
    return airspeed * wind_axes(alpha, beta)[0]


@dataclass
class WindTunnelResult:
    """Loads and coefficients of a wind-tunnel solve.

    Forces in body axes (N); ``M_b`` about O (N m). Coefficients: CL, CD, CY in
    wind axes on q S; Cl, Cm, Cn in body axes about ``moment_ref`` on q S b,
    q S c, q S b. ``planforms`` maps each planform name to its ``F_b``/``M_b``
    (about O) and CL. ``gamma`` (N,) circulations, ``dp`` (N,) pressure jumps
    (Pa), ``corners`` (N, 4, 3) posed panel corners for plots.
    """

    airspeed: float
    alpha_deg: float
    beta_deg: float
    q_dyn: float
    morph: dict
    F_b: np.ndarray
    M_b: np.ndarray
    CL: float
    CD: float
    CY: float
    Cl: float
    Cm: float
    Cn: float
    gamma: np.ndarray
    dp: np.ndarray
    corners: np.ndarray
    planforms: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        keys = ("airspeed", "alpha_deg", "beta_deg", "CL", "CD", "CY", "Cl", "Cm", "Cn")
        d = {k: float(getattr(self, k)) for k in keys}
        d.update({f"{k}_deg": math.degrees(v) for k, v in self.morph.items()})
        d.update({f"F{a}_b": float(self.F_b[i]) for i, a in enumerate("xyz")})
        d.update({f"M{a}_b": float(self.M_b[i]) for i, a in enumerate("xyz")})
        return d


LATTICE_CACHE_SIZE = 16  # lattices kept by wind_tunnel (least recently used dropped first)
LATTICE_CACHE_MAX_BYTES = 128 * 2**20  # their buffers at most (245 panels: 2.5 MB each)
_MESH_CACHE_SIZE = 16  # design-pose meshes (small: ~0.3 kB per panel)
# what the lattice is built from; anything else the call reads afresh
_LATTICE_ATTRS = ("reference", "morph_vars", "joints", "planforms", "mesh_presets")


class _Token:
    """An aircraft's lattice inputs as they were when its cache serial was issued.

    The attributes are immutable (frozen dataclasses of tuples) except the joints'
    drive dicts and the mesh presets, whose contents are compared against copies.
    """

    __slots__ = ("serial", "refs", "drives", "presets")

    def __init__(self, serial: int, aircraft):
        self.serial = serial
        self.refs = tuple(getattr(aircraft, k) for k in _LATTICE_ATTRS)
        self.drives = tuple(dict(j.drive) for j in aircraft.joints)
        self.presets = copy.deepcopy(aircraft.mesh_presets)

    def matches(self, aircraft) -> bool:
        for k, r in zip(_LATTICE_ATTRS, self.refs, strict=True):
            if getattr(aircraft, k) is not r:
                return False
        if aircraft.mesh_presets != self.presets:
            return False
        return all(j.drive == d for j, d in zip(aircraft.joints, self.drives, strict=True))


class _LatticeCache:
    def __init__(self):
        self.lock = threading.RLock()
        self.lattices = OrderedDict()  # key -> (VortexLattice, posed corners, bytes)
        self.meshes = OrderedDict()  # (serial, mesh key) -> PanelSet
        self.tokens = weakref.WeakKeyDictionary()  # aircraft -> _Token
        self.serials = itertools.count(1)  # never reused: a new object never hits old keys
        self.nbytes = 0
        self.hits = 0
        self.misses = 0

    def clear(self) -> None:
        with self.lock:
            self.lattices.clear()
            self.meshes.clear()
            self.tokens = weakref.WeakKeyDictionary()
            self.nbytes = 0
            self.hits = self.misses = 0

    def serial(self, aircraft) -> int:
        tok = self.tokens.get(aircraft)
        if tok is not None and tok.matches(aircraft):
            return tok.serial
        if tok is not None:  # changed since: its lattices can never hit again
            self._drop(lambda key, s=tok.serial: key[0] == s)
        tok = _Token(next(self.serials), aircraft)
        self.tokens[aircraft] = tok
        return tok.serial

    def _drop(self, pred) -> None:
        for key in [k for k in self.lattices if pred(k)]:
            self.nbytes -= self.lattices.pop(key)[2]
        for key in [k for k in self.meshes if pred(k)]:
            del self.meshes[key]

    def lattice(self, aircraft, mesh, wake, rho, mach, q):
        """(VortexLattice posed at q, its posed corners (N, 4, 3)), cached."""
        serial = self.serial(aircraft)
        mkey = (serial, mesh if isinstance(mesh, str) else mesh_scales(mesh))
        key = (*mkey, wake, mach, q.tobytes())
        hit = self.lattices.get(key)
        if hit is not None:
            self.lattices.move_to_end(key)
            self.hits += 1
            return hit[0], hit[1]
        self.misses += 1
        panels = self.meshes.get(mkey)
        if panels is None:
            panels = aircraft.panels(mesh)
            self.meshes[mkey] = panels
            while len(self.meshes) > _MESH_CACHE_SIZE:
                self.meshes.popitem(last=False)
        else:
            self.meshes.move_to_end(mkey)
        vlm = VortexLattice(aircraft, mesh=mesh, wake=wake, rho=rho, mach=mach, panels=panels)
        vlm.set_shape(q)
        corners = np.empty((panels.n * 4, 3))
        kin.transform_points(
            panels.corners.reshape(-1, 3), np.repeat(panels.body, 4), vlm.tree.R, vlm.tree.t,
            corners,
        )  # fmt: skip
        corners = corners.reshape(panels.n, 4, 3)
        # the lattice's own buffers; the n x n ones are allocated here, the float32
        # factors (mixed precision) on the first build
        n = vlm.n
        size = sum(v.nbytes for v in vars(vlm).values() if isinstance(v, np.ndarray))
        size += 4 * n * n if n >= vlm.mixed_min_n else 0
        if size <= LATTICE_CACHE_MAX_BYTES:
            self.lattices[key] = (vlm, corners, size)
            self.nbytes += size
            while len(self.lattices) > LATTICE_CACHE_SIZE or self.nbytes > LATTICE_CACHE_MAX_BYTES:
                self.nbytes -= self.lattices.popitem(last=False)[1][2]
        return vlm, corners


_CACHE = _LatticeCache()


def clear_lattice_cache() -> None:
    """Drop every mesh and lattice ``wind_tunnel`` keeps (and reset the counters)."""
    _CACHE.clear()


def lattice_cache_info() -> dict:
    """``wind_tunnel``'s cache use: hits, misses, lattices and meshes kept, bytes,
    and the bounds (max_lattices, max_bytes)."""
    c = _CACHE
    with c.lock:
        return {
            "hits": c.hits,
            "misses": c.misses,
            "lattices": len(c.lattices),
            "meshes": len(c.meshes),
            "bytes": c.nbytes,
            "max_lattices": LATTICE_CACHE_SIZE,
            "max_bytes": LATTICE_CACHE_MAX_BYTES,
        }


def wind_tunnel(
    aircraft,
    flow: FlowCondition | None = None,
    morph=None,
    morph_rates=None,
    wake: str = "freestream",
    mesh="paper",
    moment_ref=None,
    vlm: VortexLattice | None = None,
) -> WindTunnelResult:
    """Steady loads at a flow condition (paper's "wind-tunnel simulation").

    Args:
        aircraft: an :class:`~morphgym.aircraft.Aircraft`.
        flow: the :class:`~morphgym.aero.flow.FlowCondition` (airspeed, alpha_deg,
            beta_deg, rates_b about O, rho, mach); None = ``FlowCondition()``
            (90 m/s, 0 deg, no rates, 1.225 kg/m^3, Mach 0). ``moment_ref`` moves
            only the moment reference, not the axis of ``rates_b``.
        morph: {name: rad} (unnamed variables at their reference value), or None.
        morph_rates: {name: rad/s} morphing rates, enter the boundary condition.
        wake: "freestream" or "body". mesh: preset or refinement factor.
        moment_ref: moment reference for Cl, Cm, Cn (body, m); default the
            aircraft's ``moment_ref_b``.
        vlm: solve on this :class:`VortexLattice` (its mesh/wake/mach win over
            ``mesh``, ``wake`` and ``flow.mach``; ``flow.rho`` still applies)
            instead of the module's lattice cache (see the module docstring).
    """
    from morphgym.aircraft.aircraft import Aircraft

    if not isinstance(aircraft, Aircraft):
        raise ValueError(f"aircraft={aircraft!r}: not allowed; allowed: an Aircraft")
    if flow is None:
        flow = FlowCondition()
    elif not isinstance(flow, FlowCondition):
        raise ValueError(
            f"flow={flow!r}: not allowed; allowed: None or a FlowCondition, "
            "e.g. FlowCondition(airspeed=90.0, alpha_deg=2.0)"
        )
    V, a, b, rho = flow.airspeed, flow.alpha_deg, flow.beta_deg, flow.rho
    w_b = np.array(flow.rates_b)
    q = aircraft.morph_vector(morph, name="morph")
    # zero rates as None: the lattice then skips the morphing velocities (they are 0)
    p = None if morph_rates is None else aircraft.rate_vector(morph_rates, name="morph_rates")
    ref_b = aircraft.moment_ref_b if moment_ref is None else moment_ref
    mref = finite_vec3("moment_ref", ref_b, "m")
    alpha, beta = math.radians(a), math.radians(b)
    axes = wind_axes(alpha, beta)
    V_b = V * axes[0]
    if vlm is None:
        if not isinstance(wake, str) or wake not in WAKES:
            raise ValueError(f"wake={wake!r}: not allowed; allowed: {', '.join(WAKES)}")
        mesh_scales(mesh)  # raises ValueError naming mesh
        with _CACHE.lock:  # a cached lattice is not safe to solve from two threads at once
            vlm, corners = _CACHE.lattice(aircraft, mesh, wake, rho, flow.mach, q)
            vlm.rho = rho
            loads = vlm.solve(V_b, w_b, q, p, rho=rho)
            if vlm.n >= vlm.mixed_min_n and vlm._fac.dtype != np.float32:
                # refinement failed and the factors fell back to double: a cold lattice
                # would try single precision first, so the next hit must rebuild
                vlm._d_mat = None
        corners = corners.copy()
    else:
        if not isinstance(vlm, VortexLattice) or vlm.aircraft is not aircraft:
            raise ValueError(
                f"vlm={vlm!r}: not allowed; allowed: None or a VortexLattice of this aircraft"
            )
        vlm.rho = rho
        loads = vlm.solve(V_b, w_b, q, p, rho=rho)
        ps = vlm.panels
        corners = np.empty((ps.n * 4, 3))
        kin.transform_points(
            ps.corners.reshape(-1, 3), np.repeat(ps.body, 4), vlm.tree.R, vlm.tree.t, corners
        )
        corners = corners.reshape(ps.n, 4, 3)
    ref = aircraft.reference
    qd = 0.5 * vlm.rho * V * V
    qS = qd * ref.S
    F, M = loads.F_b, loads.M_b
    Fw = axes @ F
    fx, fy, fz = F.tolist()
    rx, ry, rz = mref.tolist()
    # moments about moment_ref: M - r x F
    mx = float(M[0]) - (ry * fz - rz * fy)
    my = float(M[1]) - (rz * fx - rx * fz)
    mz = float(M[2]) - (rx * fy - ry * fx)
    zw = axes[2]
    CLp = (zw @ loads.F_planform.T).tolist()
    planforms = {}
    for k, name in enumerate(vlm.panels.planform_names):
        planforms[name] = {
            "F_b": loads.F_planform[k].copy(),
            "M_b": loads.M_planform[k].copy(),
            "CL": -CLp[k] / qS,
        }
    return WindTunnelResult(
        airspeed=V,
        alpha_deg=a,
        beta_deg=b,
        q_dyn=qd,
        morph=dict(zip(aircraft.morph_names, q.tolist(), strict=True)),
        F_b=F,
        M_b=M,
        CL=float(-Fw[2] / qS),
        CD=float(-Fw[0] / qS),
        CY=float(Fw[1] / qS),
        Cl=mx / (qS * ref.b),
        Cm=my / (qS * ref.c),
        Cn=mz / (qS * ref.b),
        gamma=loads.gamma,
        dp=loads.dp,
        corners=corners,
        planforms=planforms,
    )
