"""Matplotlib pictures for sweeps and panel loads (no pyplot: safe headless, Agg canvas).

Figures are built with :class:`matplotlib.figure.Figure` directly, so importing this
module never changes the global backend; ``savefig`` renders with Agg.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

PANEL_QUANTITIES = {
    "dp": ("pressure jump Δp", "Pa"),
    "gamma": ("circulation Γ", "m²/s"),
}


def _figure(**kw):
    from matplotlib.figure import Figure

    return Figure(**kw)


def _deg(x: float) -> str:
    return f"{x:g}°"


def _subtitle(settings: dict, variable: str) -> str:
    parts = [f"{settings.get('aircraft', '')}"]
    if variable != "alpha_deg":
        parts.append(f"α = {_deg(settings['alpha_deg'])}")
    if variable != "beta_deg":
        parts.append(f"β = {_deg(settings['beta_deg'])}")
    base = settings.get("base_deg", {})
    swept = _swept_morph(variable)
    fixed = [f"{k} {_deg(round(v, 6))}" for k, v in base.items() if k not in swept]
    if fixed:
        parts.append("fixed: " + ", ".join(fixed))
    if variable == "asym_fraction":
        parts.append(f"θ_max = {_deg(settings['theta_max_deg'])}")
    parts.append(f"V = {settings['airspeed']:g} m/s")
    parts.append(
        f"mesh {settings['mesh']} ({settings['n_panels']} panels), wake {settings['wake']}"
    )
    lines, cur = [], ""
    for part in (p for p in parts if p):  # wrap at part boundaries
        if cur and len(cur) + len(part) + 2 > 95:
            lines.append(cur + ",")
            cur = part
        else:
            cur = f"{cur}, {part}" if cur else part
    return "\n".join([*lines, cur])


def _swept_morph(variable: str) -> tuple[str, ...]:
    from morphgym.analysis.labels import COMBINED, FLOW

    if variable in COMBINED:
        return tuple(v for v, _ in COMBINED[variable])
    if variable in FLOW:
        return ()
    return (variable[: -len("_deg")],)


def plot_sweep(result, path=None, quantities=None, fig=None):
    """One stacked panel per quantity vs the sweep value; returns the Figure.

    Args:
        result: a :class:`~morphgym.analysis.sweep.SweepResult`.
        path: save as PNG (or any matplotlib format by suffix) when given.
        quantities: columns to plot (default ``result.labels.quantities``).
        fig: draw into this Figure (default a new one).
    """
    from morphgym.analysis.labels import QUANTITY_LABELS, VARIABLE_LABELS

    qs = tuple(result.labels.quantities if quantities is None else quantities)
    if not qs:
        raise ValueError("quantities: empty; allowed: one or more result columns")
    x = result.column(result.variable)
    n = len(qs)
    if fig is None:
        fig = _figure(figsize=(7.0, 1.9 * n + 1.3), layout="constrained")
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    for ax, q in zip(axes, qs, strict=True):
        y = result.column(q)
        ax.plot(x, y, "o-", ms=3.5, lw=1.4)
        ax.axhline(0.0, color="0.6", lw=0.7, zorder=0)
        label, unit = QUANTITY_LABELS.get(q, (q, ""))
        ax.set_ylabel(f"{label} ({unit})" if unit else label, fontsize=8.5)
        ax.grid(True, alpha=0.3)
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
    xl = VARIABLE_LABELS.get(result.variable, f"{result.variable.removesuffix('_deg')} (deg)")
    axes[-1].set_xlabel(xl)
    title = result.labels.title or f"Sweep of {result.variable}"
    fig.suptitle(f"{title}\n{_subtitle(result.settings, result.variable)}", fontsize=9)
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=130)
    return fig


def _plot_frame(points: np.ndarray) -> np.ndarray:
    """Body (x fwd, y right, z down) -> plot (x fwd, -y, -z up): a proper rotation."""
    return points * np.array([1.0, -1.0, -1.0])


def plot_panels(
    result,
    ax=None,
    quantity: str = "dp",
    cmap: str = "coolwarm",
    title=None,
    elev: float = 20.0,
    azim: float = 15.0,
):
    """Posed panels of a wind-tunnel result in 3D, coloured by load, with a colourbar.

    Args:
        result: a :class:`~morphgym.aero.tunnel.WindTunnelResult` (uses ``corners``
            (N, 4, 3) and ``dp`` (N,) Pa or ``gamma`` (N,) m^2/s).
        ax: a 3D Axes (``projection="3d"``); default a new Figure and Axes.
        quantity: "dp" (pressure jump, Pa) or "gamma" (circulation, m^2/s).
        cmap: colour map; the colour scale is symmetric about zero.
        title: axes title (default: quantity, morph state and coefficients).
        elev, azim: view angles, deg (default: from the front, slightly right, above).

    Drawn in a z-up frame (x forward, -y_b, -z_b) with equal scale on all axes,
    seen from the front and above, so the gull shape shows. Returns the Axes.
    """
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if quantity not in PANEL_QUANTITIES:
        raise ValueError(f"quantity={quantity!r}: unknown; allowed: {', '.join(PANEL_QUANTITIES)}")
    values = np.asarray(getattr(result, quantity), dtype=float)
    corners = np.asarray(result.corners, dtype=float)
    if corners.ndim != 3 or corners.shape[1:] != (4, 3) or len(values) != len(corners):
        raise ValueError(
            f"result.corners shape {corners.shape}: not allowed; allowed: (N, 4, 3) with "
            f"N = len(result.{quantity}) = {len(values)}"
        )
    if ax is None:
        fig = _figure(figsize=(9.0, 6.0), layout="constrained")
        ax = fig.add_subplot(projection="3d")
    fig = ax.figure
    P = _plot_frame(corners.reshape(-1, 3)).reshape(corners.shape)
    vmax = float(np.max(np.abs(values))) if values.size else 1.0
    vmax = vmax if vmax > 0.0 and math.isfinite(vmax) else 1.0
    norm = Normalize(-vmax, vmax)
    cm = colormaps[cmap]
    poly = Poly3DCollection(
        P, facecolors=cm(norm(values)), edgecolors=(0.2, 0.2, 0.2, 0.5), linewidths=0.3
    )
    ax.add_collection3d(poly)
    lo, hi = P.reshape(-1, 3).min(axis=0), P.reshape(-1, 3).max(axis=0)
    pad = 0.05 * float(np.max(hi - lo))
    lo, hi = lo - pad, hi + pad
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo))  # equal scale on all three axes
    ax.view_init(elev=elev, azim=azim)
    ax.set_xlabel("x_b, forward (m)")
    ax.set_ylabel("−y_b, left (m)")
    ax.zaxis.set_rotate_label(False)
    ax.set_zlabel("−z_b, up (m)", rotation=90)
    ax.tick_params(labelsize=7)
    label, unit = PANEL_QUANTITIES[quantity]
    sm = ScalarMappable(norm=norm, cmap=cm)
    sm.set_array(values)
    fig.colorbar(sm, ax=ax, shrink=0.6, pad=0.08, label=f"{label} ({unit})")
    if title is None:
        morph = ", ".join(f"{k} {math.degrees(v):.4g}°" for k, v in result.morph.items())
        title = (
            f"Panel {label}: α = {result.alpha_deg:g}°, β = {result.beta_deg:g}°, "
            f"V = {result.airspeed:g} m/s\n{morph}\n"
            f"C_L = {result.CL:.4f}, C_l = {result.Cl:+.5f}, C_m = {result.Cm:+.5f}, "
            f"C_n = {result.Cn:+.5f}  (front-above view)"
        )
    ax.set_title(title, fontsize=9)
    return ax


def save_panels(result, path, quantity: str = "dp", **kw) -> Path:
    """:func:`plot_panels` into a new figure saved at ``path``; returns the path."""
    ax = plot_panels(result, quantity=quantity, **kw)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ax.figure.savefig(path, dpi=130)
    return path
