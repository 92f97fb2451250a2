"""The strict success criterion (morphgym.envs.quality) on hand-built episode records:
roll from quaternions, gulls on their stops, commands of a known RMS rate, a heading
overshoot and a settling time computed by hand; each way the criterion fails; the
Wilson interval against a hand computation."""

import math
from dataclasses import replace

import numpy as np
import pytest

from morphgym.envs.quality import (
    STOP_TOL_RAD,
    SuccessCriterion,
    episode_quality,
    heading_of,
    is_success,
    on_stop,
    roll_of,
    wilson,
    window_checks,
    window_rows,
)

N_MORPH = 4  # gull_left, gull_right, ruddervon_left, ruddervon_right
DT = 0.02  # 50 Hz
ROWS = 101  # the reset and 100 steps: 2 s
HOLD = 1.0  # s: the window is the last 50 steps, rows 50..100 (row 50: the state before)
I0 = 50
T0 = 100.0  # the record's absolute start time (s)
LOWER = np.radians([-35.0, -35.0, -25.0, -25.0])
UPPER = np.radians([45.0, 45.0, 25.0, 25.0])
H_REF = 200.0
D = math.radians


def quat(roll, heading):
    """Scalar-first quaternion of a level-pitch attitude (3-2-1 Euler, theta = 0), by hand:
    q = q_z(heading) q_x(roll)."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cy, sy = np.cos(heading / 2), np.sin(heading / 2)
    return np.stack([cr * cy, sr * cy, sr * sy, cr * sy], axis=-1)


def record(roll=None, heading=None, q=None, q_cmd=None, altitude=None, target=0.0,
           change=0.0):  # fmt: skip
    """An episode record as env.episode_record() gives it: rows of the state vector
    (layout of morphgym.dynamics.eom.Layout) and the commands; everything level, on
    the target heading and the reference altitude, at mid-travel, unless given."""
    n = N_MORPH
    roll = np.zeros(ROWS) if roll is None else np.asarray(roll, float)
    heading = np.full(ROWS, target) if heading is None else np.asarray(heading, float)
    Y = np.zeros((ROWS, 14 + 2 * n))
    Y[:, 2] = -(H_REF if altitude is None else np.asarray(altitude, float))
    Y[:, 3:7] = quat(roll, heading)
    Y[:, 7] = 90.0
    Y[:, 13 : 13 + n] = 0.0 if q is None else q
    Y[:, 13 + 2 * n] = 20.0
    QC = np.zeros((ROWS, n)) if q_cmd is None else np.asarray(q_cmd, float)
    return {
        "t": T0 + DT * np.arange(ROWS),
        "y": Y,
        "q_cmd": QC,
        "throttle": np.full(ROWS, 0.3),
        "wind_e": np.zeros((ROWS, 3)),
        "t0": T0,
        "heading_target": target,
        "heading_change": change,
        "altitude_ref": H_REF,
        "q_lower": LOWER.copy(),
        "q_upper": UPPER.copy(),
    }


CRIT = SuccessCriterion(heading_tol=D(5.0), altitude_tol=30.0, hold_s=HOLD, roll_p2p=D(5.0),
                        cmd_rate=D(20.0), no_stop_contact=True)  # fmt: skip


def checks(rec, crit=CRIT):
    return window_checks(rec["y"], rec["q_cmd"], N_MORPH, rec["q_lower"], rec["q_upper"], DT,
                         crit)  # fmt: skip


def quality(rec, crit=CRIT, terminated=False):
    return episode_quality(rec, DT, (0, 1), crit, terminated)


def window_roll(amplitude_deg, before_deg=30.0):
    """Roll amplitude cos(2 pi t) over the window (t from its start: +A at rows 50 and
    100, -A at row 75, so the peak to peak is 2 A), a steady ``before_deg`` before it."""
    r = np.full(ROWS, D(before_deg))
    k = np.arange(I0, ROWS)
    r[I0:] = D(amplitude_deg) * np.cos(2.0 * np.pi * (k - I0) * DT)
    return r


# ------------------------------------------------------------------ angles, rows
def test_roll_and_heading_from_quaternions():
    rng = np.random.default_rng(3)
    roll = rng.uniform(-1.4, 1.4, 50)
    heading = rng.uniform(-3.1, 3.1, 50)
    Y = np.zeros((50, 22))
    Y[:, 3:7] = quat(roll, heading)
    np.testing.assert_allclose(roll_of(Y), roll, rtol=0, atol=1e-12)
    np.testing.assert_allclose(heading_of(Y), heading, rtol=0, atol=1e-12)
    # the convention is that of the EOM's own 3-2-1 Euler angles
    from morphgym.dynamics.eom import euler_to_quat

    np.testing.assert_allclose(euler_to_quat(0.3, 0.0, -1.2), quat(0.3, -1.2), atol=1e-15)


def test_window_rows():
    assert window_rows(ROWS, HOLD, DT) == I0
    assert window_rows(ROWS, 0.0, DT) == ROWS - 1  # an empty window: the last state only
    assert window_rows(10, HOLD, DT) == 0  # shorter than the window: all of it
    assert window_rows(ROWS, 2.0, DT) == 0


def test_on_stop_exactly_on_the_limit():
    Q = np.array([UPPER, LOWER, 0.5 * (LOWER + UPPER), UPPER - 1e-6, LOWER + 0.5 * STOP_TOL_RAD])
    st = on_stop(Q, LOWER, UPPER)
    assert st[0].all() and st[1].all() and st[4].all()
    assert not st[2].any() and not st[3].any()


# ------------------------------------------------------------------ the window's checks
def test_window_checks_measure_what_was_built():
    q = np.zeros((ROWS, N_MORPH))
    q[:, 2] = UPPER[2] - 1e-6  # near the stop, not on it
    qc = np.zeros((ROWS, N_MORPH))
    qc[I0:, 0] = D(10.0) * DT * np.arange(ROWS - I0)  # a 10 deg/s ramp over the window
    qc[:, 1] = np.where(np.arange(ROWS) % 2, D(0.1), 0.0)  # +-0.1 deg every step: 5 deg/s
    c = checks(record(roll=window_roll(2.0), q=q, q_cmd=qc))
    assert c["roll_p2p"] == pytest.approx(D(4.0), abs=1e-12)  # 2 A, not the 30 deg before
    assert c["stop_contact"] is False
    assert c["cmd_rate_rms"] == pytest.approx(D(10.0), rel=1e-12)  # the largest channel
    # a ramp over half the window only: RMS = rate / sqrt(2)
    qc = np.zeros((ROWS, N_MORPH))
    qc[I0 + 25 :, 3] = D(30.0) * DT * np.arange(ROWS - I0 - 25)
    half = checks(record(q_cmd=qc))["cmd_rate_rms"]
    assert half == pytest.approx(D(30.0) / math.sqrt(2.0), rel=1e-12)
    # a command that moved before the window does not count (the diff into row I0 is
    # the step before the window's first)
    qc = np.zeros((ROWS, N_MORPH))
    qc[:I0, 0] = np.where(np.arange(I0) % 2, 0.5, -0.5)  # chatter up to row I0 - 1
    qc[I0:, 0] = qc[I0 - 1, 0]  # then held
    assert checks(record(q_cmd=qc))["cmd_rate_rms"] == pytest.approx(0.0, abs=1e-15)


def test_roll_window_starts_at_the_state_before_its_first_step():
    r = np.zeros(ROWS)
    r[I0 - 1] = D(20.0)  # before the window
    assert checks(record(roll=r))["roll_p2p"] == pytest.approx(0.0, abs=1e-14)
    r[I0 - 1] = 0.0
    r[I0] = D(20.0)  # the window's first row
    assert checks(record(roll=r))["roll_p2p"] == pytest.approx(D(20.0), abs=1e-12)


@pytest.mark.parametrize("limit", ["upper", "lower"])
def test_gull_exactly_on_its_limit_in_the_window_is_a_contact(limit):
    q = np.zeros((ROWS, N_MORPH))
    q[ROWS - 5 :, 1] = (UPPER if limit == "upper" else LOWER)[1]
    c = checks(record(q=q))
    assert c["stop_contact"] is True
    assert not is_success(c, True, False, CRIT)
    e = quality(record(q=q))
    assert e["stop_contact_hold"] is True and e["stop_contacts"] == 1
    assert e["strict_success"] is False and e["tracking_hold"] is True


def test_stop_contact_before_the_window_does_not_fail_it():
    q = np.zeros((ROWS, N_MORPH))
    q[10:20, 0] = UPPER[0]  # one contact
    q[30:I0, 0] = LOWER[0]  # a second, ending at the row before the window
    c = checks(record(q=q))
    assert c["stop_contact"] is False
    assert is_success(c, True, False, CRIT)
    e = quality(record(q=q))
    assert e["strict_success"] is True
    assert e["stop_contacts"] == 2  # the episode's contact onsets still counted
    assert e["stop_contact_hold"] is False


# ------------------------------------------------------------------ each failure
def _ok_record():
    return record(roll=window_roll(2.0))


def test_a_clean_record_succeeds():
    e = quality(_ok_record())
    assert e["strict_success"] is True and e["tracking_hold"] is True


def test_fails_on_roll_peak_to_peak_over_the_threshold():
    rec = record(roll=window_roll(3.0))  # 6 deg p-p > 5
    c = checks(rec)
    assert c["roll_p2p"] == pytest.approx(D(6.0), abs=1e-12)
    assert not is_success(c, True, False, CRIT)
    assert quality(rec)["strict_success"] is False
    assert quality(rec)["roll_p2p_deg"] == pytest.approx(6.0, abs=1e-10)
    # not checked without a threshold
    assert is_success(c, True, False, SuccessCriterion(roll_p2p=None))
    assert is_success(checks(record(roll=window_roll(2.4))), True, False, CRIT)  # 4.8 deg


def test_fails_on_a_stop_contact_in_the_window_unless_not_checked():
    q = np.zeros((ROWS, N_MORPH))
    q[ROWS - 1, 3] = LOWER[3]  # the ruddervon on its stop at the last row only
    rec = record(roll=window_roll(2.0), q=q)
    assert quality(rec)["strict_success"] is False
    loose = SuccessCriterion(heading_tol=D(5.0), hold_s=HOLD, no_stop_contact=False)
    assert quality(rec, loose)["strict_success"] is True


def test_fails_on_a_command_rate_over_the_threshold():
    qc = np.zeros((ROWS, N_MORPH))
    qc[I0:, 1] = D(25.0) * DT * np.arange(ROWS - I0)  # 25 deg/s > 20
    rec = record(q_cmd=qc)
    c = checks(rec)
    assert c["cmd_rate_rms"] == pytest.approx(D(25.0), rel=1e-12)
    assert not is_success(c, True, False, CRIT)
    assert quality(rec)["strict_success"] is False
    assert quality(rec)["cmd_rate_rms_deg_s"] == pytest.approx(25.0, rel=1e-12)
    qc[I0:, 1] = D(15.0) * DT * np.arange(ROWS - I0)
    assert quality(record(q_cmd=qc))["strict_success"] is True


def test_fails_when_terminated():
    rec = _ok_record()
    assert not is_success(checks(rec), True, True, CRIT)
    assert quality(rec, terminated=True)["strict_success"] is False
    assert quality(rec, terminated=True)["tracking_hold"] is True


@pytest.mark.parametrize("what", ["heading", "altitude", "short"])
def test_fails_when_tracking_is_lost(what):
    if what == "heading":  # 6 deg off the target at the last step
        h = np.zeros(ROWS)
        h[-1] = D(6.0)
        rec = record(heading=h)
    elif what == "altitude":  # 31 m low at one step of the window
        alt = np.full(ROWS, H_REF)
        alt[I0 + 10] = H_REF - 31.0
        rec = record(altitude=alt)
    else:  # an episode shorter than the hold window
        rec = _ok_record()
        for k in ("t", "y", "q_cmd", "throttle", "wind_e"):
            rec[k] = rec[k][:40]
    c = checks(rec)
    assert not is_success(c, False, False, CRIT)
    e = quality(rec)
    assert e["tracking_hold"] is False and e["strict_success"] is False
    # the window's other checks pass: tracking alone fails it
    assert is_success(c, True, False, CRIT)


def test_tracking_ignores_the_state_before_the_window():
    h = np.zeros(ROWS)
    h[I0] = D(20.0)  # row I0: the state before the window's first step
    assert quality(record(heading=h))["tracking_hold"] is True
    h[I0 + 1] = D(20.0)
    assert quality(record(heading=h))["tracking_hold"] is False


def test_is_success_thresholds_are_inclusive_and_strict_flag():
    c = {"roll_p2p": 0.1, "pitch_p2p": 0.03, "stop_contact": False, "cmd_rate_rms": 0.2}
    crit = SuccessCriterion(roll_p2p=0.1, pitch_p2p=0.03, cmd_rate=0.2)
    assert is_success(c, True, False, crit)
    assert not is_success(dict(c, roll_p2p=0.1 + 1e-12), True, False, crit)
    assert not is_success(dict(c, pitch_p2p=0.03 + 1e-12), True, False, crit)
    assert not is_success(dict(c, cmd_rate_rms=0.2 + 1e-12), True, False, crit)
    assert SuccessCriterion().strict
    assert not SuccessCriterion(roll_p2p=None, pitch_p2p=None, cmd_rate=None,
                                no_stop_contact=False).strict  # fmt: skip
    assert SuccessCriterion(roll_p2p=None, cmd_rate=None, no_stop_contact=True).strict


# ------------------------------------------------------------------ episode figures
def _turn_heading(sign, peak_deg=66.0):
    """0 -> peak at row 55 (linear), back to 60 deg by row 65, then held: against a
    60 deg target, the heading is out of 5 deg below 55 and above 65 deg, last out at
    row 56 (65.4 deg), so it settles at row 57, t = 1.14 s."""
    k = np.arange(ROWS, dtype=float)
    h = np.where(k <= 55, peak_deg * k / 55.0, peak_deg - (peak_deg - 60.0) * (k - 55) / 10.0)
    h = np.where(k >= 65, 60.0, h)
    return sign * np.radians(h)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_heading_overshoot_and_settling_time(sign):
    rec = record(heading=_turn_heading(sign), target=sign * D(60.0), change=sign * D(60.0))
    # the overshoot (rows 55, 56) is out of the 5 deg tolerance: it fails a 1 s hold
    # window (rows 51..100) and passes a 0.8 s one (rows 61..100)
    assert quality(rec)["tracking_hold"] is False
    e = quality(rec, replace(CRIT, hold_s=0.8))
    assert e["heading_overshoot_deg"] == pytest.approx(6.0, abs=1e-9)
    assert e["settling_time_s"] == pytest.approx(57 * DT, abs=1e-12)
    assert e["strict_success"] is True
    # a turn the other way round: the same heading is an undershoot of a -60 deg target
    back = record(heading=_turn_heading(sign), target=-sign * D(60.0), change=-sign * D(60.0))
    assert quality(back)["heading_overshoot_deg"] == 0.0
    assert math.isnan(quality(back)["settling_time_s"])  # never within tolerance at the end


def test_no_overshoot_settled_throughout_and_no_turn():
    k = np.arange(ROWS, dtype=float)
    h = D(40.0) * np.minimum(k / 50.0, 1.0)  # reaches the 40 deg target at row 50, no further
    e = quality(record(heading=h, target=D(40.0), change=D(40.0)))
    assert e["heading_overshoot_deg"] == pytest.approx(0.0, abs=1e-12)
    # out of tolerance while |40 - h| > 5: h < 35 deg, k < 43.75; last out row 43
    assert e["settling_time_s"] == pytest.approx(44 * DT, abs=1e-12)
    e = quality(record())  # hold: no turn, always on the target
    assert math.isnan(e["heading_overshoot_deg"])
    assert e["settling_time_s"] == 0.0


def test_rates_travel_and_contacts_of_an_episode():
    qc = np.zeros((ROWS, N_MORPH))
    # antisymmetric ramp over the window: left +8 deg/s, right -8 deg/s -> anti 8 deg/s;
    # before it the gulls moved together (no antisymmetric rate)
    qc[: I0 + 1, 0] = qc[: I0 + 1, 1] = D(3.0) * DT * np.arange(I0 + 1)
    ramp = D(8.0) * DT * np.arange(ROWS - I0)
    qc[I0:, 0] = qc[I0, 0] + ramp
    qc[I0:, 1] = qc[I0, 1] - ramp
    q = np.zeros((ROWS, N_MORPH))
    k = np.arange(ROWS)
    q[:, 0] = D(10.0) * np.minimum(k, ROWS - 1 - k) / 50.0  # 0 -> 10 deg -> 0: 20 deg travel
    q[:, 1] = D(-5.0)  # still
    q[20:25, 2] = UPPER[2]  # two ruddervon contact onsets before the window
    q[30:31, 3] = LOWER[3]
    e = quality(record(q=q, q_cmd=qc))
    assert e["anti_cmd_rate_rms_deg_s"] == pytest.approx(8.0, rel=1e-10)
    # over the episode: 50 steps at 0 and 50 at 8 deg/s
    assert e["anti_cmd_rate_rms_episode_deg_s"] == pytest.approx(8.0 / math.sqrt(2.0), rel=1e-10)
    assert e["cmd_rate_rms_deg_s"] == pytest.approx(8.0, rel=1e-10)
    assert e["gull_travel_deg"] == pytest.approx(20.0, rel=1e-10)
    assert e["stop_contacts"] == 2 and e["stop_contact_hold"] is False
    assert e["strict_success"] is True
    # a variable on a stop at the reset is an onset too
    q[:5, 3] = UPPER[3]
    assert quality(record(q=q, q_cmd=qc))["stop_contacts"] == 3


# ------------------------------------------------------------------ Wilson interval
def _wilson_by_hand(k, n, z=1.96):
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


def test_wilson_against_a_hand_computation():
    lo, hi = wilson(95, 100)
    assert lo == pytest.approx(0.8882, abs=5e-4) and hi == pytest.approx(0.9784, abs=5e-4)
    for k, n in ((95, 100), (3, 10), (50, 100), (17, 20)):
        np.testing.assert_allclose(wilson(k, n), _wilson_by_hand(k, n), rtol=1e-4)
    # 0/10: the lower bound is 0, the upper z^2 / (n + z^2)
    lo, hi = wilson(0, 10)
    assert lo == pytest.approx(0.0, abs=1e-15)
    assert hi == pytest.approx(1.959964**2 / (10 + 1.959964**2), rel=1e-6)  # 0.2775
    assert hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson(10, 10)
    assert lo == pytest.approx(10 / (10 + 1.959964**2), rel=1e-6)  # 0.7225
    assert hi == pytest.approx(1.0, abs=1e-15)
    assert all(math.isnan(x) for x in wilson(0, 0))
    lo, hi = wilson(7, 9)
    assert 0.0 <= lo < 7 / 9 < hi <= 1.0


def test_criterion_describes_every_check_it_makes():
    from morphgym.envs.quality import SuccessCriterion

    text = SuccessCriterion().describe()
    assert text == ("over the last 5 s: heading within 5 deg and altitude within 30 m, roll "
                    "peak to peak <= 5 deg, pitch peak to peak <= 2 deg, no hard-stop contact, "
                    "command rate RMS <= 20 deg/s")  # fmt: skip
    v0 = SuccessCriterion(roll_p2p=None, pitch_p2p=None, cmd_rate=None, no_stop_contact=False)
    assert v0.describe() == "over the last 5 s: heading within 5 deg and altitude within 30 m"
