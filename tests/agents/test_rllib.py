"""One RLlib PPO iteration on a local Ray instance (skipped without Ray)."""

import pytest

pytest.importorskip("ray.rllib", reason="Ray RLlib not installed (pip install morphgym[rllib])")


def test_one_rllib_iteration_on_local_ray(tmp_path):
    import ray

    from agents.rllib import build_config

    ray.init(num_cpus=2, include_dashboard=False, ignore_reinit_error=True)
    try:
        kw = {
            "task": "hold",
            "episode_s": 2.0,
            "success_hold_s": 1.0,
            "turbulence": "none",
            "actuation": "antisymmetric",
            "step_diagnostics": False,
        }
        cfg = build_config(kw, num_env_runners=1, seed=0, train_batch_size=200, minibatch_size=100)
        algo = cfg.build_algo() if hasattr(cfg, "build_algo") else cfg.build()
        res = algo.train()
        assert res["training_iteration"] == 1
        assert res.get("num_env_steps_sampled_lifetime", 200) >= 200
        algo.stop()
    finally:
        ray.shutdown()
