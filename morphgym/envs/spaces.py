"""The env's observation layout and spaces: the groups of the observation vector (the
README's observation table) as a ``Box`` or a ``Dict`` of them."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from morphgym.envs import _kernels as K


def observation_groups(n_morph: int, n_actions: int, heading_to_go: bool = False) -> dict:
    """Group name -> slice of the observation vector (15 flight entries, the morph
    positions and rates, the thrust, the previous action; with ``heading_to_go`` one
    more entry, the reference's heading still to turn)."""
    n = n_morph
    k = K.N_FLIGHT + 2 * n + 1 + n_actions
    groups = {
        "flight": slice(0, 3),
        "rates": slice(3, 6),
        "attitude": slice(6, 10),
        "tracking": slice(10, 15),
        "morph": slice(15, 15 + 2 * n),
        "thrust": slice(15 + 2 * n, 16 + 2 * n),
        "prev_action": slice(16 + 2 * n, k),
    }
    if heading_to_go:
        groups["heading_to_go"] = slice(k, k + 1)
    return groups


def observation_size(groups: dict) -> int:
    """The length of the observation vector of :func:`observation_groups`."""
    return max(s.stop for s in groups.values())


def observation_space(groups: dict, kind: str):
    """The ``Box`` of the whole vector (``kind="box"``) or a ``Dict`` of its groups."""
    n_obs = observation_size(groups)
    if kind == "dict":
        return spaces.Dict(
            {
                k: spaces.Box(-K.OBS_CLIP, K.OBS_CLIP, (s.stop - s.start,), np.float32)
                for k, s in groups.items()
            }
        )
    return spaces.Box(-K.OBS_CLIP, K.OBS_CLIP, (n_obs,), np.float32)
