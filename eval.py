"""Evaluate saved policies and classical controllers on MorphingGullWing (v1 by default).

Examples::

    python eval.py --controller pid --episodes 20 --env-kwargs actuation=antisymmetric
    python eval.py --model agents/pretrained/ppo_antisymmetric.zip --episodes 100 \\
        --json out/ppo.json --plots out/ppo
    python eval.py --controller shaped --controller pid --episodes 10   # several at once

Episode i is reset with seed ``--seed + i``, so every controller meets the same
episodes. The table's columns are defined in agents/metrics.py: success rate,
heading RMSE (deg), time to within 5 deg of the target (s, over the episodes
that get there), altitude loss (m), peak sideslip (deg), adverse roll (deg, the
largest roll opposite to the turn in its first 2 s) and the peak |M4| against
the peak aerodynamic roll moment (N m).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from agents.controllers import CONTROLLERS
from agents.evaluation import (  # noqa: F401  (re-exported: eval.fmt_row etc.)
    COLUMNS,
    DEFAULT_ENV,
    clean,
    evaluate,
    fmt_row,
    group_row,
    make_agent,
    parse_env_kwargs,
    plot_episode,
    print_table,
    run_episodes,
)
from agents.metrics import SEED_SETS


def build_parser():
    p = argparse.ArgumentParser(
        prog="eval.py",
        description="Evaluate saved SB3 policies and/or classical controllers on "
        "MorphingGullWing-v0 over seeded episodes; prints the comparison table.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument(
        "--model",
        action="append",
        default=[],
        metavar="PATH",
        help="an SB3 .zip (train.py run or agents/pretrained); repeatable",
    )
    p.add_argument(
        "--controller",
        action="append",
        default=[],
        metavar="NAME",
        help=f"a classical controller: {', '.join(CONTROLLERS)}; repeatable",
    )
    p.add_argument("--episodes", type=int, default=None,
                   help="episodes per agent (default: the seed set's, else 10)")  # fmt: skip
    p.add_argument("--seed", type=int, default=None,
                   help="episode i is reset with seed + i (default: the seed set's, "
                   "else 0)")  # fmt: skip
    p.add_argument(
        "--seed-set",
        choices=sorted(SEED_SETS),
        default=None,
        help="the protocol's seed sets: validation (1000.., 20 episodes, for tuning) or "
        "test (100000.., 100 episodes, reported only)",
    )
    p.add_argument("--env", default=None, metavar="ID",
                   help=f"registered env id (default: a model's own, {DEFAULT_ENV} for a "
                   "controller)")  # fmt: skip
    p.add_argument("--group", default=None, metavar="NAME",
                   help="also print one row NAME over all --model rows (training seeds): "
                   "mean +- std of their strict success")  # fmt: skip
    p.add_argument(
        "--env-kwargs",
        nargs="*",
        metavar="KEY=VALUE",
        help="env kwargs (over a model's own), e.g. actuation=antisymmetric heading_change_deg=90",
    )
    p.add_argument("--json", default=None, metavar="FILE", help="write the results as JSON")
    p.add_argument("--plots", default=None, metavar="DIR", help="write per-episode figures")
    p.add_argument("--plot-episodes", type=int, default=1, help="episodes per agent to plot")
    p.add_argument(
        "--no-diagnostics",
        action="store_true",
        help="run without the env's M1-M4 diagnostics (faster; no M4 columns)",
    )
    return p


def main(argv=None) -> int:
    p = build_parser()
    a = p.parse_args(argv)
    from agents.controllers import CONTROLLERS

    if not a.model and not a.controller:
        p.error("give at least one --model PATH or --controller NAME")
    for c in a.controller:
        if c not in CONTROLLERS:
            p.error(f"--controller {c!r}: allowed: {', '.join(CONTROLLERS)}")
    for m in a.model:
        if not (m.endswith(".zip") and os.path.exists(m)):
            p.error(f"--model {m!r}: no such .zip file")
    s0, n0 = SEED_SETS[a.seed_set] if a.seed_set else (0, 10)
    a.seed = s0 if a.seed is None else a.seed
    a.episodes = n0 if a.episodes is None else a.episodes
    if a.episodes < 1:
        p.error(f"--episodes {a.episodes}: must be >= 1")
    try:
        env_kwargs = parse_env_kwargs(a.env_kwargs)
        specs = [f"model:{m}" for m in a.model] + [f"controller:{c}" for c in a.controller]
        res = evaluate(specs, a.episodes, a.seed, env_kwargs, not a.no_diagnostics, a.plots,
                       a.plot_episodes, a.env)  # fmt: skip
    except ValueError as e:
        p.error(str(e))
    crit = "; ".join(sorted({r["criterion"] for r in res.values()}))
    print(f"{a.episodes} episodes per agent, seeds {a.seed}..{a.seed + a.episodes - 1}; "
          f"env {', '.join(sorted({r['env_id'] for r in res.values()}))}; strict success "
          f"{crit}")  # fmt: skip
    rows = [fmt_row(n, r) for n, r in res.items()]
    if a.group:
        members = [n for n, r in res.items() if r.get("kind") == "model"]
        if members:
            res[a.group] = group_row(res, members)
            rows.append(fmt_row(f"{a.group} (mean +- std over {len(members)})", res[a.group]))
    print_table(rows)
    if a.json:
        out = res if len(res) > 1 else next(iter(res.values()))
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        with open(a.json, "w") as f:
            json.dump(clean(out), f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
