"""Damaged files (issue 23): caches rebuild themselves, files a user hands in are one line.

For each kind of file: truncated (its first third), random bytes, and the wrong kind
of file, each asserting the rebuild (caches) or the message (files handed in).
"""

from __future__ import annotations

import io
import json
import multiprocessing as mp
import os
import pickle
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

import morphgym
from morphgym import _cache
from morphgym.aero import table as T

ROOT = Path(__file__).resolve().parents[2]
PRETRAINED = ROOT / "agents" / "pretrained"


def truncate(p: Path) -> None:
    b = p.read_bytes()
    p.write_bytes(b[: len(b) // 3])


def randomize(p: Path) -> None:
    p.write_bytes(np.random.default_rng(23).bytes(max(p.stat().st_size, 64)))


DAMAGE = {"truncated": truncate, "random bytes": randomize}


# ----------------------------------------------------------------- the cache helper
def _toy(tmp_path):
    path = tmp_path / "toy-k2.npz"
    builds = []

    def load(p):
        with np.load(p, allow_pickle=False) as z:
            if int(z["fmt"]) != 2:
                raise _cache.Stale(f"of an older format ({int(z['fmt'])})")
            return z["x"].copy()

    def build():
        builds.append(1)
        return np.arange(5.0)

    def write(v, fh):
        np.savez(fh, x=v, fmt=np.array(2))

    return path, load, build, write, builds


@pytest.mark.parametrize("kind", ["truncated", "random bytes", "empty", "older format", "other"])
def test_cache_entry_rebuilt_with_one_line_notice(tmp_path, capsys, kind):
    path, load, build, write, builds = _toy(tmp_path)
    _cache.load_or_rebuild(path, load, build, write, "toy")
    capsys.readouterr()
    old = tmp_path / "toy-k1.npz"
    if kind in DAMAGE:
        DAMAGE[kind](path)
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "older format":
        with open(path, "wb") as fh:
            np.savez(fh, x=np.zeros(2), fmt=np.array(1))
    else:  # written by another version of the code: another key, another file name
        path.rename(old)
    v, rebuilt = _cache.load_or_rebuild(
        path, load, build, write, "toy", replaces=lambda: tmp_path.glob("toy-*.npz")
    )
    assert rebuilt and np.array_equal(v, np.arange(5.0)) and len(builds) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("morphgym: toy cache ")
    assert err[0].endswith("rebuilding it")
    want = {
        "truncated": "is truncated",
        "random bytes": "is not a zip file",
        "empty": "is empty",
        "older format": "is of an older format (1)",
        "other": "toy-k1.npz in",
    }[kind]
    assert want in err[0], err[0]
    assert not old.exists()  # the other version's entry is removed once replaced
    assert sorted(p.name for p in tmp_path.iterdir()) == ["toy-k2.npz", "toy-k2.npz.lock"]
    # and then it loads, silently
    v, rebuilt = _cache.load_or_rebuild(path, load, build, write, "toy")
    assert not rebuilt and capsys.readouterr().err == ""


def _racer(args):
    path, log = args
    import time

    def load(p):
        with np.load(p, allow_pickle=False) as z:
            return z["x"].copy()

    def build():
        with open(log, "a") as f:
            f.write(f"{os.getpid()}\n")
        time.sleep(0.5)
        return np.arange(3.0)

    v, _ = _cache.load_or_rebuild(Path(path), load, build, lambda v, fh: np.savez(fh, x=v), "race")
    return v.tolist()


def test_processes_started_together_on_a_damaged_cache_rebuild_it_once(tmp_path):
    path = tmp_path / "race.npz"
    path.write_bytes(b"PK\x03\x04 the first bytes of a zip, then nothing")
    log = tmp_path / "builds.txt"
    with mp.get_context("fork").Pool(3) as pool:
        out = pool.map(_racer, [(str(path), str(log))] * 3)
    assert out == [[0.0, 1.0, 2.0]] * 3
    assert len(log.read_text().splitlines()) == 1


def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path):
    path = tmp_path / "entry.bin"
    path.write_bytes(b"old")

    def fail(fh):
        fh.write(b"half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _cache.atomic_write(path, fail)
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["entry.bin"]


# ----------------------------------------------------------------- the load-basis table
@pytest.fixture(scope="module")
def clean_table(tmp_path_factory):
    """A clean cache holding the gull wing's default table (built once, one worker)."""
    d = tmp_path_factory.mktemp("clean_cache")
    with pytest.MonkeyPatch.context() as mp_:
        mp_.setenv("MORPHGYM_CACHE_DIR", str(d))
        mp_.setattr(T, "_LOADED", {})
        mp_.setattr(T, "BUNDLED_DIR", d / "no_bundled_tables")  # built here, not shipped
        t = T.AeroTable.for_aircraft(
            morphgym.load_aircraft("gull_wing"), "coarse", workers=1, progress=False
        )
    return Path(t.meta["path"]), t


def _cache_copy(clean_table, tmp_path, monkeypatch) -> Path:
    src, _ = clean_table
    d = tmp_path / "aero_tables"
    d.mkdir()
    shutil.copy(src, d / src.name)
    monkeypatch.setenv("MORPHGYM_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(T, "_LOADED", {})
    # the cache's own repairs: the package's bundled copy would stand in for a missing file
    monkeypatch.setattr(T, "BUNDLED_DIR", tmp_path / "no_bundled_tables")
    return d / src.name


def _rewrite_meta(path: Path, **meta) -> None:
    with np.load(path, allow_pickle=False) as z:
        d = {k: z[k] for k in z.files}
    m = json.loads(str(d["meta"]))
    m.update(meta)
    d["meta"] = np.array(json.dumps(m))
    with open(path, "wb") as fh:
        np.savez(fh, **d)


@pytest.mark.parametrize(
    "kind", ["truncated", "random bytes", "older format", "another version", "stale name"]
)
def test_aero_table_cache_rebuilt_bit_for_bit(clean_table, tmp_path, monkeypatch, capsys, kind):
    path = _cache_copy(clean_table, tmp_path, monkeypatch)
    if kind in DAMAGE:
        DAMAGE[kind](path)
    elif kind == "older format":
        _rewrite_meta(path, format=1)
    elif kind == "another version":  # the right file name, another code's key inside
        _rewrite_meta(path, key="0123456789abcdef01234567")
    else:  # another version's file beside (its key in its name)
        path.rename(path.with_name("gull_wing-coarse-0123456789abcdef01234567.npz"))
    capsys.readouterr()
    t = T.AeroTable.for_aircraft(
        morphgym.load_aircraft("gull_wing"), "coarse", workers=1, progress=False
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("morphgym: aero table cache "), err
    want = {
        "truncated": "is truncated",
        "random bytes": "is not a zip file",
        "older format": "is of an older format (1; this code writes 2)",
        "another version": "is written by another version of the code",
        "stale name": "0123456789abcdef01234567.npz in",
    }[kind]
    assert want in err[0] and err[0].endswith("rebuilding it"), err[0]
    clean = clean_table[1]
    for a, b in zip(t._stored, clean._stored, strict=True):
        assert np.array_equal(a, b)
    assert np.array_equal(t.cA1, clean.cA1) and np.array_equal(t.anchor, clean.anchor)
    # one file left, the rebuilt one, which the next process loads silently
    assert [p.name for p in path.parent.glob("*.npz")] == [path.name]
    monkeypatch.setattr(T, "_LOADED", {})
    T.AeroTable.for_aircraft(morphgym.load_aircraft("gull_wing"), "coarse", progress=False)
    assert capsys.readouterr().err == ""


def _first_steps(n=6):
    from morphgym.envs import gull_wing as G

    for name in ("_TRIMS", "_TRIM_SIMS", "_LEVERS"):  # nothing kept from the last table
        if isinstance(getattr(G, name, None), dict):
            getattr(G, name).clear()
    env = G.MorphingGullWingEnv(task="hold", turbulence="none")
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(3)
    out = [obs]
    for _ in range(n):
        a = rng.uniform(-0.3, 0.3, env.action_space.shape).astype(np.float32)
        obs, r, *_ = env.step(a)
        out += [obs, np.array([r])]
    env.close()
    return out


@pytest.mark.parametrize("kind", ["truncated", "random bytes"])
def test_env_steps_after_a_rebuild_equal_a_clean_cache(clean_table, tmp_path, monkeypatch, kind):
    path = _cache_copy(clean_table, tmp_path, monkeypatch)
    clean = _first_steps()
    DAMAGE[kind](path)
    monkeypatch.setattr(T, "_LOADED", {})
    rebuilt = _first_steps()  # the first gym.make + reset on the damaged cache
    for a, b in zip(clean, rebuilt, strict=True):
        assert np.array_equal(a, b)
    assert _cache.zip_problem(path) is None


# ----------------------------------------------------------------- numba's cache
def test_a_damaged_numba_cache_file_is_recompiled_once(tmp_path, monkeypatch, capsys):
    from numba.core.caching import _CacheLocator

    from morphgym import warmup

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(warmup, "_done_needs", set())
    src = Path(warmup.__file__).resolve().parent / "aero" / "table.py"
    d = tmp_path / _CacheLocator.get_suitable_cache_subpath(str(src))
    d.mkdir(parents=True)
    good = d / "table.pack_basis-1.py311.nbi"
    good.write_bytes(pickle.dumps("version") + pickle.dumps((1, {})))
    runs = []
    stages = [("toy", lambda: runs.append(1))]
    assert warmup.ensure_compiled(quiet=True, stages=stages) is True
    monkeypatch.setattr(warmup, "_done_needs", set())
    assert warmup.ensure_compiled(quiet=True, stages=stages) is False  # warm: nothing to do
    bad = d / "table.table_basis_into-2.py311.nbc"
    bad.write_bytes(pickle.dumps(list(range(100)))[:50])
    out = io.StringIO()
    monkeypatch.setattr(warmup, "_done_needs", set())
    assert warmup.ensure_compiled(quiet=True, stages=stages, stream=out) is True
    line = out.getvalue().strip()
    assert line == f"morphgym: numba's cache file {bad} is truncated; recompiling the kernels"
    assert runs == [1, 1] and not bad.exists() and good.exists()
    randomize(good)
    out = io.StringIO()
    monkeypatch.setattr(warmup, "_done_needs", set())
    assert warmup.ensure_compiled(quiet=True, stages=stages, stream=out) is True
    assert "is not a pickle (damaged)" in out.getvalue()


def test_only_the_stages_asked_for_compile(tmp_path, monkeypatch):
    """A caller compiles the stages it needs, once each: an env never waits for the
    batched env's kernels, and a batched env later compiles only its own."""
    from morphgym import warmup

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(warmup, "_done_needs", set())
    ran = []
    stages = [(nm, lambda nm=nm: ran.append(nm)) for nm in ("lattice", "env", "batched env")]
    out = io.StringIO()
    assert warmup.ensure_compiled(stages=stages, need=("lattice", "env"), stream=out)
    assert ran == ["lattice", "env"] and "[2/2] env" in out.getvalue()
    assert not warmup.ensure_compiled(stages=stages, need=("lattice", "env"))
    monkeypatch.setattr(warmup, "_done_needs", set())  # a new process
    assert not warmup.ensure_compiled(stages=stages, need=("env",), quiet=True)
    assert warmup.ensure_compiled(stages=stages, quiet=True)  # all of them
    assert ran == ["lattice", "env", "batched env"]
    assert warmup.stage_stamp("batched env").exists()
    with pytest.raises(ValueError, match="need=.*unknown stage 'lattic'"):
        warmup.ensure_compiled(stages=stages, need=("lattic",))
    assert warmup.env_stages() == warmup.ENV_STAGES
    assert warmup.env_stages(stepwise=True) == (*warmup.ENV_STAGES, "stepwise env")
    assert warmup.env_stages("exact", batched=True) == (*warmup.ENV_STAGES, "exact path",
                                                         "batched env")  # fmt: skip


@pytest.mark.parametrize("helper", ["compiles", "fails", "one process"])
def test_a_second_process_compiles_the_lattice_and_trim_stages(tmp_path, monkeypatch, helper):
    """With two CPUs the stages of HELPER_STAGES compile in a second process while this
    one compiles the env's; if it fails, this one compiles them after a notice naming
    its exit and output; MORPHGYM_WARMUP_PROCESSES=1 keeps them all here."""
    from morphgym import warmup

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(warmup, "_done_needs", set())
    monkeypatch.setattr(warmup, "_cpus", lambda: 2)
    monkeypatch.delenv("MORPHGYM_WARMUP_PROCESSES", raising=False)
    if helper == "one process":
        monkeypatch.setenv("MORPHGYM_WARMUP_PROCESSES", "1")
    names = ("hard stops", "lattice", "environment")
    ran, started = [], []
    monkeypatch.setattr(
        warmup, "_stages", lambda: [(nm, lambda nm=nm: ran.append(nm)) for nm in names]
    )
    code = 0 if helper == "compiles" else 3

    def command(stage_names):
        started.append(list(stage_names))
        return [sys.executable, "-c", f"import sys; print('boom'); sys.exit({code})"]

    monkeypatch.setattr(warmup, "_helper_command", command)
    out = io.StringIO()
    assert warmup.ensure_compiled(need=names, stream=out)
    text = out.getvalue()
    if helper == "one process":
        assert started == [] and ran == list(names) and "[3/3] environment" in text
    else:
        assert started == [["hard stops", "lattice"]]
        assert "hard stops, lattice in a second process" in text and "[1/1] environment" in text
    if helper == "compiles":
        assert ran == ["environment"]
    if helper == "fails":
        assert ran == ["environment", "hard stops", "lattice"]
        assert (
            "the second compile process failed (exit 3: boom); compiling its stages here" in text
        )
    assert all(warmup.stage_stamp(nm).exists() for nm in names)
    monkeypatch.setattr(warmup, "_done_needs", set())
    assert not warmup.ensure_compiled(need=names)  # warm: nothing to do, in any case


def test_the_real_numba_cache_reads_as_whole():
    from morphgym.warmup import damaged_cache_files

    assert damaged_cache_files() == []


# ----------------------------------------------------------------- saved History
def _history(tmp_path) -> Path:
    K = 4
    h = morphgym.History(
        morph_names=("gull_left", "gull_right"), t=np.linspace(0, 0.3, K), q=np.zeros((K, 2)),
        p=np.zeros((K, 2)), pdot=np.zeros((K, 2)), q_cmd=np.zeros((K, 2)), thrust=np.ones(K),
        alpha=np.zeros(K), beta=np.zeros(K), airspeed=np.full(K, 90.0), J=np.zeros((K, 3, 3)),
        Jdot=np.zeros((K, 3, 3)),
    )  # fmt: skip
    return h.save(tmp_path / "actuator_w20.npz")


@pytest.mark.parametrize("kind", ["truncated", "random bytes", "a policy zip", "an aero table"])
def test_saved_history_damaged_or_wrong(tmp_path, kind, clean_table):
    from morphgym.analysis.plots_sim import _load_npz, actuator_comparison

    p = _history(tmp_path)
    assert _load_npz(p).morph_names == ("gull_left", "gull_right")
    if kind in DAMAGE:
        DAMAGE[kind](p)
    elif kind == "a policy zip":
        shutil.copy(PRETRAINED / "ppo_antisymmetric.zip", p)
    else:
        shutil.copy(clean_table[0], p)
    want = {
        "truncated": "truncated (",
        "random bytes": "not a zip file (it is binary data)",
        "a policy zip": "not only .npy arrays; expected a saved History",
        "an aero table": "no 't' array: not a saved History",
    }[kind]
    with pytest.raises(ValueError, match=r"^\S*actuator_w20.npz: ") as e:
        actuator_comparison(tmp_path, omegas=(20.0,))
    assert want in str(e.value) and "\n" not in str(e.value)


# ----------------------------------------------------------------- files handed to agents
@pytest.fixture
def shipped(tmp_path):
    """Copies of the shipped PPO (antisymmetric) and SAC (independent) policies."""
    for stem in ("ppo_antisymmetric", "sac_independent"):
        for ext in (".zip", "_vecnormalize.pkl", ".json"):
            shutil.copy(PRETRAINED / f"{stem}{ext}", tmp_path / f"{stem}{ext}")
    return tmp_path


def _policy_error(path, env=None) -> str:
    from agents.policies import SB3Policy

    with pytest.raises(ValueError) as e:
        SB3Policy(str(path), env=env)
    msg = str(e.value)
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize(
    "kind, want",
    [
        ("truncated", "ppo_antisymmetric.zip: truncated ("),
        ("random bytes", "ppo_antisymmetric.zip: not a zip file (it is binary data)"),
        ("a pickle", "ppo_antisymmetric.zip: not a zip file (it is a Python pickle)"),
        ("an npz", "ppo_antisymmetric.zip: a NumPy .npz archive, not an SB3 model"),
    ],
)
def test_policy_zip_damaged_or_wrong(shipped, tmp_path, kind, want):
    p = shipped / "ppo_antisymmetric.zip"
    if kind in DAMAGE:
        DAMAGE[kind](p)
    elif kind == "a pickle":
        shutil.copy(shipped / "ppo_antisymmetric_vecnormalize.pkl", p)
    else:
        np.savez(tmp_path / "x.npz", t=np.zeros(3))
        shutil.copy(tmp_path / "x.npz", p)
    assert want in _policy_error(p)


@pytest.mark.parametrize(
    "kind, want",
    [
        ("truncated", "_vecnormalize.pkl: truncated ("),
        ("random bytes", "_vecnormalize.pkl: not a pickle (it is binary data)"),
        ("a zip", "_vecnormalize.pkl: not a pickle (it is a zip archive)"),
        ("a dict", "_vecnormalize.pkl: a pickled dict, not VecNormalize statistics"),
        ("another layout", "_vecnormalize.pkl: observation size 29 where the env has 28"),
    ],
)
def test_vecnormalize_damaged_or_wrong(shipped, kind, want):
    p = shipped / "ppo_antisymmetric_vecnormalize.pkl"
    if kind in DAMAGE:
        DAMAGE[kind](p)
    elif kind == "a zip":
        shutil.copy(shipped / "ppo_antisymmetric.zip", p)
    elif kind == "a dict":
        p.write_bytes(pickle.dumps({"obs_rms": None}))
    else:  # the independent layout's statistics (29 observations) beside a 28-obs policy
        shutil.copy(shipped / "sac_independent_vecnormalize.pkl", p)
    assert want in _policy_error(shipped / "ppo_antisymmetric.zip")


@pytest.mark.parametrize(
    "kind, want",
    [
        ("truncated", "ppo_antisymmetric.json: truncated (the JSON ends early at line"),
        ("random bytes", "ppo_antisymmetric.json: not a text file (it is binary data)"),
        ("a list", "ppo_antisymmetric.json: JSON list, not a mapping"),
        ("no algo", "ppo_antisymmetric.json: no 'algo': incomplete (truncated?) or not"),
        ("sac", "ppo_antisymmetric.zip: a PPO model where the sidecar"),
    ],
)
def test_json_sidecar_damaged_or_wrong(shipped, kind, want):
    p = shipped / "ppo_antisymmetric.json"
    if kind in DAMAGE:
        DAMAGE[kind](p)
    elif kind == "a list":
        p.write_text("[1, 2]\n")
    elif kind == "no algo":
        p.write_text(json.dumps({"env_kwargs": {}}))
    else:
        p.write_text(json.dumps(dict(json.loads(p.read_text()), algo="sac")))
    msg = _policy_error(shipped / "ppo_antisymmetric.zip")
    assert want in msg, msg


def test_a_sac_model_where_the_sidecar_says_ppo(shipped):
    shutil.copy(shipped / "sac_independent.zip", shipped / "ppo_antisymmetric.zip")
    msg = _policy_error(shipped / "ppo_antisymmetric.zip")
    assert msg.endswith(f"a SAC model where the sidecar {shipped}/ppo_antisymmetric.json says PPO")


def _run_dir(shipped, tmp_path) -> Path:
    """A train.py run directory around the shipped PPO: config.yml, args.yml, checkpoints
    at 100 and 200 steps (each with its VecNormalize), no model.zip."""
    import yaml

    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    meta = json.loads((shipped / "ppo_antisymmetric.json").read_text())
    cfg = {k: meta[k] for k in ("algo", "env_id", "env_kwargs", "hyperparams", "action_scale")}
    cfg.update(normalize={}, n_envs=8)
    (run / "config.yml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    args = {"algo": "ppo", "env": "MorphingGullWing-v0", "seed": 0, "env_kwargs": None,
            "hyperparams": None, "conf_file": None, "n_envs": 8, "timesteps": 300}  # fmt: skip
    (run / "args.yml").write_text(yaml.safe_dump(args, sort_keys=False))
    for n in (100, 200):
        shutil.copy(
            shipped / "ppo_antisymmetric.zip", run / "checkpoints" / f"model_{n}_steps.zip"
        )
        shutil.copy(shipped / "ppo_antisymmetric_vecnormalize.pkl",
                    run / "checkpoints" / f"model_vecnormalize_{n}_steps.pkl")  # fmt: skip
    return run


@pytest.mark.parametrize(
    "kind, want",
    [
        ("truncated", "config.yml: truncated (the YAML ends mid-entry at line 9)"),
        ("random bytes", "config.yml: not a text file (it is binary data)"),
        ("a JSON sidecar", "config.yml: no 'normalize': incomplete (truncated?) or not a"),
    ],
)
def test_run_config_damaged_or_wrong(shipped, tmp_path, kind, want):
    run = _run_dir(shipped, tmp_path)
    p = run / "config.yml"
    if kind in DAMAGE:
        DAMAGE[kind](p)
    else:
        shutil.copy(shipped / "ppo_antisymmetric.json", p)
    msg = _policy_error(run / "checkpoints" / "model_200_steps.zip")
    assert want in msg, msg


@pytest.mark.parametrize(
    "kind, want",
    [
        ("truncated", "args.yml: truncated (the YAML ends mid-entry at line 3)"),
        ("cut at a line end", "args.yml: no 'hyperparams', 'n_envs': incomplete (truncated?)"),
        ("random bytes", "args.yml: not a text file (it is binary data)"),
        ("a config", "args.yml: no 'env', 'seed': incomplete (truncated?) or not"),
        ("missing", "not a train.py run directory (no args.yml)"),
    ],
)
def test_resume_args_damaged_or_wrong(shipped, tmp_path, kind, want):
    from agents.files import read_run_args

    run = _run_dir(shipped, tmp_path)
    p = run / "args.yml"
    if kind in DAMAGE:
        DAMAGE[kind](p)
    elif kind == "cut at a line end":  # YAML reads it: the keys it lacks say so
        p.write_text("".join(p.read_text().splitlines(keepends=True)[:4]))
    elif kind == "a config":
        shutil.copy(run / "config.yml", p)
    else:
        p.unlink()
    with pytest.raises(ValueError) as e:
        read_run_args(str(run))
    assert want in str(e.value), str(e.value)


@pytest.mark.parametrize("kind", ["truncated", "random bytes", "a SAC model", "no statistics"])
def test_resume_skips_a_damaged_newest_checkpoint(shipped, tmp_path, kind):
    from agents.files import resume_point

    run = _run_dir(shipped, tmp_path)
    newest = run / "checkpoints" / "model_200_steps.zip"
    if kind in DAMAGE:
        DAMAGE[kind](newest)
    elif kind == "a SAC model":
        shutil.copy(shipped / "sac_independent.zip", newest)
    else:
        (run / "checkpoints" / "model_vecnormalize_200_steps.pkl").unlink()
    said = []
    model, vn, steps = resume_point(str(run), "ppo", need_vn=True, report=said.append)
    assert steps == 100 and model.endswith("model_100_steps.zip")
    assert vn.endswith("model_vecnormalize_100_steps.pkl")
    want = {
        "truncated": "model_200_steps.zip: truncated (",
        "random bytes": "model_200_steps.zip: not a zip file",
        "a SAC model": "model_200_steps.zip: a SAC model where args.yml says PPO",
        "no statistics": "model_vecnormalize_200_steps.pkl are missing",
    }[kind]
    assert len(said) == 1 and said[0].startswith("--resume: skipping ") and want in said[0]


def test_resume_prefers_a_newer_model_zip_and_refuses_when_all_are_damaged(shipped, tmp_path):
    from agents.files import resume_point

    run = _run_dir(shipped, tmp_path)
    # the final (or Ctrl-C) model.zip at 8192 steps is newer than the 200-step checkpoint
    shutil.copy(shipped / "ppo_antisymmetric.zip", run / "model.zip")
    shutil.copy(shipped / "ppo_antisymmetric_vecnormalize.pkl", run / "vecnormalize.pkl")
    model, _, steps = resume_point(str(run), "ppo", need_vn=True, report=print)
    assert model == str(run / "model.zip") and steps == 8192
    for p in [run / "model.zip", *(run / "checkpoints").glob("model_*_steps.zip")]:
        truncate(p)
    said = []
    with pytest.raises(ValueError, match="no usable checkpoint or model.zip .3 damaged") as e:
        resume_point(str(run), "ppo", need_vn=True, report=said.append)
    assert "start a new run without --resume" in str(e.value) and len(said) == 3


def test_hyperparameter_file_damaged(tmp_path):
    from train import load_hyperparams

    p = tmp_path / "ppo.yml"
    shutil.copy(ROOT / "agents" / "hyperparams" / "ppo.yml", p)
    randomize(p)
    with pytest.raises(ValueError, match=r"ppo.yml: not a text file \(it is binary data\)"):
        load_hyperparams("ppo", conf_file=str(p))
    p.write_text("MorphingGullWing-v0:\n  n_envs: [1, 2\n")
    with pytest.raises(ValueError, match=r"ppo.yml: not valid YAML \(line 3: "):
        load_hyperparams("ppo", conf_file=str(p))


# ----------------------------------------------------------------- policy against env
def _env(**kw):
    import gymnasium as gym

    return gym.make("MorphingGullWing-v0", **kw)


def test_policy_checked_against_the_env_before_any_step(shipped):
    from agents.files import describe_env

    p = shipped / "ppo_antisymmetric.zip"
    side = shipped / "ppo_antisymmetric.json"
    meta = json.loads(side.read_text())
    env = _env(actuation="antisymmetric")
    spec = describe_env(env)
    assert spec["env_id"] == "MorphingGullWing-v0" and spec["env_version"] == 0
    assert spec["observation"]["shape"] == [28] and spec["action"]["shape"] == [4]
    assert spec["action"]["names"][0] == "gull_antisymmetric"
    assert spec["observation"]["groups"]["flight"] == [0, 3]
    side.write_text(json.dumps({**meta, **spec}))
    from agents.policies import SB3Policy

    pol = SB3Policy(str(p), env=env)
    assert pol.env_differences == []
    # the independent layout: the zip's own space says 28 observations
    msg = _policy_error(p, _env(actuation="independent"))
    assert msg.endswith("ppo_antisymmetric.zip: observation size 28 where the env has 29"), msg
    side.write_text(json.dumps({**meta, **spec, "env_id": "MorphingGullWing-v1"}))
    msg = _policy_error(p, env)
    assert msg.endswith("trained on version v1 of MorphingGullWing where the env is v0"), msg
    obs = json.loads(json.dumps(spec["observation"]))
    obs["groups"]["flight"], obs["groups"]["rates"] = [0, 2], [2, 6]
    side.write_text(json.dumps({**meta, **spec, "observation": obs}))
    assert "observation layout flight 0:2, rates 2:6," in _policy_error(p, env)
    act = dict(spec["action"], names=["a", "b", "c", "d"])
    side.write_text(json.dumps({**meta, **spec, "action": act}))
    assert "actions (a, b, c, d) where the env's are (gull_antisymmetric" in _policy_error(p, env)
    # what an evaluation is for: allowed, and listed
    side.write_text(json.dumps({**meta, **spec, "morphgym_version": "0.0.1"}))
    env2 = _env(actuation="antisymmetric", model="inertia_only", turbulence="none",
                heading_change_deg=[90.0, 90.0])  # fmt: skip
    pol = SB3Policy(str(p), env=env2)
    assert pol.env_differences == [
        "heading_change_deg=[90.0, 90.0] (trained: (30.0, 120.0))",
        "model='inertia_only' (trained: 'full')",
        "turbulence='none' (trained: 'task')",
        f"morphgym {morphgym.__version__} (trained: 0.0.1)",
    ]
