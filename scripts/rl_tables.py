"""The tables of docs/rl.md, from the evaluation JSONs in agents/results/rl/.

    python scripts/rl_tables.py NAME=JSON[:RUN_DIR] ...

Each JSON is an ``eval.py --json`` output (one agent, or several keyed by name); a run's
``timing.yml`` beside it, when present, gives the steps and the wall clock of training.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

import yaml

COLS = (
    ("strict", lambda r: f"{r['strict_success_rate']:.0%} ({_ci(r)})"),
    ("roll p-p deg", lambda r: _f(r.get("roll_p2p_deg"), 1)),
    ("pitch p-p deg", lambda r: _f(r.get("pitch_p2p_deg"), 2)),
    ("peak roll deg", lambda r: _f(r.get("peak_roll_deg"), 0)),
    ("gull at limit s", lambda r: _f(r.get("gull_saturated_s"), 1)),
    ("eps at stop", lambda r: str(r.get("stop_contact_episodes", "-"))),
    ("overshoot deg", lambda r: _f(r.get("heading_overshoot_deg"), 1)),
    ("settle s", lambda r: _f(r.get("settling_time_s"), 1)),
)


def _f(v, nd):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{nd}f}"


def _ci(r):
    lo, hi = r["strict_success_ci95"]
    return f"{lo:.0%}-{hi:.0%}"


def load(path: str) -> dict:
    """{agent name: result} of an eval.py JSON."""
    with open(path) as f:
        d = json.load(f)
    if "strict_success_rate" in d:
        return {d.get("agent", os.path.basename(path)): d}
    return {k: v for k, v in d.items() if isinstance(v, dict) and "strict_success_rate" in v}


def table(rows: list[tuple[str, dict, str]]) -> str:
    head = ["agent", *[c for c, _ in COLS], "training"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, r, train in rows:
        out.append("| " + " | ".join([name, *[f(r) for _, f in COLS], train]) + " |")
    return "\n".join(out)


def training(run_dir: str | None) -> str:
    if not run_dir:
        return "-"
    p = os.path.join(run_dir, "timing.yml")
    if not os.path.exists(p):
        return "-"
    with open(p) as f:
        t = yaml.safe_load(f) or []
    steps = t[-1]["total_steps"]
    wall = sum(x["wall_s"] for x in t)
    return f"{steps / 1e6:.2f}M steps, {wall / 60:.0f} min"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("files", nargs="+", metavar="NAME=JSON[:RUN_DIR]",
                   help="the table's rows in order: a name, an eval.py JSON and optionally "
                   "the run directory whose timing.yml gives the training")  # fmt: skip
    a = p.parse_args(argv)
    rows = []
    for item in a.files:
        name, sep, rest = item.partition("=")
        path, _, run = rest.partition(":")
        if not sep or not name or not os.path.isfile(path):
            p.error(f"{item!r}: expected NAME=JSON[:RUN_DIR] with JSON an existing eval.py file")
        if run and not os.path.isdir(run):
            p.error(f"{item!r}: RUN_DIR {run!r} is not a directory")
        res = load(path)
        key = name if name in res else next(iter(res))
        rows.append((name, res[key], training(run or None)))
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
