"""The RL recipe's env (10 Hz, rate actions) converges as RK4 should when its substeps
are refined, and v1's default (5 substeps of 20 ms) is within a small fraction of a
degree of a 2.5 ms reference: bench/env.py's ``substep_errors``, on one test episode
flown by the shipped PPO policy (``python bench/env.py`` runs three; docs/performance.md
tables the committed run)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _bench_env():
    spec = importlib.util.spec_from_file_location("bench_env_substeps", ROOT / "bench/env.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    try:
        spec.loader.exec_module(mod)
    finally:
        del sys.modules[spec.name]
    return mod


def test_rk4_substeps_converge_against_a_fine_reference():
    pytest.importorskip("stable_baselines3")
    se = _bench_env().substep_errors(1)
    assert se is not None  # the shipped policy is committed
    open_roll = {s: se[f"substeps_{s}"]["open_loop"]["max"]["roll_deg"] for s in (1, 2, 5)}
    # measured (2026-12-25): 1.4, 0.12 and 0.0066 deg. A fourth-order method gains 16x
    # from 100 to 50 ms and 39x from 50 to 20 ms; the hard stops' and the rate limits'
    # kinks and the actuators' saturations take some of that away
    assert open_roll[1] > 4 * open_roll[2] > 16 * open_roll[5] > 0.0
    v1 = se["substeps_5"]
    for mode in ("closed_loop", "open_loop"):
        worst = v1[mode]["max"]
        assert worst["roll_deg"] < 0.05 and worst["heading_deg"] < 0.05, (mode, worst)
        assert worst["airspeed_m_s"] < 0.01 and worst["altitude_m"] < 0.1, (mode, worst)
    # every substep count flew the whole episode in the same place as the reference
    ref_steps = se["reference_steps"][0]
    for s in (1, 2, 5):
        for mode in ("closed_loop", "open_loop"):
            assert se[f"substeps_{s}"][mode]["episodes"][0]["steps_flown"] == ref_steps
