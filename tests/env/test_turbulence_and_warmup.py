"""Dryden turbulence against its closed-form autocorrelations; the cold-start lock."""

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from morphgym.envs.turbulence import FT, KT, DrydenTurbulence, low_altitude_params, w20_of


def test_low_altitude_parameters_follow_mil_f_8785c():
    sig, L = low_altitude_params(500 * FT, 30 * KT)
    f = 0.177 + 0.000823 * 500
    assert L[2] == pytest.approx(500 * FT)
    assert L[0] == L[1] == pytest.approx(500 / f**1.2 * FT)
    assert sig[2] == pytest.approx(3 * KT)  # 0.1 W20
    assert sig[0] / sig[2] == pytest.approx(1 / f**0.4)
    # at 1000 ft the three scales and intensities meet (the standard's continuity)
    s1, L1 = low_altitude_params(1000 * FT, 30 * KT)
    assert L1[0] == pytest.approx(L1[2], rel=2e-3) and s1[0] == pytest.approx(s1[2], rel=2e-3)
    assert np.array_equal(low_altitude_params(5000.0, 1.0)[1], L1)  # clamped above 1000 ft
    assert w20_of("moderate") == pytest.approx(30 * KT) and w20_of("none") == 0.0
    with pytest.raises(ValueError, match="turbulence"):
        w20_of(-1.0)


def _acf(x, lags):
    x = x - x.mean()
    return np.array([np.mean(x[: len(x) - k] * x[k:]) for k in lags])


def test_sampled_gusts_have_the_dryden_variance_and_autocorrelation():
    V, dt = 90.0, 0.02
    sig = np.array([2.0, 1.5, 1.0])
    L = np.array([200.0, 150.0, 60.0])
    tb = DrydenTurbulence(sig, L, V, dt, np.random.default_rng(0))
    n = 400_000
    G = np.array([tb.sample() for _ in range(n)])
    lags = np.array([0, 5, 20, 60])
    tau = lags * dt
    for k in range(3):
        x = V * tau / L[k]
        ref = np.exp(-x) if k == 0 else (1 - x / 2) * np.exp(-x)
        acf = _acf(G[:, k], lags) / sig[k] ** 2
        # sampling error of an autocorrelation estimate over n / (L / V dt) correlation times
        tol = 4 * math.sqrt(2 * L[k] / (V * dt) / n) + 0.01
        assert acf == pytest.approx(ref, abs=tol), (k, acf, ref)
    # the components are independent
    assert abs(np.corrcoef(G[:, 0], G[:, 2])[0, 1]) < 0.03


def test_gusts_are_seeded():
    a = DrydenTurbulence([1, 1, 1], [100, 100, 50], 90, 0.02, np.random.default_rng(5))
    b = DrydenTurbulence([1, 1, 1], [100, 100, 50], 90, 0.02, np.random.default_rng(5))
    assert np.array_equal([a.sample() for _ in range(10)], [b.sample() for _ in range(10)])


def test_workers_started_together_on_a_cold_cache_compile_once(tmp_path):
    """Four processes call ensure_compiled at once with a stamp directory of their own:
    one runs the (stand-in) workload, the others wait for its lock and skip it."""
    code = textwrap.dedent(
        f"""
        import os, sys, time
        os.environ["NUMBA_CACHE_DIR"] = {str(tmp_path)!r}
        from morphgym import warmup
        log = {str(tmp_path / "ran.log")!r}
        def work():
            with open(log, "a") as fh:
                fh.write(str(os.getpid()) + "\\n")
            time.sleep(1.0)
        did = warmup.ensure_compiled(stages=[("stand-in", work)])
        print("compiled" if did else "waited")
        """
    )
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )  # fmt: skip
        for _ in range(4)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1] for o in outs]
    said = sorted(o[0].strip() for o in outs)
    assert said == ["compiled", "waited", "waited", "waited"]
    assert len((tmp_path / "ran.log").read_text().split()) == 1
    # the one that compiled printed a single notice line with its progress
    notices = [o[1] for o in outs if "compiling" in o[1]]
    assert len(notices) == 1 and "[1/1] stand-in" in notices[0]
    assert notices[0].count("\n") == 1
