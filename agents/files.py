"""Checks of the files a user hands to train.py, eval.py and agents.policies.

Every reader here returns the file's content or raises a ValueError of one line
naming the file and what is wrong with it: "truncated", "not a zip file (it is a
Python pickle)", "a SAC model where the sidecar says PPO", "observation size 28
where the env has 29". The command lines turn it into their usual one-line error
(a non-zero exit, no traceback); no exception of a dependency (zipfile, pickle,
yaml, json, torch) leaves a reader.

Files: SB3 policy zips (:func:`read_policy_zip`, :func:`load_model`), VecNormalize
pickles (:func:`read_vecnormalize`, :func:`load_vecnormalize`), the JSON and YAML
sidecars and configs (:func:`read_json`, :func:`read_yaml`), checkpoints and
``--resume`` directories (:func:`read_run_args`, :func:`resume_point`: a damaged
newest checkpoint is skipped, with a line saying so, for the newest good one).

A saved policy carries what it needs to be checked (:func:`describe_env`, written
by train.py into config.yml and by ``agents.policies.export`` into NAME.json): env
id and version, the observation and action layouts (names and shapes), beside the
action scale and env kwargs. :func:`check_policy_env` refuses an env whose id,
version or layouts differ, before any step, and lists the env kwargs that differ
from training (allowed: evaluating on another model variant, aircraft or
turbulence is what evaluation is for).
"""

from __future__ import annotations

import base64
import inspect
import io
import json
import os
import pickle
import pickletools
import re
import zipfile
from pathlib import Path

from morphgym._cache import looks_like, zip_problem

ALGOS = ("ppo", "sac", "tqc")  # tqc: sb3-contrib's TQC (the train extra)
# what describe_env records (train.py's config.yml, a shipped NAME.json)
SPEC_KEYS = ("env_id", "env_version", "morphgym_version", "observation", "action")
# env kwargs that change how an episode is recorded, not the task: never listed
_NOT_LISTED = ("step_diagnostics", "render_mode")


def _exists(path, what: str) -> Path:
    p = Path(path)
    if not p.exists():
        raise ValueError(f"{path}: no such file; expected {what}")
    if p.is_dir():
        raise ValueError(f"{path}: a directory; expected {what}")
    return p


# ----------------------------------------------------------------- text files
def _text(path, what: str) -> str:
    p = _exists(path, what)
    data = p.read_bytes()
    if not data.strip():
        raise ValueError(f"{path}: empty; expected {what}")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = None
    if text is None or "\x00" in text:
        raise ValueError(
            f"{path}: not a text file (it is {looks_like(data[:8])}); expected {what}"
        )
    return text


def read_json(path, what: str = "a JSON file", required=()) -> dict:
    """A JSON object, checked: a ValueError naming the file when it is missing,
    truncated, not JSON, not an object, or lacks a ``required`` key."""
    text = _text(path, what)
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as e:
        if e.pos >= len(text.rstrip()) - 1 or not text.rstrip().endswith(("}", "]")):
            raise ValueError(
                f"{path}: truncated (the JSON ends early at line {e.lineno}); expected {what}"
            ) from None
        raise ValueError(
            f"{path}: not valid JSON (line {e.lineno} column {e.colno}: {e.msg}); expected {what}"
        ) from None
    return _mapping(path, obj, what, required, "JSON")


def read_yaml(path, what: str = "a YAML file", required=()) -> dict:
    """A YAML mapping, checked like :func:`read_json`. YAML reads most truncations
    without a syntax error, so ``required`` is what finds a cut-off file."""
    import yaml

    text = _text(path, what)
    try:
        obj = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        if mark is not None and mark.line >= text.count("\n") - 1 and not text.endswith("\n"):
            raise ValueError(  # an error on a last line cut short: a cut-off file
                f"{path}: truncated (the YAML ends mid-entry at line {mark.line + 1}); "
                f"expected {what}"
            ) from None
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ValueError(f"{path}: not valid YAML ({where}{problem}); expected {what}") from None
    return _mapping(path, obj, what, required, "YAML")


def _mapping(path, obj, what, required, fmt) -> dict:
    if not isinstance(obj, dict):
        raise ValueError(f"{path}: {fmt} {type(obj).__name__}, not a mapping; expected {what}")
    missing = [k for k in required if k not in obj]
    if missing:
        raise ValueError(
            f"{path}: no {', '.join(repr(k) for k in missing)}: incomplete (truncated?) or "
            f"not {what}"
        )
    return obj


# ----------------------------------------------------------------- SB3 model zips
def _algo_of(data: dict) -> str | None:
    pc = data.get("policy_class")
    mod = pc.get("__module__", "") if isinstance(pc, dict) else ""
    if ".tqc." in mod or "top_quantiles_to_drop_per_net" in data:
        return "tqc"
    if ".sac." in mod or {"buffer_size", "tau", "target_entropy"} <= data.keys():
        return "sac"
    if {"n_epochs", "clip_range", "gae_lambda"} <= data.keys():
        return "ppo"
    return None


def _space(entry):
    """The gymnasium space SB3 stored (cloudpickled) in its 'data' JSON, or None."""
    if not isinstance(entry, dict) or ":serialized:" not in entry:
        return None
    try:
        import cloudpickle

        return cloudpickle.loads(base64.b64decode(entry[":serialized:"]))
    except Exception:  # noqa: BLE001  (fall back to the shape SB3 wrote beside it)
        shape = entry.get("_shape")
        if isinstance(shape, list):
            import gymnasium as gym
            import numpy as np

            return gym.spaces.Box(-np.inf, np.inf, tuple(shape), np.float32)
        return None


def read_policy_zip(path) -> dict:
    """What an SB3 model zip holds, checked without loading its networks: a dict with
    "algo" ("ppo", "sac", "tqc" or None for another algorithm), "observation_space",
    "action_space" (gymnasium spaces or None), "num_timesteps". A ValueError naming the
    file when it is missing, truncated, not a zip, damaged or not an SB3 model."""
    what = "an SB3 model .zip"
    p = _exists(path, what)
    why = zip_problem(p)
    if why is not None:
        raise ValueError(f"{path}: {why}; expected {what}")
    with zipfile.ZipFile(p) as z:
        names = z.namelist()
        if "data" not in names:
            kind = (
                "a NumPy .npz archive"
                if names and all(n.endswith(".npy") for n in names)
                else f"a zip of {', '.join(names[:3])}{', ...' if len(names) > 3 else ''}"
            )
            raise ValueError(f"{path}: {kind}, not an SB3 model (no 'data' entry)")
        if "policy.pth" not in names:
            raise ValueError(f"{path}: no 'policy.pth' entry: not a whole SB3 model")
        try:
            data = json.loads(z.read("data"))
        except (ValueError, UnicodeDecodeError) as e:
            raise ValueError(f"{path}: its 'data' entry is not SB3's JSON ({e})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: its 'data' entry is not SB3's JSON (a {type(data).__name__})")
    return {
        "algo": _algo_of(data),
        "policy": (data.get("policy_class") or {}).get("__module__")
        if isinstance(data.get("policy_class"), dict)
        else None,
        "observation_space": _space(data.get("observation_space")),
        "action_space": _space(data.get("action_space")),
        "num_timesteps": data.get("num_timesteps"),
    }


def algo_class(algo: str):
    """The SB3 algorithm class of ``algo`` (one of :data:`ALGOS`): PPO and SAC from
    stable-baselines3, TQC from sb3-contrib (a clear error when it is not installed)."""
    if algo == "ppo":
        from stable_baselines3 import PPO

        return PPO
    if algo == "sac":
        from stable_baselines3 import SAC

        return SAC
    if algo == "tqc":
        try:
            from sb3_contrib import TQC
        except ImportError:
            raise ValueError(
                "algo='tqc': needs sb3-contrib (pip install 'morphgym[train]')"
            ) from None
        return TQC
    raise ValueError(f"algo={algo!r}: unknown; allowed: {', '.join(ALGOS)}")


def load_model(cls, path, **kwargs):
    """``cls.load(path, **kwargs)`` (an SB3 algorithm class) after
    :func:`read_policy_zip`, with SB3's own failures as a ValueError naming the file."""
    info = read_policy_zip(path)
    # the SB3 algorithm the class is (agents.sac's SAC subclass loads SAC zips; sb3-contrib's
    # TQC is one of its own)
    libs = ("stable_baselines3", "sb3_contrib")
    base = next((c for c in cls.__mro__ if c.__module__.startswith(libs)), cls)
    want = base.__name__.lower()
    if info["algo"] is not None and not want.startswith(info["algo"]):
        raise ValueError(f"{path}: a {info['algo'].upper()} model where {cls.__name__} was asked")
    try:
        return cls.load(path, **kwargs)
    except Exception as e:  # noqa: BLE001  (SB3, torch: one line naming the file)
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise ValueError(f"{path}: SB3 could not load it ({type(e).__name__}: {msg})") from None


# ----------------------------------------------------------------- VecNormalize pickles
def _space_problem(theirs, ours, whose: str) -> str | None:
    """How the observation space ``theirs`` (a policy's, its statistics') differs from
    the env's ``ours``, or None when they agree in type and shapes."""
    import gymnasium as gym

    if theirs is None or ours is None:
        return None
    if isinstance(ours, gym.spaces.Dict) != isinstance(theirs, gym.spaces.Dict):
        kind = "dict" if isinstance(theirs, gym.spaces.Dict) else "box"
        return f"{whose} observation is a {kind} where the env's is not (observation=...)"
    if isinstance(ours, gym.spaces.Dict):
        if list(theirs.spaces) != list(ours.spaces):
            return (
                f"{whose} observation keys {list(theirs.spaces)} where the env has "
                f"{list(ours.spaces)}"
            )
        for k in ours.spaces:
            a, b = theirs.spaces[k].shape, ours.spaces[k].shape
            if a != b:
                return f"{whose} observation {k!r} has shape {a} where the env's has {b}"
        return None
    a, b = getattr(theirs, "shape", None), getattr(ours, "shape", None)
    if a != b:
        if a is not None and b is not None and len(a) == len(b) == 1:
            return f"observation size {a[0]} where the env has {b[0]}"
        return f"observation shape {a} where the env has {b}"
    return None


def _pickle_problem(data: bytes) -> str | None:
    """Why ``data`` is not one whole pickle ("truncated", "damaged"; opcodes walked,
    nothing loaded), else None."""
    try:
        for _op in pickletools.genops(io.BytesIO(data)):
            pass
    except ValueError as e:
        if "exhausted" in str(e) or "remain" in str(e):
            return f"truncated ({len(data)} bytes: the pickle ends early)"
        return f"damaged ({e})"
    except Exception as e:  # noqa: BLE001
        return f"damaged ({type(e).__name__}: {e})"
    return None


def read_vecnormalize(path, observation_space=None):
    """The VecNormalize statistics pickled at ``path`` (without a venv), checked: a
    ValueError naming the file when it is missing, truncated, not a pickle, another
    object, or normalises observations of another shape than ``observation_space``."""
    what = "VecNormalize statistics (vecnormalize.pkl)"
    p = _exists(path, what)
    data = p.read_bytes()
    if not data:
        raise ValueError(f"{path}: empty (0 bytes); expected {what}")
    kind = looks_like(data[:8])
    if kind != "a Python pickle":
        raise ValueError(f"{path}: not a pickle (it is {kind}); expected {what}")
    why = _pickle_problem(data)
    if why is not None:
        raise ValueError(f"{path}: {why}; expected {what}")
    try:
        obj = pickle.loads(data)  # noqa: S301  (the user's own file, as SB3 loads it)
    except ModuleNotFoundError as e:
        raise ValueError(f"{path}: needs code this environment lacks ({e})") from None
    except Exception as e:  # noqa: BLE001
        raise ValueError(f"{path}: damaged ({type(e).__name__}: {e}); expected {what}") from None
    from stable_baselines3.common.vec_env import VecNormalize

    if not isinstance(obj, VecNormalize):
        raise ValueError(f"{path}: a pickled {type(obj).__name__}, not {what}")
    theirs = getattr(obj, "observation_space", None)
    why = _space_problem(theirs, observation_space, "its statistics'")
    if why is not None:
        raise ValueError(f"{path}: {why} (VecNormalize statistics of another env layout)")
    return obj


def load_vecnormalize(path, venv):
    """``VecNormalize.load(path, venv)`` after :func:`read_vecnormalize`."""
    vn = read_vecnormalize(path, venv.observation_space)
    vn.set_venv(venv)
    return vn


# ----------------------------------------------------------------- env layout
def _layout(space, groups=None) -> dict:
    import gymnasium as gym

    if isinstance(space, gym.spaces.Dict):
        return {
            "space": "Dict",
            "groups": {k: [int(d) for d in s.shape] for k, s in space.spaces.items()},
        }
    out = {"space": type(space).__name__, "shape": [int(d) for d in space.shape]}
    if groups:
        out["groups"] = {k: [int(s.start), int(s.stop)] for k, s in groups.items()}
    return out


def describe_env(env) -> dict:
    """What a policy trained on ``env`` must find again: env id and version, morphgym's
    version, the observation layout (space, shape, named groups) and the action layout
    (shape, names). Plain lists and numbers (YAML and JSON safe)."""
    import morphgym

    u = env.unwrapped
    spec = getattr(env, "spec", None) or getattr(u, "spec", None)
    obs = _layout(u.observation_space, getattr(u, "_groups", None))
    act = {
        "shape": [int(d) for d in env.action_space.shape],
        "names": [str(n) for n in getattr(u, "action_names", ())],
    }
    return {
        "env_id": getattr(spec, "id", None),
        "env_version": getattr(spec, "version", None),
        "morphgym_version": morphgym.__version__,
        "observation": obs,
        "action": act,
    }


def _env_defaults(env) -> dict:
    try:
        sig = inspect.signature(type(env.unwrapped).__init__)
    except (TypeError, ValueError):
        return {}
    return {
        k: p.default for k, p in sig.parameters.items() if p.default is not inspect.Parameter.empty
    }


def _same(a, b) -> bool:
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def kwargs_differences(trained: dict, env) -> list[str]:
    """The env kwargs of ``env`` (its gym.make spec) that differ from ``trained``,
    each as "name=value (trained: value)", defaults filled in from the env's signature."""
    spec = getattr(env, "spec", None) or getattr(env.unwrapped, "spec", None)
    used = dict(getattr(spec, "kwargs", None) or {})
    defaults = _env_defaults(env)
    out = []
    for k in sorted(set(trained) | set(used)):
        if k in _NOT_LISTED:
            continue
        miss = object()
        a = trained.get(k, defaults.get(k, miss))
        b = used.get(k, defaults.get(k, miss))
        if not _same(a, b):
            ta = "(default)" if a is miss else repr(a)
            tb = "(default)" if b is miss else repr(b)
            out.append(f"{k}={tb} (trained: {ta})")
    return out


def _groups_text(layout: dict) -> str:
    g = layout.get("groups") or {}
    return ", ".join(f"{k} {':'.join(str(x) for x in v)}" for k, v in g.items())


def check_policy_env(path, meta: dict, info: dict, env) -> list[str]:
    """Refuse ``env`` for the policy at ``path`` (its sidecar ``meta``, its zip's
    ``info`` from :func:`read_policy_zip`) when the env id, its version, or the
    observation or action layout differ: a ValueError naming the mismatch. Returns the
    allowed differences: env kwargs other than training's, another morphgym version."""
    here = describe_env(env)
    tid, eid = meta.get("env_id"), here["env_id"]
    if tid and eid and tid != eid:
        tn, _, tv = str(tid).rpartition("-v")
        en, _, ev = str(eid).rpartition("-v")
        if tn == en:
            raise ValueError(f"{path}: trained on version v{tv} of {tn} where the env is v{ev}")
        raise ValueError(f"{path}: trained on {tid} where the env is {eid}")
    tv, ev = meta.get("env_version"), here["env_version"]
    if tv is not None and ev is not None and tv != ev:
        raise ValueError(f"{path}: trained on env version {tv} where the env is version {ev}")
    why = _space_problem(info.get("observation_space"), env.observation_space, "its")
    if why is not None:
        raise ValueError(f"{path}: {why}")
    t_obs, e_obs = meta.get("observation"), here["observation"]
    if isinstance(t_obs, dict) and t_obs != e_obs:
        raise ValueError(
            f"{path}: observation layout {_groups_text(t_obs)} where the env's is "
            f"{_groups_text(e_obs)}"
        )
    a_space = info.get("action_space")
    a_shape = getattr(a_space, "shape", None)
    if a_shape is not None and tuple(a_shape) != tuple(env.action_space.shape):
        raise ValueError(
            f"{path}: action size {a_shape[0] if len(a_shape) == 1 else a_shape} where the env "
            f"has {env.action_space.shape[0]} ({', '.join(here['action']['names'])})"
        )
    t_act = meta.get("action")
    if isinstance(t_act, dict):
        tn, en = list(t_act.get("names") or []), here["action"]["names"]
        if tn and en and tn != en:
            raise ValueError(f"{path}: actions ({', '.join(tn)}) where the env's are "
                             f"({', '.join(en)})")  # fmt: skip
    scale = meta.get("action_scale")
    if isinstance(scale, list) and len(scale) not in (1, env.action_space.shape[0]):
        raise ValueError(
            f"{path}: action_scale has {len(scale)} entries where the env has "
            f"{env.action_space.shape[0]} actions"
        )
    diffs = kwargs_differences(dict(meta.get("env_kwargs") or {}), env)
    mv = meta.get("morphgym_version")
    if mv is not None and mv != here["morphgym_version"]:
        diffs.append(f"morphgym {here['morphgym_version']} (trained: {mv})")
    return diffs


def load_policy(model_path, vn_path, meta: dict, env=None, device: str = "cpu"):
    """(model, VecNormalize or None, allowed differences) of a saved policy whose
    sidecars are ``vn_path`` and ``meta`` (agents.policies.sidecars), every file
    checked first, and checked against ``env`` when given (:func:`check_policy_env`)."""
    info = read_policy_zip(model_path)
    algo, side = info["algo"], meta.get("_sidecar")
    if algo is None:
        raise ValueError(
            f"{model_path}: an SB3 model of another algorithm (policy {info['policy']}); "
            f"{', '.join(a.upper() for a in ALGOS)} models load here"
        )
    if side is not None and meta.get("algo") != algo:
        said = str(meta.get("algo")).upper()
        raise ValueError(f"{model_path}: a {algo.upper()} model where the sidecar {side} says "
                         f"{said}")  # fmt: skip
    diffs = check_policy_env(model_path, meta, info, env) if env is not None else []
    space = env.observation_space if env is not None else info["observation_space"]
    vn = read_vecnormalize(vn_path, space) if vn_path is not None else None
    model = load_model(algo_class(algo), model_path, device=device)
    return model, vn, diffs


def sidecar_meta(path) -> dict:
    """A shipped policy's NAME.json (algorithm, env kwargs, action scale), checked."""
    meta = read_json(path, "a policy sidecar (NAME.json)", required=("algo", "env_kwargs"))
    _check_meta(path, meta)
    return meta


def config_meta(path) -> dict:
    """A train.py run's config.yml, checked; returns the whole mapping."""
    cfg = read_yaml(
        path,
        "a train.py config.yml",
        required=("algo", "env_id", "env_kwargs", "hyperparams", "normalize", "n_envs"),
    )
    _check_meta(path, cfg)
    return cfg


def _check_meta(path, meta):
    if meta.get("algo") not in ALGOS:
        raise ValueError(f"{path}: algo={meta.get('algo')!r}; allowed: {', '.join(ALGOS)}")
    if not isinstance(meta.get("env_kwargs"), dict):
        raise ValueError(f"{path}: env_kwargs={meta.get('env_kwargs')!r}: expected a mapping")
    s = meta.get("action_scale")
    ok = s is None or (
        (isinstance(s, int | float) and not isinstance(s, bool))
        or (isinstance(s, list) and s and all(isinstance(x, int | float) for x in s))
    )
    if not ok:
        raise ValueError(f"{path}: action_scale={s!r}: expected a number or a list of numbers")


# ----------------------------------------------------------------- runs and resume
RUN_ARGS = ("algo", "env", "seed", "env_kwargs", "hyperparams", "n_envs")


def read_run_args(run) -> dict:
    """A ``--resume`` directory's args.yml, checked (a ValueError naming what is
    missing or damaged)."""
    if not os.path.isdir(run):
        raise ValueError(f"--resume {run!r}: no such run directory")
    path = os.path.join(run, "args.yml")
    if not os.path.exists(path):
        raise ValueError(f"--resume {run!r}: not a train.py run directory (no args.yml)")
    old = read_yaml(path, "train.py's args.yml", required=RUN_ARGS)
    if old.get("algo") not in ALGOS:
        raise ValueError(f"{path}: algo={old.get('algo')!r}; allowed: {', '.join(ALGOS)}")
    return old


def _candidates(run) -> list[tuple]:
    """(steps or None, model path, VecNormalize path) of every model a resume could
    start from: the checkpoints and the final (or interrupted) model.zip."""
    out = []
    ck = os.path.join(run, "checkpoints")
    if os.path.isdir(ck):
        for f in os.listdir(ck):
            m = re.fullmatch(r"model_(\d+)_steps\.zip", f)
            if m:
                n = int(m.group(1))
                out.append((n, os.path.join(ck, f),
                            os.path.join(ck, f"model_vecnormalize_{n}_steps.pkl")))  # fmt: skip
    final = os.path.join(run, "model.zip")
    if os.path.exists(final):
        try:
            steps = read_policy_zip(final)["num_timesteps"]
        except ValueError:
            steps = None  # damaged: reported when its turn comes (first)
        out.append((steps, final, os.path.join(run, "vecnormalize.pkl")))
    # newest first; a model.zip whose steps cannot be read comes first (it is reported);
    # at equal steps the final model.zip (saved last) before the checkpoint
    out.sort(key=lambda c: (c[0] is None, c[0] or 0, c[1] == final), reverse=True)
    return out


def _say(msg: str) -> None:
    print(msg, flush=True)


def resume_point(run, algo: str | None = None, need_vn: bool = False, report=None):
    """(model path, VecNormalize path or None, steps) of the newest good model of the
    run directory ``run``: checkpoints and model.zip by their step counts (a model.zip
    saved on Ctrl-C after the last checkpoint is newer). A damaged one (model or, when
    ``need_vn``, its VecNormalize statistics) is skipped with a line through
    ``report`` naming it and what is wrong. None when the run has no model at all; a
    ValueError when every one is damaged."""
    skipped = []
    for steps, model, vn in _candidates(run):
        try:
            info = read_policy_zip(model)
            if algo is not None and info["algo"] not in (None, algo):
                raise ValueError(f"{model}: a {info['algo'].upper()} model where args.yml "
                                 f"says {algo.upper()}")  # fmt: skip
            if need_vn:
                if not os.path.exists(vn):
                    raise ValueError(f"{model}: its VecNormalize statistics {vn} are missing")
                read_vecnormalize(vn, info["observation_space"])
        except ValueError as e:
            skipped.append(str(e))
            (report or _say)(f"--resume: skipping {e}")
            continue
        n = steps if steps is not None else -1
        return model, (vn if os.path.exists(vn) else None), n
    if skipped:
        raise ValueError(
            f"--resume {run!r}: no usable checkpoint or model.zip ({len(skipped)} damaged, "
            f"newest: {skipped[0]}); start a new run without --resume"
        )
    return None


__all__ = [
    "ALGOS",
    "SPEC_KEYS",
    "algo_class",
    "check_policy_env",
    "config_meta",
    "describe_env",
    "kwargs_differences",
    "load_model",
    "load_policy",
    "load_vecnormalize",
    "read_json",
    "read_policy_zip",
    "read_run_args",
    "read_vecnormalize",
    "read_yaml",
    "resume_point",
    "sidecar_meta",
]
