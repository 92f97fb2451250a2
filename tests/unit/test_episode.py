"""The episode bookkeeping (morphgym/envs/episode.py): the record, the step's info,
the termination's name and text."""

import math

import numpy as np

from morphgym.dynamics.status import Status
from morphgym.envs import _kernels as K
from morphgym.envs.config import EnvConfig
from morphgym.envs.episode import (
    DIAG_KEYS,
    INFO_FROM_AUX,
    STEP_INFO_FLOATS,
    EpisodeRecord,
    reset_info,
    step_info,
    termination_of,
)
from morphgym.envs.tasks import REWARD_TERMS


def test_record_writes_grows_and_copies():
    rec = EpisodeRecord(2, 5, 2)
    for k in range(5):  # past the capacity: it doubles
        rec.write(k, np.full(5, k), [k, -k], 0.5 * k, [k, 0, 0], 0.1 * k)
    assert rec.capacity == 8
    rows = rec.rows(3)
    assert list(rows) == ["t", "y", "q_cmd", "throttle", "wind_e"]
    np.testing.assert_array_equal(rows["t"], [0.0, 0.1, 0.2, 0.1 * 3])
    np.testing.assert_array_equal(rows["q_cmd"][:, 1], [0, -1, -2, -3])
    rows["y"][:] = -1.0  # a copy
    assert rec.y[1, 0] == 1.0
    assert rec.arrays[0] is rec.y and rec.arrays[4] is rec.t


def test_record_bound_to_rows_writes_into_them():
    Y, QC, THR, W, T = (np.zeros((2, 4, 3)), np.zeros((2, 4, 1)), np.zeros((2, 4)),
                        np.zeros((2, 4, 3)), np.zeros((2, 4)))  # fmt: skip
    rec = EpisodeRecord(4, 3, 1)
    rec.bind(Y[1], QC[1], THR[1], W[1], T[1])
    rec.write(2, [1, 2, 3], [4], 5, [6, 7, 8], 9)
    assert Y[1, 2, 2] == 3 and T[1, 2] == 9 and Y[0].max() == 0


def _aux(**kw):
    a = dict.fromkeys(K.AUX, 0.0)
    a.update(kw)
    return [a[k] for k in K.AUX]


def test_step_info_order_and_values():
    aux = _aux(airspeed=91.0, heading=0.3, roll=0.1, morph_velocity_ratio=0.02)
    terms = np.arange(len(REWARD_TERMS), dtype=float)
    cmd = np.zeros(5)
    info = step_info(1.5, 0.2, 0.01, aux, 0.7, 90.0, 0.05, cmd, np.array([1.0, 0, 0]), terms)
    assert list(info)[: len(STEP_INFO_FLOATS)] == list(STEP_INFO_FLOATS)
    assert list(info)[len(STEP_INFO_FLOATS) :] == ["commands", "wind_e", "reward_terms",
                                                    "termination"]  # fmt: skip
    assert info["airspeed_error"] == 1.0 and info["heading"] == 0.3
    assert info["commands"] is cmd and info["termination"] is None
    assert list(info["reward_terms"]) == list(REWARD_TERMS)
    for name in INFO_FROM_AUX:
        assert info[name] == aux[K.AUX.index(name)]


def test_step_info_termination_and_diagnostics():
    diag = np.arange(30.0).reshape(10, 3)
    info = step_info(0.0, 0.0, 0.0, _aux(), 0.0, 90.0, 0.0, np.zeros(5), np.zeros(3),
                     np.zeros(len(REWARD_TERMS)), ("roll", "roll 90 deg"), diag)  # fmt: skip
    keys = list(info)
    assert keys[keys.index("termination") + 1] == "termination_detail"
    assert keys[-len(DIAG_KEYS) :] == list(DIAG_KEYS)
    np.testing.assert_array_equal(info["M4"], diag[3])
    diag[3] = -1.0  # copied
    assert info["M4"][0] == 9.0


def test_termination_names_and_texts():
    cfg = EnvConfig()
    aux = _aux(airspeed=50.0, roll=math.radians(90.0), altitude_error=-120.0)
    assert termination_of(Status.ROLL, "ok", aux, 200.0, cfg, 90.0) == (
        "roll", "roll 90.0 deg beyond +-85 deg"
    )  # fmt: skip
    assert termination_of(Status.ALTITUDE, "ok", aux, 80.0, cfg, 90.0) == (
        "altitude", "altitude error -120.0 m beyond +-100.0 m"
    )  # fmt: skip
    assert termination_of(Status.AIRSPEED_BAND, "ok", aux, 80.0, cfg, 90.0)[1] == (
        "airspeed 50.0 m/s more than 30.0 m/s from 90.0"
    )
    assert termination_of(Status.GROUND, "ok", aux, -2.0, cfg, 90.0)[1] == (
        "below the ground (altitude -2.0 m)"
    )
    # the physics' statuses are named by the status, their detail is the simulator's text
    status = "stopped: alpha 21.0 deg beyond 20 deg"
    assert termination_of(Status.ALPHA, status, aux, 0.0, cfg, 90.0) == ("alpha", status)
    text = "diverged: non-finite state"
    assert termination_of(Status.DIVERGED, text, aux, 0, cfg, 90)[0] == "diverged"
    assert termination_of(Status.OMEGA, "stopped: omega", aux, 0, cfg, 90)[0] == "rates"
    assert termination_of(Status.BETA, "stopped: beta", aux, 0, cfg, 90)[0] == "beta"
    assert termination_of(Status.AIRSPEED, "stopped: V", aux, 0, cfg, 90)[0] == "airspeed"
    assert termination_of(Status.INTEGRATOR, "step size underflow", aux, 0, cfg, 90)[0] == (
        "simulator"
    )


def test_reset_info():
    info = reset_info(0.1, 0.5, 0.4, 90.0, 200.0, 7, {"throttle": 0.3})
    assert info == {"t": 0.0, "psi_ref": 0.1, "heading_target": 0.5, "heading_change": 0.4,
                    "airspeed_ref": 90.0, "altitude_ref": 200.0, "turbulence_seed": 7,
                    "trim": {"throttle": 0.3}}  # fmt: skip
