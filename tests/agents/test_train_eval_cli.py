"""train.py and eval.py as a user runs them: subprocesses in a temporary directory."""

import importlib.util
import json
import os

import pytest
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# short episodes (the hold task, 2 s) keep the subprocess runs to seconds of simulation
SHORT = ["task=hold", "episode_s=2.0", "success_hold_s=1.0", "turbulence=none"]


def _train(runner, tmp_path, algo, steps, extra=()):
    args = [
        "train.py",
        "--algo",
        algo,
        "--timesteps",
        str(steps),
        "--log-dir",
        str(tmp_path),
        "--run-name",
        algo,
        "--eval-freq",
        "100",
        "--eval-episodes",
        "1",
        "--save-freq",
        "100",
        "--no-progress",
        "--env-kwargs",
        *SHORT,
        *extra,
    ]
    return runner(args)


def test_ppo_smoke_and_resume(runner, tmp_path):
    p = _train(
        runner,
        tmp_path,
        "ppo",
        128,
        ["--n-envs", "2", "--hyperparams", "n_steps=64", "batch_size=64"],
    )
    assert p.returncode == 0, p.stderr[-3000:]
    run = tmp_path / "ppo"
    for f in (
        "config.yml",
        "args.yml",
        "command.txt",
        "model.zip",
        "vecnormalize.pkl",
        "best_model/best_model.zip",
        "best_model/vecnormalize.pkl",
    ):
        assert (run / f).exists(), f
    assert list((run / "checkpoints").glob("model_*_steps.zip"))
    assert list((run / "tb").iterdir())
    cfg = yaml.safe_load((run / "config.yml").read_text())
    assert (
        cfg["env_kwargs"]["task"] == "hold" and cfg["env_kwargs"]["actuation"] == "antisymmetric"
    )
    assert cfg["hyperparams"]["n_steps"] == 64
    assert cfg["vec"] == "MorphingGullWingVectorEnv"  # --vec auto: the env's batched env
    # resume: continues from the newest checkpoint up to the new total
    p = runner(["train.py", "--resume", str(run), "--timesteps", "256", "--no-progress"])
    assert p.returncode == 0, p.stderr[-3000:]
    assert "resuming from" in p.stdout
    timing = yaml.safe_load((run / "timing.yml").read_text())
    assert timing[-1]["total_steps"] >= 256
    assert len((run / "command.txt").read_text().splitlines()) == 2
    # the run's own model evaluates through eval.py (config.yml gives its env kwargs)
    out = tmp_path / "ev.json"
    p = runner(
        [
            "eval.py",
            "--model",
            str(run / "model.zip"),
            "--episodes",
            "1",
            "--json",
            str(out),
            "--no-diagnostics",
        ]
    )
    assert p.returncode == 0, p.stderr[-3000:]
    r = json.loads(out.read_text())
    assert r["env_kwargs"]["task"] == "hold"


def test_ppo_batched_vec_env_with_evaluation_and_bc(runner, tmp_path):
    """--vec batched: the env's own compiled vector env, through its SB3 adapter, with
    the EvalCallback's VecNormalize sync (the evaluation env is wrapped the same way);
    --bc: the behaviour-cloning warm start fits the controller's actions."""
    p = _train(
        runner,
        tmp_path,
        "ppo",
        256,
        [
            "--n-envs",
            "2",
            "--vec",
            "batched",
            "--hyperparams",
            "n_steps=64",
            "batch_size=64",
            "--bc",
            "pid",
            "--bc-steps",
            "400",
        ],  # fmt: skip
    )
    assert p.returncode == 0, p.stderr[-3000:]
    run = tmp_path / "ppo"
    assert (run / "best_model" / "best_model.zip").exists()
    cfg = yaml.safe_load((run / "config.yml").read_text())
    assert cfg["vec"] == "MorphingGullWingVectorEnv"
    bc = cfg["bc"]
    assert bc["controller"] == "pid" and bc["bc_samples"] == 400
    assert bc["bc_loss_last"] < 0.2 * bc["bc_loss_first"], bc


def test_bc_on_rate_actions_is_a_one_line_error(runner, tmp_path):
    # the v1 recipe acts on command rates; the controllers' actions are absolute commands
    p = runner(["train.py", "--env", "MorphingGullWing-v1", "--bc", "pid", "--log-dir",
                str(tmp_path), "--timesteps", "64", "--no-progress"])  # fmt: skip
    assert p.returncode != 0
    assert "--bc pid: needs action_mode='absolute'" in p.stderr
    assert "Traceback" not in p.stderr and not list(tmp_path.iterdir())


def test_sac_smoke(runner, tmp_path):
    """With rl-zoo's linear learning-rate schedule: config.yml keeps the string, and
    the saved model's schedule falls from 1e-3 to 0 over the run. With an averaged
    actor (agents/sac.py), recorded in config.yml; its zip is a SAC zip."""
    p = _train(runner, tmp_path, "sac", 200,
               ["--hyperparams", "learning_starts=50", "learning_rate=lin_1e-3",
                "actor_ema=0.05"])  # fmt: skip
    assert p.returncode == 0, p.stderr[-3000:]
    assert (tmp_path / "sac" / "model.zip").exists()
    assert (tmp_path / "sac" / "vecnormalize.pkl").exists()
    cfg = yaml.safe_load((tmp_path / "sac" / "config.yml").read_text())
    assert cfg["hyperparams"]["learning_rate"] == "lin_1e-3"
    assert cfg["hyperparams"]["actor_ema"] == 0.05
    from stable_baselines3 import SAC

    back = SAC.load(tmp_path / "sac" / "model.zip", device="cpu")
    assert back.actor_ema == 0.05
    assert [back.lr_schedule(x) for x in (1.0, 0.25, 0.0)] == pytest.approx([1e-3, 2.5e-4, 0])


def test_tqc_smoke_and_eval(runner, tmp_path):
    """--algo tqc (sb3-contrib's TQC, agents/hyperparams/tqc.yml): the run directory
    as for SAC, a zip read as TQC (not SAC, whose keys it shares), eval.py loads and
    flies it, and --bc is refused with one line before any run directory."""
    p = _train(runner, tmp_path, "tqc", 200,
               ["--env", "MorphingGullWing-v1", "--n-envs", "2", "--hyperparams",
                "learning_starts=50"])  # fmt: skip
    assert p.returncode == 0, p.stderr[-3000:]
    run = tmp_path / "tqc"
    for f in ("config.yml", "command.txt", "model.zip", "vecnormalize.pkl"):
        assert (run / f).exists(), f
    cfg = yaml.safe_load((run / "config.yml").read_text())
    assert cfg["algo"] == "tqc"
    assert cfg["hyperparams"]["top_quantiles_to_drop_per_net"] == 1
    from agents.files import read_policy_zip

    assert read_policy_zip(run / "model.zip")["algo"] == "tqc"
    out = tmp_path / "eval.json"
    p = runner(["eval.py", "--model", str(run / "model.zip"), "--episodes", "1",
                "--no-diagnostics", "--json", str(out)])  # fmt: skip
    assert p.returncode == 0, p.stderr[-3000:]
    assert json.loads(out.read_text())
    bad = tmp_path / "bc"
    p = runner(["train.py", "--algo", "tqc", "--env", "MorphingGullWing-v1", "--bc", "pid",
                "--log-dir", str(bad), "--timesteps", "64", "--no-progress"])  # fmt: skip
    assert p.returncode == 2
    assert "--bc pid: with --algo ppo or sac (not tqc)" in p.stderr
    assert "Traceback" not in p.stderr and not bad.exists()


def test_rllib_backend_refuses_an_algo_other_than_ppo(runner, tmp_path):
    p = runner(["train.py", "--backend", "rllib", "--algo", "sac", "--log-dir", str(tmp_path)])
    assert p.returncode == 2
    assert "--backend rllib: trains PPO only (not --algo sac)" in p.stderr
    assert "Traceback" not in p.stderr and not list(tmp_path.iterdir())


def test_tqc_without_sb3_contrib_names_the_extra(monkeypatch):
    import sys

    from agents.files import algo_class

    monkeypatch.setitem(sys.modules, "sb3_contrib", None)  # import raises ImportError
    with pytest.raises(ValueError, match=r"algo='tqc': needs sb3-contrib \(pip install"):
        algo_class("tqc")
    with pytest.raises(ValueError, match="algo='a2c': unknown; allowed: ppo, sac, tqc"):
        algo_class("a2c")


def test_sac_smoothness_records_and_resumes(runner, tmp_path):
    """--hyperparams smoothness=...: SAC with the smoothness terms (agents/sac.py); the
    completed dict is in config.yml, the terms are in the log, and --resume continues
    the run with them (its zip is a SAC zip, loaded into the same class)."""
    extra = ["--hyperparams", "learning_starts=50", "smoothness={'temporal': 0.01}",
             "--verbose", "1"]  # fmt: skip
    p = _train(runner, tmp_path, "sac", 200, extra)
    assert p.returncode == 0, p.stderr[-3000:]
    run = tmp_path / "sac"
    cfg = yaml.safe_load((run / "config.yml").read_text())
    assert cfg["hyperparams"]["smoothness"] == {"temporal": 0.01, "spatial": 0.0, "sigma": 0.05}
    assert "smooth_temporal" in p.stdout
    p = runner(["train.py", "--resume", str(run), "--timesteps", "300", "--no-progress",
                "--verbose", "1"])  # fmt: skip
    assert p.returncode == 0, p.stderr[-3000:]
    assert "resuming from" in p.stdout
    from stable_baselines3 import SAC

    # the resumed model trained with the terms: they are saved with it (and unused by SAC)
    back = SAC.load(run / "model.zip", device="cpu")
    assert back.num_timesteps >= 300 and back.smoothness["temporal"] == 0.01
    # a SAC-only hyperparameter: PPO refuses it before any run directory exists
    p = _train(runner, tmp_path / "ppo", "ppo", 64, ["--hyperparams", "smoothness={}"])
    assert p.returncode != 0 and "a SAC hyperparameter (--algo sac, not ppo)" in p.stderr
    assert not (tmp_path / "ppo").exists()


def test_sac_bc_warm_start(runner, tmp_path):
    """--algo sac --bc pid: the clone's actor (mean and log-std head), its recorded
    transitions (DAgger's included) in the replay buffer, the critics fitted with the
    actor frozen, and SAC (anchored to the clone: agents.bc.anchored_sac) starting from
    them without a random-action warm-up; the saved model loads as a plain SAC."""
    p = _train(
        runner,
        tmp_path,
        "sac",
        150,
        [
            "--bc",
            "pid",
            "--bc-steps",
            "500",
            "--bc-dagger",
            "1",
            "--bc-critic-steps",
            "50",
            "--hyperparams",
            "batch_size=64",
            "train_freq=1",
            "gradient_steps=1",
            "policy_kwargs=dict(net_arch=[32, 32], log_std_init=-2.5)",
        ],  # fmt: skip
    )
    assert p.returncode == 0, p.stderr[-3000:]
    run = tmp_path / "sac"
    assert (run / "model.zip").exists() and (run / "bc_model.zip").exists()
    bc = yaml.safe_load((run / "config.yml").read_text())["bc"]
    assert bc["replay_prefilled"] == 1000 and bc["learning_starts"] == 0, bc
    assert bc["dagger_1"]["bc_samples"] == 1000
    assert bc["bc_loss_last"] < 0.5 * bc["bc_loss_first"], bc
    assert bc["critic_mc_loss_last"] < bc["critic_mc_loss_first"], bc
    assert bc["critic_fit_steps"] == 50 and "critic_td_loss_last" in bc, bc
    assert bc["anchor_weight"] == 1.0, bc  # the default: SAC anchored to the clone
    from stable_baselines3 import SAC

    clone = SAC.load(run / "bc_model.zip", device="cpu")
    # the clone's buffer is not saved, but its log-std head was fitted to log_std_init
    import torch

    with torch.no_grad():
        x = torch.zeros((8, clone.observation_space.shape[0]))
        _, log_std, _ = clone.actor.get_action_dist_params(x)
    assert abs(float(log_std.mean()) + 2.5) < 0.5, float(log_std.mean())


@pytest.mark.parametrize(
    "args, msg",
    [
        (["--algo", "a2c"], "invalid choice"),
        (["--timesteps", "0"], "--timesteps 0"),
        (["--env-kwargs", "actuation"], "expected key=value"),
        (["--env-kwargs", "actuation=sideways", "--timesteps", "1"], "actuation='sideways'"),
        (["--resume", "/nonexistent/run"], "no such run directory"),
        (
            ["--hyperparams", "learning_rate=exp_3", "--timesteps", "1"],
            "learning_rate='exp_3': expected a number or 'lin_<x>' with x > 0",
        ),
    ],
)
def test_train_bad_arguments_one_line(runner, args, msg):
    p = runner(["train.py", *args])
    assert p.returncode == 2
    err = [ln for ln in p.stderr.strip().splitlines() if ln.startswith("train.py: error")]
    assert len(err) == 1 and msg in err[0], p.stderr[-2000:]
    assert "Traceback" not in p.stderr


def test_help_is_complete(runner):
    p = runner(["train.py", "--help"])
    assert p.returncode == 0
    for opt in (
        "--algo",
        "--timesteps",
        "--n-envs",
        "--seed",
        "--env-kwargs",
        "--hyperparams",
        "--resume",
        "--eval-freq",
        "--save-freq",
        "--threads",
        "--backend",
    ):
        assert opt in p.stdout
    p = runner(["eval.py", "--help"])
    for opt in ("--model", "--controller", "--episodes", "--env-kwargs", "--json", "--plots"):
        assert opt in p.stdout


def test_eval_bad_arguments(runner):
    p = runner(["eval.py", "--controller", "bangbang"])
    assert p.returncode == 2 and "allowed: trim_hold" in p.stderr
    p = runner(["eval.py", "--episodes", "3"])
    assert p.returncode == 2 and "--model PATH or --controller NAME" in p.stderr


def test_eval_every_controller_and_plots(runner, tmp_path):
    names = ["trim_hold", "paper_asymmetric", "paper_antisymmetric", "pid", "shaped"]
    args = [
        "eval.py",
        "--episodes",
        "1",
        "--json",
        str(tmp_path / "c.json"),
        "--plots",
        str(tmp_path / "fig"),
        "--env-kwargs",
        *SHORT,
        "actuation=antisymmetric",
    ]
    for n in names:
        args += ["--controller", n]
    p = runner(args)
    assert p.returncode == 0, p.stderr[-3000:]
    res = json.loads((tmp_path / "c.json").read_text())
    assert sorted(res) == sorted(names)
    for n in names:
        r = res[n]
        for k in ("success_rate", "heading_rmse_deg", "adverse_roll_deg", "episodes"):
            assert k in r
        assert (tmp_path / "fig" / f"{n}_ep0.png").stat().st_size > 10_000
        assert r["peak_M4_roll_Nm"] is not None  # diagnostics on by default
    assert "success" in p.stdout and "adverse roll deg" in p.stdout


SHIPPED = os.path.join(ROOT, "agents", "pretrained", "ppo_antisymmetric.zip")


def test_eval_shipped_policy(runner, tmp_path):
    assert os.path.exists(SHIPPED), "the shipped antisymmetric PPO is missing"
    out = tmp_path / "p.json"
    p = runner(
        [
            "eval.py",
            "--model",
            SHIPPED,
            "--episodes",
            "1",
            "--json",
            str(out),
            "--no-diagnostics",
            "--env-kwargs",
            *SHORT,
        ]
    )
    assert p.returncode == 0, p.stderr[-3000:]
    r = json.loads(out.read_text())
    assert r["env_kwargs"]["actuation"] == "antisymmetric"
    assert r["n_episodes"] == 1 and len(r["episodes"]) == 1


@pytest.mark.skipif(importlib.util.find_spec("ray") is not None, reason="ray is installed")
def test_rllib_backend_without_ray_is_a_one_line_error(runner):
    p = runner(["train.py", "--backend", "rllib", "--timesteps", "10"])
    assert p.returncode == 2 and "pip install morphgym[rllib]" in p.stderr
    assert "Traceback" not in p.stderr


def test_rl_zoo3_reads_the_hyperparameters(runner, tmp_path):
    pytest.importorskip("rl_zoo3")
    zoo_kwargs = [
        f"{k}:{v!r}" if not v[0].isdigit() else f"{k}:{v}"
        for k, v in (s.split("=") for s in SHORT)
    ]
    p = runner(
        [
            "-m",
            "rl_zoo3.train",
            "--algo",
            "ppo",
            "--env",
            "MorphingGullWing-v0",
            "--gym-packages",
            "morphgym",
            "--conf-file",
            "agents/hyperparams/ppo.yml",
            "-n",
            "128",
            "--eval-freq",
            "-1",
            "-f",
            str(tmp_path),
            "-params",
            "n_steps:64",
            "batch_size:64",
            "n_envs:1",
            "--env-kwargs",
            *zoo_kwargs,
        ]
    )
    assert p.returncode == 0, p.stderr[-3000:]
    runs = list((tmp_path / "ppo").glob("MorphingGullWing-v0_*"))
    assert runs and (runs[0] / "MorphingGullWing-v0.zip").exists()
    cfg = (runs[0] / "MorphingGullWing-v0" / "config.yml").read_text()
    # the YAML's entries reached the run (rl_zoo3's --env-kwargs replaces its env_kwargs)
    assert "log_std_init=-1.0" in cfg and "task: hold" in cfg
