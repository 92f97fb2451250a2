"""The env's actions: their channels, their map to the commands, and rate actions.

An action ``a`` sets the commands about the episode's trim: ``q_cmd = q_trim + B a[:-1]``
(rad, clipped to the hinge limits) and ``throttle = thr_trim + THROTTLE_SCALE a[-1]``
(clipped to [0, 1]); :func:`command_matrix` builds ``B`` for an actuation layout. With
``action_mode="rate"`` each action is a command rate, integrated by
:func:`rate_to_absolute` before the compiled step.
"""

from __future__ import annotations

import numpy as np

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


def rate_to_absolute(prev, rate, step, q_trim, B, P, lo, hi, thr_trim, thr_scale):
    """``action_mode="rate"``: the absolute actions (rows) that the rate actions ``rate``
    (rows, clipped to [-1, 1]) give from the previous absolute actions ``prev`` (rows):
    ``u = clip(prev + step * rate, -1, 1)`` (``step``: the action units moved per control
    step at a unit rate, per channel), then kept within the hinge limits and the
    throttle's [0, 1] (the commands ``q_trim + B u[:-1]`` clipped to ``[lo, hi]`` and
    mapped back through ``P``, the pseudo-inverse of B, on the rows that clipped), so
    that the integrated command never winds up past a stop.

    Elementwise arithmetic only, column by column, so that a row gives the same bits
    alone (the single env) as in a batch (the batched env). q_trim (rows, n) and
    thr_trim (rows,) are per row."""
    r = np.clip(rate, -1.0, 1.0)
    u = np.clip(prev + step * r, -1.0, 1.0)
    n, m = B.shape  # morph variables, morph channels
    c = np.empty((u.shape[0], n))
    for i in range(n):
        ci = q_trim[:, i].copy()
        for j in range(m):
            if B[i, j] != 0.0:
                ci += B[i, j] * u[:, j]
        c[:, i] = ci
    cc = np.clip(c, lo, hi)
    clipped = (cc != c).any(axis=1)
    if clipped.any():
        for j in range(m):
            uj = np.zeros(u.shape[0])
            for i in range(n):
                if P[j, i] != 0.0:
                    uj += P[j, i] * (cc[:, i] - q_trim[:, i])
            u[:, j] = np.where(clipped, np.clip(uj, -1.0, 1.0), u[:, j])
    # throttle = thr_trim + thr_scale u[-1] within [0, 1]
    u[:, m] = np.clip(u[:, m], -thr_trim / thr_scale, (1.0 - thr_trim) / thr_scale)
    return u


__all__ = ["ACTION_NAMES", "THROTTLE_SCALE", "command_matrix", "rate_to_absolute"]
