"""Learning curves of train.py runs: strict success and return against env steps.

Every ``--every`` env steps, each run's checkpoint (``checkpoints/model_N_steps.zip``
with its frozen VecNormalize statistics) is flown deterministically over a seed set of
the evaluation protocol (``validation`` by default: seeds 1000.., 20 episodes) on the
run's own env; its strict success and mean return are plotted against N beside the
training episodes' own figures, which train.py logs to TensorBoard (``morph/success``
over the last 20 training episodes, with exploration noise, and ``rollout/ep_rew_mean``).
The checkpoint figures are written back as TensorBoard scalars too
(``checkpoint_eval/strict_success`` and ``checkpoint_eval/return`` under each run's
``tb/checkpoint_eval``), and every evaluated checkpoint is cached in the JSON, so a
second call evaluates only what is new.

Example::

    python scripts/learning_curves.py --run s0=runs/ppo_s0 --run s1=runs/ppo_s1 \\
        --png docs/figures/learning_ppo.png --json docs/data/learning/ppo.json
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import re
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def checkpoints(run: str, every: int) -> list[tuple[int, str]]:
    """(steps, path) of the run's checkpoints nearest each multiple of ``every``, and the
    final model.zip (at its own step count, from timing.yml when present)."""
    found = []
    for p in glob.glob(os.path.join(run, "checkpoints", "model_*_steps.zip")):
        m = re.search(r"model_(\d+)_steps\.zip$", p)
        if m:
            found.append((int(m.group(1)), p))
    found.sort()
    picked: dict[int, tuple[int, str]] = {}
    for n, p in found:
        k = int(round(n / every))
        if k >= 1 and (k not in picked or abs(n - k * every) < abs(picked[k][0] - k * every)):
            picked[k] = (n, p)
    out = [picked[k] for k in sorted(picked)]
    final = os.path.join(run, "model.zip")
    if os.path.exists(final):
        n_final = _final_steps(run) or (out[-1][0] if out else 0)
        if not out or n_final > out[-1][0]:
            out.append((n_final, final))
    return out


def _final_steps(run: str) -> int | None:
    import yaml

    path = os.path.join(run, "timing.yml")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        rows = yaml.safe_load(f) or []
    return int(rows[-1]["total_steps"]) if rows else None


def tb_scalars(run: str, tags: tuple[str, ...]) -> dict[str, list[tuple[int, float]]]:
    """The run's TensorBoard scalars of ``tags`` as {tag: [(step, value)]} (all event
    files under tb/, the checkpoint_eval ones excluded)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out: dict[str, list[tuple[int, float]]] = {t: [] for t in tags}
    for d in sorted(glob.glob(os.path.join(run, "tb", "*"))):
        if not os.path.isdir(d) or os.path.basename(d) == "checkpoint_eval":
            continue
        ea = EventAccumulator(d, size_guidance={"scalars": 0})
        ea.Reload()
        have = set(ea.Tags().get("scalars", []))
        for t in tags:
            if t in have:
                out[t] += [(int(e.step), float(e.value)) for e in ea.Scalars(t)]
    for t in tags:
        out[t].sort()
    return out


def evaluate_checkpoint(path: str, seed: int, episodes: int) -> dict:
    from agents.evaluation import evaluate

    res = next(iter(evaluate([f"model:{path}"], episodes, seed, {}, diagnostics=False).values()))
    return {
        "strict_success_rate": res["strict_success_rate"],
        "strict_successes": res["strict_successes"],
        "return": res["return"],
        "episodes": episodes,
        "seed": seed,
    }


def write_tb(run: str, rows: list[dict]) -> None:
    from torch.utils.tensorboard import SummaryWriter

    d = os.path.join(run, "tb", "checkpoint_eval")
    for old in glob.glob(os.path.join(d, "events.*")):
        os.remove(old)
    w = SummaryWriter(d)
    for r in rows:
        w.add_scalar("checkpoint_eval/strict_success", r["strict_success_rate"], r["steps"])
        w.add_scalar("checkpoint_eval/return", r["return"], r["steps"])
    w.close()


def plot(data: dict, path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from morphgym.envs.quality import wilson

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (name, d) in enumerate(data["runs"].items()):
        c = colors[i % len(colors)]
        rows = d["checkpoints"]
        x = np.array([r["steps"] for r in rows]) / 1e6
        s = np.array([r["strict_success_rate"] for r in rows])
        if len(x):
            n = rows[0]["episodes"]
            lo_hi = np.array([wilson(int(round(v * n)), n) for v in s])
            a1.fill_between(x, lo_hi[:, 0], lo_hi[:, 1], color=c, alpha=0.12, lw=0)
            a1.plot(x, s, "o-", color=c, label=f"{name}: checkpoints, deterministic")
            a2.plot(x, [r["return"] for r in rows], "o-", color=c, label=f"{name}: checkpoints")
        tr = d.get("train", {})
        if tr.get("morph/success"):
            st, v = zip(*tr["morph/success"], strict=True)
            a1.plot(np.array(st) / 1e6, v, "-", color=c, alpha=0.35, lw=1,
                    label=f"{name}: training episodes (last 20)")  # fmt: skip
        if tr.get("rollout/ep_rew_mean"):
            st, v = zip(*tr["rollout/ep_rew_mean"], strict=True)
            a2.plot(np.array(st) / 1e6, v, "-", color=c, alpha=0.35, lw=1,
                    label=f"{name}: training episodes")  # fmt: skip
    a1.axhline(0.9, color="k", ls=":", lw=1)
    a1.set_xlabel("env steps (millions)")
    a1.set_ylabel("strict success")
    a1.set_ylim(-0.02, 1.02)
    a1.set_title(f"strict success ({data['seed_set']} seeds, {data['episodes']} episodes; "
                 "band: Wilson 95 %)", fontsize=9)  # fmt: skip
    a2.set_xlabel("env steps (millions)")
    a2.set_ylabel("episode return")
    a2.set_title("return", fontsize=9)
    a1.legend(fontsize=6, loc="lower right")
    a2.legend(fontsize=6, loc="lower right")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    from agents.metrics import SEED_SETS

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", action="append", required=True, metavar="NAME=DIR",
                   help="a train.py run directory; repeatable")  # fmt: skip
    p.add_argument("--every", type=int, default=250_000, help="env steps between points")
    p.add_argument("--seed-set", choices=sorted(SEED_SETS), default="validation")
    p.add_argument("--episodes", type=int, default=None, help="default: the seed set's")
    p.add_argument("--json", required=True, help="results (and the cache of evaluations)")
    p.add_argument("--png", default=None, help="the figure")
    p.add_argument("--title", default="learning curves")
    p.add_argument("--no-tb", action="store_true", help="don't write TensorBoard scalars")
    a = p.parse_args(argv)
    if a.every < 1:
        p.error(f"--every {a.every}: must be >= 1")
    runs = {}
    for item in a.run:
        name, sep, d = item.partition("=")
        if not sep or not name or not os.path.isdir(d):
            p.error(f"--run {item!r}: expected NAME=DIR with DIR a run directory")
        runs[name] = d
    seed, n_default = SEED_SETS[a.seed_set]
    episodes = n_default if a.episodes is None else a.episodes
    if episodes < 1:
        p.error(f"--episodes {episodes}: must be >= 1")
    cache = {}
    if os.path.exists(a.json):
        with open(a.json) as f:
            old = json.load(f)
        if old.get("seed_set") == a.seed_set and old.get("episodes") == episodes:
            cache = old.get("runs", {})
    data = {"seed_set": a.seed_set, "episodes": episodes, "every": a.every, "runs": {}}
    for name, d in runs.items():
        done = {r["path"]: r for r in cache.get(name, {}).get("checkpoints", [])}
        rows = []
        for steps, path in checkpoints(d, a.every):
            rel = os.path.relpath(path, d)
            r = done.get(rel)
            if r is None:
                r = {"steps": steps, "path": rel, **evaluate_checkpoint(path, seed, episodes)}
                print(f"{name} {steps:>9d} steps: strict {r['strict_success_rate']:.0%}, "
                      f"return {r['return']:.1f}", flush=True)  # fmt: skip
            rows.append(r)
        train = tb_scalars(d, ("morph/success", "rollout/ep_rew_mean"))
        data["runs"][name] = {"dir": d, "checkpoints": rows, "train": train}
        if not a.no_tb and rows:
            write_tb(d, rows)
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        with open(a.json, "w") as f:
            json.dump(data, f, indent=1)
    if a.png:
        plot(data, a.png, a.title)
    return 0


if __name__ == "__main__":
    sys.exit(main())
