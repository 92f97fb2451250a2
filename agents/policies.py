"""Saved SB3 policies behind the controller interface (``reset``, ``__call__``).

A saved policy is ``NAME.zip`` (the SB3 model) with, beside it, either the files
of a train.py run directory (``vecnormalize.pkl`` and ``config.yml``) or the
shipped form in agents/pretrained: ``NAME_vecnormalize.pkl`` and ``NAME.json``
(algorithm, env kwargs, training figures).
"""

from __future__ import annotations

import json
import os
import re

import numpy as np

from agents.files import SPEC_KEYS, config_meta, read_policy_zip, sidecar_meta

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
        meta = dict(sidecar_meta(stem + ".json"), _sidecar=stem + ".json")
    else:
        # a run directory: model.zip, best_model/best_model.zip, checkpoints/model_N_steps.zip
        for cand in (d, os.path.dirname(d)):
            cfg = os.path.join(cand, "config.yml")
            if os.path.exists(cfg):
                c = config_meta(cfg)
                meta = {k: c[k] for k in ("algo", "env_kwargs", *SPEC_KEYS) if k in c}
                meta["action_scale"] = c.get("action_scale")
                meta["_sidecar"] = cfg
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
    if "algo" not in meta:  # no sidecar: the zip says which algorithm it is
        meta["algo"] = read_policy_zip(model_path)["algo"] or "ppo"
    meta.setdefault("env_kwargs", {})
    return vn, meta


def policy_name(model_path: str) -> str:
    """A saved policy's name: its file stem (``ppo_antisymmetric_v1``), or for a train.py
    run directory's files the run's name (``runs/ppo_s0/model.zip`` -> ``ppo_s0``,
    ``.../best_model/best_model.zip`` -> ``ppo_s0:best``, a checkpoint -> ``ppo_s0@N``)."""
    stem = os.path.basename(model_path)[: -len(".zip")]
    d = os.path.dirname(os.path.abspath(model_path))
    if stem == "model":
        return os.path.basename(d)
    if stem == "best_model":
        return os.path.basename(os.path.dirname(d)) + ":best"
    m = re.fullmatch(r"model_(\d+)_steps", stem)
    if m and os.path.basename(d) == "checkpoints":
        return f"{os.path.basename(os.path.dirname(d))}@{m.group(1)}"
    return stem


class SB3Policy:
    """A saved SB3 model (and its frozen observation normalisation) as a controller.

    Every file is checked first (agents.files: a ValueError of one line naming a
    damaged or wrong file). With ``env``, the policy is checked against it before any
    step: another env id or version, or another observation or action layout, is a
    ValueError naming the mismatch; env kwargs other than training's are allowed and
    listed in :attr:`env_differences`."""

    def __init__(self, model_path: str, deterministic: bool = True, device: str = "cpu",
                 env=None):  # fmt: skip
        from agents.files import load_policy

        self.vn_path, self.meta = sidecars(model_path)
        self.model, self.vn, self.env_differences = load_policy(
            model_path, self.vn_path, self.meta, env, device
        )
        self.name = policy_name(model_path)
        self.deterministic = deterministic
        if self.vn is not None:  # VecNormalize without its venv: only the stats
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
        a = np.clip(np.asarray(a, np.float64), -1.0, 1.0)
        scale = self.meta.get("action_scale")
        if scale is not None:  # the policy acts through agents.sb3.ScaleAction
            a = a * np.asarray(scale, np.float64)
        return a.astype(np.float32)


def export(run: str, dest_stem: str, which: str = "best") -> dict:
    """Copy a train.py run's model into the shipped form: ``dest_stem``.zip,
    ``dest_stem``_vecnormalize.pkl and ``dest_stem``.json (algorithm, env kwargs,
    action scale, training steps and wall-clock time, source run)."""
    import shutil

    import yaml

    cfg = config_meta(os.path.join(run, "config.yml"))
    from agents.config import latest_checkpoint

    steps = None
    if which == "best" and os.path.exists(os.path.join(run, "best_model", "best_model.zip")):
        src = os.path.join(run, "best_model", "best_model.zip")
        vn = os.path.join(run, "best_model", "vecnormalize.pkl")
        source = "best"
    elif os.path.exists(os.path.join(run, "model.zip")):
        src, vn = os.path.join(run, "model.zip"), os.path.join(run, "vecnormalize.pkl")
        source = "final"
    else:  # a run stopped before its end: its newest checkpoint
        ck = latest_checkpoint(os.path.join(run))
        if ck is None:
            raise ValueError(f"{run}: no model, best model or checkpoint")
        src, vn, steps = ck
        source = f"checkpoint at {steps} steps"
    timing = []
    if os.path.exists(os.path.join(run, "timing.yml")):
        with open(os.path.join(run, "timing.yml")) as f:
            timing = yaml.safe_load(f) or []
    # wall clock and steps from the Monitor files when the run did not finish
    mon_t, mon_steps = 0.0, 0
    mdir = os.path.join(run, "monitor")
    if os.path.isdir(mdir):
        for fn in os.listdir(mdir):
            rows = open(os.path.join(mdir, fn)).read().splitlines()[2:]
            if rows:
                mon_t = max(mon_t, float(rows[-1].split(",")[2]))
                mon_steps += sum(int(r.split(",")[1]) for r in rows)
    best_at = None
    ev = os.path.join(run, "eval", "evaluations.npz")
    if os.path.exists(ev):
        d = np.load(ev)
        k = int(np.argmax(d["results"].mean(axis=1)))
        best_at = int(d["timesteps"][k])
    meta = {
        "algo": cfg["algo"],
        "env_id": cfg["env_id"],
        "env_kwargs": cfg["env_kwargs"],
        "action_scale": cfg.get("action_scale"),
        "hyperparams": cfg["hyperparams"],
        "source": source,
        "best_model_at_steps": best_at if source == "best" else steps,
        "trained_steps": steps
        if steps is not None
        else (int(timing[-1]["total_steps"]) if timing else mon_steps),
        "train_wall_s": float(sum(t["wall_s"] for t in timing)) if timing else mon_t,
        "n_envs": cfg["n_envs"],
        "vec": cfg.get("vec"),
        # the behaviour-cloning warm start (train.py --bc), whose wall time is not in
        # train_wall_s
        "bc": cfg.get("bc"),
    }
    meta.update({k: cfg[k] for k in SPEC_KEYS if k in cfg})  # what eval.py checks
    read_policy_zip(src)  # a damaged model is not shipped
    os.makedirs(os.path.dirname(os.path.abspath(dest_stem)), exist_ok=True)
    shutil.copyfile(src, dest_stem + ".zip")
    if os.path.exists(vn):
        shutil.copyfile(vn, dest_stem + "_vecnormalize.pkl")
    with open(dest_stem + ".json", "w") as f:
        json.dump(meta, f, indent=1)
    return meta


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description="Export a train.py run to agents/pretrained form.")
    ap.add_argument("run", help="train.py run directory")
    ap.add_argument("dest", help="destination without extension, e.g. agents/pretrained/ppo_x")
    ap.add_argument("--which", choices=("best", "final"), default="best")
    a = ap.parse_args()
    print(json.dumps(export(a.run, a.dest, a.which), indent=1))
