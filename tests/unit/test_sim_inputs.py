"""Simulator inputs and run endings (morphgym/sim.py).

Bad arguments raise ValueError naming what is wrong; runs that leave the
model's validity envelope (morphgym.sim.Envelope: |alpha|, |beta| <= 20 deg,
10 <= airspeed <= 250 m/s, |omega| <= 20 rad/s) or diverge stop cleanly with
``hist.status`` / ``hist.reason`` saying why and no NaN in the History; the
same inputs give bit-identical Histories.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import morphgym
from morphgym.analysis.trim import trim
from morphgym.sim import Envelope, Simulator, State

NAN, INF = math.nan, math.inf


@pytest.fixture(scope="module")
def ac():
    return morphgym.load_aircraft("gull_wing")


@pytest.fixture(scope="module")
def free_sim(ac):
    return Simulator(ac, aero=False, gravity=False, thrust=False)


@pytest.fixture(scope="module")
def aero_sim(ac):
    return Simulator(ac, mesh="coarse")


@pytest.fixture(scope="module")
def tr90(ac, aero_sim):
    return trim(ac, 90.0, sim=aero_sim)


def match(*fragments: str) -> str:
    return "(?s)" + ".*".join(re.escape(f) for f in fragments)


def history_arrays(h):
    """Every float array of a History (fields and the vector dict), by name."""
    out = {k: v for k, v in h.__dict__.items() if isinstance(v, np.ndarray)}
    out.update(h.vec)
    return out


def assert_no_nan(h, allow=()):
    for k, v in history_arrays(h).items():
        if k in allow or v.dtype.kind != "f":
            continue
        assert np.all(np.isfinite(v)), f"History.{k} has non-finite values"


# ---------------------------------------------------------------------------- bad input
COMMAND_CASES = [
    ({"foo": 0.1}, ("unknown name 'foo'", "allowed", "gull_left", "throttle")),
    ({"Gull_Left": 0.1}, ("unknown name 'Gull_Left'",)),
    ({"gull_left": NAN}, ("commands['gull_left']=nan", "must be finite")),
    ({"gull_right": INF}, ("commands['gull_right']=inf", "must be finite")),
    ({"ruddervon_left": np.float64(-INF)}, ("commands['ruddervon_left']", "must be finite")),
    ({"throttle": NAN}, ("commands['throttle']=nan", "must be finite")),
    ({"gull_left": "0.1"}, ("commands['gull_left']='0.1'", "expected a number")),
    ({"gull_left": True}, ("commands['gull_left']=True", "expected a number")),
    ({"gull_left": None}, ("commands['gull_left']=None", "expected a number")),
    (3.0, ("commands=3.0", "expected a callable")),
    ([0.1, 0.2], ("commands=[0.1, 0.2]", "a vector of 4 morph commands")),
    ([0.1, NAN, 0.0, 0.0], ("commands['gull_right']=nan", "must be finite")),
    ([0.1, 0.2, 0.0, 0.0, INF], ("commands['throttle']=inf", "must be finite")),
    (lambda t: [0.1, 0.2], ("returned [0.1, 0.2]", "expected a dict")),
]


@pytest.mark.parametrize(("commands", "fragments"), COMMAND_CASES)
def test_bad_commands(ac, free_sim, commands, fragments):
    """Unknown names, non-finite or non-numeric values, wrong container: ValueError
    naming the command (checked before integrating, at the run's start time)."""
    with pytest.raises(ValueError, match=match(*fragments)):
        free_sim.run(State.rest(ac), commands, t_end=0.1)


def test_vector_command_equals_dict_command(ac, free_sim):
    """A per-step command vector (morph variables in order, then throttle) is the same
    command as the dict naming them: bit-identical runs."""
    q = [0.2, 0.4, 0.05, -0.05]
    h1 = free_sim.run(State.rest(ac), q + [0.5], t_end=0.2, dt_out=0.05)
    named = dict(zip((*ac.morph_names, "throttle"), q + [0.5], strict=True))
    h2 = free_sim.run(State.rest(ac), named, t_end=0.2, dt_out=0.05)
    assert np.array_equal(h1.q, h2.q) and np.array_equal(h1.omega_b, h2.omega_b)
    assert np.array_equal(h1.q_cmd[-1], q)


def test_bad_command_later_in_the_run(ac, free_sim):
    """A command function that goes bad mid-run (non-finite at t > 0.05 s, or an unknown
    name) raises ValueError naming it and the time."""
    with pytest.raises(ValueError, match=match("commands['gull_left']=inf at t=0.0", "finite")):
        free_sim.run(State.rest(ac), lambda t: {"gull_left": INF if t > 0.05 else 0.1}, t_end=0.1)
    with pytest.raises(ValueError, match="unknown name 'flap'"):
        free_sim.run(State.rest(ac), lambda t: {"flap": 0.1} if t > 0.05 else {}, t_end=0.1)


STATE_FIELDS = ("R_e", "quat_eb", "V_b", "omega_b", "q", "p", "q_cmd")


@pytest.mark.parametrize("field", STATE_FIELDS)
@pytest.mark.parametrize("bad", [NAN, INF])
def test_non_finite_initial_state(ac, free_sim, field, bad):
    """A NaN/inf in any vector of the initial State: ValueError naming the field."""
    st = State.rest(ac)
    v = np.array(getattr(st, field), dtype=float)
    v[0] = bad
    setattr(st, field, v)
    with pytest.raises(ValueError, match=match(f"state.{field}=", "must be finite")):
        free_sim.run(st, None, t_end=0.1)


@pytest.mark.parametrize("field", ["t", "thrust", "throttle"])
def test_non_finite_initial_scalar(ac, free_sim, field):
    st = State.rest(ac)
    setattr(st, field, NAN)
    with pytest.raises(ValueError, match=match(f"state.{field}=nan", "must be finite")):
        free_sim.run(st, None, t_end=0.1)


def test_malformed_initial_state(ac, free_sim):
    """Wrong vector length, a non-unit quaternion, q outside the morph limits."""
    st = State.rest(ac)
    st.V_b = np.zeros(2)
    with pytest.raises(ValueError, match=match("state.V_b", "expected 3 values")):
        free_sim.run(st, None, t_end=0.1)
    st = State.rest(ac)
    st.quat_eb = np.array([1.0, 0.1, 0.0, 0.0])
    with pytest.raises(ValueError, match="state.quat_eb: must be a unit quaternion"):
        free_sim.run(st, None, t_end=0.1)
    st = State.rest(ac)
    st.q = np.array([1.0, 0.5, 0.0, 0.0])
    with pytest.raises(ValueError, match=match("state.q['gull_left']", "outside the limits")):
        free_sim.run(st, None, t_end=0.1)


@pytest.mark.parametrize("rtol", [0.0, -1e-6, NAN, INF])
def test_bad_rtol(ac, rtol):
    with pytest.raises(ValueError, match=match(f"rtol={rtol!r}", "must be finite and > 0")):
        Simulator(ac, aero=False, rtol=rtol)


@pytest.mark.parametrize("t_end", [0.0, -1.0, NAN, INF])
def test_bad_t_end(ac, free_sim, t_end):
    with pytest.raises(ValueError, match=match(f"t_end={t_end!r}", "must be finite and > 0")):
        free_sim.run(State.rest(ac), None, t_end=t_end)


@pytest.mark.parametrize("dt_out", [0.0, -0.01, NAN])
def test_bad_dt_out(ac, free_sim, dt_out):
    with pytest.raises(ValueError, match=match(f"dt_out={dt_out!r}", "must be finite and > 0")):
        free_sim.run(State.rest(ac), None, t_end=0.1, dt_out=dt_out)


@pytest.mark.parametrize(
    ("kwargs", "fragments"),
    [
        ({"model": "flexible"}, ("model='flexible'", "allowed: full, inertia_only, rigid")),
        ({"model": "Full"}, ("model='Full'", "allowed")),
        ({"integrator": "euler"}, ("integrator='euler'", "allowed: rkm, rk4")),
        ({"integrator": "rk4", "dt": 0.0}, ("dt=0.0", "must be finite and > 0")),
        ({"h_max": -1.0}, ("h_max=-1.0", "must be finite and > 0")),
        ({"gravity": "yes"}, ("gravity='yes'", "expected True or False")),
        ({"rho": 0.0}, ("rho=0.0", "must be finite and > 0")),
        ({"wind_e": (1.0, NAN, 0.0)}, ("wind_e=", "expected 3 finite numbers")),
    ],
)
def test_bad_simulator_options(ac, kwargs, fragments):
    with pytest.raises(ValueError, match=match(*fragments)):
        Simulator(ac, aero=False, **kwargs)


@pytest.mark.parametrize(
    ("state_kw", "fragments"),
    [
        ({"airspeed": 90.0, "alpha_deg": 25.0}, ("alpha 25.00 deg", "+-20.0 deg")),
        ({"airspeed": 90.0, "alpha_deg": -21.0}, ("alpha -21.00 deg",)),
        ({"airspeed": 90.0, "beta_deg": -25.0}, ("beta -25.00 deg",)),
        ({"airspeed": 5.0}, ("airspeed 5.00 m/s < 10.0 m/s",)),
        ({"airspeed": 300.0}, ("airspeed 300.00 m/s > 250.0 m/s",)),
        ({"airspeed": 90.0, "omega_b": (0.0, 0.0, 30.0)}, ("|omega_b| = 30.00 rad/s",)),
    ],
)
def test_initial_state_outside_envelope(ac, aero_sim, state_kw, fragments):
    """A start outside the validity envelope is refused (ValueError naming the quantity,
    its value and the limit) rather than run and stopped at t = 0."""
    st = State.flight(ac, **state_kw)
    with pytest.raises(ValueError, match=match("initial state outside", *fragments)):
        aero_sim.run(st, None, t_end=0.1)


def test_rest_with_aero_is_outside_envelope(ac, aero_sim):
    with pytest.raises(ValueError, match=match("airspeed 0.00 m/s < 10.0 m/s")):
        aero_sim.run(State.rest(ac), None, t_end=0.1)


# ---------------------------------------------------------------------------- run endings
def _check_stopped(h, t_end, pattern):
    """A run that stopped early: status/reason record why, no NaN, shorter than t_end."""
    assert h.status != "ok"
    assert h.status.startswith("stopped: ")
    assert re.search(pattern, h.reason), h.reason
    assert h.t[-1] < t_end
    assert len(h.t) >= 2
    assert_no_nan(h)


def test_huge_ruddervon_leaves_alpha_envelope(ac, aero_sim, tr90):
    """From the 90 m/s trim, both ruddervons to -0.4 rad (trailing edge up, nose up): alpha
    passes +20 deg within 0.5 s; the run stops at the first accepted step beyond it, and
    the record ends there (all earlier outputs inside, the last one outside)."""
    cmd = {"ruddervon_left": -0.4, "ruddervon_right": -0.4}
    h = aero_sim.run(tr90.state, cmd, t_end=3.0, dt_out=0.05)
    print(f"\nruddervon -0.4 rad: {h.status!r}")
    _check_stopped(h, 3.0, r"left envelope: alpha 2\d\.\d\d deg beyond \+-20\.0 deg at t=")
    a = np.degrees(h.alpha)
    assert np.all(np.abs(a[:-1]) <= 20.0) and a[-1] > 20.0
    assert h.t[-1] < 0.5
    fs = aero_sim.final_state
    assert fs.t == h.t[-1] and np.all(np.isfinite(fs.vector()))


def test_start_at_12_m_s_stops_cleanly(ac, aero_sim):
    """12 m/s, level, aero/gravity on: far below the minimum speed, the aircraft stalls
    (alpha beyond 20 deg) or slows below 10 m/s; the run stops with the reason."""
    h = aero_sim.run(State.flight(ac, 12.0), None, t_end=5.0, dt_out=0.05)
    print(f"\n12 m/s start: {h.status!r}")
    _check_stopped(h, 5.0, r"left envelope: (alpha|airspeed)")


def test_low_speed_glide_without_thrust_ends_with_reason(ac, aero_sim):
    """Gravity and aero on, zero throttle, 15 m/s nose-up 30 deg: the speed bleeds off and
    the run ends (envelope exit) with a reason, no NaN."""
    st = State.flight(ac, 15.0, alpha_deg=5.0, euler_deg=(0.0, 30.0, 0.0), throttle=0.0)
    h = aero_sim.run(st, {"throttle": 0.0}, t_end=10.0, dt_out=0.05)
    print(f"\nlow-speed glide: {h.status!r}")
    _check_stopped(h, 10.0, r"left envelope: (alpha|airspeed|beta|\|omega_b\|)")


def _diverging_run(ac, fast):
    env = Envelope(
        alpha_max_deg=1e9, beta_max_deg=1e9, airspeed_min=0.0, airspeed_max=INF, omega_max=INF
    )
    sim = Simulator(ac, mesh="coarse", integrator="rk4", dt=0.1, envelope=env, fast=fast)
    st = State.flight(ac, 90.0, alpha_deg=2.0)
    with np.errstate(over="ignore", invalid="ignore"):
        # dt_out = dt: outputs every 0.01 s would shorten the steps to 0.01 s (stable)
        h = sim.run(st, {"ruddervon_left": 0.4}, t_end=20.0, dt_out=0.1)
    print(f"\nrk4 dt = 0.1 s (fast={fast}): {h.status!r}, t = {h.t[-1]:.2f} s")
    assert h.status.startswith("diverged") and h.reason == h.status
    assert h.t[-1] < 20.0
    # step_err is NaN by design for fixed-step runs (no error estimate; documented in
    # morphgym/dynamics/integrators.py), so it is exempt
    assert_no_nan(h, allow=("step_err",))
    assert np.all(np.isfinite(sim.final_state.vector()))


def test_numerically_diverging_run_stops_cleanly(ac):
    """Exact fixed-step path (``fast=False``): RK4 with a far too large step (0.1 s
    against a 14 rad/s Dutch roll and 20 rad/s actuators) and the envelope switched off
    blows up; the run ends with status/reason "diverged" before t_end, the History and
    the final state hold only finite numbers."""
    _diverging_run(ac, fast=False)


def test_numerically_diverging_run_stops_cleanly_fast_path(ac):
    """Same run on the default compiled RK4 path (``fast=True``): must stop cleanly too
    (status "diverged: non-finite state"). At commit e3849de this raised
    numpy.linalg.LinAlgError out of Simulator.run (numba np.linalg.solve in eom_kernel fed
    an overflowed RK4 stage); since c0b90d1 eom_kernel solves by block elimination (no
    LAPACK), so the non-finite stage reaches the finiteness check in FastPath.advance."""
    _diverging_run(ac, fast=True)


# ---------------------------------------------------------------------------- determinism
def _morph_cmd(t):
    s = min(t / 0.3, 1.0)
    s = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
    return {"gull_left": math.radians(30.0) - 0.2 * s, "ruddervon_right": 0.05 * s}


@pytest.mark.parametrize(("integrator", "fast"), [("rkm", False), ("rk4", False), ("rk4", True)])
def test_deterministic(ac, tr90, integrator, fast):
    """Same inputs -> bit-identical History arrays (every array, step record included),
    for a fresh Simulator and for the same Simulator run twice (its caches must not leak
    between runs). Aero on (coarse mesh), morphing from the 90 m/s trim, 0.3 s; RK-Merson,
    exact RK4 and the compiled RK4 path."""
    kw = dict(mesh="coarse", integrator=integrator, rtol=1e-7, dt=0.005, fast=fast)
    a = Simulator(ac, **kw)
    h1 = a.run(tr90.state, _morph_cmd, t_end=0.3, dt_out=0.02)
    h2 = a.run(tr90.state, _morph_cmd, t_end=0.3, dt_out=0.02)
    h3 = Simulator(ac, **kw).run(tr90.state, _morph_cmd, t_end=0.3, dt_out=0.02)
    assert h1.status == "ok", h1.reason
    A1 = history_arrays(h1)
    assert len(A1) > 20
    for other in (h2, h3):
        A = history_arrays(other)
        assert A.keys() == A1.keys()
        for k, v in A1.items():
            assert np.array_equal(v, A[k], equal_nan=True), k
        assert (other.rejected, other.n_steps, other.status) == (
            h1.rejected,
            h1.n_steps,
            h1.status,
        )


# ---------------------------------------------------------------------------- sim.step's arguments
@pytest.mark.parametrize("dt", [-0.02, 0.0, -0.0, NAN, INF, -INF])
def test_step_bad_dt_value_names_dt(ac, free_sim, dt):
    """sim.step(state, commands, dt): a dt <= 0 or not finite is reported as ``dt``
    (not as the t_end of the run it calls), with the value and the allowed range."""
    with pytest.raises(ValueError, match=match(f"dt={dt!r}", "sim.step", "finite and > 0 s")):
        free_sim.step(State.rest(ac), None, dt)


@pytest.mark.parametrize("dt", ["0.02", None, True, [0.02], np.array([0.02])])
def test_step_bad_dt_type_names_dt(ac, free_sim, dt):
    with pytest.raises(TypeError, match=match(f"dt={dt!r}", "real number of seconds", "> 0")):
        free_sim.step(State.rest(ac), None, dt)


def test_step_accepts_numpy_and_int_dt(ac, free_sim):
    """np.float64 and int durations are real numbers: accepted (same result as float)."""
    a = free_sim.step(State.rest(ac), {"gull_left": 0.6}, np.float64(0.02))
    b = free_sim.step(State.rest(ac), {"gull_left": 0.6}, 0.02)
    assert np.array_equal(a.q, b.q) and a.t == b.t == 0.02
    c = free_sim.step(State.rest(ac), None, 1)
    assert c.t == 1.0


@pytest.mark.parametrize("state", [None, 0.0, "rest", {"q": [0.5] * 4}])
def test_step_bad_state_type_names_state(ac, free_sim, state):
    """state=None used to end in an AttributeError deep inside; now a TypeError naming
    ``state`` and what is expected (also for sim.run)."""
    with pytest.raises(TypeError, match=match(f"state={state!r}", "expected a morphgym State")):
        free_sim.step(state, None, 0.02)
    with pytest.raises(TypeError, match=match(f"state={state!r}", "expected a morphgym State")):
        free_sim.run(state, None, t_end=0.02)


def test_step_state_vector_instead_of_state(ac, free_sim):
    with pytest.raises(TypeError, match=match("state=array(", "got ndarray")):
        free_sim.step(State.rest(ac).vector(), None, 0.02)


def test_step_bad_state_field_names_the_field(ac, free_sim):
    st = State.rest(ac)
    st.omega_b = np.array([0.0, NAN, 0.0])
    with pytest.raises(ValueError, match=match("state.omega_b=", "must be finite")):
        free_sim.step(st, None, 0.02)
    st = State.rest(ac)
    st.q = np.array([0.5, 0.5, 0.0])
    with pytest.raises(ValueError, match=match("state.q", "expected 4 values")):
        free_sim.step(st, None, 0.02)


@pytest.mark.parametrize(("commands", "fragments"), COMMAND_CASES)
def test_step_bad_commands_name_commands(ac, free_sim, commands, fragments):
    """Bad commands to sim.step name ``commands`` as they do for sim.run."""
    with pytest.raises(ValueError, match=match(*fragments)):
        free_sim.step(State.rest(ac), commands, 0.02)
