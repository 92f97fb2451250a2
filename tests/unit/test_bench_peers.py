"""bench/env.py's jsbgym peer is optional: without jsbgym it is skipped with a note, our
loops are still summarised, and bench/report.py renders the table without a ratio.

No timing: the rounds below are made-up figures, and nothing is stepped.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _load(name: str, rel: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / rel)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # report.py's dataclass looks its module up
    try:
        spec.loader.exec_module(mod)
    finally:
        del sys.modules[name]
    return mod


def test_jsbgym_peer_skipped_when_not_importable(monkeypatch, capsys):
    bench_env = _load("bench_env_peers", "bench/env.py")
    monkeypatch.setitem(sys.modules, "jsbgym", None)  # `import jsbgym` raises ImportError
    assert bench_env.jsbgym_peer(0) is None
    assert "jsbgym peer skipped" in capsys.readouterr().out

    rounds = [(100, 0.01, 0.01), (100, 0.02, 0.02), (100, 0.01, 0.01)]
    out = {"ours_v0_default": rounds, "ours_v1_rl_10hz": rounds, "pendulum": rounds}
    info = {
        "ours_v0_default": {"env_id": "MorphingGullWing-v0", "control_period_s": 0.02,
                            "episodes_reset": 1},
        "ours_v1_rl_10hz": {"env_id": "MorphingGullWing-v1", "control_period_s": 0.1,
                            "episodes_reset": 2, "reset_wall": [0.0, 0.001, 0.0]},
    }  # fmt: skip
    peers = bench_env.peer_summary(out, info, skipped="jsbgym is not importable")
    assert peers["jsbgym"]["skipped"] == "jsbgym is not importable"
    for key in ("ours_v0_default", "ours_v1_rl_10hz"):
        assert "sim_s_per_s_ratio_to_jsbgym" not in peers[key]
    # steps/s x control period, from the made-up rounds (median 10,000 steps/s)
    assert peers["ours_v0_default"]["sim_s_per_s"] == pytest.approx(200.0)
    assert peers["ours_v1_rl_10hz"]["sim_s_per_s"] == pytest.approx(1000.0)
    assert "sim_s_per_s_resets_excluded" in peers["ours_v1_rl_10hz"]
    bench_env.print_peers(peers)
    assert "jsbgym C172     skipped" in capsys.readouterr().out

    report = _load("bench_report_peers", "bench/report.py")
    data = {"peers": peers, "pendulum": {"steps_per_s": 10_000.0}}
    src = report.Source(ROOT / "x.json", data, "2026-01-01", "a test machine", True)
    text = "\n".join(report.peer_table(src))
    assert "jsbgym was not timed in this run" in text
    assert "over jsbgym's" in text and "x (" not in text  # the column, no ratio in it
    assert "`MorphingGullWing-v1`, the RL recipe's settings" in text
