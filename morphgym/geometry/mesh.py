"""Planforms -> trapezoids -> tensor-product vortex-lattice mesh (paper section II).

The mesh is built once, in the design pose (all morph variables zero), as flat
float64 arrays. Poses for other morph vectors come from the joint-tree
transforms in :mod:`morphgym.geometry.kinematics`.
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
from numba import njit

from morphgym.geometry.camber import camber_slope
from morphgym.geometry.spacing import chord_stations, uniform


@dataclass(frozen=True)
class PanelSet:
    """Flat panel arrays in the design pose (body axes, m). N panels.

    Attributes:
        A, B: (N, 3) bound-leg end points (quarter-chord line of each panel).
        C: (N, 3) control points (three-quarter chord, mid-span of the panel).
        M: (N, 3) bound-leg midpoints (where Kutta-Joukowski loads act).
        normal: (N, 3) unit camber normals at the control points.
        corners: (N, 4, 3) panel corners (LE-left, LE-right, TE-right, TE-left).
        area: (N,) panel areas, m^2.
        body: (N,) int rigid-body index (0 = airframe, j + 1 = joint j).
        planform: (N,) int planform index.
        cd0: (N,) parasite-drag coefficient of the panel's planform.
        planform_names: names in index order.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    M: np.ndarray
    normal: np.ndarray
    corners: np.ndarray
    area: np.ndarray
    body: np.ndarray
    planform: np.ndarray
    cd0: np.ndarray
    planform_names: tuple[str, ...]

    @property
    def n(self) -> int:
        return int(self.A.shape[0])


class ChordStrips(NamedTuple):
    """A planform's chordwise strips (nc,), as chord fractions (0 leading edge, 1 trailing)."""

    x0: np.ndarray  # strip leading edges
    x1: np.ndarray  # strip trailing edges
    xq: np.ndarray  # quarter-chord points (bound legs)
    xc: np.ndarray  # three-quarter-chord points (control points)
    slope: np.ndarray  # camber slope dz/dx at xc


class MeshArrays(NamedTuple):
    """The panel arrays :func:`trapezoid_panels` fills (design pose, body axes); the
    fields of :class:`PanelSet` of the same names."""

    A: np.ndarray  # (N, 3) m, bound-leg start
    B: np.ndarray  # (N, 3) m, bound-leg end
    C: np.ndarray  # (N, 3) m, control point
    M: np.ndarray  # (N, 3) m, bound-leg midpoint
    normal: np.ndarray  # (N, 3) unit camber normal at C
    corners: np.ndarray  # (N, 4, 3) m, LE-left, LE-right, TE-right, TE-left
    area: np.ndarray  # (N,) m^2


def oriented_sections(planform) -> tuple[list, tuple[int, ...]]:
    """Sections ordered so that the lattice normal points up (-z_b) for lifting surfaces.

    Kutta-Joukowski loads do not depend on the order, but camber does: it is
    applied towards the normal. Vertical surfaces keep the given order.
    """
    secs = list(planform.sections)
    n_span = tuple(planform.n_span)
    (_, y0, z0), (_, y1, z1) = secs[0].le_b, secs[-1].le_b
    # (-x_b) x (le1 - le0), written out: the chord direction has one non-zero component
    nz = -(y1 - y0)
    if nz > 1e-9 * np.sqrt((z1 - z0) ** 2 + nz * nz):
        secs = secs[::-1]
        n_span = n_span[::-1]
    return secs, n_span


def section_chord_vectors(secs) -> np.ndarray:
    """(K, 3) chord vectors LE -> TE with the sections' nose-up twist applied."""
    le = np.array([s.le_b for s in secs], dtype=float)
    twist = np.radians(np.array([s.twist_deg for s in secs], dtype=float))
    chord = np.array([s.chord for s in secs], dtype=float)
    out = np.empty_like(le)
    _chord_vectors(le, chord, np.cos(twist), np.sin(twist), out)
    return out


@njit(cache=True)
def _chord_vectors(le, chord, cos_t, sin_t, out):
    """Chord vectors: -x_b rotated nose-up by the twist about the local span direction
    (central difference of the leading edges; one-sided at the ends)."""
    K = le.shape[0]
    nu = np.empty(3)
    for k in range(K):
        lo, hi = max(k - 1, 0), min(k + 1, K - 1)
        bx = le[hi, 0] - le[lo, 0]
        by = le[hi, 1] - le[lo, 1]
        bz = le[hi, 2] - le[lo, 2]
        _cross_unit(-1.0, 0.0, 0.0, bx, by, bz, nu)
        c, s = cos_t[k], sin_t[k]
        out[k, 0] = chord[k] * (c * -1.0 - s * nu[0])
        out[k, 1] = chord[k] * (c * 0.0 - s * nu[1])
        out[k, 2] = chord[k] * (c * 0.0 - s * nu[2])


def planform_mesh(planform, chord_scale: float = 1.0, span_scale: float = 1.0):
    """Panel arrays of one planform. ``*_scale`` refine (> 1) or coarsen the mesh.

    Returns a dict of arrays (design pose) without body/planform indices.
    """
    from morphgym.aircraft.model import Planform

    if not isinstance(planform, Planform):
        raise ValueError(f"planform={planform!r}: not allowed; allowed: a Planform")
    for nm, v in (("chord_scale", chord_scale), ("span_scale", span_scale)):
        if not (_is_real(v) and np.isfinite(v) and 0.0 < v <= MAX_SCALE):
            raise ValueError(f"{nm}={v!r}: not allowed; allowed: a number in (0, {MAX_SCALE:g}]")
    secs, n_span = oriented_sections(planform)
    le = np.array([s.le_b for s in secs])
    cv = section_chord_vectors(secs)
    if planform.chord_spacing == "nonuniform":
        h_max = min(0.5, planform.h_max / chord_scale)
        h_min = min(planform.h_min / chord_scale, h_max)  # coarsening may push it past h_max
        xs = chord_stations("nonuniform", 0, h_min, h_max)
    else:
        nc = max(1, int(round(planform.n_chord * chord_scale)))
        xs = chord_stations(planform.chord_spacing, nc, 0.0, 0.0)
    x0, x1 = xs[:-1], xs[1:]
    xq = x0 + 0.25 * (x1 - x0)
    xc = x0 + 0.75 * (x1 - x0)
    slope = np.ascontiguousarray(camber_slope(planform.camber, xc), dtype=float)
    etas = [uniform(max(1, int(round(n_span[t] * span_scale)))) for t in range(len(secs) - 1)]
    eta_ptr = np.zeros(len(etas) + 1, dtype=np.int64)
    eta_ptr[1:] = np.cumsum([e.size for e in etas])
    n = xq.size * int(sum(e.size - 1 for e in etas))
    out = {
        "A": np.empty((n, 3)),
        "B": np.empty((n, 3)),
        "C": np.empty((n, 3)),
        "M": np.empty((n, 3)),
        "normal": np.empty((n, 3)),
        "corners": np.empty((n, 4, 3)),
        "area": np.empty(n),
    }
    strips = ChordStrips(np.ascontiguousarray(x0), np.ascontiguousarray(x1), xq, xc, slope)
    trapezoid_panels(
        np.ascontiguousarray(le, dtype=float), np.ascontiguousarray(cv, dtype=float), strips,
        np.concatenate(etas), eta_ptr, MeshArrays(**out),
    )  # fmt: skip
    return out


@njit(cache=True)
def _point(le, cv, t, xi, et, out):
    """Bilinear surface between sections t and t + 1 at chord fraction xi, span fraction et."""
    for k in range(3):
        p0 = le[t, k] + xi * cv[t, k]
        p1 = le[t + 1, k] + xi * cv[t + 1, k]
        out[k] = (1.0 - et) * p0 + et * p1


@njit(cache=True)
def _cross_unit(ax, ay, az, bx, by, bz, out):
    """out = unit(a x b); the operation order of numpy's cross and norm (same bits)."""
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    r = np.sqrt(cx * cx + cy * cy + cz * cz)
    out[0] = cx / r
    out[1] = cy / r
    out[2] = cz / r


@njit(cache=True)
def trapezoid_panels(le, cv, strips, eta, eta_ptr, out):
    """Panels of the trapezoids between consecutive sections, trapezoid by trapezoid,
    chordwise strip by strip, spanwise across each strip (the lattice's run order).

    le, cv: (K, 3) section leading edges and chord vectors, m; strips: the
    :class:`ChordStrips`; eta: spanwise stations of trapezoid t in
    eta[eta_ptr[t]:eta_ptr[t + 1]]. Fills ``out``, a :class:`MeshArrays`.
    """
    x0, x1, xq, xc, slope = strips.x0, strips.x1, strips.xq, strips.xc, strips.slope
    A, B, C, M, normal = out.A, out.B, out.C, out.M, out.normal
    corners, area = out.corners, out.area
    nc = xq.shape[0]
    c0 = np.empty(3)
    c1 = np.empty(3)
    nf = np.empty(3)
    ch = np.empty(3)
    k = 0
    for t in range(eta_ptr.shape[0] - 1):
        lo = eta_ptr[t]
        ns = eta_ptr[t + 1] - lo - 1
        for i in range(nc):
            for j in range(ns):
                e0 = eta[lo + j]
                e1 = eta[lo + j + 1]
                em = 0.5 * (e0 + e1)
                _point(le, cv, t, xq[i], e0, A[k])
                _point(le, cv, t, xq[i], e1, B[k])
                _point(le, cv, t, xc[i], em, C[k])
                for d in range(3):
                    M[k, d] = 0.5 * (A[k, d] + B[k, d])
                # local chord at mid-span: normal of the flat panel, then tilted by the camber
                _point(le, cv, t, x1[i], em, c1)
                _point(le, cv, t, x0[i], em, c0)
                lx = c1[0] - c0[0]
                ly = c1[1] - c0[1]
                lz = c1[2] - c0[2]
                _cross_unit(
                    lx, ly, lz, B[k, 0] - A[k, 0], B[k, 1] - A[k, 1], B[k, 2] - A[k, 2], nf
                )
                r = np.sqrt(lx * lx + ly * ly + lz * lz)
                ch[0] = lx / r
                ch[1] = ly / r
                ch[2] = lz / r
                s = slope[i]
                gx = nf[0] - s * ch[0]
                gy = nf[1] - s * ch[1]
                gz = nf[2] - s * ch[2]
                r = np.sqrt(gx * gx + gy * gy + gz * gz)
                normal[k, 0] = gx / r
                normal[k, 1] = gy / r
                normal[k, 2] = gz / r
                cr = corners[k]
                _point(le, cv, t, x0[i], e0, cr[0])
                _point(le, cv, t, x0[i], e1, cr[1])
                _point(le, cv, t, x1[i], e1, cr[2])
                _point(le, cv, t, x1[i], e0, cr[3])
                dx = cr[2, 0] - cr[0, 0]
                dy = cr[2, 1] - cr[0, 1]
                dz = cr[2, 2] - cr[0, 2]
                fx = cr[1, 0] - cr[3, 0]
                fy = cr[1, 1] - cr[3, 1]
                fz = cr[1, 2] - cr[3, 2]
                ax = dy * fz - dz * fy
                ay = dz * fx - dx * fz
                az = dx * fy - dy * fx
                area[k] = 0.5 * np.sqrt(ax * ax + ay * ay + az * az)
                k += 1


MAX_SCALE = 20.0  # largest mesh refinement factor


def _is_real(v) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(
        v, bool | np.bool_
    )


MESH_PRESETS = {
    # (chordwise refinement, spanwise refinement) applied to the TOML's base counts
    "coarse": (0.75, 0.75),  # gull wing: 144 panels (see README, mesh convergence)
    "paper": (1.0, 1.0),
    "fine": (2.0, 2.0),
    "converged": (4.0, 4.0),
}


def mesh_scales(mesh) -> tuple[float, float]:
    """Resolve a mesh argument: preset name, a refinement factor, or (chord, span) factors."""
    allowed = (
        f"allowed: a preset ({', '.join(MESH_PRESETS)}), a refinement factor in "
        f"(0, {MAX_SCALE:g}], or (chordwise, spanwise) factors in (0, {MAX_SCALE:g}]"
    )
    if isinstance(mesh, str):
        if mesh not in MESH_PRESETS:
            raise ValueError(f"mesh={mesh!r}: unknown preset; {allowed}")
        return MESH_PRESETS[mesh]
    if _is_real(mesh):
        if not (np.isfinite(mesh) and 0.0 < mesh <= MAX_SCALE):
            raise ValueError(f"mesh={mesh!r}: out of range; {allowed}")
        return float(mesh), float(mesh)
    if (
        not isinstance(mesh, tuple | list | np.ndarray)
        or len(mesh) != 2
        or not all(_is_real(v) for v in mesh)
        or not all(np.isfinite(v) and 0.0 < v <= MAX_SCALE for v in mesh)
    ):
        raise ValueError(f"mesh={mesh!r}: not allowed; {allowed}")
    return float(mesh[0]), float(mesh[1])


def build_panels(aircraft, mesh="paper") -> PanelSet:
    """Collapse all planforms of ``aircraft`` into one :class:`PanelSet`."""
    presets = getattr(aircraft, "mesh_presets", {})
    if isinstance(mesh, str) and mesh in presets:
        table = presets[mesh]
        pfs = []
        for pf in aircraft.planforms:
            for pattern, fields in table.items():
                if fnmatch.fnmatch(pf.name, pattern):
                    pf = replace(pf, **fields)
                    break
            pfs.append(pf)
        cs, ss = 1.0, 1.0
    else:
        pfs = list(aircraft.planforms)
        cs, ss = mesh_scales(mesh)
    parts = []
    body_idx, pf_idx, cd0 = [], [], []
    for k, pf in enumerate(pfs):
        d = planform_mesh(pf, cs, ss)
        parts.append(d)
        n = d["A"].shape[0]
        body_idx.append(np.full(n, aircraft.body_index(pf.joint), dtype=np.int64))
        pf_idx.append(np.full(n, k, dtype=np.int64))
        cd0.append(np.full(n, pf.cd0))
    cat = {key: np.ascontiguousarray(np.concatenate([p[key] for p in parts])) for key in parts[0]}
    return PanelSet(
        A=cat["A"],
        B=cat["B"],
        C=cat["C"],
        M=cat["M"],
        normal=cat["normal"],
        corners=cat["corners"],
        area=cat["area"],
        body=np.concatenate(body_idx),
        planform=np.concatenate(pf_idx),
        cd0=np.concatenate(cd0),
        planform_names=tuple(p.name for p in aircraft.planforms),
    )
