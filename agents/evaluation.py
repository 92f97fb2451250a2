"""Evaluation of saved policies and classical controllers: the logic behind eval.py.

Episode i of an agent is reset with seed ``seed + i``, so every agent meets the same
episodes. :func:`evaluate` flies each agent and aggregates its episodes
(:func:`agents.metrics.aggregate`); :func:`print_table` prints the comparison with the
columns of :data:`COLUMNS`; :func:`plot_episode` draws one episode's figure.
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

DEFAULT_ENV = "MorphingGullWing-v1"
COLUMNS = (
    ("env_id", "env", "{}"),
    ("strict_success_rate", "strict", "{:.0%}"),
    ("strict_success_ci95", "95% CI", "ci"),
    ("success_rate", "env success", "{:.0%}"),
    ("roll_p2p_deg", "roll p-p deg", "{:.1f}"),
    ("pitch_p2p_deg", "pitch p-p deg", "{:.1f}"),
    ("bank_rmse_deg", "bank RMSE deg", "{:.1f}"),
    ("peak_roll_deg", "peak roll deg", "{:.0f}"),
    ("stop_contact_episodes", "eps at stop", "{:d}"),
    ("stop_contacts_per_episode", "stops/ep", "{:.1f}"),
    ("anti_cmd_rate_rms_deg_s", "anti rate RMS deg/s", "{:.1f}"),
    ("gull_travel_deg", "gull travel deg", "{:.0f}"),
    ("gull_saturated_s", "gull at limit s", "{:.1f}"),
    ("heading_overshoot_deg", "overshoot deg", "{:.1f}"),
    ("settling_time_s", "settle s", "{:.1f}"),
    ("peak_beta_deg", "peak beta deg", "{:.2f}"),
    ("adverse_roll_deg", "adverse roll deg", "{:.2f}"),
    ("peak_M4_roll_Nm", "peak|M4x| Nm", "{:.1f}"),
    ("peak_aero_roll_Nm", "peak|Lx| Nm", "{:.1f}"),
)


def parse_env_kwargs(items):
    from agents.config import parse_kv

    return parse_kv(items, "--env-kwargs")


def make_agent(spec: str, env):
    """'controller:NAME' or 'model:PATH' -> (name, agent with reset/__call__)."""
    kind, _, what = spec.partition(":")
    if kind == "controller":
        from agents.controllers import make_controller

        return what, make_controller(what, env)
    from agents.policies import SB3Policy

    p = SB3Policy(what, env=env)  # checked against the env before any step
    return p.name, p


def run_episodes(agent, env, episodes: int, seed: int, record: int = 0, options=None):
    """Episodes seeded seed, seed+1, ...: (per-episode summaries, recorded episodes).

    The first ``record`` episodes keep their time series and ``History`` for plots."""
    from agents.metrics import EpisodeTracker, flight_quality

    summaries, recorded = [], []
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i, options=options)
        agent.reset(obs, info)
        tr = EpisodeTracker(record=i < record)
        done = False
        while not done:
            obs, r, term, trunc, info = env.step(agent(obs, info))
            tr.add(info, r)
            done = term or trunc
        s = tr.summary()
        s.update(flight_quality(env, bool(term)))
        s["seed"] = seed + i
        summaries.append(s)
        if i < record:
            recorded.append((tr.series, env.unwrapped.history()))
    return summaries, recorded


def fmt_row(name, agg):
    cells = [name]
    for key, _, f in COLUMNS:
        v = agg.get(key)
        if f == "ci":
            cells.append("-" if v is None else f"{v[0]:.0%}-{v[1]:.0%}")
        elif isinstance(v, str):  # a group's "mean +- std"
            cells.append(v)
        else:
            bad = v is None or (isinstance(v, float) and math.isnan(v))
            if not bad and f == "{:d}" and isinstance(v, float):  # a group's mean count
                f = "{:.1f}"
            cells.append("-" if bad else f.format(v))
    return cells


def group_row(results: dict, names: list[str]) -> dict:
    """A learned row over training seeds: each seed's strict success is one sample; the
    row gives mean +- std over the seeds (episodes are not pooled across seeds)."""
    rates = np.array([results[n]["strict_success_rate"] for n in names], float)
    sd = float(rates.std(ddof=1)) if len(rates) > 1 else 0.0
    row = {
        "strict_success_rate": f"{rates.mean():.0%} +- {sd:.0%}",
        "per_seed_strict_success": rates.tolist(),
        "members": names,
    }
    for key, _, f in COLUMNS:
        if key in row or f == "ci":
            continue
        vals = [results[n].get(key, math.nan) for n in names]
        if any(isinstance(x, str) for x in vals):  # a text column (the env id)
            row[key] = ", ".join(sorted({str(x) for x in vals}))
            continue
        v = np.array(vals, float)
        v = v[np.isfinite(v)]
        if v.size:
            row[key] = float(v.mean())
    return row


def print_table(rows, file=sys.stdout):
    head = ["agent"] + [h for _, h, _ in COLUMNS]
    cells = [head] + rows
    w = [max(len(r[j]) for r in cells) for j in range(len(head))]
    for k, r in enumerate(cells):
        print("  ".join(c.rjust(w[j]) if j else c.ljust(w[j]) for j, c in enumerate(r)), file=file)
        if k == 0:
            print("  ".join("-" * x for x in w), file=file)


def plot_episode(series, hist, path, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    deg = np.degrees
    t = np.asarray(series["t"])
    fig = plt.figure(figsize=(14, 10))
    ax = [fig.add_subplot(3, 3, k) for k in range(1, 8)]
    ax[0].plot(t, deg(series["roll"]))
    ax[0].set_ylabel("roll (deg)")
    ax[1].plot(t, deg(np.unwrap(series["heading"])), label="heading")
    ax[1].plot(t, deg(np.unwrap(series["psi_ref"])), "--", label="reference")
    ax[1].set_ylabel("heading (deg)")
    ax[1].legend()
    ax[2].plot(t, deg(series["beta"]))
    ax[2].set_ylabel("sideslip beta (deg)")
    ax[3].plot(t, deg(series["alpha"]))
    ax[3].set_ylabel("alpha (deg)")
    names = list(hist.morph_names)
    th = hist.t - hist.t[0]
    for j, n in enumerate(names):
        if n.startswith("gull"):
            (line,) = ax[4].plot(th, deg(hist.q[:, j]), label=n)
            ax[4].plot(th, deg(hist.q_cmd[:, j]), ":", color=line.get_color(),
                       label=f"{n} command")  # fmt: skip
    ax[4].set_ylabel("gull angle (deg)")
    ax[4].legend(fontsize=7)
    ax[5].plot(t, series["M4_x"], label="M4 (morphing)")
    ax[5].plot(t, series["M_aero_x"], label="aerodynamic")
    ax[5].set_ylabel("roll moment (N m)")
    ax[5].legend()
    for a in ax[:6]:
        a.set_xlabel("t (s)")
        a.grid(alpha=0.3)
    ax[6].remove()
    a3 = fig.add_subplot(3, 3, (7, 9), projection="3d")
    R = hist.R_e
    a3.plot(R[:, 1], R[:, 0], -R[:, 2])
    a3.set_xlabel("east (m)")
    a3.set_ylabel("north (m)")
    a3.set_zlabel("altitude (m)")
    a3.set_title("trajectory")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def evaluate(specs, episodes, seed, env_kwargs, diagnostics=True, plots=None, record=1,
             env_id=None):  # fmt: skip
    """Evaluate every agent of ``specs``; returns {name: result dict}.

    ``env_id``: the registered env to fly on; None: a model's own (its sidecar's) and
    :data:`DEFAULT_ENV` for a controller."""
    import gymnasium as gym

    import morphgym  # noqa: F401
    from agents.metrics import aggregate, protocol_criterion

    results = {}
    for spec in specs:
        kw = {}
        eid = DEFAULT_ENV if env_id is None else env_id
        if spec.startswith("model:"):
            from agents.policies import sidecars

            side = sidecars(spec[len("model:") :])[1]
            kw.update(side["env_kwargs"])
            if env_id is None:
                eid = side.get("env_id", "MorphingGullWing-v0")
        kw.update(env_kwargs)
        kw["step_diagnostics"] = diagnostics
        env = gym.make(eid, **kw)
        name, agent = make_agent(spec, env)
        diffs = getattr(agent, "env_differences", None) or []
        if diffs:  # allowed (what an evaluation is for), and said
            print(f"{name}: evaluated on env settings other than its training's: "
                  f"{'; '.join(diffs)}", flush=True)  # fmt: skip
        t0 = time.time()
        eps, rec = run_episodes(agent, env, episodes, seed, record if plots else 0)
        wall = time.time() - t0
        agg = aggregate(eps)
        agg.update(
            {
                "agent": name,
                "env_id": eid,
                "env_kwargs": {k: v for k, v in kw.items()},
                "seed": seed,
                "wall_s": round(wall, 1),
                "env_differences": diffs,
                "criterion": protocol_criterion(env).describe(),
                "kind": spec.partition(":")[0],
                "episodes": eps,
            }
        )
        results[name] = agg
        if plots:
            os.makedirs(plots, exist_ok=True)
            for i, (series, hist) in enumerate(rec):
                sign = eps[i]["turn_sign"]
                plot_episode(
                    series,
                    hist,
                    os.path.join(plots, f"{name}_ep{i}.png"),
                    f"{name}, episode seed {seed + i} (turn sign {sign:+.0f})",
                )
        env.close()
    return results


def clean(x):
    """JSON-safe: NaN and inf become null, numpy scalars plain numbers."""
    if isinstance(x, dict):
        return {str(k): clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [clean(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
