"""``python -m morphgym.warmup`` runs its whole workload and exits.

Run as a script the module is loaded twice (as ``__main__`` and, through the env's
own import, as ``morphgym.warmup``). Before this was fixed the env's import saw no
warm-up in progress and waited for the file lock its own process held: on a fresh
machine ``make install`` hung at "[3/4] environment" for ever.
"""

import os
import subprocess
import sys


def test_warmup_command_runs_every_stage_and_exits():
    """--force runs every stage's workload (on the cached kernels) and the process exits."""
    r = subprocess.run(
        [sys.executable, "-m", "morphgym.warmup", "--force"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    from morphgym import warmup

    stages = warmup._stages()
    here = len(stages) - len(warmup._helper_split(stages))  # the rest in a second process
    assert f"[{here}/{here}]" in r.stderr and "done in" in r.stderr, r.stderr[-2000:]


def test_stale_numba_cache_is_cleared_with_a_new_code_key(tmp_path):
    """numba validates a cached kernel against its own file only (not the callees it
    inlined from other modules), so the warm-up drops morphgym's whole numba cache
    when the code key changes: the files numba wrote for a kernel are found and
    removed, and nothing else in the cache folder is touched."""
    code = (
        "from morphgym.envs import _kernels as K; K._sat(1.0, 2.0, 0)\n"
        "from morphgym.warmup import numba_cache_files as f; print(len(f()))\n"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert int(r.stdout.split()[-1]) >= 2  # index and data of the kernel
    other = tmp_path / "unrelated.nbi"
    other.write_text("x")
    from morphgym.warmup import clear_stale_cache, numba_cache_files

    n = clear_stale_cache(str(tmp_path))
    assert n >= 2 and numba_cache_files(str(tmp_path)) == []
    assert other.exists()


def test_warm_cache_covers_the_batched_env_and_the_exact_aero_path():
    """After the warm-up, a new process's batched env (its numba-parallel step, ~40 s to
    compile), the env's aero="exact" path and its turbulent step (separate calls) load
    their kernels from the cache: before they were not in the warm-up's workload, and
    their first step compiled silently."""
    code = (
        "import numpy as np, gymnasium as gym, morphgym\n"
        "from morphgym.envs import _kernels as K\n"
        "from morphgym.dynamics import fast as F\n"
        "from morphgym.envs import actions as A\n"
        "v = gym.make_vec('MorphingGullWing-v0', num_envs=2,"
        " vectorization_mode='vector_entry_point')\n"
        "v.reset(seed=1)\n"
        "for _ in range(3): v.step(np.full((2, 5), 0.2, np.float32))\n"
        "e = gym.make('MorphingGullWing-v0', aero='exact')\n"
        "e.reset(seed=1)\n"
        "for _ in range(3): e.step(np.full(5, 0.2, np.float32))\n"
        "e = gym.make('MorphingGullWing-v0', turbulence='moderate')\n"
        "e.reset(seed=1)\n"
        "for _ in range(3): e.step(np.full(5, 0.2, np.float32))\n"
        "for kw in ({}, {'actuation': 'antisymmetric'}):\n"
        "    e = gym.make('MorphingGullWing-v1', action_mode='rate', **kw)\n"
        "    e.reset(seed=1)\n"
        "    for _ in range(3): e.step(e.action_space.sample())\n"
        "v = gym.make_vec('MorphingGullWing-v1', num_envs=2, action_mode='rate',"
        " vectorization_mode='vector_entry_point')\n"
        "v.reset(seed=1)\n"
        "for _ in range(3): v.step(np.full((2, 5), 0.2, np.float32))\n"
        "fs = (K.fused_steps_batch, K.batch_books, K.vector_info_rows, F.rk4_run_moving,\n"
        "      K.command_into, K.post_step_into, A.rate_to_absolute,\n"
        "      K.fused_rate_step_packed)\n"
        "print(sum(f.stats.cache_hits.total() for f in fs),"
        " sum(f.stats.cache_misses.total() for f in fs))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=900)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    hits, misses = map(int, r.stdout.split()[-2:])
    assert misses == 0 and hits >= 8, (hits, misses, r.stderr[-2000:])


def test_force_keeps_the_cache_and_recompile_drops_it(tmp_path, monkeypatch):
    """--force reruns the stages on numba's cache (the code version's stamp stays, so no
    cache is cleared); --recompile drops that stamp too, which makes the next warm-up
    clear morphgym's numba cache and compile anew."""
    from morphgym import warmup

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    base = warmup.stamp_path()
    stages = [warmup.stage_stamp(nm) for nm in ("lattice", "batched env")]
    for p in [base, *stages]:
        p.write_text("1\n")
    warmup._drop_stamps(stages_only=True)
    assert base.exists() and not any(p.exists() for p in stages)
    for p in stages:
        p.write_text("1\n")
    warmup._drop_stamps()
    assert not base.exists() and not any(p.exists() for p in stages)


def test_second_process_refuses_another_code():
    """The warm-up's second process compiles only for the code of the process that
    started it (its --code-key): a morphgym of another key exits 2 naming both keys,
    and the first process then compiles those stages itself."""
    r = subprocess.run(
        [sys.executable, "-m", "morphgym.warmup", "--code-key", "0" * 16, "--stages-only",
         "lattice"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr[-2000:]
    assert "is another code" in r.stderr and "0" * 16 in r.stderr


def test_bad_stage_name_and_process_count_are_named(monkeypatch):
    r = subprocess.run(
        [sys.executable, "-m", "morphgym.warmup", "--stages-only", "lattic"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 2 and "--stages-only 'lattic': allowed hard stops, lattice" in r.stderr
    import pytest

    from morphgym import warmup

    monkeypatch.setenv("MORPHGYM_WARMUP_PROCESSES", "3")
    with pytest.raises(ValueError, match=r"MORPHGYM_WARMUP_PROCESSES='3': allowed 1 .* or 2"):
        warmup._helper_split([("lattice", None), ("environment", None)])
