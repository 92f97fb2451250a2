"""Saved SB3 policies behind the controller interface (``reset``, ``__call__``).

A saved policy is ``NAME.zip`` (the SB3 model) with, beside it, either the files
of a train.py run directory (``vecnormalize.pkl`` and ``config.yml``) or the
shipped form in agents/pretrained: ``NAME_vecnormalize.pkl`` and ``NAME.json``
(algorithm, env kwargs, training figures).
"""

from __future__ import annotations

import json
import os
import pickle

import numpy as np

PRETRAINED = os.path.join(os.path.dirname(os.path.abspath(__file__)), "pretrained")


def sidecars(model_path: str) -> tuple[str | None, dict]:
    """(VecNormalize path or None, metadata with at least "algo" and "env_kwargs")."""
    if not model_path.endswith(".zip"):
        raise ValueError(f"--model {model_path!r}: expected an SB3 .zip")
    if not os.path.exists(model_path):
        raise ValueError(f"--model {model_path!r}: no such file")
    stem = model_path[: -len(".zip")]
    d = os.path.dirname(model_path)
    meta: dict = {}
    if os.path.exists(stem + ".json"):
        with open(stem + ".json") as f:
            meta = json.load(f)
    else:
        # a run directory: model.zip, best_model/best_model.zip, checkpoints/model_N_steps.zip
        for cand in (d, os.path.dirname(d)):
            cfg = os.path.join(cand, "config.yml")
            if os.path.exists(cfg):
                import yaml

                with open(cfg) as f:
                    c = yaml.safe_load(f)
                meta = {"algo": c["algo"], "env_kwargs": c.get("env_kwargs", {})}
                break
    vn = None
    base = os.path.basename(stem)
    for cand in (
        stem + "_vecnormalize.pkl",
        os.path.join(d, "vecnormalize.pkl"),
        os.path.join(d, base.replace("model_", "model_vecnormalize_") + ".pkl"),
    ):
        if os.path.exists(cand):
            vn = cand
            break
    if "algo" not in meta:
        name = base.lower()
        meta["algo"] = "sac" if "sac" in name else "ppo"
    meta.setdefault("env_kwargs", {})
    return vn, meta


class SB3Policy:
    """A saved SB3 model (and its frozen observation normalisation) as a controller."""

    def __init__(self, model_path: str, deterministic: bool = True, device: str = "cpu"):
        from stable_baselines3 import PPO, SAC

        self.vn_path, self.meta = sidecars(model_path)
        cls = {"ppo": PPO, "sac": SAC}.get(self.meta["algo"])
        if cls is None:
            raise ValueError(f"{model_path}: unknown algorithm {self.meta['algo']!r}")
        self.model = cls.load(model_path, device=device)
        self.name = os.path.basename(model_path)[: -len(".zip")]
        self.deterministic = deterministic
        self.vn = None
        if self.vn_path is not None:
            with open(self.vn_path, "rb") as f:
                self.vn = pickle.load(f)  # VecNormalize without its venv: only the stats
            self.vn.training = False

    @property
    def env_kwargs(self) -> dict:
        return dict(self.meta.get("env_kwargs", {}))

    def reset(self, obs, info=None) -> None:
        pass

    def __call__(self, obs, info=None) -> np.ndarray:
        o = np.asarray(obs, np.float32)
        if self.vn is not None:
            o = self.vn.normalize_obs(o[None])[0]
        a, _ = self.model.predict(o, deterministic=self.deterministic)
        return np.asarray(a, np.float32)
