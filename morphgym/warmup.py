"""Compile morphgym's numba kernels ahead of use: ``python -m morphgym.warmup``.

The kernels are ``@njit(cache=True)``: the first process on a machine (or after
the code changed) compiles them (about 50 s for a single env on two CPUs, 90 s for
everything), and every later process loads them from numba's cache in a second or two.
:func:`ensure_compiled` (called when an environment is built) does that first compile
with a one-line notice and its progress, and holds a file lock while it does, so that
workers started together on a cold cache (``SubprocVecEnv``, ``AsyncVectorEnv``) compile
once: the others wait for the lock, then load the cache. A stamp file marks a
warm cache for this code version (it names the package sources' sizes and
modification times, which is also what numba's cache checks). A damaged cache file
(truncated, random bytes: numba itself would stop on it with a pickle error) is
found when a process first checks the stamp, and the kernels are recompiled with a
one-line notice naming it (:func:`damaged_cache_files`).

The warm-up compiles by calling the kernels, on the bundled aircraft and on arrays of
the env's shapes and dtypes (:func:`_env_parts`): it builds no env, so the env's module
and this one do not import each other's. It runs in named stages, and compiles only the
ones a caller needs (:data:`ENV_STAGES` for an env; the batched env and the exact
aero paths add theirs): each stage has a stamp of its own, so a user who never makes a
batched env never waits for its kernels. ``python -m morphgym.warmup`` runs them all.

Given two CPUs the stages of :data:`HELPER_STAGES` (the hard stops, the lattice, the
trim, the exact path) compile in a second process (``python -m morphgym.warmup
--stages-only ...``) while this one compiles the env's own: numba's cache is per
function, so a kernel the second process wrote is loaded, not compiled, where the env's
step calls it. The env's stages build on the bundled aero table and a level-flight
state, not a trim, so they never wait for the second process (a kernel it has not yet
written is compiled here too); if that process fails, this one compiles its stages
after a notice. ``MORPHGYM_WARMUP_PROCESSES=1`` keeps every stage in one process.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import os
import sys
import time
from pathlib import Path

_done_needs: set[tuple] = set()  # the stage lists this process made sure of
_running = False


def _package_dir() -> Path:
    return Path(__file__).resolve().parent


def _stamp_dir() -> Path:
    """Where the stamp and the lock live: beside numba's cache."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        return Path(env)
    d = _package_dir() / "__pycache__"
    try:
        d.mkdir(exist_ok=True)
        probe = d / ".morphgym-write-probe"
        probe.touch()
        probe.unlink()
        return d
    except OSError:
        return Path.home() / ".cache" / "morphgym"


def kernel_sources() -> list[Path]:
    """The package sources the compiled kernels depend on: every module that defines a
    numba kernel, and every package module those import (transitively), since numba
    freezes the globals a kernel reads and inlines the kernels it calls. A module
    outside this set (the env's Python, the agents' helpers, the docs) cannot change
    a compiled kernel, so editing it keeps the cache."""
    import re

    root = _package_dir()
    pat = re.compile(r"^\s*(?:from\s+morphgym((?:\.\w+)*)\s+import\s+(\([^)]*\)|[\w, ]+)"
                     r"|import\s+morphgym((?:\.\w+)+))", re.M)  # fmt: skip
    texts = {p: p.read_text(encoding="utf-8") for p in sorted(root.rglob("*.py"))}

    def module_file(dotted: str) -> list[Path]:
        base = root.joinpath(*[x for x in dotted.split(".") if x])
        q = base.with_suffix(".py")
        return [q] if q in texts else []

    def package_names(dotted: str, names: list[str]) -> list[Path]:
        """``from morphgym.x import a, b``: a submodule for each name that is one, else
        the package's ``__init__`` (the name is defined there)."""
        out = []
        for name in names:
            sub = module_file(f"{dotted}.{name}")
            init = root.joinpath(*[x for x in dotted.split(".") if x]) / "__init__.py"
            out += sub if sub else ([init] if init in texts else [])
        return out

    kernel = re.compile(r"^\s*@(?:numba\.)?njit\b", re.M)
    todo = [p for p, t in texts.items() if kernel.search(t)]
    seen: set[Path] = set()
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        for m in pat.finditer(texts[p]):
            if m.group(3) is not None:  # import morphgym.x.y
                found = module_file(m.group(3))
            else:
                mod = m.group(1)
                names = [x.split()[0] for x in m.group(2).strip("()").split(",") if x.split()]
                found = module_file(mod) + package_names(mod, names)
            todo += [q for q in found if q not in seen]
    return sorted(seen)


def code_key() -> str:
    """A hash of the versions and of the content of every source the kernels are
    compiled from (:func:`kernel_sources`)."""
    import numba
    import numpy

    h = hashlib.sha256()
    h.update(f"{sys.version}|{numba.__version__}|{numpy.__version__}".encode())
    root = _package_dir()
    for p in kernel_sources():
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def numba_cache_files(cache_dir: str | None = None) -> list[Path]:
    """numba's cache files (index .nbi, data .nbc) of morphgym's kernels: in the
    package's ``__pycache__`` folders, or under ``cache_dir`` (default
    ``$NUMBA_CACHE_DIR``) in the per-folder subdirectories numba names there."""
    from numba.core.caching import _CacheLocator

    root = _package_dir()
    cache_dir = os.environ.get("NUMBA_CACHE_DIR") if cache_dir is None else cache_dir
    out = []
    for src in sorted(root.rglob("*.py")):
        if cache_dir:
            d = Path(cache_dir) / _CacheLocator.get_suitable_cache_subpath(str(src))
        else:
            d = src.parent / "__pycache__"
        if d.is_dir():
            out += [p for p in d.glob(f"{src.stem}.*") if p.suffix in (".nbi", ".nbc")]
    return out


def clear_stale_cache(cache_dir: str | None = None) -> int:
    """Delete morphgym's numba cache files; returns how many.

    numba checks a cached kernel against its own source file only, not against the
    kernels it calls and inlines from other modules: after an edit of one module a
    kernel of another would load with the old code of its callee. The cache is
    therefore dropped as a whole whenever the package's code key changes (a new
    stamp is due), and rebuilt by the warm-up."""
    n = 0
    for p in numba_cache_files(cache_dir):
        with contextlib.suppress(OSError):
            p.unlink()
            n += 1
    return n


def damaged_cache_files(cache_dir: str | None = None) -> list[tuple[Path, str]]:
    """morphgym's numba cache files that are not whole pickles, with what is wrong
    ("empty", "truncated", "not a pickle"). Walks the pickle opcodes without loading
    them (~30 ms for the whole cache): what numba would unpickle is there in full."""
    import io
    import pickletools

    bad = []
    for p in numba_cache_files(cache_dir):
        try:
            data = p.read_bytes()
        except OSError as e:
            bad.append((p, f"unreadable ({e})"))
            continue
        if not data:
            bad.append((p, "empty"))
            continue
        s = io.BytesIO(data)
        why = None
        # an index (.nbi) holds two pickles (numba's version, then the overloads)
        for _ in range(2 if p.suffix == ".nbi" else 1):
            try:
                for _op in pickletools.genops(s):
                    pass
            except ValueError as e:
                cut = "exhausted" in str(e) or "remain" in str(e)
                why = "truncated" if cut else "not a pickle (damaged)"
                break
            except Exception:  # noqa: BLE001  (random bytes: any opcode error)
                why = "not a pickle (damaged)"
                break
        if why is not None:
            bad.append((p, why))
    return bad


def _drop_damaged(out) -> None:
    """Under the warm-up lock: a damaged cache file found, the stamp is dropped (the
    caller then recompiles, once for every process waiting on the lock)."""
    bad = damaged_cache_files()
    if not bad:
        return
    p, why = bad[0]
    more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
    out.write(f"morphgym: numba's cache file {p} is {why}{more}; recompiling the kernels\n")
    out.flush()
    for q, _ in bad:
        with contextlib.suppress(OSError):
            q.unlink()
    _drop_stamps()


def stamp_path() -> Path:
    """The code version's stamp: the cache holds kernels of this code (the stale cache
    was dropped when it was written). Each stage done has its own beside it."""
    return _stamp_dir() / f"morphgym-warm-{code_key()}"


def stage_stamp(name: str, base: Path | None = None) -> Path:
    """The stamp of one stage, beside the code version's ``base`` (default
    :func:`stamp_path`; pass it to hash the sources once)."""
    base = stamp_path() if base is None else base
    return base.with_name(f"{base.name}.{name.replace(' ', '_')}")


def _drop_stamps(stages_only: bool = False) -> None:
    """Remove the code version's stamps; ``stages_only`` keeps the version's own stamp,
    so the next warm-up reruns every stage on the numba cache instead of dropping it."""
    base = stamp_path()
    for p in [*([] if stages_only else [base]), *base.parent.glob(f"{base.name}.*")]:
        with contextlib.suppress(OSError):
            p.unlink()


@contextlib.contextmanager
def _file_lock(path: Path):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as fh:
        try:
            import fcntl
        except ImportError:  # no POSIX locks (Windows): compile without coordination
            yield
            return
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _env_parts(actuation: str = "independent"):
    """What the env's compiled step is called with, made without an env: the bundled
    aircraft and its Simulator on the env's default mesh (its table the bundled one), a
    level-flight state at 90 m/s and the arrays of one episode (the shapes and dtypes of
    the env's own, for one compile of each kernel). Returns a dict of them. No trim: the
    values do not matter to the compiler, and the env's stages then need neither the
    lattice's nor the trim's kernels (a second process compiles those meanwhile)."""
    import numpy as np

    import morphgym
    from morphgym.dynamics.control_step import pack_step_model
    from morphgym.envs import _kernels as K
    from morphgym.envs.actions import ACTION_NAMES, MORPH, THROTTLE_SCALE, command_matrix
    from morphgym.envs.episode import EpisodeRecord
    from morphgym.envs.tasks import REWARD_TERMS, HeadingProfile
    from morphgym.envs.vehicle import morph_levers
    from morphgym.sim import State

    mesh, key = "coarse", ("name", "gull_wing")
    ac = morphgym.load_aircraft("gull_wing")
    start = State.flight(ac, 90.0, alpha_deg=2.0, R_e=(0.0, 0.0, -1000.0), throttle=0.3)
    sim = morphgym.Simulator(ac, integrator="rk4", dt=0.02, mesh=mesh, fast_aero="table")
    stepper = sim.fast.stepper
    sim.fast.set_envelope(sim.envelope)
    n, na = ac.n_morph, len(ACTION_NAMES[actuation])
    y = start.vector().copy()
    q_lo, q_hi = ac.q_lower.copy(), ac.q_upper.copy()
    buf = np.empty(na + n + 1)
    par = np.zeros(K.N_PAR)
    par[K.P_VREF], par[K.P_HREF], par[K.P_TMAX] = 90.0, -y[2], ac.propulsion.thrust_max
    par[K.P_ALTBAND] = par[K.P_VBAND] = par[K.P_MAXROLL] = par[K.P_MAXPITCH] = 100.0
    par[K.P_MAXRATIO] = np.inf
    p = {
        "sim": sim, "stepper": stepper, "packed": pack_step_model(stepper), "n": n, "na": na,
        "y": y, "q_trim": start.q_cmd.copy(), "thr_trim": float(start.throttle),
        "B": command_matrix(actuation, [ac.morph_names.index(m) for m in MORPH], n),
        "q_lo": q_lo, "q_hi": q_hi, "q_mid": 0.5 * (q_lo + q_hi), "q_half": 0.5 * (q_hi - q_lo),
        "lever": morph_levers(ac, key, mesh),
        "prev": np.zeros(na), "a": buf[:na], "cmd": buf[na:], "par": par,
        "prf": HeadingProfile(0.0, 0.5, 0.1, 0.05, 1.0).params, "wind": np.zeros(3),
        "obs": np.zeros(K.N_FLIGHT + 2 * n + 1 + na, np.float32), "aux": np.zeros(len(K.AUX)),
        "terms": np.zeros(len(REWARD_TERMS)), "diag": np.zeros((10, 3)),
        "rec": EpisodeRecord(4, y.shape[0], n).arrays,
    }  # fmt: skip
    # the compiled step's records, as the env makes them at its reset
    p["arrays"] = K.StepArrays(y, p["prev"], par, p["obs"], p["aux"], p["terms"], p["diag"],
                               p["rec"])  # fmt: skip
    p["cmap"] = K.CommandMap(p["q_trim"], p["B"], q_lo, q_hi, p["thr_trim"], THROTTLE_SCALE)
    p["task"] = K.TaskArrays(p["prf"], 0.0, p["wind"], p["q_mid"], p["q_half"], p["lever"])
    return p


def _both_layouts():
    """:func:`_env_parts` of each action layout."""
    for actuation in ("independent", "antisymmetric"):
        yield _env_parts(actuation)


def _stages():
    """The work that compiles every kernel the environment and the simulator use, by
    calling them (the env's and the batched env's kernels on arrays of their shapes and
    dtypes: tests/env/test_warmup_cli.py checks that an env then compiles nothing)."""

    def stops():
        # the hard stops (plastic impact at fixed momentum: ~10 s of kernels; the stage
        # also compiles the mesh and mass kernels the trim shares), first in the second
        # process, so that they are cached before the env's stage reaches them
        from morphgym.dynamics.actuators import hard_stops

        p = _env_parts()
        act = p["sim"].fast.model.act
        hard_stops(p["y"].copy(), p["n"], act.lower, act.upper, p["sim"].fast.mass)

    def tunnel():
        import morphgym

        ac = morphgym.load_aircraft("gull_wing")
        morphgym.wind_tunnel(
            ac, morphgym.FlowCondition(airspeed=90.0, alpha_deg=2.0), mesh="coarse"
        )

    def trim():
        import morphgym

        ac = morphgym.load_aircraft("gull_wing")
        morphgym.trim(ac, 90.0, mesh="coarse")

    def env():
        # the env's reset (start state, observation) and its step fused in one call, on
        # both action layouts
        import numpy as np

        from morphgym.envs import _kernels as K
        from morphgym.envs.actions import THROTTLE_SCALE, rate_to_absolute

        for p in _both_layouts():
            n, y, par, task = p["n"], p["y"], p["par"], p["task"]
            K.observe_into(y, n, par, 0.0, 0.0, task, p["prev"], p["obs"], p["aux"])
            a_in = np.full(p["na"], 0.1)
            for k in (1, 2):  # the records as plain tuples, as the env passes them
                settings = K.StepSettings(0.02, p["stepper"].h, 1, k == 2)
                K.fused_step_packed(a_in, p["a"], p["cmd"], 0.02 * (k - 1), k,
                                    tuple(p["arrays"]), tuple(p["cmap"]), tuple(task),
                                    tuple(settings), p["packed"])  # fmt: skip
            # action_mode="rate": the rates integrated to absolute actions (the batched
            # env's rows; the single env's inside its compiled step), with the
            # pseudo-inverse as the env makes it
            one = np.zeros((1, p["na"]))
            step, P = np.full(p["na"], 0.05), np.linalg.pinv(p["B"])
            rate_to_absolute(one, one + 0.1, step, p["q_trim"][None, :], p["B"], P, p["q_lo"],
                             p["q_hi"], np.array([p["thr_trim"]]), THROTTLE_SCALE)  # fmt: skip
            K.fused_rate_step_packed(a_in, np.empty(p["na"]), np.empty(n), step, P, p["a"],
                                     p["cmd"], 0.04, 3, tuple(p["arrays"]), tuple(p["cmap"]),
                                     tuple(task), tuple(settings), p["packed"])  # fmt: skip

    def stepwise():
        # the env's step as separate calls (commands, physics, observation and reward),
        # which it takes when the wind changes within the episode (turbulence)
        import numpy as np

        from morphgym.envs import _kernels as K
        from morphgym.envs.actions import THROTTLE_SCALE

        for p in _both_layouts():
            n, y, stp, par, task = p["n"], p["y"], p["stepper"], p["par"], p["task"]
            a_in = np.full(p["na"], 0.1)
            for diag_on in (False, True):
                da_sq = K.command_into(a_in, p["q_trim"], p["B"], p["q_lo"], p["q_hi"],
                                       p["thr_trim"], THROTTLE_SCALE, p["prev"], p["a"],
                                       p["cmd"])  # fmt: skip
                stp.step_diag(y, p["cmd"][:n], p["cmd"][n], 1, p["diag"], diag_on)
                par[K.P_DASQ] = da_sq
                K.post_step_into(y, n, par, task, p["a"], p["obs"], p["aux"], p["terms"])

    def batched():
        # the batched env's numba-parallel step is a kernel of its own (~40 s to compile),
        # and its bookkeeping two more (the diagnostics flag is an argument, not a type:
        # one setting compiles both)
        import numpy as np

        from morphgym.dynamics.control_step import BatchTableStepper
        from morphgym.envs import _kernels as K
        from morphgym.envs.actions import THROTTLE_SCALE
        from morphgym.envs.episode import INFO_FROM_AUX, STEP_INFO_FLOATS

        p = _env_parts()
        N, n, na, ny, cap = 2, p["n"], p["na"], p["y"].shape[0], 4
        s = BatchTableStepper(p["sim"], N, p["sim"].fast.table, mesh="coarse")
        one = s.single

        def rows(*shape, dtype=float):
            return np.zeros((N, *shape), dtype)

        Y, CMD, T, T0, PRF, PAR = rows(ny), rows(n + 1), rows(), rows(), rows(8), rows(K.N_PAR)
        Y[:], PAR[:], PRF[:] = p["y"], p["par"], p["prf"]
        QT, THT, PREV, AC, D = rows(n), rows(), rows(na), rows(na), rows(10, 3)
        QT[:], THT[:] = p["q_trim"], p["thr_trim"]
        OBS = rows(p["obs"].shape[0], dtype=np.float32)
        AUX, TERMS = rows(len(K.AUX)), rows(p["terms"].shape[0])
        RY, RQC, RTHR, RW, RT = rows(cap, ny), rows(cap, n), rows(cap), rows(cap, 3), rows(cap)
        KK, OI, OF = rows(dtype=np.int64), rows(4, dtype=np.int64), rows(4)
        PEAK, INTOL, elapsed = rows(), rows(dtype=np.int64), rows(dtype=np.int64)
        # the records as the batched env makes them of its rows
        arrays = K.StepArrays(Y, PREV, PAR, OBS, AUX, TERMS, D, (RY, RQC, RTHR, RW, RT))
        cmap = K.CommandMap(QT, p["B"], p["q_lo"], p["q_hi"], THT, THROTTLE_SCALE)
        task = K.TaskArrays(PRF, T0, p["wind"], p["q_mid"], p["q_half"], p["lever"])
        brows = K.BatchRows(T, KK, PEAK, INTOL, elapsed, rows(), rows(), rows(dtype=np.int64),
                            AC, CMD, OI, OF)  # fmt: skip
        run = np.ones(N, dtype=bool)
        K.fused_steps_batch(run, np.full((N, na), 0.1), arrays, cmap, task,
                            K.StepSettings(0.02, one.h, 1, True), brows, one.fp.model, one.src,
                            s.B)  # fmt: skip
        flags = [np.zeros(N, dtype=bool) for _ in range(3)]
        K.batch_books(run, AUX, brows, 1500, 1500, rows(), *flags)
        aux_rows = np.array([STEP_INFO_FLOATS.index(k) for k in INFO_FROM_AUX])
        aux_cols = np.array([K.AUX.index(k) for k in INFO_FROM_AUX])
        S = np.empty((len(STEP_INFO_FLOATS) + TERMS.shape[1], N))
        K.vector_info_rows(run, arrays, task, brows, True, aux_rows, aux_cols, S,
                           np.empty_like(CMD), np.empty((N, 3)), np.empty((10, N, 3)))  # fmt: skip

    def exact():
        # RK-Merson, and the env's aero="exact" path (lattice bases at knots along the
        # moving shape) with its diagnostics
        import numpy as np

        import morphgym

        ac = morphgym.load_aircraft("gull_wing")
        tr = morphgym.trim(ac, 90.0, mesh="coarse")
        cmd = dict(tr.commands, gull_left=tr.commands["gull_left"] - 0.1)
        sim = morphgym.Simulator(ac, mesh="coarse", integrator="rkm")
        sim.step(tr.state, cmd, 0.02)
        sim = morphgym.Simulator(ac, integrator="rk4", mesh="coarse", dt=0.02, fast_aero="exact")
        st = tr.state
        n = ac.n_morph
        rng = np.random.default_rng(0)
        for _ in range(3):  # the env's commands: an array (morph..., throttle), moving
            c = np.append(tr.state.q_cmd + rng.uniform(-0.3, 0.3, n), tr.state.throttle)
            st = sim.step(st, c, 0.02)
            sim.fast.diagnostics(st.vector(), c[:n], float(c[n]))  # step_diagnostics=True

    return [("hard stops", stops), ("lattice", tunnel), ("trim", trim), ("environment", env),
            ("stepwise env", stepwise), ("batched env", batched),
            ("exact path", exact)]  # fmt: skip


# what an env needs compiled before its first step (the batched env adds "batched env",
# aero="exact" and integrator="rkm" add "exact path", and an env with turbulence
# "stepwise env"; all in the env's constructor)
ENV_STAGES = ("hard stops", "lattice", "trim", "environment")
# the stages a second process compiles while this one compiles the env's, when this
# process may use two CPUs: the lattice, the trim and RK-Merson are not in the env's step;
# the hard stops are, and the env's step loads them from the cache once written
HELPER_STAGES = ("hard stops", "lattice", "trim", "exact path")
# seconds each stage took to compile on an idle 2-core machine, measured with
# `python -m morphgym.warmup --recompile --times --json bench/results/warmup_stages.json`
# (2026-12-24; docs/performance.md); the notice gives the larger of the sums of the
# stages each process runs
STAGE_SECONDS = {"hard stops": 25, "lattice": 15, "trim": 10, "environment": 40,
                 "stepwise env": 5, "batched env": 40, "exact path": 23}  # fmt: skip


def env_stages(
    aero: str = "table", integrator: str = "rk4", batched: bool = False, stepwise: bool = False
) -> tuple:
    """The stages an env of these settings needs compiled before its first step
    (``stepwise``: its step as separate calls, taken with turbulence)."""
    extra = ("exact path",) if aero == "exact" or integrator == "rkm" else ()
    extra += ("stepwise env",) if stepwise else ()
    return ENV_STAGES + extra + (("batched env",) if batched else ())


_RUNNING_ENV = "_MORPHGYM_WARMUP_PID"


def ensure_compiled(quiet: bool = False, stages=None, stream=None, need=None) -> bool:
    """Make sure the kernels are compiled and cached; True if this call compiled any.

    Cheap once warm (a stamp lookup per stage). ``need``: the names of the stages to
    make sure of (default: all of them); ``stages``: [(name, callable)] to run instead
    of the default workload (tests use it).
    """
    global _running
    # os.environ, not only the module flag: run as ``python -m morphgym.warmup`` this
    # file is also loaded as "__main__", whose flags the env's import does not see, and
    # a second flock on the lock file from the same process would wait forever
    if _running or os.environ.get(_RUNNING_ENV) == str(os.getpid()):
        return False
    real = stages is None
    all_stages = _stages() if real else list(stages)
    names = [nm for nm, _ in all_stages] if need is None else list(need)
    unknown = [nm for nm in names if nm not in dict(all_stages)]
    if unknown:
        raise ValueError(f"need={need!r}: unknown stage {unknown[0]!r}; allowed: "
                         f"{', '.join(nm for nm, _ in all_stages)}")  # fmt: skip
    key = tuple(names)
    if key in _done_needs:
        return False

    stamp = stamp_path()  # hashes the kernel sources: once per call

    def todo():
        if not stamp.exists():
            return [st for st in all_stages if st[0] in names]
        wanted = [st for st in all_stages if st[0] in names]
        return [st for st in wanted if not stage_stamp(st[0], stamp).exists()]

    out = sys.stderr if stream is None else stream
    lock = stamp.parent / "morphgym-warm.lock"
    if not todo():
        if not damaged_cache_files():
            _done_needs.add(key)
            return False
        with _file_lock(lock):  # one process reports and drops them; the others wait
            _drop_damaged(out)
    t0 = time.perf_counter()
    with _file_lock(lock):
        run = todo()  # another process may have compiled some while this one waited
        if not run:
            _done_needs.add(key)
            return False
        if not stamp.exists():
            if real:  # a new code version: recompile all of it against this code
                clear_stale_cache()
            _drop_stamps()
            _write_stamp(stamp)
        beside = _helper_split(run) if real else []
        mine = [st for st in run if st[0] not in beside]
        if not quiet:
            est = max(sum(STAGE_SECONDS.get(nm, 0) for nm, _ in mine),
                      sum(STAGE_SECONDS.get(nm, 0) for nm in beside))  # fmt: skip
            about = f"about {est} s" if est else "a while"
            two = f", {', '.join(beside)} in a second process" if beside else ""
            out.write(
                f"morphgym: compiling numba kernels, first run only ({about} on an idle "
                f"2-core machine{two}; `python -m morphgym.warmup` does it ahead):"
            )
            out.flush()
        _running = True
        os.environ[_RUNNING_ENV] = str(os.getpid())
        helper = _start_helper(beside) if beside else None
        try:
            for i, (name, fn) in enumerate(mine):
                if not quiet:
                    out.write(f" [{i + 1}/{len(mine)}] {name}")
                    out.flush()
                fn()
                _write_stamp(stage_stamp(name, stamp))
            if helper is not None:
                if not quiet:
                    out.write(" [waiting for the second process]")
                    out.flush()
                ok = _finish_helper(helper, out)
                for name, fn in run:  # its stages, here if the helper failed
                    if name in beside:
                        if not ok:
                            fn()
                        _write_stamp(stage_stamp(name, stamp))
        finally:
            if helper is not None and helper.poll() is None:  # this process failed
                helper.kill()
                helper.wait()
                helper.log.close()
            _running = False
            os.environ.pop(_RUNNING_ENV, None)
        if not quiet:
            out.write(f" ... done in {time.perf_counter() - t0:.0f} s\n")
            out.flush()
    _done_needs.add(key)
    return True


def _cpus() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _helper_split(run) -> list[str]:
    """The names of the stages of ``run`` that a second process compiles beside this one:
    those of :data:`HELPER_STAGES`, when this process keeps others and may run on two
    CPUs or more (``MORPHGYM_WARMUP_PROCESSES=1`` keeps every stage here)."""
    procs = os.environ.get("MORPHGYM_WARMUP_PROCESSES", "")
    if procs not in ("", "1", "2"):
        raise ValueError(f"MORPHGYM_WARMUP_PROCESSES={procs!r}: allowed 1 (one compile "
                         "process) or 2 (the default, given two CPUs)")  # fmt: skip
    if procs == "1" or _cpus() < 2:
        return []
    beside = [nm for nm, _ in run if nm in HELPER_STAGES]
    return beside if 0 < len(beside) < len(run) else []


def _helper_command(names) -> list[str]:
    """The second process's command line: these stages' workloads, without stamps, on
    this code (it exits 2 if it imports a morphgym of another code key)."""
    return [sys.executable, "-m", "morphgym.warmup", "--code-key", code_key(),
            "--stages-only", *names]  # fmt: skip


def _start_helper(names):
    """``python -m morphgym.warmup --stages-only NAMES`` in a new process (on this
    process's numba cache), its output kept for a report if it fails."""
    import subprocess
    import tempfile

    log = tempfile.TemporaryFile(mode="w+")
    env = dict(os.environ)  # this process's package first on the path: the same copy
    path = [str(_package_dir().parent), *filter(None, [env.get("PYTHONPATH")])]
    env["PYTHONPATH"] = os.pathsep.join(path)
    proc = subprocess.Popen(_helper_command(names), stdout=log, stderr=subprocess.STDOUT,
                            env=env)  # fmt: skip
    proc.log = log
    return proc


def _finish_helper(proc, out) -> bool:
    """Wait for the helper; True if it compiled its stages, else a notice with the tail
    of its output, printed even by a quiet warm-up (this process then compiles them
    itself)."""
    rc = proc.wait()
    proc.log.seek(0)
    text = proc.log.read().strip().splitlines()
    proc.log.close()
    if rc == 0:
        return True
    tail = " | ".join(text[-3:])
    out.write(f"\nmorphgym: the second compile process failed (exit {rc}: {tail}); "
              "compiling its stages here")  # fmt: skip
    return False


def _write_stamp(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(f"{time.time()}\n")
    tmp.replace(path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--force", action="store_true",
                    help="run every stage's workload even if warm, on the kernels numba has "
                    "cached (seconds): a check that the warm-up works")  # fmt: skip
    ap.add_argument(
        "--recompile",
        action="store_true",
        help="drop morphgym's numba cache and compile every stage anew (minutes)",
    )
    ap.add_argument("--times", action="store_true",
                    help="time each stage and print its seconds (with --recompile: the "
                    "compile times)")  # fmt: skip
    ap.add_argument(
        "--json",
        metavar="FILE",
        help="with --times: write the stages' seconds, the date and the load "
        "average to FILE (bench/report.py reads bench/results/warmup_stages.json)",
    )
    ap.add_argument("--stages-only", nargs="+", metavar="STAGE", help=argparse.SUPPRESS)
    ap.add_argument("--code-key", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.stages_only:  # the second process of ensure_compiled: its stages, no stamps
        if args.code_key and args.code_key != code_key():
            print(f"morphgym at {_package_dir()} is another code ({code_key()}, not "
                  f"{args.code_key})", file=sys.stderr)  # fmt: skip
            return 2
        stages = dict(_stages())
        unknown = [nm for nm in args.stages_only if nm not in stages]
        if unknown:
            ap.error(f"--stages-only {unknown[0]!r}: allowed {', '.join(stages)}")
        os.environ[_RUNNING_ENV] = str(os.getpid())
        for name in args.stages_only:
            stages[name]()
        return 0
    if args.json and not args.times:
        ap.error("--json needs --times")
    if args.recompile or args.force:
        _drop_stamps(stages_only=not args.recompile)
    t0 = time.perf_counter()
    load0 = os.getloadavg() if hasattr(os, "getloadavg") else None
    stages = {}
    if args.times:
        for name, _ in _stages():
            t1 = time.perf_counter()
            ensure_compiled(quiet=True, need=(name,))
            stages[name] = round(time.perf_counter() - t1, 1)
            print(f"morphgym: stage {name!r}: {stages[name]:.1f} s")
    did = ensure_compiled()
    dt = time.perf_counter() - t0
    if args.json:
        import datetime
        import json

        rec = {
            "date": datetime.date.today().isoformat(),
            "recompile": bool(args.recompile),
            "stages_s": stages,
            "total_s": round(dt, 1),
            "load_average_start": list(load0) if load0 else None,
            "load_average_end": list(os.getloadavg()) if load0 else None,
            "command": "python -m morphgym.warmup " + " ".join(argv or sys.argv[1:]),
        }
        Path(args.json).write_text(json.dumps(rec, indent=1) + "\n")
    print(f"morphgym: kernels {'compiled' if did or args.times else 'already compiled'} "
          f"({dt:.1f} s)")  # fmt: skip
    return 0


if __name__ == "__main__":
    from morphgym.warmup import main as _main  # the module the env's import uses

    raise SystemExit(_main())
