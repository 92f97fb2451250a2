"""The :class:`Aircraft`: a validated, immutable collection of morph variables,
joints, planforms and mass parts, with helpers that collapse it into arrays."""

from __future__ import annotations

import fnmatch
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from morphgym.aircraft.model import (
    BODY,
    CHORD_SPACINGS,
    H_LOWER,
    H_UPPER,
    MAX_CD0,
    MAX_LENGTH,
    MAX_N_CHORD,
    MAX_N_SPAN,
    MAX_TWIST_DEG,
    POSITIVE,
    Joint,
    MassPart,
    MorphVariable,
    Planform,
    Propulsion,
    Range,
    Reference,
    Section,
    check_name,
    check_number,
    check_vec3,
)
from morphgym.geometry.camber import parse_naca4
from morphgym.geometry.kinematics import JointTree, transform_points


@dataclass(frozen=True)
class MassProperties:
    """Mass (kg), CM ``cm_b`` (body, m) and inertia ``inertia_b`` about O (kg m^2)."""

    mass: float
    cm_b: np.ndarray
    inertia_b: np.ndarray

    @property
    def inertia_cm_b(self) -> np.ndarray:
        """Inertia about the CM (parallel-axis theorem), kg m^2."""
        d = self.cm_b
        return self.inertia_b - self.mass * (float(d @ d) * np.eye(3) - np.outer(d, d))


class Aircraft:
    """A morphing aircraft. Build with :meth:`from_toml`, :meth:`simple_wing` or directly.

    Args:
        name: label.
        reference: reference area/chord/span for coefficients.
        morph_vars: the morph variables, in state-vector order.
        joints: revolute joints; any order (sorted parent-first here).
        planforms: lifting surfaces.
        masses: rigid mass parts (may be empty for aero-only use).
        propulsion: thrust model.
        moment_ref_b: default moment reference point for coefficients (m).
    """

    def __init__(
        self,
        name: str,
        reference: Reference,
        morph_vars: tuple[MorphVariable, ...] = (),
        joints: tuple[Joint, ...] = (),
        planforms: tuple[Planform, ...] = (),
        masses: tuple[MassPart, ...] = (),
        propulsion: Propulsion | None = None,
        moment_ref_b: tuple[float, float, float] = (0.0, 0.0, 0.0),
        mesh_presets: dict | None = None,
    ):
        self.name = check_name("name", name)
        if not isinstance(reference, Reference):
            raise ValueError(f"reference={reference!r}: not allowed; allowed: a Reference")
        self.reference = reference
        self.morph_vars = _typed("morph_vars", morph_vars, MorphVariable)
        joints = _typed("joints", joints, Joint)
        self.planforms = _typed("planforms", planforms, Planform)
        self.masses = _typed("masses", masses, MassPart)
        if propulsion is not None and not isinstance(propulsion, Propulsion):
            raise ValueError(
                f"propulsion={propulsion!r}: not allowed; allowed: a Propulsion or None"
            )
        self.propulsion = propulsion or Propulsion()
        self.moment_ref_b = tuple(check_vec3("reference.moment_ref", moment_ref_b).tolist())
        self.mesh_presets = _check_mesh_presets(mesh_presets or {}, self.planforms)
        names = [v.name for v in self.morph_vars]
        _unique("morph", names)
        _unique("joints", [j.name for j in joints])
        _unique("planforms", [p.name for p in self.planforms])
        _unique("masses", [m.name for m in self.masses])
        if not self.planforms:
            raise ValueError("planforms: an aircraft needs at least one planform")
        self.joints = _sort_joints(tuple(joints))
        jnames = {j.name for j in self.joints}
        for j in self.joints:
            for var in j.drive:
                if var not in names:
                    raise ValueError(
                        f"joints.{j.name}.drive.{var}: unknown morph variable {var!r}; "
                        f"allowed: {', '.join(names) or '(none defined)'}"
                    )
        for kind, items in (("planforms", self.planforms), ("masses", self.masses)):
            for it in items:
                if it.joint != BODY and it.joint not in jnames:
                    raise ValueError(
                        f"{kind}.{it.name}.joint: unknown joint {it.joint!r}; "
                        f"allowed: {', '.join([BODY, *sorted(jnames)])}"
                    )

    # ------------------------------------------------------------------ indexing
    @property
    def morph_names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.morph_vars)

    @property
    def n_morph(self) -> int:
        return len(self.morph_vars)

    def body_index(self, joint_name: str) -> int:
        """Rigid-body index of the part hanging on ``joint_name`` (0 = airframe)."""
        if joint_name == BODY:
            return 0
        for j, jt in enumerate(self.joints):
            if jt.name == joint_name:
                return j + 1
        raise ValueError(f"unknown joint {joint_name!r}")

    @cached_property
    def q_lower(self) -> np.ndarray:
        return np.array([v.lower for v in self.morph_vars])

    @cached_property
    def q_upper(self) -> np.ndarray:
        return np.array([v.upper for v in self.morph_vars])

    @cached_property
    def q_reference(self) -> np.ndarray:
        return np.array([v.reference for v in self.morph_vars])

    def morph_vector(self, morph=None, *, name: str = "morph", base=None) -> np.ndarray:
        """Morph dict ({name: rad}), array, or None (reference) -> validated q (nv,).

        Names not in the dict keep their value in ``base`` (default: reference).
        Values outside a variable's limits raise ValueError naming it.
        """
        q = (self.q_reference if base is None else np.asarray(base, dtype=float)).copy()
        if morph is None:
            return q
        if isinstance(morph, Mapping):
            for key, val in morph.items():
                if key not in self.morph_names:
                    raise ValueError(
                        f"{name}: unknown morph variable {key!r}; "
                        f"allowed: {', '.join(self.morph_names) or '(none)'}"
                    )
                q[self.morph_names.index(key)] = _finite(f"{name}[{key!r}]", val)
        else:
            arr = _float_array(morph)
            if arr is None or arr.shape != (self.n_morph,):
                raise ValueError(
                    f"{name}={morph!r}: not allowed; allowed: a dict {{name: rad}} or "
                    f"{self.n_morph} finite numbers ({', '.join(self.morph_names)})"
                )
            if not np.all(np.isfinite(arr)):
                raise ValueError(
                    f"{name}={arr.tolist()}: not finite; allowed: {self.n_morph} finite numbers"
                )
            q = arr.copy()
        for i, v in enumerate(self.morph_vars):
            if not (v.lower - 1e-12 <= q[i] <= v.upper + 1e-12):
                raise ValueError(
                    f"{name}[{v.name!r}]={float(q[i])!r} rad ({math.degrees(q[i]):.3f} deg): "
                    f"outside the limits of {v.name!r}; allowed: [{v.lower:.6g}, {v.upper:.6g}] "
                    f"rad ([{math.degrees(v.lower):.2f}, {math.degrees(v.upper):.2f}] deg)"
                )
        return q

    def rate_vector(self, rates=None, *, name: str = "morph_rates") -> np.ndarray:
        """Morph-rate dict/array/None -> validated finite p (nv,), rad/s."""
        p = np.zeros(self.n_morph)
        if rates is None:
            return p
        if isinstance(rates, Mapping):
            for key, val in rates.items():
                if key not in self.morph_names:
                    raise ValueError(
                        f"{name}: unknown morph variable {key!r}; "
                        f"allowed: {', '.join(self.morph_names) or '(none)'}"
                    )
                p[self.morph_names.index(key)] = _finite(f"{name}[{key!r}]", val)
            return p
        arr = _float_array(rates)
        if arr is None or arr.shape != (self.n_morph,) or not np.all(np.isfinite(arr)):
            raise ValueError(
                f"{name}={rates!r}: not allowed; allowed: a dict {{name: rad/s}} or "
                f"{self.n_morph} finite numbers ({', '.join(self.morph_names)})"
            )
        return arr.copy()

    # ------------------------------------------------------------------ arrays
    def joint_tree(self) -> JointTree:
        """A fresh :class:`JointTree` (own buffers) for this aircraft."""
        nj = len(self.joints)
        parent = np.array([self.body_index(j.parent) for j in self.joints], dtype=np.int64)
        axis = np.array([j.axis_b for j in self.joints]).reshape(nj, 3)
        hinge = np.array([j.hinge_b for j in self.joints]).reshape(nj, 3)
        gains = np.zeros((nj, self.n_morph))
        for k, j in enumerate(self.joints):
            for var, g in j.drive.items():
                gains[k, self.morph_names.index(var)] = g
        return JointTree(parent, axis, hinge, gains)

    def mass_properties(self, morph=None) -> MassProperties:
        """Total mass, CM and inertia about O for a morph state (None = reference; eqs. 23-24)."""
        if not self.masses:
            raise ValueError(f"aircraft {self.name!r} has no mass parts")
        q = self.morph_vector(morph)
        tree = self.joint_tree()
        tree.pose(q)
        m_tot = 0.0
        first = np.zeros(3)
        J = np.zeros((3, 3))
        for mp in self.masses:
            k = self.body_index(mp.joint)
            R = tree.R[k]
            c = R @ np.asarray(mp.cm_b) + tree.t[k]
            m_tot += mp.mass
            first += mp.mass * c
            J += R @ np.asarray(mp.inertia_b) @ R.T + mp.mass * (
                c @ c * np.eye(3) - np.outer(c, c)
            )
        return MassProperties(m_tot, first / m_tot, J)

    def translated(self, delta_b, move_moment_ref: bool = True) -> Aircraft:
        """A copy with every point (sections, hinges, CMs, thrust and, unless
        ``move_moment_ref`` is False, the moment reference) moved by delta_b."""
        d = np.asarray(delta_b, dtype=float)

        def mv(p):
            return tuple((np.asarray(p) + d).tolist())

        joints = tuple(replace(j, hinge_b=mv(j.hinge_b)) for j in self.joints)
        planforms = tuple(
            replace(p, sections=tuple(replace(s, le_b=mv(s.le_b)) for s in p.sections))
            for p in self.planforms
        )
        masses = tuple(replace(m, cm_b=mv(m.cm_b)) for m in self.masses)
        prop = replace(self.propulsion, point_b=mv(self.propulsion.point_b))
        return Aircraft(
            self.name,
            self.reference,
            self.morph_vars,
            joints,
            planforms,
            masses,
            prop,
            mv(self.moment_ref_b) if move_moment_ref else self.moment_ref_b,
            self.mesh_presets,
        )

    def panels(self, mesh="paper"):
        """Design-pose :class:`~morphgym.geometry.mesh.PanelSet` for a mesh preset/factor."""
        from morphgym.geometry.mesh import build_panels

        return build_panels(self, mesh)

    def panel_points(self, morph=None, mesh="paper"):
        """Posed panel arrays (A, B, C, M, normal) for a morph state, as a dict of (N, 3)."""
        from morphgym.geometry.kinematics import rotate_vectors

        ps = self.panels(mesh)
        tree = self.joint_tree()
        tree.pose(self.morph_vector(morph))
        out = {}
        for key in ("A", "B", "C", "M"):
            X = np.empty_like(getattr(ps, key))
            transform_points(getattr(ps, key), ps.body, tree.R, tree.t, X)
            out[key] = X
        nrm = np.empty_like(ps.normal)
        rotate_vectors(ps.normal, ps.body, tree.R, nrm)
        out["normal"] = nrm
        return out

    # ------------------------------------------------------------------ export
    def multibody(self) -> list[dict]:
        """Rigid-part tree at q = 0 for outside multibody tools (docs/design.md section 5).

        One dict per rigid body (airframe first): name, parent (None for the
        root), mass, com (own frame), inertia (about com, own frame), joint_pos
        (parent frame), joint_axis (parent frame, None for the root), drive.
        A part's own frame has its origin at its joint (the root's at O) and, at
        q = 0, its parent's orientation, so at q = 0 every frame is parallel to
        the body frame. Mass parts on the same body are lumped exactly.
        """
        origins = [np.zeros(3)] + [np.asarray(j.hinge_b) for j in self.joints]
        names = [BODY] + [j.name for j in self.joints]
        out = []
        for k, nm in enumerate(names):
            parts = [m for m in self.masses if self.body_index(m.joint) == k]
            m = sum(p.mass for p in parts)
            if m > 0.0:
                com = sum(p.mass * np.asarray(p.cm_b) for p in parts) / m
                J = np.zeros((3, 3))
                for p in parts:
                    r = np.asarray(p.cm_b) - com
                    J += np.asarray(p.inertia_b) + p.mass * (r @ r * np.eye(3) - np.outer(r, r))
            else:
                com, J = origins[k].copy(), np.zeros((3, 3))
            if k == 0:
                parent, jpos, jaxis, drive = None, np.zeros(3), None, {}
            else:
                jt = self.joints[k - 1]
                pk = self.body_index(jt.parent)
                parent = names[pk]
                jpos = np.asarray(jt.hinge_b) - origins[pk]
                jaxis = np.asarray(jt.axis_b)
                drive = dict(jt.drive)
            out.append(
                {
                    "name": nm,
                    "parent": parent,
                    "mass": float(m),
                    "com": (com - origins[k]),
                    "inertia": J,
                    "joint_pos": jpos,
                    "joint_axis": jaxis,
                    "drive": drive,
                }
            )
        return out

    # ------------------------------------------------------------------ builders
    @classmethod
    def from_toml(cls, path) -> Aircraft:
        """Load and validate a TOML aircraft file (see ``data/gull_wing.toml``)."""
        from morphgym.aircraft.toml_io import load_toml

        return load_toml(Path(path))

    @classmethod
    def simple_wing(
        cls,
        span: float = 5.0,
        root_chord: float = 1.0,
        tip_chord: float = 1.0,
        sweep_le_deg: float = 0.0,
        dihedral_deg: float = 0.0,
        n_span: int = 4,
        n_chord: int = 1,
        chord_spacing: str = "uniform",
        camber: str = "0000",
        S_ref: float | None = None,
        c_ref: float | None = None,
        moment_ref=(0.0, 0.0, 0.0),
        twist_tip_deg: float = 0.0,
        h_min: float = 0.05,
        h_max: float = 0.25,
        cd0: float = 0.0,
        name: str = "simple_wing",
    ) -> Aircraft:
        """A plain trapezoidal wing, both halves, root leading edge at O.

        Args:
            span: tip-to-tip span b (m). root_chord, tip_chord: m.
            sweep_le_deg: leading-edge sweep (deg, positive aft), in (-80, 80).
            dihedral_deg: deg, in (-80, 80). n_span: panels per semispan.
            n_chord: chordwise panels. chord_spacing: uniform/cosine/nonuniform.
            camber: NACA 4-digit. S_ref: default the planform area.
            c_ref: default the mean aerodynamic chord. moment_ref: body, m.
            twist_tip_deg: linear twist, root 0 to tip (nose-up positive).
        """
        span = _pos_arg("span", span)
        root_chord = _pos_arg("root_chord", root_chord)
        tip_chord = _pos_arg("tip_chord", tip_chord)
        angle = Range(-80.0, 80.0, True, True, unit="deg")
        sweep_le_deg = check_number("sweep_le_deg", sweep_le_deg, angle)
        dihedral_deg = check_number("dihedral_deg", dihedral_deg, angle)
        n_span = check_number("n_span", n_span, Range(1, MAX_N_SPAN, integer=True))
        n_chord = check_number("n_chord", n_chord, Range(1, MAX_N_CHORD, integer=True))
        twist = Range(-MAX_TWIST_DEG, MAX_TWIST_DEG, True, True, unit="deg")
        twist_tip_deg = check_number("twist_tip_deg", twist_tip_deg, twist)
        if not isinstance(chord_spacing, str) or chord_spacing not in CHORD_SPACINGS:
            raise ValueError(
                f"chord_spacing={chord_spacing!r}: unknown spacing; "
                f"allowed: {', '.join(CHORD_SPACINGS)}"
            )
        try:
            parse_naca4(camber)
        except ValueError as e:
            raise ValueError(f"camber={camber!r}: {e}; allowed: a NACA 4-digit string") from None
        for nm, v in (("h_min", h_min), ("h_max", h_max)):
            check_number(nm, v, Range(H_LOWER, H_UPPER))
        if not h_min <= h_max:
            raise ValueError(
                f"h_min={h_min!r} > h_max={h_max!r}; allowed: "
                f"{H_LOWER:g} <= h_min <= h_max <= {H_UPPER:g}"
            )
        check_number("cd0", cd0, Range(0.0, MAX_CD0))
        check_name("name", name)
        if span > MAX_LENGTH or max(root_chord, tip_chord) > MAX_LENGTH:
            raise ValueError(
                f"span={span!r}, root_chord={root_chord!r}, tip_chord={tip_chord!r}: out of "
                f"range; allowed: each in (0, {MAX_LENGTH:g}] m"
            )
        s = 0.5 * span
        tan_sw = math.tan(math.radians(sweep_le_deg))
        dih = math.radians(dihedral_deg)
        tip_le = (-s * tan_sw, s * math.cos(dih), -s * math.sin(dih))
        area = 0.5 * (root_chord + tip_chord) * span
        lam = tip_chord / root_chord
        mac = 2.0 / 3.0 * root_chord * (1 + lam + lam**2) / (1 + lam)
        ref = Reference(
            S=area if S_ref is None else _pos_arg("S_ref", S_ref),
            c=mac if c_ref is None else _pos_arg("c_ref", c_ref),
            b=span,
        )
        mr = check_vec3("moment_ref", moment_ref)
        left_tip = (tip_le[0], -tip_le[1], tip_le[2])
        common = dict(
            camber=camber,
            n_span=n_span,
            n_chord=n_chord,
            chord_spacing=chord_spacing,
            h_min=h_min,
            h_max=h_max,
            cd0=cd0,
        )
        right = Planform(
            "wing_right",
            BODY,
            (Section((0.0, 0.0, 0.0), root_chord), Section(tip_le, tip_chord, twist_tip_deg)),
            **common,
        )
        left = Planform(
            "wing_left",
            BODY,
            (Section(left_tip, tip_chord, twist_tip_deg), Section((0.0, 0.0, 0.0), root_chord)),
            **common,
        )
        return cls(name, ref, planforms=(left, right), moment_ref_b=tuple(mr.tolist()))

    def __repr__(self) -> str:
        return (
            f"Aircraft({self.name!r}, {len(self.planforms)} planforms, {len(self.joints)} joints, "
            f"morph={list(self.morph_names)})"
        )


MESH_OVERRIDE_KEYS = ("n_span", "n_chord", "chord_spacing", "h_min", "h_max")


def _check_mesh_presets(presets: dict, planforms) -> dict:
    """{preset: {planform name or glob pattern: {field: value}}}, validated."""
    if not isinstance(presets, dict):
        raise ValueError(f"meshes: expected a table of presets, got {presets!r}")
    names = [p.name for p in planforms]
    out = {}
    for preset, table in presets.items():
        w = f"meshes.{preset}"
        if not isinstance(table, dict) or not table:
            raise ValueError(f"{w}: expected a non-empty table of planform patterns")
        for pattern, fields in table.items():
            hits = fnmatch.filter(names, pattern)
            if not hits:
                raise ValueError(
                    f"{w}.{pattern}: matches no planform; allowed: names or glob patterns "
                    f"over {', '.join(names)}"
                )
            if not isinstance(fields, dict):
                raise ValueError(f"{w}.{pattern}: expected a table of mesh fields")
            for k in fields:
                if k not in MESH_OVERRIDE_KEYS:
                    raise ValueError(
                        f"{w}.{pattern}.{k}: unknown key; allowed: {', '.join(MESH_OVERRIDE_KEYS)}"
                    )
            for pf in planforms:
                if pf.name in hits:
                    replace(pf, **fields)  # the Planform checks the values (names the field)
        out[preset] = {k: dict(v) for k, v in table.items()}
    return out


def _unique(kind: str, names: list[str]) -> None:
    seen = set()
    for n in names:
        if n in seen:
            raise ValueError(f"{kind}: duplicate name {n!r}")
        seen.add(n)


def _finite(name: str, v) -> float:
    return check_number(name, v)


def _pos_arg(name: str, v) -> float:
    return check_number(name, v, POSITIVE)


def _float_array(x) -> np.ndarray | None:
    """``x`` as a float array if it is a number or a (nested) sequence of numbers, else None."""
    if isinstance(x, str | bytes | Mapping):
        return None
    try:
        arr = np.asarray(x)
    except (TypeError, ValueError):
        return None
    if arr.dtype.kind not in "iuf":  # bool, str, object, complex: refuse
        return None
    return arr.astype(float)


def _typed(kind: str, items, cls) -> tuple:
    if isinstance(items, str | Mapping) or not hasattr(items, "__iter__"):
        raise ValueError(f"{kind}={items!r}: not allowed; allowed: a sequence of {cls.__name__}")
    out = tuple(items)
    for it in out:
        if not isinstance(it, cls):
            raise ValueError(f"{kind}: item {it!r} not allowed; allowed: {cls.__name__} objects")
    return out


def _sort_joints(joints: tuple[Joint, ...]) -> tuple[Joint, ...]:
    """Parent-first order; unknown parents and cycles raise ValueError."""
    by_name = {j.name: j for j in joints}
    for j in joints:
        if j.parent != BODY and j.parent not in by_name:
            raise ValueError(
                f"joints.{j.name}.parent: unknown parent {j.parent!r}; "
                f"allowed: {', '.join([BODY, *sorted(by_name)])}"
            )
    out: list[Joint] = []
    done: set[str] = set()
    for j in joints:
        chain = []
        cur = j
        while cur.name not in done:
            if cur.name in chain:
                cyc = " -> ".join([*chain[chain.index(cur.name) :], cur.name])
                raise ValueError(
                    f"joints.{cur.name}.parent={cur.parent!r}: cyclic joint tree ({cyc}, "
                    f"following parents); allowed: a chain of parents that ends at '{BODY}'"
                )
            chain.append(cur.name)
            if cur.parent == BODY:
                break
            cur = by_name[cur.parent]
        for name in reversed(chain):
            if name not in done:
                done.add(name)
                out.append(by_name[name])
    return tuple(out)
