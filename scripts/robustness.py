"""Robustness of the baselines: each agent on the evaluation protocol's test set under
conditions it was not designed or trained for.

Conditions (MorphingGullWing-v1, the default turns):

- ``nominal``;
- ``turbulence``: moderate Dryden turbulence (``turbulence="moderate"``);
- ``mass_inertia``: every episode's mass and inertia scaled by a factor drawn in
  0.9-1.1 (``mass_scale_range``, ``inertia_scale_range``);
- ``sensor_noise``: Gaussian noise of 0.02 (in the observation's normalised units) on
  every flight entry (``sensor_noise``);
- ``max_m4``: the other bundled aircraft, ``gull_wing_max_m4``.

The controllers are designed on the nominal vehicle; a policy (``--model NAME=PATH``)
flies on its own env id and settings, with every perturbation (turbulence, mass and
inertia scaling, sensor noise, the aircraft) as the condition sets it and the others at
their defaults (:func:`nominal`), whatever it trained with.

    python scripts/robustness.py --layout antisymmetric
    python scripts/robustness.py --agents lqr pid --model ppo=runs/x/model.zip

Writes ``--out``/robustness_{layout}.json and .md (strict success with its Wilson 95 %
interval, per agent and condition).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

CONDITIONS = {
    "nominal": {},
    "turbulence": {"turbulence": "moderate"},
    "mass_inertia": {"mass_scale_range": (0.9, 1.1), "inertia_scale_range": (0.9, 1.1)},
    "sensor_noise": {"sensor_noise": 0.02},
    "max_m4": {"aircraft": "gull_wing_max_m4"},
}


def nominal() -> dict:
    """Every kwarg a condition perturbs, at the env's default (EnvConfig's): each condition
    sets all of them, so that a policy trained under one (say, with sensor noise) is
    flown without it elsewhere."""
    import dataclasses

    from morphgym.envs.config import EnvConfig

    names = {k for kw in CONDITIONS.values() for k in kw}
    return {f.name: f.default for f in dataclasses.fields(EnvConfig) if f.name in names}


def main(argv=None) -> int:
    from agents.evaluation import clean, evaluate
    from agents.metrics import SEED_SETS

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--layout", default="antisymmetric", choices=("antisymmetric", "independent"))
    p.add_argument("--agents", nargs="*", default=["lqr", "pid"], help="controllers")
    p.add_argument("--model", action="append", default=[], metavar="NAME=PATH")
    p.add_argument("--conditions", nargs="*", default=list(CONDITIONS))
    p.add_argument("--episodes", type=int, default=SEED_SETS["test"][1])
    p.add_argument("--out", default=os.path.join(ROOT, "agents", "results", "v1"))
    a = p.parse_args(argv)
    for m in a.model:
        name, _, path = m.partition("=")
        if not name or not path.endswith(".zip") or not os.path.exists(path):
            p.error(f"--model {m!r}: expected NAME=PATH with PATH an existing SB3 .zip")
    if a.episodes < 1:
        p.error(f"--episodes {a.episodes}: must be >= 1")
    seed = SEED_SETS["test"][0]
    specs = [f"controller:{c}" for c in a.agents]
    specs += [f"model:{m.split('=', 1)[1]}" for m in a.model]
    res: dict = {}
    defaults = nominal()
    for cond in a.conditions:
        kw = {"actuation": a.layout, **defaults, **CONDITIONS[cond]}
        r = evaluate(specs, a.episodes, seed, kw, diagnostics=False)
        res[cond] = {n: {k: v[k] for k in ("strict_success_rate", "strict_success_ci95",
                                            "roll_p2p_deg", "stop_contact_episodes",
                                            "terminations", "env_id")}
                     for n, v in r.items()}  # fmt: skip
        for n, v in res[cond].items():
            lo, hi = v["strict_success_ci95"]
            print(f"{cond} {n}: strict {v['strict_success_rate']:.0%} ({lo:.0%}-{hi:.0%})",
                  flush=True)  # fmt: skip
    os.makedirs(a.out, exist_ok=True)
    cmd = "python scripts/robustness.py " + " ".join(argv if argv is not None else sys.argv[1:])
    base = os.path.join(a.out, f"robustness_{a.layout}")
    with open(base + ".json", "w") as f:
        json.dump(clean({"command": cmd.strip(), "seed": seed, "episodes": a.episodes,
                         "conditions": CONDITIONS, "results": res}), f, indent=1)  # fmt: skip
    names = list(next(iter(res.values())))
    lines = [f"Command: `{cmd.strip()}`", "", "| condition | " + " | ".join(names) + " |",
             "|---|" + "---|" * len(names)]  # fmt: skip
    for cond, r in res.items():
        cells = []
        for n in names:
            v = r[n]
            lo, hi = v["strict_success_ci95"]
            cells.append(f"{v['strict_success_rate']:.0%} ({lo:.0%}-{hi:.0%})")
        lines.append(f"| {cond} | " + " | ".join(cells) + " |")
    with open(base + ".md", "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
