"""Parameter sweeps of the wind-tunnel solve, the paper's static figures, and a CLI.

A sweep varies one quantity (a flow angle, one morph variable, or a combined
gull/ruddervon setting) over a list of values and runs
:func:`morphgym.aero.tunnel.wind_tunnel` at each, reusing one
:class:`~morphgym.aero.vlm.VortexLattice` (mesh and buffers are built once; the
influence matrices are rebuilt only when the shape or the wake direction change).

Sweep variables (``variable=``), all in degrees except the fraction:

- ``"alpha_deg"``, ``"beta_deg"``: angle of attack / sideslip;
- ``"<morph variable>_deg"``: one morph variable, e.g. ``"gull_left_deg"``,
  ``"gull_right_deg"``, ``"ruddervon_left_deg"``;
- ``"gull_sym_deg"``: both gull angles set to the value;
- ``"gull_anti_deg"``: the paper's antisymmetric gull, ``gull_left = +x``,
  ``gull_right = -x`` (for x > 0 the paper's right-wing "V", our inverted gull, and
  the left seagull: the paper's right turn; docs/design.md section 1);
- ``"asym_fraction"``: the x-axis of the paper's Figs. 16-17, the fraction f of the
  antisymmetric configuration, ``gull_left = f theta_max``, ``gull_right = -f theta_max``
  (``theta_max_deg``, default 30). f is allowed in [-1, 1]; -f is the mirror image of f;
- ``"ruddervon_sym_deg"``: both ruddervons set to the value (positive = trailing edge
  down on both, an elevator deflection).

Variables the sweep does not set keep their value in ``base`` (a morph dict in rad
like ``wind_tunnel(morph=...)``; default the reference configuration, both gulls at
+30 deg, ruddervons 0); the flow is ``flow=`` (a
:class:`~morphgym.aero.flow.FlowCondition`, default ``FlowCondition()``), whose
``alpha_deg``/``beta_deg`` a flow-angle sweep overrides point by point::

    sweep(ac, "alpha_deg", [-2, 0, 2, 4], flow=FlowCondition(airspeed=60.0, beta_deg=2.0))

Presets (:data:`PRESETS`) reproduce the kind of data in the paper's static figures:
``fig5`` (left gull deflected from the symmetric 30 deg trim, right at 30 deg),
``fig16``/``fig17`` (antisymmetric fraction 0..1 from the flat wing at beta 0 / -1 deg),
``alpha`` and ``beta`` (polars at the reference configuration).

Command line::

    python -m morphgym.analysis.sweep fig16 --mesh coarse --out out/
    python -m morphgym.analysis.sweep custom --variable gull_sym_deg --values=-10:40:26
    python -m morphgym.analysis.sweep panels --morph gull_left=0 --alpha 2 --out out/

writes ``DIR/<name>.csv`` and ``DIR/<name>.png`` (``DIR/panels.png`` for ``panels``).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from morphgym.aero.flow import ALPHA_RANGE_DEG, BETA_RANGE_DEG, FlowCondition
from morphgym.aero.tunnel import WindTunnelResult, wind_tunnel
from morphgym.aero.vlm import WAKES, VortexLattice
from morphgym.analysis.labels import COMBINED, FLOW, QUANTITY_LABELS

ASYM_FRACTION_RANGE = (-1.0, 1.0)
THETA_MAX_RANGE_DEG = (0.0, 90.0)  # open below
MAX_POINTS = 100_000

COEFFICIENTS = ("CL", "CD", "CY", "Cl", "Cm", "Cn")
# the sweep variables that are FlowCondition fields (labels.FLOW), with their ranges
FLOW_RANGES_DEG = {"alpha_deg": ALPHA_RANGE_DEG, "beta_deg": BETA_RANGE_DEG}


# ---------------------------------------------------------------------- checks
def _real(name: str, value, lo: float = -math.inf, hi: float = math.inf, unit="") -> float:
    """A finite real number (bool, strings refused) in [lo, hi]; ValueError naming ``name``."""
    u = f" {unit}" if unit else ""
    ok_type = isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )
    if ok_type and math.isfinite(float(value)) and lo <= float(value) <= hi:
        return float(value)
    if math.isinf(lo) and math.isinf(hi):
        allowed = f"a finite number{u}"
    else:
        allowed = f"a finite number in [{lo:g}, {hi:g}]{u}"
    raise ValueError(f"{name}={value!r}: not allowed; allowed: {allowed}")


def allowed_variables(aircraft) -> tuple[str, ...]:
    """Sweep variables valid for ``aircraft`` (flow angles, per-variable, combined)."""
    names = set(aircraft.morph_names)
    out = list(FLOW) + [f"{n}_deg" for n in aircraft.morph_names]
    out += [k for k, parts in COMBINED.items() if all(v in names for v, _ in parts)]
    return tuple(out)


def _check_variable(aircraft, variable) -> str:
    allowed = allowed_variables(aircraft)
    if not isinstance(variable, str) or variable not in allowed:
        raise ValueError(f"variable={variable!r}: unknown; allowed: {', '.join(allowed)}")
    return variable


def _check_values(values) -> np.ndarray:
    allowed = "a non-empty 1-D sequence of finite numbers"
    if isinstance(values, str | bytes | Mapping) or not isinstance(values, Iterable | np.ndarray):
        raise ValueError(f"values={values!r}: not allowed; allowed: {allowed}")
    vals = list(values)
    if not vals:
        raise ValueError(f"values={values!r}: empty; allowed: {allowed}")
    for i, v in enumerate(vals):
        _real(f"values[{i}]", v)
    if len(vals) > MAX_POINTS:
        raise ValueError(f"values: {len(vals)} points; allowed: at most {MAX_POINTS}")
    return np.array(vals, dtype=float)


def _deg_dict_to_rad(name: str, d) -> dict:
    if d is None:
        return {}
    if not isinstance(d, Mapping):
        raise ValueError(f"{name}={d!r}: not allowed; allowed: a dict {{morph variable: deg}}")
    return {k: math.radians(_real(f"{name}[{k!r}]", v, unit="deg")) for k, v in d.items()}


# ---------------------------------------------------------------------- result
@dataclass(frozen=True)
class SweepLabels:
    """What a sweep is called and shows: carried into its result for files and plots.

    Attributes:
        name: the sweep's name (the command line's file stem).
        title: figure title ("" = "Sweep of <variable>").
        quantities: the columns plotted by default (keys of
            :data:`~morphgym.analysis.labels.QUANTITY_LABELS`), stored as a tuple.
    """

    name: str = "custom"
    title: str = ""
    quantities: tuple[str, ...] = COEFFICIENTS

    def __post_init__(self):
        for k in ("name", "title"):
            if not isinstance(getattr(self, k), str):
                raise ValueError(f"{k}={getattr(self, k)!r}: not allowed; allowed: a string")
        if isinstance(self.quantities, str | bytes) or not isinstance(self.quantities, Iterable):
            raise ValueError(
                f"quantities={self.quantities!r}: not allowed; allowed: a sequence of "
                f"{', '.join(QUANTITY_LABELS)}"
            )
        quantities = tuple(self.quantities)
        for qn in quantities:
            if qn not in QUANTITY_LABELS:
                raise ValueError(
                    f"quantities: {qn!r} unknown; allowed: {', '.join(QUANTITY_LABELS)}"
                )
        object.__setattr__(self, "quantities", quantities)


@dataclass
class SweepResult:
    """Rows of a sweep: the sweep value under ``variable`` plus ``WindTunnelResult.as_dict()``.

    Attributes:
        variable: the swept variable (see module docstring).
        values: (n,) sweep values in the variable's unit.
        rows: one dict per value: ``{variable: value, "airspeed", "alpha_deg",
            "beta_deg", "CL", "CD", "CY", "Cl", "Cm", "Cn", "<morph>_deg", "Fx_b",
            ..., "Mz_b"}`` (forces N, moments about O N m, angles deg).
        settings: the fixed conditions (aircraft, mesh, wake, airspeed, alpha_deg,
            beta_deg, base morph in deg, theta_max_deg, rho, mach).
        labels: name, title and default plotted columns (:class:`SweepLabels`).
        results: the :class:`WindTunnelResult` of every point (panel loads, corners).
    """

    variable: str
    values: np.ndarray
    rows: list[dict]
    settings: dict
    labels: SweepLabels = field(default_factory=SweepLabels)
    results: list[WindTunnelResult] = field(default_factory=list, repr=False)

    def __len__(self) -> int:
        return len(self.rows)

    @property
    def columns(self) -> list[str]:
        cols: list[str] = []
        for r in self.rows:
            cols += [k for k in r if k not in cols]
        return cols

    def column(self, key: str) -> np.ndarray:
        """One column as a float array (ValueError naming the allowed columns)."""
        if key not in self.columns:
            raise ValueError(f"column {key!r}: unknown; allowed: {', '.join(self.columns)}")
        return np.array([r.get(key, np.nan) for r in self.rows], dtype=float)

    def to_csv(self, path) -> Path:
        """Write the rows as CSV (header = columns, full float precision); returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        cols = self.columns
        with path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=cols)
            w.writeheader()
            for r in self.rows:
                w.writerow({k: repr(v) if isinstance(v, float) else v for k, v in r.items()})
        return path

    def plot(self, path=None, quantities=None):
        """Figure with one panel per quantity vs the sweep value (saved if ``path``)."""
        from morphgym.analysis.plots import plot_sweep

        return plot_sweep(self, path=path, quantities=quantities)


# ---------------------------------------------------------------------- sweep
def _morph_at(aircraft, variable: str, i: int, x: float, q_base: np.ndarray, theta_max: float):
    """Full morph dict (rad) for sweep value ``values[i] = x``, validated against the limits."""
    q = q_base.copy()
    names = aircraft.morph_names
    if variable in COMBINED:
        amount = x * theta_max if variable == "asym_fraction" else math.radians(x)
        for var, sign in COMBINED[variable]:
            q[names.index(var)] = sign * amount + 0.0  # no -0.0 in the output
    elif variable not in FLOW:
        q[names.index(variable[: -len("_deg")])] = math.radians(x)
    q = aircraft.morph_vector(q, name=f"values[{i}] ({variable}={x:g}) gives morph")
    return dict(zip(names, q.tolist(), strict=True))


def sweep(
    aircraft,
    variable: str,
    values,
    base=None,
    flow: FlowCondition | None = None,
    mesh="paper",
    wake: str = "freestream",
    theta_max_deg: float = 30.0,
    moment_ref=None,
    vlm: VortexLattice | None = None,
    labels: SweepLabels | None = None,
) -> SweepResult:
    """Run :func:`wind_tunnel` at each value of ``variable`` with one shared lattice.

    Args:
        aircraft: an :class:`~morphgym.aircraft.Aircraft` (or a bundled name, e.g.
            ``"gull_wing"``).
        variable: what to sweep; see :func:`allowed_variables` / module docstring.
        values: the sweep values (deg, or the fraction for ``"asym_fraction"``).
        base: morph dict {name: rad} for the variables the sweep leaves alone
            (None = reference configuration).
        flow: the fixed :class:`~morphgym.aero.flow.FlowCondition` (None =
            ``FlowCondition()``); a swept ``"alpha_deg"`` or ``"beta_deg"`` overrides
            its own field at each point. ``flow.rho``, ``flow.mach``: the lattice's
            when ``vlm`` is not given (with ``vlm``, its Mach number wins and
            ``flow.rho`` still applies).
        mesh, wake: lattice options (ignored when ``vlm`` is given).
        theta_max_deg: full gull angle of the antisymmetric configuration for
            ``"asym_fraction"`` (default 30 deg), in (0, 90].
        moment_ref: body point for Cl, Cm, Cn (default the aircraft's).
        vlm: reuse an existing lattice of this aircraft.
        labels: name, title and plotted quantities carried into the result
            (:class:`SweepLabels`; None = ``SweepLabels()``).

    Every point is validated (morph limits, alpha/beta ranges) before any solve;
    bad arguments raise ValueError naming the argument and what is allowed.
    """
    from morphgym.aircraft import Aircraft, load_aircraft

    if isinstance(aircraft, str):
        aircraft = load_aircraft(aircraft)
    if not isinstance(aircraft, Aircraft):
        raise ValueError(
            f"aircraft={aircraft!r}: not allowed; allowed: an Aircraft or a bundled name"
        )
    variable = _check_variable(aircraft, variable)
    vals = _check_values(values)
    lo, hi = THETA_MAX_RANGE_DEG
    theta_max = math.radians(_real("theta_max_deg", theta_max_deg, lo, hi, "deg"))
    if theta_max == 0.0:
        raise ValueError(f"theta_max_deg={theta_max_deg!r}: not allowed; allowed: (0, 90] deg")
    if flow is None:
        flow = FlowCondition()
    elif not isinstance(flow, FlowCondition):
        raise ValueError(f"flow={flow!r}: not allowed; allowed: None or a FlowCondition")
    if not isinstance(wake, str) or wake not in WAKES:
        raise ValueError(f"wake={wake!r}: not allowed; allowed: {', '.join(WAKES)}")
    q_base = aircraft.morph_vector(base, name="base")
    if variable == "asym_fraction":
        lo_f, hi_f = ASYM_FRACTION_RANGE
        for i, v in enumerate(vals):
            _real(f"values[{i}] (asym_fraction)", float(v), lo_f, hi_f)
    if labels is None:
        labels = SweepLabels()
    elif not isinstance(labels, SweepLabels):
        raise ValueError(f"labels={labels!r}: not allowed; allowed: None or a SweepLabels")

    # validate every point first (cheap), then solve
    points = []
    for i, x in enumerate(vals.tolist()):
        morph = _morph_at(aircraft, variable, i, x, q_base, theta_max)
        point_flow = flow
        if variable in FLOW_RANGES_DEG:  # the swept angle overrides the flow's own
            _real(f"values[{i}] ({variable})", x, *FLOW_RANGES_DEG[variable], unit="deg")
            point_flow = dataclasses.replace(flow, **{variable: x})
        points.append((x, morph, point_flow))
    if vlm is None:
        vlm = VortexLattice(aircraft, mesh=mesh, wake=wake, rho=flow.rho, mach=flow.mach)
    rows, results = [], []
    for x, morph, point_flow in points:
        res = wind_tunnel(
            aircraft,
            point_flow,
            morph=morph,
            wake=wake,
            mesh=mesh,
            moment_ref=moment_ref,
            vlm=vlm,
        )
        row = {variable: x}
        row.update({k: v for k, v in res.as_dict().items() if k != variable})
        rows.append(row)
        results.append(res)
    settings = {
        "aircraft": aircraft.name,
        "mesh": mesh,
        "wake": vlm.wake,
        "n_panels": vlm.n,
        "airspeed": float(flow.airspeed),
        "alpha_deg": flow.alpha_deg,
        "beta_deg": flow.beta_deg,
        "base_deg": {
            k: math.degrees(v) for k, v in zip(aircraft.morph_names, q_base, strict=True)
        },
        "theta_max_deg": math.degrees(theta_max),
        "rho": float(flow.rho),
        "mach": float(vlm.mach),
    }
    return SweepResult(
        variable=variable,
        values=vals,
        rows=rows,
        settings=settings,
        labels=labels,
        results=results,
    )


# ---------------------------------------------------------------------- presets
@dataclass(frozen=True)
class Preset:
    """A named sweep: variable, default values, fixed conditions, plotted quantities.

    ``title`` may use ``{alpha}``, ``{beta}``, ``{theta}`` (theta_max) and
    ``{gull_right}`` (deg), filled in with the values actually used.
    """

    name: str
    variable: str
    values: tuple[float, ...]
    quantities: tuple[str, ...]
    title: str
    base_deg: Mapping[str, float] = field(default_factory=dict)
    alpha_deg: float = 0.0
    beta_deg: float = 0.0
    theta_max_deg: float = 30.0


def _lin(a: float, b: float, n: int) -> tuple[float, ...]:
    return tuple(float(v) for v in np.linspace(a, b, n))


PRESETS: dict[str, Preset] = {
    "fig5": Preset(
        "fig5",
        "gull_left_deg",
        _lin(-10.0, 30.0, 21),
        ("CL", "Cl", "Cm", "Cn"),
        "Paper Fig. 5: asymmetric gull wing, left gull deflected from the symmetric "
        "30° trim (right gull {gull_right:g}°)",
        base_deg={"gull_right": 30.0},
    ),
    "fig16": Preset(
        "fig16",
        "asym_fraction",
        _lin(0.0, 1.0, 21),
        ("CL", "Cl", "Cm", "Cn"),
        "Paper Fig. 16: antisymmetric gull wing (θ_L = −θ_R = f·{theta:g}°) from the "
        "flat wing, β = {beta:g}°",
        beta_deg=0.0,
    ),
    "fig17": Preset(
        "fig17",
        "asym_fraction",
        _lin(0.0, 1.0, 21),
        ("CL", "Cl", "Cm", "Cn"),
        "Paper Fig. 17: antisymmetric gull wing (θ_L = −θ_R = f·{theta:g}°) from the "
        "flat wing, β = {beta:g}°",
        beta_deg=-1.0,
    ),
    "alpha": Preset(
        "alpha",
        "alpha_deg",
        _lin(-4.0, 8.0, 13),
        ("CL", "CD", "Cm"),
        "Angle-of-attack sweep, reference configuration (both gulls 30°)",
    ),
    "beta": Preset(
        "beta",
        "beta_deg",
        _lin(-8.0, 8.0, 17),
        ("CY", "Cl", "Cn"),
        "Sideslip sweep, reference configuration (both gulls 30°)",
    ),
}


def run_preset(
    name: str,
    aircraft="gull_wing",
    values=None,
    mesh="paper",
    wake: str = "freestream",
    airspeed: float = 90.0,
    alpha_deg: float | None = None,
    beta_deg: float | None = None,
    base_deg: Mapping[str, float] | None = None,
    theta_max_deg: float | None = None,
    vlm: VortexLattice | None = None,
) -> SweepResult:
    """Run a named preset (:data:`PRESETS`); arguments given override the preset's.

    ``base_deg`` ({morph variable: deg}) is merged over the preset's base (which is
    over the reference configuration). For fig16/fig17 the sweep sets both gulls.
    """
    if not isinstance(name, str) or name not in PRESETS:
        raise ValueError(f"preset={name!r}: unknown; allowed: {', '.join(PRESETS)}")
    p = PRESETS[name]
    base = {
        **_deg_dict_to_rad("preset base", p.base_deg),
        **_deg_dict_to_rad("base_deg", base_deg),
    }
    a = p.alpha_deg if alpha_deg is None else alpha_deg
    b = p.beta_deg if beta_deg is None else beta_deg
    th = p.theta_max_deg if theta_max_deg is None else theta_max_deg
    title = p.title.format(
        alpha=_real("alpha_deg", a, unit="deg"),
        beta=_real("beta_deg", b, unit="deg"),
        theta=_real("theta_max_deg", th, unit="deg"),
        gull_right=math.degrees(base.get("gull_right", math.nan)),
    )
    return sweep(
        aircraft,
        p.variable,
        p.values if values is None else values,
        base=base or None,
        flow=FlowCondition(airspeed=airspeed, alpha_deg=a, beta_deg=b),
        mesh=mesh,
        wake=wake,
        theta_max_deg=th,
        vlm=vlm,
        labels=SweepLabels(name, title, p.quantities),
    )


# ---------------------------------------------------------------------- CLI
def parse_values(text: str) -> np.ndarray:
    """``"a:b:n"`` -> n points from a to b; ``"v1,v2,..."`` -> those values."""
    allowed = "a:b:n (n >= 1 points from a to b) or a comma list v1,v2,..."
    s = text.strip()
    try:
        if ":" in s:
            parts = s.split(":")
            if len(parts) != 3:
                raise ValueError
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1 or n > MAX_POINTS or not (math.isfinite(a) and math.isfinite(b)):
                raise ValueError
            return np.linspace(a, b, n)
        vals = [float(v) for v in s.split(",") if v.strip()]
        if not vals or not all(math.isfinite(v) for v in vals):
            raise ValueError
        return np.array(vals)
    except ValueError:
        raise ValueError(f"--values={text!r}: not allowed; allowed: {allowed}") from None


def parse_morph(items: Sequence[str] | None) -> dict:
    """``["gull_left=0", "gull_right=30"]`` -> {name: deg}."""
    out = {}
    for it in items or ():
        name, sep, val = it.partition("=")
        try:
            if not sep or not name.strip():
                raise ValueError
            v = float(val)
            if not math.isfinite(v):
                raise ValueError
        except ValueError:
            raise ValueError(
                f"--morph {it!r}: not allowed; allowed: NAME=DEG with a finite number of degrees"
            ) from None
        out[name.strip()] = v
    return out


def _parse_mesh(text: str):
    try:
        return float(text)
    except ValueError:
        return text


def build_parser() -> argparse.ArgumentParser:
    commands = [*PRESETS, "custom", "panels"]
    p = argparse.ArgumentParser(
        prog="python -m morphgym.analysis.sweep",
        usage="%(prog)s {" + ",".join(commands) + "} [options]  (--help for the options)",
        description=(
            "Wind-tunnel sweeps of the morphing gull-wing aircraft (paper Figs. 5, 16, 17 "
            "and alpha/beta polars) and a panel-load picture. Writes DIR/<name>.csv and "
            "DIR/<name>.png (panels: DIR/panels.png)."
        ),
        epilog=(
            "presets: "
            + "; ".join(
                f"{k}: {v.variable} {v.values[0]:g}..{v.values[-1]:g}" for k, v in PRESETS.items()
            )
            + ". Negative --values need '=': --values=-10:30:21."
        ),
    )
    p.add_argument("command", choices=commands, help="preset, 'custom' sweep, or 'panels'")
    p.add_argument(
        "--variable",
        help="custom: what to sweep (alpha_deg, beta_deg, <morph>_deg, gull_sym_deg, "
        "gull_anti_deg, asym_fraction, ruddervon_sym_deg)",
    )
    p.add_argument(
        "--values", help="sweep values a:b:n (linspace) or v1,v2,...; overrides a preset's"
    )
    p.add_argument("--aircraft", default="gull_wing", help="bundled name or TOML path")
    p.add_argument("--mesh", default="paper", help="mesh preset or refinement factor")
    p.add_argument("--wake", default="freestream", help=f"one of {', '.join(WAKES)}")
    p.add_argument("--airspeed", type=float, default=90.0, help="m/s (default 90)")
    p.add_argument("--alpha", type=float, default=None, help="angle of attack, deg")
    p.add_argument("--beta", type=float, default=None, help="sideslip, deg")
    p.add_argument(
        "--morph",
        action="append",
        metavar="NAME=DEG",
        help="base morph value in DEGREES (repeatable), e.g. --morph gull_left=0",
    )
    p.add_argument(
        "--theta-max", type=float, default=None, help="asym_fraction: full gull angle, deg"
    )
    p.add_argument(
        "--quantity", default="dp", help="panels: colour by 'dp' (Pa) or 'gamma' (m^2/s)"
    )
    p.add_argument("--name", default=None, help="output file stem (default: the command)")
    p.add_argument("--out", default=".", help="output directory (default: .)")
    return p


def _cli_flow(args) -> FlowCondition:
    """--airspeed, --alpha, --beta (unset angles 0) as a FlowCondition."""
    return FlowCondition(
        airspeed=args.airspeed,
        alpha_deg=0.0 if args.alpha is None else args.alpha,
        beta_deg=0.0 if args.beta is None else args.beta,
    )


def _run(args) -> list[Path]:
    from morphgym.aircraft import load_aircraft

    if not math.isfinite(args.airspeed):
        raise ValueError(f"--airspeed={args.airspeed!r}: not allowed; allowed: a finite m/s")
    ac = load_aircraft(args.aircraft)
    mesh = _parse_mesh(args.mesh)
    base_deg = parse_morph(args.morph)
    out = Path(args.out)
    stem = args.name or args.command
    if args.command == "panels":
        from morphgym.analysis.plots import save_panels

        base = aircraft_morph_rad(ac, base_deg)
        res = wind_tunnel(ac, _cli_flow(args), morph=base, wake=args.wake, mesh=mesh)
        png = save_panels(res, out / f"{args.name or 'panels'}.png", quantity=args.quantity)
        print(
            f"CL={res.CL:.5f} CD={res.CD:.5f} CY={res.CY:.5f} Cl={res.Cl:.6f} "
            f"Cm={res.Cm:.6f} Cn={res.Cn:.6f}"
        )
        return [png]
    values = None if args.values is None else parse_values(args.values)
    if args.command == "custom":
        if args.variable is None or values is None:
            raise ValueError("custom: --variable and --values are required")
        base = aircraft_morph_rad(ac, base_deg)
        th = 30.0 if args.theta_max is None else args.theta_max
        title = f"Sweep of {args.variable}"
        res = sweep(
            ac,
            args.variable,
            values,
            base=base or None,
            flow=_cli_flow(args),
            mesh=mesh,
            wake=args.wake,
            theta_max_deg=th,
            labels=SweepLabels(name=stem, title=title),
        )
    else:
        if args.variable is not None:
            raise ValueError(f"--variable: not allowed with preset {args.command!r} (use custom)")
        res = run_preset(
            args.command,
            ac,
            values=values,
            mesh=mesh,
            wake=args.wake,
            airspeed=args.airspeed,
            alpha_deg=args.alpha,
            beta_deg=args.beta,
            base_deg=base_deg,
            theta_max_deg=args.theta_max,
        )
        res.labels = dataclasses.replace(res.labels, name=stem)
    csv_path = res.to_csv(out / f"{stem}.csv")
    png_path = out / f"{stem}.png"
    res.plot(png_path)
    first, last = res.rows[0], res.rows[-1]
    for row in (first, last):
        vals = " ".join(f"{q}={row[q]:+.6f}" for q in res.labels.quantities)
        print(f"{res.variable}={row[res.variable]:g}: {vals}")
    return [csv_path, png_path]


def aircraft_morph_rad(aircraft, base_deg: Mapping[str, float]) -> dict:
    """{name: deg} -> validated {name: rad} for ``aircraft`` (unknown names refused)."""
    rad = _deg_dict_to_rad("--morph", base_deg)
    aircraft.morph_vector(rad, name="--morph")
    return rad


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        paths = _run(args)
    except (ValueError, OSError) as e:
        parser.error(" ".join(str(e).split()))
    for p in paths:
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
