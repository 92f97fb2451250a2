"""Integrators: RK-Merson (paper Fig. 2 / Fig. 14) and fixed-step RK4."""

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from morphgym.dynamics import (
    IntegrationError,
    IntegrationResult,
    RKMerson,
    integrate_fixed,
    rk4_step,
    rk_merson_step,
)

# ---------------------------------------------------------------------------
# test problems with known solutions


def forced_decay(t, y):
    """y' = -y + sin t; y(0) = 1 -> y = (sin t - cos t)/2 + 1.5 e^-t."""
    return -y + np.sin(t)


def forced_decay_exact(t):
    return 0.5 * (np.sin(t) - np.cos(t)) + 1.5 * np.exp(-t)


OSC = np.array([[0.0, 1.0], [-1.0, 0.0]])


def oscillator(t, y):
    """Harmonic oscillator x'' = -x as y = (x, x')."""
    return OSC @ y


def oscillator_exact(t, y0):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, s], [-s, c]]) @ y0


def gaussian(t, y):
    """y' = -2 t y; y(0) = 1 -> y = exp(-t^2)."""
    return -2.0 * t * y


def van_der_pol(t, y, mu=1.0):
    return np.array([y[1], mu * (1.0 - y[0] ** 2) * y[1] - y[0]])


def _march(step, f, y0, t_end, n):
    h = t_end / n
    y = np.array(y0, dtype=float)
    for i in range(n):
        y = step(f, i * h, y, h)
    return y


def _merson(f, t, y, h):
    return rk_merson_step(f, t, y, h)[0]


def _fitted_order(hs, errs):
    return np.polyfit(np.log(hs), np.log(errs), 1)[0]


# ---------------------------------------------------------------------------
# single steps: coefficients and convergence order


@pytest.mark.parametrize("step", [_merson, rk4_step], ids=["merson", "rk4"])
@pytest.mark.parametrize("problem", ["forced_decay", "oscillator"])
def test_fourth_order_convergence(step, problem):
    if problem == "forced_decay":
        f, y0, t_end = forced_decay, [1.0], 2.0
        exact = forced_decay_exact(t_end)
        ns = [40, 80, 160, 320]  # RK4 is pre-asymptotic on this one below ~40
    else:
        f, y0, t_end = oscillator, [1.0, 0.3], 2.0 * np.pi
        exact = oscillator_exact(t_end, np.array(y0))
        ns = [20, 40, 80, 160]
    errs = np.array([np.abs(_march(step, f, y0, t_end, n) - exact).max() for n in ns])
    ratios = errs[:-1] / errs[1:]
    order = _fitted_order(t_end / np.array(ns), errs)
    assert 3.7 < order < 4.3, (order, errs)
    assert np.all((ratios > 12.0) & (ratios < 20.0)), ratios  # ~16 per halving


def test_merson_step_matches_the_tableau():
    """Scalar y' = y: one step equals the Merson stability polynomial."""
    h = 0.3
    y_new, err, f0 = rk_merson_step(lambda t, y: y, 0.0, [1.0], h)
    # R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 + z^5/144 for Merson's y_new,
    # and the embedded solution has z^5/120, so E = z^5 (1/144 - 1/120).
    z = h
    r = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24 + z**5 / 144
    assert y_new[0] == pytest.approx(r, rel=1e-14)
    assert err[0] == pytest.approx(z**5 * (1 / 144 - 1 / 120), rel=1e-10)
    assert f0[0] == 1.0


def test_merson_k1_reuse_saves_an_evaluation():
    calls = []

    def f(t, y):
        calls.append(t)
        return forced_decay(t, y)

    y = np.array([1.0])
    a = rk_merson_step(f, 0.2, y, 0.1)
    assert len(calls) == 5
    calls.clear()
    b = rk_merson_step(f, 0.2, y, 0.1, k1=a[2])
    assert len(calls) == 4
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_merson_error_estimate_tracks_true_local_error_on_linear_ode():
    y0 = np.array([1.0, 0.3])
    for h in [0.4, 0.2, 0.1, 0.05, 0.025]:
        y_new, err, _ = rk_merson_step(oscillator, 0.0, y0, h)
        true = y_new - oscillator_exact(h, y0)
        ratio = np.linalg.norm(err) / np.linalg.norm(true)
        assert 0.2 < ratio < 20.0, (h, ratio)
    # and it is O(h^5) there, like the true local error
    e1 = np.linalg.norm(rk_merson_step(oscillator, 0.0, y0, 0.1)[1])
    e2 = np.linalg.norm(rk_merson_step(oscillator, 0.0, y0, 0.05)[1])
    assert 4.7 < math.log2(e1 / e2) < 5.3


# ---------------------------------------------------------------------------
# adaptive integration


@pytest.mark.parametrize("rtol", [1e-4, 1e-6, 1e-8])
def test_gaussian_global_error_within_tolerance(rtol):
    atol = 1e-12
    res = RKMerson(rtol=rtol, atol=atol).integrate(gaussian, 0.0, [1.0], 3.0, dt_out=0.1)
    assert res.ok and res.status == "ok"
    exact = np.exp(-(res.t_out**2))
    scaled = np.abs(res.y_out[:, 0] - exact) / (atol + rtol * exact)
    assert scaled.max() < 5.0, scaled.max()  # measured 1.07, 1.39, 1.37
    assert np.all(res.steps_err[res.steps_accepted] <= 1.0)
    assert np.all(res.steps_err[~res.steps_accepted] > 1.0)


def test_van_der_pol_against_dop853_reference():
    t_out = np.linspace(0.0, 20.0, 201)
    ref = solve_ivp(
        van_der_pol, (0.0, 20.0), [2.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-14, t_eval=t_out
    ).y.T
    errors = []
    for rtol in [1e-4, 1e-6, 1e-8]:
        res = RKMerson(rtol=rtol, atol=1e-3 * rtol).integrate(
            van_der_pol, 0.0, [2.0, 0.0], 20.0, dt_out=0.1
        )
        assert res.ok
        np.testing.assert_allclose(res.t_out, t_out, rtol=0, atol=1e-12)
        err = np.abs(res.y_out - ref).max()
        errors.append(err)
        # global error over ~3 limit cycles, |y| <= 2.7: measured 1.0, 5.5, 6.8 x rtol
        assert err < 20.0 * rtol, (rtol, err)
    assert errors[0] > errors[1] > errors[2]


def test_outputs_land_exactly_on_the_grid_and_t_end():
    res = RKMerson(rtol=1e-6).integrate(van_der_pol, 0.5, [2.0, 0.0], 3.05, dt_out=0.1)
    expected = 0.5 + 0.1 * np.arange(26)
    assert np.array_equal(res.t_out[:-1], expected)
    assert res.t_out[-1] == 3.05 == res.t_final
    assert np.array_equal(res.y_out[-1], res.y_final)
    # the landing steps did not leave slivers: no step is absurdly short
    assert res.steps_h.min() > 1e-4
    # without dt_out every accepted step is an output
    res2 = RKMerson(rtol=1e-6).integrate(van_der_pol, 0.5, [2.0, 0.0], 3.05)
    assert res2.t_out.size == res2.n_accepted + 1
    assert res2.t_out[-1] == 3.05
    assert np.all(np.diff(res2.t_out) > 0)


def test_step_rejection_and_small_steps_at_a_sudden_forcing_change():
    """Like the paper's Fig. 14: small dt where the forcing changes fast."""
    t_step, width = 5.0, 0.01

    def f(t, y):
        return -y + 10.0 * np.tanh((t - t_step) / width)

    res = RKMerson(rtol=1e-6, atol=1e-9).integrate(f, 0.0, [0.0], 10.0)
    assert res.ok
    assert res.n_rejected > 0
    n_steps = res.n_accepted + res.n_rejected
    assert res.steps_t.size == res.steps_h.size == res.steps_err.size == n_steps
    assert res.steps_accepted.sum() == res.n_accepted
    near = np.abs(res.steps_t - t_step) < 0.2
    rejected_t = res.steps_t[~res.steps_accepted]
    assert np.all(np.abs(rejected_t - t_step) < 1.0), rejected_t
    far = (np.abs(res.steps_t - t_step) > 1.0) & (res.steps_t > 1.0)  # skip the start-up
    # measured: 0.0037 s near the step vs a median 0.28 s elsewhere (~75x)
    assert res.steps_h[near].min() < 0.05 * np.median(res.steps_h[far])


def test_f_eval_count():
    """1 (f0) + 1 (start-step estimate) + 4 per attempt + 1 per further step."""
    res = RKMerson(rtol=1e-6).integrate(van_der_pol, 0.0, [2.0, 0.0], 5.0)
    attempts = res.n_accepted + res.n_rejected
    assert res.n_f_evals == 2 + 4 * attempts + (res.n_accepted - 1)
    res = RKMerson(rtol=1e-6, h_init=0.01).integrate(van_der_pol, 0.0, [2.0, 0.0], 5.0)
    attempts = res.n_accepted + res.n_rejected
    assert res.n_f_evals == 1 + 4 * attempts + (res.n_accepted - 1)
    assert res.steps_h[0] == 0.01


def test_h_max_is_respected():
    res = RKMerson(rtol=1e-3, h_max=0.05).integrate(gaussian, 0.0, [1.0], 3.0)
    assert res.steps_h.max() <= 0.05


def test_stop_hook_ends_cleanly_with_reason():
    seen = []

    def stop(t, y):
        seen.append(t)
        return "envelope exit: x > 2.5" if y[0] > 2.5 else None

    res = RKMerson(rtol=1e-8).integrate(
        lambda t, y: np.array([1.0, -y[1]]), 0.0, [0.0, 1.0], 10.0, dt_out=0.5, stop=stop
    )
    assert res.status == "stopped: envelope exit: x > 2.5"
    assert res.stop_reason == "envelope exit: x > 2.5" and not res.ok
    assert 2.5 < res.t_final < 10.0
    assert res.y_final[0] == pytest.approx(res.t_final, rel=1e-12)
    assert res.t_out[-1] == res.t_final and np.array_equal(res.y_out[-1], res.y_final)
    assert np.all(res.t_out[:-1] <= 2.5)
    assert len(seen) == res.n_accepted  # checked after every accepted step


def test_post_step_renormalises_the_state():
    """A unit vector rotating about z, renormalised after every step."""
    w = np.array([0.0, 0.3, 1.0])
    calls = []

    def f(t, y):
        return np.cross(w, y)

    def post_step(t, y):
        calls.append(t)
        return y / np.linalg.norm(y)

    res = RKMerson(rtol=1e-4).integrate(f, 0.0, [1.0, 0.0, 0.0], 10.0, post_step=post_step)
    assert res.ok and len(calls) == res.n_accepted
    np.testing.assert_allclose(np.linalg.norm(res.y_out, axis=1), 1.0, rtol=0, atol=1e-15)

    # None keeps the (possibly in-place corrected) state
    def in_place(t, y):
        y /= np.linalg.norm(y)

    res2 = RKMerson(rtol=1e-4).integrate(f, 0.0, [1.0, 0.0, 0.0], 10.0, post_step=in_place)
    np.testing.assert_array_equal(res2.y_out, res.y_out)

    res3 = integrate_fixed(f, 0.0, [1.0, 0.0, 0.0], 10.0, 0.1, post_step=post_step)
    np.testing.assert_allclose(np.linalg.norm(res3.y_out, axis=1), 1.0, rtol=0, atol=1e-15)


def test_callback_runs_at_every_output_point():
    got = []
    res = RKMerson().integrate(
        gaussian, 0.0, [1.0], 1.0, dt_out=0.25, callback=lambda t, y: got.append((t, y[0]))
    )
    assert [t for t, _ in got] == list(res.t_out)
    assert [v for _, v in got] == list(res.y_out[:, 0])


def test_rhs_contract_fresh_inputs_and_reused_outputs():
    """f may keep its y argument and may return one buffer it reuses."""
    kept = []
    buf = np.empty(2)

    def f_keep(t, y):
        kept.append((y, y.copy()))
        buf[0] = y[1]
        buf[1] = (1.0 - y[0] ** 2) * y[1] - y[0]
        return buf

    res = RKMerson(rtol=1e-6).integrate(f_keep, 0.0, [2.0, 0.0], 5.0, dt_out=0.5)
    ref = RKMerson(rtol=1e-6).integrate(van_der_pol, 0.0, [2.0, 0.0], 5.0, dt_out=0.5)
    np.testing.assert_array_equal(res.y_out, ref.y_out)
    assert all(np.array_equal(a, b) for a, b in kept)  # never overwritten later
    kept.clear()
    res = integrate_fixed(f_keep, 0.0, [2.0, 0.0], 5.0, 0.01, dt_out=0.5)
    ref = integrate_fixed(van_der_pol, 0.0, [2.0, 0.0], 5.0, 0.01, dt_out=0.5)
    np.testing.assert_array_equal(res.y_out, ref.y_out)
    assert all(np.array_equal(a, b) for a, b in kept)


# ---------------------------------------------------------------------------
# failure modes


def _nan_after_one(t, y):
    return np.array([np.nan]) if t > 1.0 else -y


@pytest.mark.parametrize("dt_out", [None, 0.1])
def test_non_finite_rhs_ends_with_diverged_and_finite_outputs(dt_out):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # our own arithmetic must not warn
        res = RKMerson().integrate(_nan_after_one, 0.0, [1.0], 3.0, dt_out=dt_out)
    assert res.status == "diverged"
    assert res.t_final <= 1.0 and res.t_final > 0.99
    assert np.isfinite(res.y_out).all() and np.isfinite(res.y_final).all()
    assert res.t_out[-1] == res.t_final
    assert np.isinf(res.steps_err[~res.steps_accepted]).any()
    assert res.y_final[0] == pytest.approx(math.exp(-res.t_final), rel=1e-5)


def test_non_finite_rhs_at_t0_and_fixed_step():
    res = RKMerson().integrate(lambda t, y: np.array([np.inf]), 0.0, [1.0], 1.0)
    assert res.status == "diverged" and res.t_final == 0.0 and res.n_accepted == 0
    assert np.array_equal(res.y_out, [[1.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = integrate_fixed(_nan_after_one, 0.0, [1.0], 3.0, 0.01, dt_out=0.1)
    assert res.status == "diverged" and res.n_rejected == 1
    assert res.t_final == pytest.approx(1.0) and np.isfinite(res.y_out).all()
    with pytest.raises(IntegrationError) as info:
        RKMerson(raise_on_failure=True).integrate(_nan_after_one, 0.0, [1.0], 3.0)
    assert isinstance(info.value.result, IntegrationResult)
    assert info.value.result.status == "diverged"


def test_step_size_underflow_is_a_status_not_an_exception():
    def jump(t, y):
        return np.array([1e3 if t > 1.0 else 0.0])

    integ = RKMerson(rtol=1e-10, atol=1e-12, h_min=1e-3)
    res = integ.integrate(jump, 0.0, [0.0], 2.0)
    assert res.status == "step size underflow"
    assert res.t_final < 1.0 and res.steps_h[-1] == pytest.approx(1e-3)
    assert res.t_out[-1] == res.t_final
    with pytest.raises(IntegrationError, match="step size underflow"):
        RKMerson(rtol=1e-10, atol=1e-12, h_min=1e-3, raise_on_failure=True).integrate(
            jump, 0.0, [0.0], 2.0
        )
    # y' = y^2 blows up at t = 1: the steps shrink to h_min there
    res = RKMerson(h_min=1e-8).integrate(lambda t, y: y**2, 0.0, [1.0], 2.0)
    assert res.status == "step size underflow" and res.t_final == pytest.approx(1.0, abs=1e-5)


def test_max_steps():
    res = RKMerson(max_steps=10).integrate(van_der_pol, 0.0, [2.0, 0.0], 20.0)
    assert res.status == "max steps exceeded"
    assert res.n_accepted + res.n_rejected == 10


def test_determinism_bit_for_bit():
    def run():
        return RKMerson(rtol=1e-7, atol=1e-10).integrate(
            van_der_pol, 0.0, [2.0, 0.0], 10.0, dt_out=0.05
        )

    a, b = run(), run()
    for name in ["t_out", "y_out", "steps_t", "steps_h", "steps_err", "steps_accepted"]:
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    assert (a.n_accepted, a.n_rejected, a.n_f_evals) == (b.n_accepted, b.n_rejected, b.n_f_evals)
    c = integrate_fixed(van_der_pol, 0.0, [2.0, 0.0], 10.0, 0.01, dt_out=0.05)
    d = integrate_fixed(van_der_pol, 0.0, [2.0, 0.0], 10.0, 0.01, dt_out=0.05)
    assert c.y_out.tobytes() == d.y_out.tobytes()


# ---------------------------------------------------------------------------
# fixed-step RK4


def test_integrate_fixed_outputs_and_counts():
    # h does not divide dt_out: each 0.25 interval is split into 3 steps of 1/12
    res = integrate_fixed(forced_decay, 0.0, [1.0], 2.0, 0.1, dt_out=0.25)
    assert res.ok
    np.testing.assert_array_equal(res.t_out, 0.25 * np.arange(9))
    assert res.n_accepted == 8 * 3 and res.n_rejected == 0
    assert res.n_f_evals == 4 * res.n_accepted
    np.testing.assert_allclose(res.steps_h, 0.25 / 3, rtol=1e-14)
    assert np.isnan(res.steps_err).all() and res.steps_accepted.all()
    np.testing.assert_allclose(res.y_out[:, 0], forced_decay_exact(res.t_out), atol=1e-5)
    # agrees with marching rk4_step by hand
    y = np.array([1.0])
    for i in range(24):
        y = rk4_step(forced_decay, (i // 3) * 0.25 + (i % 3) * (0.25 / 3), y, 0.25 / 3)
    np.testing.assert_allclose(res.y_final, y, rtol=1e-14)
    # no dt_out: every step is an output, steps split [t0, t_end] evenly
    res = integrate_fixed(forced_decay, 0.0, [1.0], 1.0, 0.3)
    assert res.t_out.size == 5 and res.t_out[-1] == 1.0
    np.testing.assert_allclose(np.diff(res.t_out), 0.25, rtol=1e-14)


def test_integrate_fixed_stop():
    res = integrate_fixed(
        lambda t, y: np.ones(1), 0.0, [0.0], 5.0, 0.1, stop=lambda t, y: "high" if y[0] > 1 else ""
    )
    assert res.status == "stopped: high" and res.t_final == pytest.approx(1.1)
    assert res.t_out[-1] == res.t_final


# ---------------------------------------------------------------------------
# argument checking


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"rtol": 0.0}, r"rtol.*rtol=0\.0"),
        ({"rtol": -1e-6}, r"rtol.*-1e-06"),
        ({"rtol": float("nan")}, r"rtol.*nan"),
        ({"atol": -1.0}, r"atol.*-1\.0"),
        ({"h_min": 1.0, "h_max": 0.1}, r"h_min.*1\.0.*h_max=0\.1"),
        ({"h_min": 0.0}, r"h_min.*0\.0"),
        ({"h_init": -0.1}, r"h_init.*-0\.1"),
        ({"safety": 1.5}, r"safety.*1\.5"),
        ({"grow": 0.5}, r"grow.*0\.5"),
        ({"shrink": 1.0}, r"shrink.*1\.0"),
    ],
)
def test_bad_constructor_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RKMerson(**kwargs)


def test_bad_integrate_arguments():
    integ = RKMerson()
    with pytest.raises(ValueError, match=r"t_end.*t_end=1\.0.*t0=1\.0"):
        integ.integrate(gaussian, 1.0, [1.0], 1.0)
    with pytest.raises(ValueError, match=r"t_end.*t_end=0\.0.*t0=1\.0"):
        integ.integrate(gaussian, 1.0, [1.0], 0.0)
    with pytest.raises(ValueError, match=r"y0.*nan"):
        integ.integrate(gaussian, 0.0, [1.0, float("nan")], 1.0)
    with pytest.raises(ValueError, match=r"y0.*inf"):
        integrate_fixed(gaussian, 0.0, [np.inf], 1.0, 0.1)
    with pytest.raises(ValueError, match=r"y0.*shape"):
        integ.integrate(gaussian, 0.0, [[1.0]], 1.0)
    with pytest.raises(ValueError, match=r"dt_out.*-0\.1"):
        integ.integrate(gaussian, 0.0, [1.0], 1.0, dt_out=-0.1)
    with pytest.raises(ValueError, match=r"h.*h=0\.0"):
        integrate_fixed(gaussian, 0.0, [1.0], 1.0, 0.0)
    with pytest.raises(ValueError, match=r"t_end.*t_end=0\.0"):
        integrate_fixed(gaussian, 0.0, [1.0], 0.0, 0.1)
    with pytest.raises(ValueError, match=r"atol.*\(3,\).*\(2,\)"):
        RKMerson(atol=[1e-9, 1e-9]).integrate(gaussian, 0.0, [1.0, 2.0, 3.0], 1.0)


def test_per_component_atol():
    res = RKMerson(rtol=1e-6, atol=[1e-12, 1e-3]).integrate(
        van_der_pol, 0.0, [2.0, 0.0], 2.0, dt_out=1.0
    )
    assert res.ok and res.y_out.shape == (3, 2)


def _jump_rhs(t, y):
    """y' = -2 y + 1000 u(t), u a unit step at t = 0.3 read the way a controller's held
    command usually is (floor of t / 0.1 with a small guard: it switches just before
    the grid time, so the step landing on 0.3 sees it at its last stage)."""
    u = 1.0 if math.floor(t / 0.1 + 1e-9) >= 3 else 0.0
    return np.array([-2.0 * y[0] + 1000.0 * u])


def _jump_exact(t):
    decay = np.exp(-2.0 * t)
    return np.where(t < 0.3, decay, decay + 500.0 * (1.0 - np.exp(-2.0 * (t - 0.3))))


def test_merson_accepts_a_landing_step_at_h_min_across_a_command_jump():
    """A large jump in the forcing at an output time: every step landing there fails,
    down to h_min. With accept_at_h_min that landing step is accepted at h_min (counted
    in n_forced) and the solution follows the exact one; without it the run ends in
    underflow. (Landing steps were once excluded from the forced acceptance, so a
    Simulator run with such a command jump ended in underflow.)"""
    kw = dict(rtol=1e-10, atol=1e-12, h_min=1e-9, h_max=0.05)
    integ = RKMerson(accept_at_h_min=True, **kw)
    res = integ.integrate(_jump_rhs, 0.0, [1.0], 0.6, dt_out=0.1)
    assert res.status == "ok", res.status
    assert integ.n_forced == res.n_forced == 1
    err = np.abs(res.y_out[:, 0] - _jump_exact(res.t_out)).max()
    assert err < 1e-6, err  # measured 8.5e-8 (the jump drives y to ~500)
    res0 = RKMerson(**kw).integrate(_jump_rhs, 0.0, [1.0], 0.6, dt_out=0.1)
    assert res0.status == "step size underflow"


def test_merson_forced_steps_in_a_row_still_end_in_underflow():
    """y' = -5e9 (y - 1) is unstable for any explicit step near h_min = 1e-9 s: forcing
    acceptance there would march to 1e90 and report "ok". More than max_forced_row (2)
    forced steps in a row end the run in underflow instead."""
    integ = RKMerson(rtol=1e-6, atol=1e-9, h_min=1e-9, accept_at_h_min=True)
    res = integ.integrate(lambda t, y: -5e9 * (y - 1.0), 0.0, [0.0], 1e-7, dt_out=1e-8)
    assert res.status == "step size underflow"
    assert res.n_forced == 2
    with pytest.raises(ValueError, match="max_forced_row"):
        RKMerson(accept_at_h_min=True, max_forced_row=0)
