"""The load-basis table (morphgym.aero.table) against the exact lattice basis.

The issue's criterion: along 20 random-action episodes of 10 s (new uniform
commands in all four morph variables every 20 ms through the actuators), at
every step, the tabulated aerodynamic force and moment at the visited state are
within 1% of the exact lattice's at that same state, relative to the episode's
peak. The exact loads are those of direct_basis at the state's own shape, which
tests/validation/test_fast_path.py checks against ordinary lattice solves.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from pathlib import Path

import numpy as np
import pytest

import morphgym
from morphgym.aero.basis import basis_loads, direct_basis
from morphgym.aero.table import AeroTable, cache_dir
from morphgym.aero.vlm import VortexLattice
from morphgym.analysis.aero_check import episode_errors, random_episodes


@pytest.fixture(scope="module")
def ac():
    return morphgym.load_aircraft("gull_wing")


@pytest.fixture(scope="module")
def table(ac):
    return AeroTable.for_aircraft(ac, "coarse", progress=False)


@pytest.fixture(scope="module")
def vlm(ac):
    return VortexLattice(ac, mesh="coarse", wake="body")


def test_random_action_episodes_within_1pct(ac, table, vlm):
    # 20 episodes of 2 s here (one exact basis per visited state); bench/aero_table.py
    # runs the full 20 x 10 s
    eps, exits = random_episodes(ac, 20, 2.0, seed=7, table=table)
    assert len(eps) == 20 and all(len(Y) == 101 for Y in eps)
    # the wings do move over most of their range
    q = np.concatenate([Y[:, 13:17] for Y in eps])
    span = (q.max(axis=0) - q.min(axis=0)) / (ac.q_upper - ac.q_lower)
    assert np.all(span > 0.2), span
    errs = np.array([episode_errors(lambda s: table.basis(s, 1.225), vlm, Y) for Y in eps])
    assert errs[:, 0].max() < 1e-2, errs[:, 0].max()  # force, measured 4e-4
    assert errs[:, 1].max() < 1e-2, errs[:, 1].max()  # moment, measured 2e-3


def test_random_shapes_of_the_box(ac, table, vlm):
    """Whole box, flight-like inputs: the cut expansion plus interpolation error.

    Not every shape is within 1%: where a wing's trailing legs sweep through the
    ruddervon's control points (gull near its lower limit, ruddervon near -15 deg on
    the current design) the lattice's own loads are jagged on a 0.25 deg scale and no
    smooth table follows them (see the module docstring of morphgym.aero.table);
    elsewhere the error is ~1e-3."""
    rng = np.random.default_rng(3)
    eF, eM = [], []
    peak_F = peak_M = 0.0
    for q in rng.uniform(ac.q_lower, ac.q_upper, (40, ac.n_morph)):
        ex, ap = direct_basis(vlm, q, 1.225), table.basis(q, 1.225)
        for _ in range(4):
            al = np.radians(rng.uniform(-4, 10))
            x = np.concatenate(
                (
                    90 * np.array([np.cos(al), 0.0, np.sin(al)]),
                    rng.uniform(-0.5, 0.5, 3),
                    rng.uniform(-4, 4, ac.n_morph),
                )
            )
            F0, M0 = basis_loads(ex[0], ex[1], x, *ex[2:])
            F1, M1 = basis_loads(ap[0], ap[1], x, *ap[2:])
            eF.append(np.linalg.norm(F1 - F0))
            eM.append(np.linalg.norm(M1 - M0))
            peak_F = max(peak_F, np.linalg.norm(F0))
            peak_M = max(peak_M, np.linalg.norm(M0))
    eF = np.array(eF) / peak_F
    eM = np.array(eM) / peak_M
    assert np.quantile(eF, 0.9) < 2e-3 and np.quantile(eM, 0.9) < 3e-3, (eF, eM)
    assert np.mean(eF < 1e-2) > 0.95 and np.mean(eM < 1e-2) > 0.95
    assert eF.max() < 0.1 and eM.max() < 0.1  # measured 1.9e-2 and 6.1e-2


def test_parasite_maps_and_symmetry(ac, table, vlm):
    """Panel midpoints and their morph-rate Jacobian are one-variable functions:
    tabulated to interpolation accuracy; QF, QM symmetric; exact at table nodes
    on the cuts through the anchor."""
    rng = np.random.default_rng(5)
    q = rng.uniform(ac.q_lower, ac.q_upper)
    ex, ap = direct_basis(vlm, q, 1.0), table.basis(q, 1.0)
    assert np.abs(ap[4] - ex[4]).max() < 1e-5  # Mp, m
    assert np.abs(ap[2] - ex[2]).max() < 1e-5  # Jp, m/rad
    assert np.array_equal(ap[3], ex[3])
    assert np.array_equal(ap[0], ap[0].transpose(0, 2, 1))
    qa = table.anchor.copy()
    qa[0] = table.nodes[0][3]
    qa[2] = table.nodes[2][5]
    ex, ap = direct_basis(vlm, qa, 1.0), table.basis(qa, 1.0)
    # to the float32 rounding of the stored pair tables (6e-8 relative, summed over
    # the six pair tables of the cut expansion)
    assert np.abs(ap[0] - ex[0]).max() < 1e-6 * np.abs(ex[0]).max()
    assert np.abs(ap[1] - ex[1]).max() < 1e-6 * np.abs(ex[1]).max()
    # linear in rho
    a2 = table.basis(q, 2.0)
    assert np.allclose(a2[0], 2.0 * table.basis(q, 1.0)[0], rtol=1e-14, atol=0)


def _worker(args):
    d, q = args
    os.environ["MORPHGYM_CACHE_DIR"] = d
    t = AeroTable.for_aircraft(
        morphgym.load_aircraft("gull_wing"), "coarse", tol=0.05, n0=3, workers=1, progress=False
    )
    return t.meta["pid"], t.meta["key"], t.basis(q, 1.0)[0]


def test_cache_built_once_by_concurrent_processes_and_rebuilt_when_stale(tmp_path, ac):
    q = ac.morph_vector(None) + 0.01
    ctx = mp.get_context("fork")
    with ctx.Pool(2) as pool:
        res = pool.map(_worker, [(str(tmp_path), q)] * 2)
    assert res[0][0] == res[1][0]  # one builder, the other loaded its file
    assert res[0][1] == res[1][1]
    assert np.array_equal(res[0][2], res[1][2])
    files = list((tmp_path / "aero_tables").glob("*.npz"))
    assert len(files) == 1
    # another geometry (a moved fin) is another key: a new table replaces the old file
    vlm1 = VortexLattice(ac, mesh="coarse", wake="body")
    vlm2 = VortexLattice(ac, mesh="coarse", wake="body")
    vlm2.panels.C[-1, 2] += 1e-3
    assert AeroTable.key(vlm1) != AeroTable.key(vlm2)
    assert AeroTable.key(vlm1, tol=1e-3) != AeroTable.key(vlm1)
    # a corrupt file is rebuilt
    files[0].write_bytes(b"not a table")
    pid, key, Q = _worker((str(tmp_path), q))
    assert key == res[0][1] and np.array_equal(Q, res[0][2])


def _daemon_build(args):
    d, q = args
    os.environ["MORPHGYM_CACHE_DIR"] = d
    # workers=2, as a table built on first use asks for on a 2-core machine
    t = AeroTable.for_aircraft(
        morphgym.load_aircraft("gull_wing"), "coarse", tol=0.05, n0=3, workers=2, progress=False
    )
    return t.meta["workers"], t.basis(q, 1.0)[0]


def test_table_builds_inside_a_daemonic_worker(tmp_path, ac, monkeypatch):
    """SubprocVecEnv's and AsyncVectorEnv's workers are daemons, which may not start
    processes: a first env in one of them, on an empty cache, builds the table
    in-process (it stopped with "daemonic processes are not allowed to have children"),
    and the table is the one a pool of workers builds."""
    q = ac.morph_vector(None) + 0.01
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:  # a Pool's workers are daemons
        workers, Q = pool.map(_daemon_build, [(str(tmp_path / "a"), q)])[0]
    assert workers == 1
    monkeypatch.setenv("MORPHGYM_CACHE_DIR", str(tmp_path / "b"))
    t = AeroTable.for_aircraft(ac, "coarse", tol=0.05, n0=3, workers=2, progress=False)
    assert t.meta["workers"] == 2
    assert np.array_equal(Q, t.basis(q, 1.0)[0])


def test_bundled_table_is_this_codes_and_equals_a_fresh_build(tmp_path, ac, monkeypatch):
    """The default aircraft's table ships with the package: its key is this code's (else
    ``python -m morphgym.aero.table --bundle`` writes it anew), a first start on an empty
    cache loads it instead of building, and it is bit for bit the table a build makes."""
    from morphgym.aero import table as T

    vlm = VortexLattice(ac, mesh="coarse", wake="body")
    name = f"gull_wing-coarse-{AeroTable.key(vlm)}.npz"
    files = sorted(p.name for p in T.BUNDLED_DIR.glob("gull_wing-coarse-*.npz"))
    fix = "python -m morphgym.aero.table --bundle"
    assert files == [name], f"stale bundled table {files}: run {fix}"
    monkeypatch.setenv("MORPHGYM_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(T, "_LOADED", {})
    t = AeroTable.for_aircraft(ac, "coarse", progress=False)
    assert t.meta.get("bundled") and t.meta["path"] == str(T.BUNDLED_DIR / name)
    assert not list(tmp_path.glob("aero_tables/*.npz"))  # nothing built
    fresh = AeroTable.for_aircraft(ac, "coarse", workers=1, progress=False, cache=False)
    for a, b in zip(t._stored, fresh._stored, strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert np.array_equal(t.cA1, fresh.cA1) and np.array_equal(t.anchor, fresh.anchor)
    # a bundled file of another key is never used: the cache builds its own
    monkeypatch.setattr(T, "_LOADED", {})
    other = AeroTable.for_aircraft(ac, "coarse", tol=0.05, n0=3, workers=1, progress=False)
    assert not other.meta.get("bundled")
    assert Path(other.meta["path"]).parent == tmp_path / "aero_tables"


def test_cache_dir_env(monkeypatch, tmp_path):
    monkeypatch.setenv("MORPHGYM_CACHE_DIR", str(tmp_path / "x"))
    assert cache_dir() == tmp_path / "x"
    monkeypatch.delenv("MORPHGYM_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    if os.name == "posix" and not os.uname().sysname == "Darwin":
        assert cache_dir() == tmp_path / "morphgym"


def test_bad_arguments(ac, vlm):
    with pytest.raises(ValueError, match="tol"):
        AeroTable.build(vlm, "coarse", tol=0.5)
    with pytest.raises(ValueError, match="n0"):
        AeroTable.build(vlm, "coarse", n0=1)
    from morphgym.sim import Simulator

    with pytest.raises(ValueError, match="fast_aero"):
        Simulator(ac, integrator="rk4", fast_aero="lookup")
    fs = VortexLattice(ac, mesh="coarse", wake="freestream")
    with pytest.raises(ValueError, match="wake"):
        AeroTable.build(fs, "coarse")


def test_bad_shape(table):
    with pytest.raises(ValueError, match="q="):
        table.basis(np.zeros(3), 1.0)


def test_table_fast_path_follows_the_exact_basis_path(ac, table):
    """sim.step with aero from the table (TableFastPath) against the compiled path with
    exact bases at knots: random commands every 20 ms for 2 s from trim."""
    from morphgym.analysis.trim import trim
    from morphgym.dynamics.control_step import TableFastPath
    from morphgym.sim import Simulator

    sims = [Simulator(ac, integrator="rk4", dt=0.01, mesh="coarse", fast_aero=fa)
            for fa in ("exact", "table")]  # fmt: skip
    assert not isinstance(sims[0].fast, TableFastPath)
    assert isinstance(sims[1].fast, TableFastPath)  # the default
    tr = trim(ac, 90.0, sim=sims[0])
    rng = np.random.default_rng(11)
    cmds = [dict(zip(ac.morph_names, tr.state.q + rng.uniform(-0.3, 0.3, 4), strict=True))
            for _ in range(100)]  # fmt: skip
    out = []
    for sim in sims:
        s = tr.state
        E = []
        for c in cmds:
            s = sim.step(s, c, dt=0.02)
            E.append(np.concatenate((s.euler, s.V_b, s.q)))
        out.append(np.array(E))
    d = np.abs(out[1] - out[0])
    assert np.array_equal(out[1][:, 6:], out[0][:, 6:])  # same actuator path
    assert np.degrees(d[:, :3].max()) < 0.1, np.degrees(d[:, :3].max())  # measured 0.02
    assert d[:, 3:6].max() < 0.05, d[:, 3:6].max()  # m/s, measured 0.014
    assert sims[1].fast.n_basis_builds == 0 < sims[0].fast.n_basis_builds
    with pytest.raises(ValueError, match="mesh"):
        TableFastPath(Simulator(ac, integrator="rk4", dt=0.01, mesh="paper"), table)


def test_batched_steps_equal_single_steps_bit_for_bit(ac, table):
    from morphgym.analysis.trim import trim
    from morphgym.dynamics.control_step import BatchTableStepper, TableStepper
    from morphgym.sim import Simulator

    sim = Simulator(ac, integrator="rk4", dt=0.01, mesh="coarse")
    y0 = trim(ac, 90.0, sim=sim).state.vector()
    N = 3
    rng = np.random.default_rng(2)
    C = rng.uniform(ac.q_lower, ac.q_upper, (40, N, ac.n_morph))
    thr = np.array([0.3, 0.5, 0.7])
    bst = BatchTableStepper(sim, N, table)
    Y = np.repeat(y0[None], N, axis=0)
    exits = 0
    for c in C:
        codes, done = bst.step(Y, c, thr, 2)
        exits += int(np.count_nonzero(codes))
        Y[codes != 0] = y0
    for k in range(N):
        st = TableStepper(Simulator(ac, integrator="rk4", dt=0.01, mesh="coarse"), table)
        y = y0.copy()
        for c in C:
            if st.step(y, c[k], thr[k], 2)[0] != 0:
                y[:] = y0
        assert np.array_equal(y, Y[k])
    assert not np.array_equal(Y[0], Y[1])
    with pytest.raises(ValueError, match="n_envs"):
        BatchTableStepper(sim, 0, table)


def _fly_closed_loop(ac, fast_aero, T=30.0, heading_deg=30.0):
    """Trim hold for 5 s, then a 30 deg heading change: bank demand from the heading
    error, antisymmetric gull from the bank error and roll rate, every 20 ms."""
    from morphgym.analysis.trim import trim
    from morphgym.sim import Simulator

    sim = Simulator(ac, integrator="rk4", dt=0.01, mesh="coarse", fast_aero=fast_aero)
    tr = trim(ac, 90.0, sim=sim)
    q0 = tr.state.q.copy()
    s = tr.state
    out = []
    for _ in range(int(round(T / 0.02))):
        phi, _, psi = s.euler
        psi_ref = np.radians(heading_deg) if s.t >= 5.0 else 0.0
        phi_ref = np.clip(1.5 * (psi_ref - psi), -np.radians(25), np.radians(25))
        d = 0.6 * (phi - phi_ref) + 0.25 * s.omega_b[0]
        c = q0.copy()
        c[0] += d
        c[1] -= d
        s = sim.step(s, dict(zip(ac.morph_names, c, strict=True)), dt=0.02)
        out.append(np.concatenate((s.euler, [np.linalg.norm(s.V_b)])))
    return np.array(out)


def test_closed_loop_30s_table_vs_exact_path(ac, table):
    """The issue's closed-loop criterion: within 1 deg of attitude and 1 m/s of
    airspeed of the exact-basis path over 30 s (measured 0.003 deg, 0.0012 m/s)."""
    A = _fly_closed_loop(ac, "table")
    B = _fly_closed_loop(ac, "exact")
    assert abs(np.degrees(A[-1, 2]) - 30.0) < 3.0  # the turn is really flown
    assert np.degrees(np.abs(A[:, 0]).max()) > 10.0
    assert np.degrees(np.abs(A[:, :3] - B[:, :3]).max()) < 1.0
    assert np.abs(A[:, 3] - B[:, 3]).max() < 1.0
