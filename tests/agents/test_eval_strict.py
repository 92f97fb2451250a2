"""eval.py's strict columns (in-process main(argv)): strict success with its Wilson
interval and the flight-quality figures in the JSON, on the v1 env by default; the
protocol's seed sets. (--group needs trained models: not tested here.)"""

import json
import math

import numpy as np
import pytest

import eval as ev
from agents.metrics import SEED_SETS
from morphgym.envs.quality import wilson

QUALITY_KEYS = (
    "strict_success_rate", "strict_success_ci95", "strict_successes", "roll_p2p_deg",
    "stop_contact_episodes", "stop_contacts_per_episode", "anti_cmd_rate_rms_deg_s",
    "cmd_rate_rms_deg_s", "gull_travel_deg", "heading_overshoot_deg", "settling_time_s",
)  # fmt: skip
EPISODE_KEYS = (
    "strict_success", "tracking_hold", "roll_p2p_deg", "stop_contact_hold", "cmd_rate_rms_deg_s",
    "stop_contacts", "anti_cmd_rate_rms_deg_s", "anti_cmd_rate_rms_episode_deg_s",
    "gull_travel_deg", "heading_overshoot_deg", "settling_time_s",
)  # fmt: skip


def _median(eps, key):
    v = np.array([math.nan if e[key] is None else e[key] for e in eps], float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else None


@pytest.fixture(scope="module")
def lqr_json(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval") / "lqr.json"
    argv = "--controller lqr --episodes 2 --env-kwargs actuation=antisymmetric".split()
    argv += ["--json", str(out)]
    assert ev.main(argv) == 0
    return json.loads(out.read_text())


def test_json_has_the_strict_columns(lqr_json, capsys):
    r = lqr_json
    for k in QUALITY_KEYS:
        assert k in r, k
    assert r["env_id"] == "MorphingGullWing-v1"  # the default env for a controller
    assert r["env_kwargs"]["actuation"] == "antisymmetric"
    assert r["seed"] == 0 and [e["seed"] for e in r["episodes"]] == [0, 1]
    eps = r["episodes"]
    for e in eps:
        for k in EPISODE_KEYS:
            assert k in e, k
    # the lqr flies both turns within the strict criterion
    assert [e["strict_success"] for e in eps] == [True, True]
    assert r["strict_successes"] == 2 and r["strict_success_rate"] == 1.0
    assert r["strict_success_ci95"] == pytest.approx(list(wilson(2, 2)), abs=1e-12)
    assert r["strict_success_ci95"][0] == pytest.approx(2 / (2 + 1.959964**2), rel=1e-6)
    assert r["stop_contact_episodes"] == 0 and r["stop_contacts_per_episode"] == 0.0
    # the aggregates are the medians of the episodes' figures
    for k in ("roll_p2p_deg", "cmd_rate_rms_deg_s", "anti_cmd_rate_rms_deg_s", "gull_travel_deg",
              "heading_overshoot_deg", "settling_time_s"):  # fmt: skip
        assert r[k] == pytest.approx(_median(eps, k), rel=1e-12), k
    assert r["roll_p2p_deg"] <= 5.0 and r["cmd_rate_rms_deg_s"] <= 20.0
    assert 0.0 < r["gull_travel_deg"] and 0.0 < r["settling_time_s"] < 30.0
    # on the v1 env the env's own success is the strict one
    assert r["success_rate"] == r["strict_success_rate"]


def test_strict_rate_counts_failures(lqr_json):
    """aggregate over a mix: the strict rate and its interval over all episodes."""
    from agents.metrics import aggregate

    eps = [dict(e) for e in lqr_json["episodes"]]
    # JSON nulls (NaN) back to NaN for aggregate
    eps = [{k: (math.nan if v is None else v) for k, v in e.items()} for e in eps]
    eps = eps + [dict(eps[0], strict_success=False, stop_contacts=3)]
    agg = aggregate(eps)
    assert agg["strict_successes"] == 2
    assert agg["strict_success_rate"] == pytest.approx(2 / 3)
    assert agg["strict_success_ci95"] == pytest.approx(list(wilson(2, 3)))
    assert agg["stop_contact_episodes"] == 1
    assert agg["stop_contacts_per_episode"] == pytest.approx(1.0)


@pytest.mark.parametrize(
    "argv, seed, episodes",
    [
        (["--seed-set", "validation"], 1000, 20),
        (["--seed-set", "test"], 100_000, 100),
        (["--seed-set", "validation", "--episodes", "3"], 1000, 3),
        (["--seed-set", "test", "--seed", "7"], 7, 100),
        ([], 0, 10),
    ],
)
def test_seed_sets_set_the_seeds(monkeypatch, capsys, argv, seed, episodes):
    """The protocol's seed sets give evaluate() its first seed and episode count (an
    explicit --seed / --episodes wins); evaluate is stubbed so nothing is flown."""
    got = {}

    def fake(specs, n, s, env_kwargs, *args, **kw):
        got.update(specs=specs, episodes=n, seed=s, env_kwargs=env_kwargs, args=args)
        return {"lqr": {"env_id": "MorphingGullWing-v1", "criterion": "the strict criterion"}}

    monkeypatch.setattr(ev, "evaluate", fake)
    assert ev.main(["--controller", "lqr", *argv]) == 0
    assert got["seed"] == seed and got["episodes"] == episodes
    assert got["specs"] == ["controller:lqr"]
    out = capsys.readouterr().out
    assert f"seeds {seed}..{seed + episodes - 1}" in out
    assert SEED_SETS["validation"] == (1000, 20) and SEED_SETS["test"] == (100_000, 100)


def test_seed_set_validation_flies_those_episodes(tmp_path):
    """--seed-set validation in a real run: episode i is reset with seed 1000 + i."""
    out = tmp_path / "v.json"
    argv = "--controller lqr --seed-set validation --episodes 2 --no-diagnostics".split()
    argv += ["--env-kwargs", "actuation=antisymmetric", "--json", str(out)]
    assert ev.main(argv) == 0
    r = json.loads(out.read_text())
    assert r["seed"] == 1000
    assert [e["seed"] for e in r["episodes"]] == [1000, 1001]
    assert r["strict_success_rate"] == 1.0


@pytest.mark.filterwarnings("ignore:.*out of date.*:DeprecationWarning")
def test_env_option_and_v0_judged_by_the_protocol(tmp_path):
    """--env MorphingGullWing-v0: the env's own success is v0's tracking rule, the strict
    columns are still v1's criterion (agents.metrics.protocol_criterion)."""
    out = tmp_path / "v0.json"
    argv = "--controller lqr --episodes 1 --env MorphingGullWing-v0 --no-diagnostics".split()
    argv += ["--env-kwargs", "actuation=antisymmetric", "--json", str(out)]
    assert ev.main(argv) == 0
    r = json.loads(out.read_text())
    assert r["env_id"] == "MorphingGullWing-v0"
    for k in QUALITY_KEYS:
        assert k in r, k
    e = r["episodes"][0]
    assert isinstance(e["strict_success"], bool) and isinstance(e["tracking_hold"], bool)


def _fake_model_row(rate, stops, env_id="MorphingGullWing-v1"):
    return {
        "env_id": env_id, "kind": "model", "strict_success_rate": rate,
        "strict_success_ci95": list(wilson(round(rate * 20), 20)), "success_rate": rate,
        "roll_p2p_deg": 2.0 * rate, "stop_contact_episodes": stops, "gull_travel_deg": 100.0,
        "settling_time_s": math.nan, "criterion": "the strict criterion",
    }  # fmt: skip


def test_group_row_over_training_seeds():
    """--group's row (eval.group_row; the models themselves are not needed): mean +- std
    of the seeds' strict success, means of the other columns, the env id kept as text,
    and a table row that formats (a mean count is not an integer)."""
    res = {"s0": _fake_model_row(0.8, 1), "s1": _fake_model_row(0.6, 2)}
    g = ev.group_row(res, ["s0", "s1"])
    assert g["strict_success_rate"] == f"{0.7:.0%} +- {np.std([0.8, 0.6], ddof=1):.0%}"
    assert g["per_seed_strict_success"] == [0.8, 0.6] and g["members"] == ["s0", "s1"]
    assert g["roll_p2p_deg"] == pytest.approx(1.4)
    assert g["stop_contact_episodes"] == pytest.approx(1.5)
    assert g["env_id"] == "MorphingGullWing-v1"
    assert "settling_time_s" not in g  # no finite value
    cells = ev.fmt_row("ppo (mean +- std over 2)", g)
    assert cells[0].startswith("ppo") and "70% +- 14%" in cells
    assert "1.5" in cells and "MorphingGullWing-v1" in cells


def test_group_option_in_main(monkeypatch, tmp_path):
    """main --group over the model rows evaluate() returned (stubbed: no models here)."""
    res = {"s0": _fake_model_row(1.0, 0), "s1": _fake_model_row(0.5, 3),
           "lqr": dict(_fake_model_row(1.0, 0), kind="controller")}  # fmt: skip
    monkeypatch.setattr(ev, "evaluate", lambda *a, **k: {n: dict(r) for n, r in res.items()})
    out = tmp_path / "g.json"
    assert ev.main(["--controller", "lqr", "--group", "ppo", "--json", str(out)]) == 0
    g = json.loads(out.read_text())["ppo"]
    assert g["members"] == ["s0", "s1"] and g["per_seed_strict_success"] == [1.0, 0.5]
    assert g["stop_contact_episodes"] == 1.5 and g["env_id"] == "MorphingGullWing-v1"
