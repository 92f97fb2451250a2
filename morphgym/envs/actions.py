"""The env's actions: their channels, their map to the commands, and rate actions.

An action ``a`` sets the commands about the episode's trim: ``q_cmd = q_trim + B a[:-1]``
(rad, clipped to the hinge limits) and ``throttle = thr_trim + THROTTLE_SCALE a[-1]``
(clipped to [0, 1]); :func:`command_matrix` builds ``B`` for an actuation layout. With
``action_mode="rate"`` each action is a command rate, integrated by
:func:`rate_to_absolute` (the batched env's rows) or inside the single env's compiled
step (:func:`rate_row_into`, the row form both use).
"""

from __future__ import annotations

import numpy as np
from numba import njit

MORPH = ("gull_left", "gull_right", "ruddervon_left", "ruddervon_right")
ACTION_NAMES = {
    "independent": ("gull_left", "gull_right", "ruddervon_left", "ruddervon_right", "throttle"),
    "antisymmetric": ("gull_antisymmetric", "gull_symmetric", "ruddervon_symmetric", "throttle"),
}
# action scaling about the trim: command = trim + SCALE * action (rad; throttle: fraction)
GULL_SCALE = 1.0  # rad per unit action
RUDDERVON_SCALE = 0.4  # rad per unit action
THROTTLE_SCALE = 1.0  # throttle fraction per unit action
ACTION_MODES = ("absolute", "rate")
# action_mode="rate": the default command rate of a unit action, in action units per second
# per channel kind (gull channels 0.5 rad/s = 28.6 deg/s; ruddervons 0.5 x 0.4 rad/s =
# 11.5 deg/s; throttle 0.5 per s)
DEFAULT_ACTION_RATE = {"gull": 0.5, "ruddervon": 0.5, "throttle": 0.5}


def command_matrix(actuation: str, morph_index, n_morph: int) -> np.ndarray:
    """B (n_morph, n_actions - 1): the morph commands' change (rad) per unit action of
    each morph channel. ``morph_index``: the indices of MORPH's variables in the
    aircraft's morph vector."""
    B = np.zeros((n_morph, len(ACTION_NAMES[actuation]) - 1))
    iGL, iGR, iRL, iRR = morph_index
    if actuation == "independent":
        B[iGL, 0] = B[iGR, 1] = GULL_SCALE
        B[iRL, 2] = B[iRR, 3] = RUDDERVON_SCALE
    else:
        B[iGL, 0], B[iGR, 0] = GULL_SCALE, -GULL_SCALE  # positive: right wing inverted
        B[iGL, 1] = B[iGR, 1] = GULL_SCALE
        B[iRL, 2] = B[iRR, 2] = RUDDERVON_SCALE
    return B


def action_array(action, names) -> np.ndarray:
    """The action as float64 of shape (len(names),), or ValueError naming it."""
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"action={action!r}: expected {len(names)} numbers") from None
    if a.shape != (len(names),):
        raise ValueError(f"action shape {a.shape}: expected {(len(names),)} ({', '.join(names)})")
    return a


def raise_non_finite(a, names):
    """ValueError naming the action's non-finite channels."""
    bad = [f"{names[i]} (index {i}) = {a[i]}" for i in np.flatnonzero(~np.isfinite(a))]
    raise ValueError(f"action: non-finite value in {', '.join(bad)}; must be finite")


@njit(cache=True, inline="always")
def rate_row_into(prev, rate, step, q_trim, B, P, lo, hi, thr_trim, thr_scale, u, c):
    """One row of :func:`rate_to_absolute`: the absolute action u (n_actions,) that the
    rate action ``rate`` gives from ``prev`` (both (n_actions,)), for this row's trim
    commands q_trim (n,) and trim throttle thr_trim; c (n,) is scratch. The one place
    of the rate integration: the batched env's rows and the single env's compiled step
    both come here, so that a row gives the same bits alone as in a batch."""
    m1 = rate.shape[0]  # the morph channels and the throttle
    n, m = B.shape  # morph variables, morph channels
    for j in range(m1):
        r = min(max(rate[j], -1.0), 1.0)
        u[j] = min(max(prev[j] + step[j] * r, -1.0), 1.0)
    clipped = False
    for i in range(n):
        ci = q_trim[i]
        for j in range(m):
            if B[i, j] != 0.0:
                ci += B[i, j] * u[j]
        c[i] = ci
        if min(max(ci, lo[i]), hi[i]) != ci:
            clipped = True
    if clipped:
        for j in range(m):
            uj = 0.0
            for i in range(n):
                if P[j, i] != 0.0:
                    uj += P[j, i] * (min(max(c[i], lo[i]), hi[i]) - q_trim[i])
            u[j] = min(max(uj, -1.0), 1.0)
    # throttle = thr_trim + thr_scale u[-1] within [0, 1]
    t_lo, t_hi = -thr_trim / thr_scale, (1.0 - thr_trim) / thr_scale
    u[m] = min(max(u[m], t_lo), t_hi)


@njit(cache=True)
def rate_to_absolute(prev, rate, step, q_trim, B, P, lo, hi, thr_trim, thr_scale):
    """``action_mode="rate"``: the absolute actions (rows) that the rate actions ``rate``
    (rows, clipped to [-1, 1]) give from the previous absolute actions ``prev`` (rows):
    ``u = clip(prev + step * rate, -1, 1)`` (``step``: the action units moved per control
    step at a unit rate, per channel), then kept within the hinge limits and the
    throttle's [0, 1] (the commands ``q_trim + B u[:-1]`` clipped to ``[lo, hi]`` and
    mapped back through ``P``, the pseudo-inverse of B, on the rows that clipped), so
    that the integrated command never winds up past a stop.

    Compiled, row by row (:func:`rate_row_into`): the batched env calls it once per
    step for its rows, the single env's compiled step calls the row form itself. q_trim
    (rows, n) and thr_trim (rows,) are per row; arrays of float64."""
    rows, m1 = rate.shape
    u = np.empty((rows, m1))
    c = np.empty(B.shape[0])
    for k in range(rows):
        rate_row_into(prev[k], rate[k], step, q_trim[k], B, P, lo, hi, thr_trim[k], thr_scale,
                      u[k], c)  # fmt: skip
    return u


__all__ = ["ACTION_NAMES", "THROTTLE_SCALE", "command_matrix", "rate_row_into", "rate_to_absolute"]
