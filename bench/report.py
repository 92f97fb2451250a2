"""Write docs/performance.md from the benchmarks' JSON files.

    python bench/report.py [--out docs/performance.md] [--bench-dir out]
                           [--results bench/results]

``make bench`` runs it last, after ``bench/vlm.py``, ``bench/sim.py`` and ``bench/env.py``
have written ``out/bench_{vlm,sim,env}.json``. For each benchmark the newest file is used
among those in ``--bench-dir`` (``bench_env.json``, ``bench_vlm.json``, ``bench_sim.json``;
the memory and cold-start figures from ``bench_env.json``'s ``memory`` and ``cold_start``
entries, written by ``bench/env.py --memory STEPS --cold WORKERS``) and the committed
runs in ``--results`` (``env.json``, ``vlm.json``, ``sim.json``, ``memory_*.json``,
``cold_start_*.json``); on the same day the one in ``--bench-dir`` wins. A benchmark with
no file keeps the figures recorded below (``RECORDED_*``), with their date and machine.

Every figure is printed with its date and machine:

- date: the file's own ``date`` entry if it has one; else, for a committed file that is
  unchanged in the work tree, the date of its last commit; else its modification time;
- machine: the file's own ``machine`` entry if it has one; else, for a file in
  ``--bench-dir`` (written by ``make bench`` just before, on this machine), this
  machine's description; else the note in ``MACHINES``.

Only the standard library is used: the page can be written without the benchmarks'
dependencies.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import subprocess
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# where the committed results were measured (their JSON does not record it)
DEV_MACHINE = "the project's shared 2-vCPU development machine (Linux; not recorded in the file)"
DEV = "the shared 2-vCPU development machine"
MACHINES = {
    "env.json": DEV_MACHINE,
    "memory_1M.json": DEV_MACHINE,
    "cold_start_4.json": DEV_MACHINE,
    "warmup_stages.json": "the project's 2-core development machine, idle (Linux)",
}

# floors and targets of the env's speed, steps/s at default settings
FLOORS = {"default_plain": (5_000, 10_000), "batched_64": (15_000, 30_000)}

# The figures of benchmarks that have no JSON file yet, as they were measured.
LOADED_2026_12_17 = (
    "2026-12-17",
    f"{DEV}, about 4x oversubscribed by other jobs "
    "(load average 7-9): every time is 2-10x the quiet machine's",
)
VLM_NOTE = """\
Three runs of three interleaved rounds each, best per run, ranges over the runs
(AeroSandbox 4.2.10 in the same run). AeroSandbox suffers more from the load than the
lattice, so the speed ratios are higher than on a quiet machine."""
VLM_ROWS = (
    ("", "240 panels", "1600 panels"),
    ("(a) full solve (geometry + AIC + LU + induced velocities + loads)", "2.38-2.48 ms",
     "246-342 ms"),
    ("of which AIC / LU / induced-velocity matrices", "0.34-0.37 / 0.96-0.97 / 0.45-0.48 ms",
     "26-49 / 145-162 / 51-67 ms"),
    ("(d) public `wind_tunnel()` call, new alpha (new wake direction) each call, mesh and "
     "pose from its cache", "2.56-2.70 ms", "241-329 ms"),
    ("(e) public `wind_tunnel()` call, alpha sweep with body-fixed legs (factored lattice "
     "from its cache)", "238-239 us", "30-38 ms"),
    ("(c) cached re-solve (new freestream and rates, same geometry)", "126-129 us",
     "33-35 ms"),
    ("AeroSandbox VortexLatticeMethod, public call (same wing, mesh, freestream legs), "
     "defaults", "242-347 ms", "3409-4770 ms"),
    ("same, on one BLAS thread (its faster setting here)", "124-185 ms", "3210-3901 ms"),
    ("speed ratio, public calls (d), against AeroSandbox's faster setting",
     "46-72x (target 30x)", "12-13x (target 10x)"),
    ("speed ratio, full solve (a), against the same", "50-76x", "9.4-16x"),
    ("AIC assembly", "5.8-6.5 ns/entry (target 10)", "10-19 ns/entry"),
)  # fmt: skip
VLM_AFTER = """\
Against AeroSandbox at its defaults the public call is 95-129x (240) and 13-15x (1600)
faster. CL agrees with AeroSandbox to 2.4e-5 (240) and 4.0e-5 (1600).

On the same machine when quiet (2026-12-14, the code of that day, with thread variables
set): full solve 0.74 ms and 58.1 ms, AeroSandbox 22.8 ms and 895 ms, ratio 30.8x
(29.8-38x over runs) and 15.4x."""
SIM_NOTE = """\
Three runs, best of 2 (turn) and 5 (RK4) per run, ranges over the runs. The third column:
the same machine when quiet (2026-12-14, the code and vehicle of that day, with thread
variables set)."""
SIM_ROWS = (
    ("", "loaded machine", "quiet machine, 2026-12-14", "target"),
    ("60 s asymmetric turn, mesh paper (245 panels), RK-Merson rtol 1e-6",
     "10.8-12.0 s wall, 1841 steps, 22 rejected, 9895 RHS evaluations, 489 lattice builds",
     "0.96-1.03 s, 1998 steps", "<= 1.5 s (paper: ~90 s CPU)"),
    ("fixed-step RK4 (compiled path), mesh coarse (148 panels), dt 10 ms, outputs every "
     "50 ms, 30 s of the same manoeuvre",
     "320-486 ms wall: 62-94x real time, 14 lattice bases built",
     "47.5-52.5 ms: 571-632x (aero moments within 2.1e-4 of RK-Merson)", ">= 500x"),
    ("same, dt 25 ms", "", "32 ms: 932x, 11 bases (aero moments within 2.3e-3)", ""),
    ("same, dt 5 ms", "", "74 ms: 403x", ""),
    ("`sim.step(dt=0.02)`, mesh coarse, shape held / both gulls moving",
     "0.94-1.52 / 1.89-2.83 ms per call", "0.10 / 0.20 ms", ""),
)  # fmt: skip
SIM_AFTER = """\
The loaded figures are about 10x the quiet ones for every row: they say how the code
shares a busy machine, not what it does alone; the step and evaluation counts are exact.
On the quiet machine `sim.step` at a 20 ms control step runs 90-200x real time, far below
what `run` reaches (the Python around the compiled calls: input validation, command
handling, the new State)."""
SPREAD_NOTE = f"""\
Seven runs of `bench/env.py` on 2026-12-18, on {DEV} and the code of that day (the median
rounds of each run; the machine's speed drifts by up to 2x from one second to the
next):"""
SPREAD_ROWS = (
    ("loop", "median rounds over 7 runs", "slowest single round"),
    ("one env, default", "5,520-8,885", "4,624"),
    ("one env, `step_diagnostics=True`", "4,340-6,959", ""),
    ("batched, N = 64, default", "18,997-24,991", "15,991"),
    ("batched, N = 64, `step_diagnostics=True`", "14,268-18,059", ""),
    ("Pendulum-v1, same rounds", "6,171-10,567", ""),
    ('one env, `aero="exact"`', "131-240", ""),
)
SPREAD_AFTER = """\
At default settings one env was above 5,000 steps/s and the batched env above 15,000 in
all seven runs; the slowest rounds fell in the machine's slow phases, where Pendulum-v1
fell to 6,171-6,472. With `step_diagnostics=True` one env was above 5,000 in 6 of 7 runs,
the batched env above 15,000 in 5 of 7."""
RECORDED_COLD_NOTE = (
    "`python -m morphgym.warmup --recompile` (all seven stages, in two processes) took 90 s "
    "on the same machine, idle (2026-12-24; `bench/results/warmup_two_processes.txt`), "
    "against 158 s for its stages in turn."
)
# as reported for a 2-core machine, not re-measured here
PEERS = (
    ("jsbgym", "~8,700", "table-lookup aerodynamic coefficients, rigid aircraft"),
    ("gym-pybullet-drones", "~3,900", "quadrotors in PyBullet"),
    ("PyFlyt fixed-wing", "~800", ""),
    ("PyFly", "~260", ""),
)


@dataclass
class Source:
    """One benchmark's figures and where they come from."""

    path: Path
    data: dict
    date: str
    machine: str
    fresh: bool  # written in --bench-dir (by make bench)


def _git(*args: str) -> str:
    try:
        r = subprocess.run(
            ["git", "-C", str(ROOT), *args], capture_output=True, text=True, timeout=30
        )
    except (OSError, subprocess.SubprocessError):
        return ""
    return r.stdout.strip() if r.returncode == 0 else ""


def file_date(path: Path, data: dict) -> str:
    """The date of the figures in ``path`` (YYYY-MM-DD)."""
    if isinstance(data.get("date"), str):
        return data["date"][:10]
    rel = os.path.relpath(path, ROOT)
    if not rel.startswith("..") and not _git("status", "--porcelain", "--", rel):
        d = _git("log", "-1", "--format=%cd", "--date=format:%Y-%m-%d", "--", rel)
        if d:
            return d
    return dt.datetime.fromtimestamp(path.stat().st_mtime, dt.UTC).strftime("%Y-%m-%d")


def this_machine() -> str:
    """CPU model and count, OS and Python of the machine running this script."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    text = (
        f"{model}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}"
    )
    if hasattr(os, "getloadavg"):
        text += f" (15-min load average {os.getloadavg()[2]:.1f} when this page was written)"
    return text


def load(path: Path, fresh: bool, key: str | None = None) -> Source | None:
    """The figures in ``path`` (its entry ``key`` if given), or None."""
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if key is not None:
        data = data.get(key)
    if not isinstance(data, dict) or not data:
        return None
    top = json.loads(path.read_text())
    if isinstance(top.get("machine"), str):
        machine = top["machine"]
    elif fresh:
        machine = this_machine()
    else:
        machine = MACHINES.get(path.name, DEV_MACHINE)
    return Source(path, data, file_date(path, top), machine, fresh)


def newest(*cands: Source | None) -> Source | None:
    """The newest source (by date; on the same day the fresh one)."""
    found = [c for c in cands if c is not None]
    return max(found, key=lambda s: (s.date, s.fresh), default=None)


def find_sources(bench_dir: Path, results: Path) -> dict[str, Source | None]:
    """Each benchmark's newest source: env, memory, cold, vlm, sim."""
    env_out = bench_dir / "bench_env.json"
    src = {
        "env": newest(load(env_out, True), load(results / "env.json", False)),
        "memory": newest(
            load(env_out, True, "memory"),
            *(load(p, False) for p in sorted(results.glob("memory_*.json"))),
        ),
        "cold": newest(
            load(env_out, True, "cold_start"),
            *(load(p, False) for p in sorted(results.glob("cold_start_*.json"))),
        ),
        # python -m morphgym.warmup --recompile --times --json bench/results/warmup_stages.json
        "stages": load(results / "warmup_stages.json", False),
    }
    for name in ("vlm", "sim"):
        src[name] = newest(
            load(bench_dir / f"bench_{name}.json", True), load(results / f"{name}.json", False)
        )
    return src


def table(rows) -> list[str]:
    """A Markdown table, the first row its header."""
    out = ["| " + " | ".join(rows[0]) + " |", "|" + " --- |" * len(rows[0])]
    return out + ["| " + " | ".join(r) + " |" for r in rows[1:]]


def n0(x) -> str:
    """A count or rate with thousands separators."""
    return "-" if x is None else f"{x:,.0f}"


def g(x, nd: int = 2) -> str:
    """A figure to ``nd`` decimals."""
    return "-" if x is None else f"{x:.{nd}f}"


def rel(src: Source) -> str:
    return os.path.relpath(src.path, ROOT)


def dated(src: Source, word: str = "Measured") -> str:
    return f"{word} {src.date} on {src.machine}; `{rel(src)}`."


def section_env(s: Source) -> list[str]:
    d = s.data
    rounds = d.get("rounds", "R")
    per = d.get("default_plain", {}).get("steps")
    counts = []
    if isinstance(rounds, int) and rounds > 0:
        one, bat = d.get("default_plain", {}), d.get("batched_64", {})
        pend = d.get("pendulum", {})
        if one.get("steps"):
            counts.append(f"{n0(one['steps'] / rounds)} steps of one env (each setting)")
        if bat.get("vector_steps") and bat.get("steps"):
            counts.append(
                f"{n0(bat['vector_steps'] / rounds)} vector steps of {bat.get('num_envs', 64)} "
                f"envs ({n0(bat['steps'] / rounds)} env steps, each setting)"
            )
        if pend.get("steps"):
            counts.append(f"{n0(pend['steps'] / rounds)} Pendulum-v1 steps")
    out = [
        "## The environment (`bench/env.py`)",
        "",
        dated(s) + load_note(d),
        "",
        "Default settings, one process, a fresh random action at every step (the wings move "
        "all the time), the default tabulated aero; episodes end and restart throughout. "
        f"Each loop runs in {rounds} rounds taken in turn"
        + (f" ({n0(per)} single-env steps in all)" if per else "")
        + (f"; per round {', '.join(counts)}" if counts else "")
        + ", with nothing timed inside a round; each figure is its median round, with the "
        "slowest and fastest round beside it.",
        "",
        "| loop | steps/s, median round | slowest / fastest round | steps per CPU s "
        "| floor / target |",
        "| --- | --- | --- | --- | --- |",
    ]
    rows = (
        ("default_plain", "one env (`gym.make`), default"),
        ("diagnostics_plain", "one env, `step_diagnostics=True`"),
        ("batched_64", "batched, N = 64 (`vector_entry_point`), default"),
        ("batched_64_diagnostics", "batched, N = 64, `step_diagnostics=True`"),
        ("pendulum", "gymnasium Pendulum-v1, same rounds (a yardstick of the machine)"),
    )
    for key, label in rows:
        r = d.get(key)
        if not r:
            continue
        fl = FLOORS.get(key)
        out.append(
            f"| {label} | {n0(r.get('steps_per_s'))} | {n0(r.get('min_steps_per_s'))} / "
            f"{n0(r.get('max_steps_per_s'))} | {n0(r.get('steps_per_cpu_s'))} | "
            + (f"{n0(fl[0])} / {n0(fl[1])}" if fl else "")
            + " |"
        )
    ex = d.get("exact_aero")
    if ex:
        out.append(
            f'| one env, `aero="exact"` (one loop, {g(ex.get("basis_builds_per_step"))} '
            f"lattice bases per step) | {n0(ex.get('steps_per_s'))} | | "
            f"{n0(ex.get('steps_per_cpu_s'))} | |"
        )
    verdict = []
    for key, name in (("default_plain", "one env"), ("batched_64", "the batched env")):
        r, fl = d.get(key), FLOORS[key]
        if r and r.get("steps_per_s") is not None:
            v = r["steps_per_s"]
            where = (
                "above its target"
                if v >= fl[1]
                else "above its floor, below its target"
                if v >= fl[0]
                else "below its floor"
            )
            verdict.append(f"{name} is {where}")
    if verdict:
        out += ["", "At default settings " + "; ".join(verdict) + "."]
    out += peer_table(s)
    out += substep_table(s.data)
    out += split_table(d)
    return out


# the loops beside jsbgym in bench/env.py's ``peers`` entry, in the table's order
PEER_ROWS = (
    ("ours_v0_default", "morphgym `MorphingGullWing-v0`, one env, default (the loop above)"),
    ("ours_v1_default", "morphgym `MorphingGullWing-v1`, one env, default"),
    ("ours_v1_rl_10hz", "morphgym `MorphingGullWing-v1`, the RL recipe's settings "
     '(`control_hz=10`, `action_mode="rate"`, antisymmetric, 35 s episodes)'),
    ("ours_v1_rl_10hz_2sub", "... at 2 RK4 substeps of 50 ms per step (`substeps=2`; v1: 5 "
     "of 20 ms)"),
    ("ours_v1_rl_10hz_1sub", "... at 1 RK4 step of 100 ms (`substeps=1`)"),
    ("jsbgym", "jsbgym, C172 heading task (`C172-HeadingControlTask-Shaping.STANDARD-NoFG-v0`)"),
)  # fmt: skip
# simulated seconds per second at the default control rate, against jsbgym's
PEER_TARGET = 2.0


def load_note(d: dict) -> str:
    """The load average at the run's start and end, as a sentence (empty if not recorded)."""
    loads = []
    for word, key in (("start", "load_average_start"), ("end", "load_average_end")):
        v = d.get(key)
        if isinstance(v, list) and len(v) == 3:
            loads.append(f"{word} " + ", ".join(f"{x:.1f}" for x in v))
    return f" Load average (1, 5, 15 min) at the run's {' and '.join(loads)}." if loads else ""


def peer_table(s: Source) -> list[str]:
    """Beside jsbgym: simulated seconds per second (bench/env.py's ``peers``)."""
    d = s.data
    peers = d.get("peers")
    if not isinstance(peers, dict) or not peers:
        return []
    jsb = peers.get("jsbgym", {})
    ver = (jsb.get("versions") or {}) if isinstance(jsb, dict) else {}
    out = [
        "",
        "### Beside jsbgym: simulated seconds per second",
        "",
        dated(s) + load_note(d),
        "",
        "Timed in the same rounds as the loops above, with the same loop (a fresh uniform "
        "random action in [-1, 1] every step, a reset where an episode ends), one env in one "
        "process each. Simulated seconds per second = steps/s x the control period (ours "
        "`1 / control_hz`; jsbgym's the agent interaction period, 12 JSBSim steps at 60 Hz). "
        "Resets are in the figures, and counted; for the loops that time them apart, the "
        "figure without them beside it. On a shared machine these figures drift with the "
        "load: the ratios taken in the same rounds, and each loop's steps/s over "
        "Pendulum-v1's, are what carry from one run to the next.",
        "",
    ]
    if "skipped" in jsb:
        out += [f"jsbgym was not timed in this run: {jsb['skipped']}.", ""]
    elif ver:
        out += [
            "Versions: " + ", ".join(f"{k} {v}" for k, v in ver.items() if v) + " (the "
            "`bench` extra).",
            "",
        ]
    rows = [("loop", "control period", "steps/s, median round",
             "simulated s per s, median (slowest / fastest round)", "resets (steps)",
             "simulated s per s, resets excluded", "steps/s over Pendulum-v1's",
             "simulated s per s over jsbgym's (rounds)")]  # fmt: skip
    for key, label in PEER_ROWS:
        r = peers.get(key)
        if not isinstance(r, dict) or "sim_s_per_s" not in r:
            continue
        p = r.get("control_period_s")
        ratio = r.get("sim_s_per_s_ratio_to_jsbgym")
        rows.append((
            label,
            "-" if p is None else f"{1e3 * p:g} ms ({1 / p:g} Hz)",
            n0(r.get("steps_per_s")),
            f"{n0(r.get('sim_s_per_s'))} ({n0(r.get('min_sim_s_per_s'))} / "
            f"{n0(r.get('max_sim_s_per_s'))})",
            f"{n0(r.get('episodes_reset'))} ({n0(r.get('steps'))})",
            n0(r.get("sim_s_per_s_resets_excluded")) if "sim_s_per_s_resets_excluded" in r
            else "",
            g(r.get("steps_per_pendulum_step")),
            "" if ratio is None else f"{g(ratio)}x ({g(r.get('min_round_ratio_to_jsbgym'))}-"
            f"{g(r.get('max_round_ratio_to_jsbgym'))}x)",
        ))  # fmt: skip
    out += table(rows)
    pend = d.get("pendulum", {}).get("steps_per_s")
    if pend:
        out += ["", f"Pendulum-v1 in the same rounds: {n0(pend)} steps/s."]
    v0 = peers.get("ours_v0_default", {})
    ratio = v0.get("sim_s_per_s_ratio_to_jsbgym")
    if ratio is not None:
        where = "meets" if ratio >= PEER_TARGET else "falls short of"
        out += [
            "",
            f"At the default control rate (50 Hz) one env simulates {n0(v0.get('sim_s_per_s'))} "
            f"s per second, {g(ratio)}x jsbgym's {n0(jsb.get('sim_s_per_s'))}: it {where} the "
            f"target of {PEER_TARGET:g}x.",
        ]
    return out


def substep_table(d: dict) -> list[str]:
    """The RK4 substeps' error against a fine reference (bench/env.py's
    ``substep_errors``), beside their speed in the peers table."""
    se = d.get("substep_errors")
    if not isinstance(se, dict):
        return []
    subs = sorted(int(k.split("_")[1]) for k in se if k.startswith("substeps_"))
    seeds = ", ".join(map(str, se.get("seeds", [])))
    out = [
        "",
        "### What fewer RK4 substeps cost in accuracy",
        "",
        f"The RL recipe's env (10 Hz, rate actions) at fewer RK4 substeps per "
        f"{1e3 * se.get('control_period_s', 0.1):g} ms step, against "
        f"{se.get('reference_substeps')} substeps "
        f"({1e3 * se.get('reference_rk4_step_s', 0.0025):g} ms), on "
        f"{len(se.get('seeds', []))} test episodes (seeds {seeds}) "
        f"flown by the shipped `{se.get('policy')}` (trained at 5 substeps). Closed loop: "
        "the policy flies each env; open loop: the reference flight's actions replayed, so "
        "that the differences are the integration's alone. Each figure is the largest "
        "difference over an episode, median (max) over the episodes.",
        "",
    ]
    rows = [("substeps (RK4 step)", "loop", "roll deg", "pitch deg", "heading deg",
             "airspeed m/s", "altitude m")]  # fmt: skip
    for sub in subs:
        r = se[f"substeps_{sub}"]
        for mode in ("closed_loop", "open_loop"):
            m, x = r[mode]["median"], r[mode]["max"]
            rows.append((f"{sub} ({1e3 * r['rk4_step_s']:g} ms)", mode.replace("_", " "),
                         *(f"{m[k]:.2g} ({x[k]:.2g})" for k in ("roll_deg", "pitch_deg",
                           "heading_deg", "airspeed_m_s", "altitude_m"))))  # fmt: skip
    return out + table(rows)


def split_table(d: dict) -> list[str]:
    a, b = d.get("default"), d.get("diagnostics")
    out = []
    if a and b:
        out += [
            "",
            "### One env's step, timed apart",
            "",
            "A second run of one env with timers around the physics call (with the table, "
            "one compiled call per step: commands, actuators, RK4, diagnostics when asked "
            "for, observation, reward terms and termination checks); the timers' own cost is "
            "in these figures.",
            "",
            "| | default | `step_diagnostics=True` |",
            "| --- | --- | --- |",
            f"| steps/s of this run | {n0(a.get('steps_per_s'))} | {n0(b.get('steps_per_s'))} |",
            f"| time per step (us) | {g(a.get('us_per_step'), 0)} | "
            f"{g(b.get('us_per_step'), 0)} |",
            f"| of which the physics call (us) | {g(a.get('physics_call_us'), 0)} | "
            f"{g(b.get('physics_call_us'), 0)} |",
            f"| of which the Python outside it: the env's, gymnasium's wrappers', the loop's "
            f"action draw (us) | {g(a.get('python_outside_us'), 0)} | "
            f"{g(b.get('python_outside_us'), 0)} |",
            f"| a reset (ms) | {g(a.get('reset_ms'))} | {g(b.get('reset_ms'))} |",
            f"| lattice bases built per step | {g(a.get('basis_builds_per_step'))} | "
            f"{g(b.get('basis_builds_per_step'))} |",
        ]
    k, p = d.get("kernel_split"), d.get("python_overhead")
    if k:
        out += [
            "",
            f"Inside numba, the compiled control step takes {g(k.get('compiled_step_us'), 0)} us "
            f"({g(k.get('compiled_step_diagnostics_us'), 0)} us with the diagnostics): a table "
            f"evaluation {g(k.get('table_eval_us'), 1)} us "
            f"({100 * k.get('table_share_of_step', 0):.0f}% of the step), a moving-wing "
            f"right-hand side of the EOM {g(k.get('rhs_moving_us'), 1)} us (four per RK4 step, "
            f"{100 * k.get('rhs_share_of_step', 0):.0f}%). Called from Python it takes "
            f"{g(k.get('call_from_python_us'), 0)} us ({g(k.get('call_overhead_us'), 0)} us of "
            f"argument unboxing); the env's one compiled call, returning at once, "
            f"{g(k.get('fused_call_dispatch_us'), 1)} us.",
        ]
    if p:
        out += [
            "",
            f"The env's own Python around the physics call (the call stubbed out, CPU time, "
            f"best of 7 blocks): {g(p.get('env_python_us'), 1)} us per step "
            f"({g(p.get('env_python_via_gym_make_us'), 1)} us through `gym.make`'s wrappers, "
            f"{g(p.get('env_python_diagnostics_us'), 1)} us with `step_diagnostics=True`), "
            f"against {g(p.get('pendulum_us_bare'), 1)} us for a bare Pendulum-v1 step in the "
            "same run.",
        ]
    return out


def section_memory(s: Source | None) -> list[str]:
    out = ["### Memory", ""]
    if s is None:
        return out + ["No measurement: `python bench/env.py --memory 1000000 --json FILE`.", ""]
    d = s.data
    out += [
        dated(s),
        "",
        f"Resident memory of one env process over {n0(d.get('steps'))} random-action steps "
        f"(default settings, resets included): {g(d.get('rss_first_mb'), 0)} MB at the start, "
        f"{g(d.get('rss_last_mb'), 0)} MB at the end, at most {g(d.get('rss_max_mb'), 0)} MB; "
        f"growth after the first sample {g(d.get('growth_after_first_sample_mb'), 1)} MB; "
        f"{n0(d.get('steps_per_s'))} steps/s over the run.",
    ]
    samples = d.get("rss_mb")
    if samples:
        out += [
            "",
            "Sampled: " + ", ".join(f"{n0(k)}: {g(m, 1)} MB" for k, m in samples) + ".",
        ]
    return out + [""]


def section_cold(s: Source | None) -> list[str]:
    out = ["### Cold start", ""]
    if s is None:
        return out + ["No measurement: `python bench/env.py --cold 4 --json FILE`.", ""]
    d = s.data
    workers = [k for k in d if k.startswith("cold_") and k.endswith("_workers_s")]
    out += [
        dated(s),
        "",
        "The first `import morphgym` + `gym.make` + `reset` + `step` in a new process on "
        + (
            "empty numba and morphgym caches (`NUMBA_CACHE_DIR`, `MORPHGYM_CACHE_DIR`: the "
            "kernels compile; the default aircraft's aero table is the one bundled with the "
            "package)"
            if d.get("caches")
            else "an empty numba cache (`NUMBA_CACHE_DIR`)"
        )
        + ", then again in another process:",
        "",
        "| | seconds | compile notice |",
        "| --- | --- | --- |",
        f"| cold: the first process | {g(d.get('cold_s'), 1)} | "
        f"{'yes' if d.get('cold_notice') else 'no'} |",
        f"| warm: the next process | {g(d.get('warm_s'), 1)} | "
        f"{'yes' if d.get('warm_notice') else 'no'} |",
    ]
    for k in workers:
        n = k[len("cold_") : -len("_workers_s")]
        notices = d.get(f"cold_{n}_workers_notices")
        said = "-" if notices is None else f"{notices} notice" + ("" if notices == 1 else "s")
        out.append(
            f"| {n} `SubprocVecEnv` workers started together on another empty cache, all "
            f"stepping | {g(d[k], 1)} | {said} |"
        )
    if not s.fresh:
        out += ["", RECORDED_COLD_NOTE]
    return out + [""]


# the stages a configuration compiles (morphgym.warmup.env_stages)
STAGE_USE = {"hard stops": "every env", "lattice": "every env", "trim": "every env",
             "environment": "every env (with the aero table)",
             "stepwise env": "an env with turbulence",
             "batched env": "the batched env (`train.py --vec batched`)",
             "exact path": '`aero="exact"`, `integrator="rkm"`'}  # fmt: skip


def section_stages(s: Source | None) -> list[str]:
    """The warm-up's stages and what each costs on a cold cache."""
    if s is None:
        return []
    d = s.data
    st = d.get("stages_s") or {}
    if not st:
        return []
    from morphgym.warmup import ENV_STAGES, HELPER_STAGES

    one = sum(st.get(k, 0.0) for k in ENV_STAGES)
    beside = [k for k in ENV_STAGES if k in HELPER_STAGES]
    here = [k for k in ENV_STAGES if k not in HELPER_STAGES]
    out = [
        "#### The warm-up's stages",
        "",
        dated(s) + load_note(d),
        "",
        f"`{d.get('command', 'python -m morphgym.warmup --recompile --times')}`: each stage "
        "compiled anew, in turn. An env compiles only the stages its configuration needs.",
        "",
        "| stage | compiled for | seconds |",
        "| --- | --- | --- |",
        *(f"| {k} | {STAGE_USE.get(k, '')} | {g(v, 1)} |" for k, v in st.items()),
        f"| all, in turn | `python -m morphgym.warmup --recompile --times` | "
        f"{g(d.get('total_s'), 1)} |",
        "",
        f"A single env needs {', '.join(ENV_STAGES)}: {g(one, 0)} s in turn. Given two "
        f"CPUs its first process compiles {', '.join(here)} "
        f"({g(sum(st.get(k, 0.0) for k in here), 0)} s) while a second process compiles "
        f"{', '.join(beside)} ({g(sum(st.get(k, 0.0) for k in beside), 0)} s): the cold "
        "start above.",
        "",
    ]
    return out


def section_vlm(s: Source | None) -> list[str]:
    out = [
        "## The lattice (`bench/vlm.py`)",
        "",
        "AR 8 rectangular wing, alpha 5 deg, uniform mesh at 240 and 1600 panels; "
        "morphgym's solver against AeroSandbox's `VortexLatticeMethod` (the `bench` extra), "
        "measured in interleaved rounds, best over the rounds.",
        "",
    ]
    if s is None:
        date, machine = LOADED_2026_12_17
        return out + [f"Recorded {date} on {machine}.", "", VLM_NOTE, "", *table(VLM_ROWS),
                      "", VLM_AFTER]  # fmt: skip
    d = s.data

    def row(label, key, fmt=g, unit=""):
        return (
            f"| {label} | {fmt(d.get(key + '_240'))}{unit} | {fmt(d.get(key + '_1600'))}{unit} |"
        )

    ver = d.get("aerosandbox_version")
    out += [
        dated(s) + (f" AeroSandbox {ver}." if ver else " AeroSandbox not installed."),
        "",
        "| | 240 panels | 1600 panels |",
        "| --- | --- | --- |",
        row("(a) full solve: geometry, AIC, LU, induced velocities, loads (ms)", "full_solve_ms"),
        row("of which the AIC (ms)", "aic_ms"),
        row("of which the LU (ms)", "lu_ms"),
        row("of which the induced-velocity matrices (ms)", "induced_ms"),
        row("AIC assembly (ns per entry; target 10)", "aic_ns_per_entry", lambda x: g(x, 1)),
        row(
            "(d) public `wind_tunnel()` call, a new alpha (new wake direction) each call (ms)",
            "public_ms",
        ),
        row(
            "(e) public `wind_tunnel()` call, alpha sweep with body-fixed legs (us)",
            "public_body_us",
            lambda x: g(x, 0),
        ),
        row(
            "(c) cached re-solve: new freestream and rates (us)",
            "cached_resolve_us",
            lambda x: g(x, 0),
        ),  # fmt: skip
        row("AeroSandbox, defaults (ms)", "asb_ms"),
        row("AeroSandbox, one BLAS thread (ms)", "asb_ms_1thread"),
        row(
            "speed ratio, public call (d) against AeroSandbox's faster setting (targets 30x, 10x)",
            "speedup_public_vs_aerosandbox",
            lambda x: g(x, 1),
            "x",
        ),
        row(
            "speed ratio, full solve (a), against the same",
            "speedup_vs_aerosandbox",
            lambda x: g(x, 1),
            "x",
        ),  # fmt: skip
        row(
            "speed ratio, public call (d) against AeroSandbox's defaults",
            "speedup_public_vs_aerosandbox_defaults",
            lambda x: g(x, 1),
            "x",
        ),  # fmt: skip
        row("CL, morphgym", "CL", lambda x: g(x, 5)),
        row("CL, AeroSandbox", "asb_CL", lambda x: g(x, 5)),
    ]
    return out


def section_sim(s: Source | None) -> list[str]:
    out = [
        "## The simulator (`bench/sim.py`)",
        "",
        "The paper's 60 s asymmetric turn (left gull to 0 deg at t = 15 s) with RK-Merson on "
        "the paper mesh; 30 s of the same manoeuvre on the compiled fixed-step RK4 path, "
        "coarse mesh; `sim.step` at a 20 ms control step.",
        "",
    ]
    if s is None:
        date, machine = LOADED_2026_12_17
        return out + [f"Recorded {date} on {machine}.", "", SIM_NOTE, "", *table(SIM_ROWS),
                      "", SIM_AFTER]  # fmt: skip
    d = s.data
    dt_ms = 1e3 * d.get("rk4_coarse_dt", 0.01)
    wall4 = d.get("rk4_coarse_wall_s_30s")
    out += [
        dated(s),
        "",
        "| | figure | target |",
        "| --- | --- | --- |",
        f"| 60 s asymmetric turn, mesh paper ({d.get('paper_turn_panels', '-')} panels), "
        f"RK-Merson rtol 1e-6 | {g(d.get('paper_turn_wall_s'))} s wall, "
        f"{d.get('paper_turn_steps', '-')} steps, {d.get('paper_turn_rejected', '-')} "
        f"rejected, {d.get('paper_turn_evals', '-')} RHS evaluations, "
        f"{d.get('paper_turn_vlm_builds', '-')} lattice builds | <= 1.5 s (paper: ~90 s CPU) |",
        f"| fixed-step RK4 (compiled path), mesh coarse ({d.get('rk4_coarse_panels', '-')} "
        f"panels), dt {dt_ms:g} ms, 30 s | "
        + ("-" if wall4 is None else f"{1e3 * wall4:.0f} ms wall: ")
        + f"{g(d.get('rk4_coarse_realtime_factor'), 0)}x real time, "
        f"{d.get('rk4_coarse_basis_builds', '-')} lattice bases built | >= 500x |",
        f"| `sim.step(dt=0.02)`, mesh coarse, shape held / both gulls moving | "
        f"{g(d.get('step_held_us'), 0)} / {g(d.get('step_moving_us'), 0)} us per call | |",
    ]
    return out


def section_peers(s: Source | None) -> list[str]:
    out = [
        "## Beside its peers",
        "",
        "Random actions, one process on a 2-core machine. The rows marked as reported are "
        "for a machine of this kind, not re-measured here; the control rates differ, so "
        "steps/s alone does not compare them (simulated seconds per second beside jsbgym: "
        "above).",
        "",
        "| env | steps/s | aerodynamics and dynamics |",
        "| --- | --- | --- |",
    ]
    d = s.data if s is not None else {}
    ours = (
        ("default_plain", "morphgym `MorphingGullWing-v0`, one env, default",
         "the lattice's load basis of the current shape at every RK4 step (tabulated over the "
         "morph box), full morphing EOM (moving CM, time-varying inertia, M1-M4, F1-F4), "
         "second-order actuators"),
        ("diagnostics_plain", "the same, `step_diagnostics=True`",
         "as above, and M1-M4, F1-F4 and the loads in every info"),
        ("batched_64", "the same, batched, N = 64 (`vector_entry_point`)",
         "as above, the 64 aircraft in one numba-parallel call"),
        ("pendulum", "gymnasium Pendulum-v1, timed in the same rounds",
         "a pendulum (a yardstick of the machine's phase)"),
    )  # fmt: skip
    for key, label, what in ours:
        if d.get(key):
            out.append(f"| {label} | {n0(d[key].get('steps_per_s'))} | {what} |")
    jsb = (d.get("peers") or {}).get("jsbgym") or {}
    if jsb.get("steps_per_s") is not None:
        ver = (jsb.get("versions") or {}).get("jsbgym")
        out.append(
            f"| jsbgym{' ' + ver if ver else ''}, C172 heading task, measured in the same "
            f"rounds (5 Hz; ours above at 50 Hz) | {n0(jsb['steps_per_s'])} | JSBSim (C++) "
            "at 60 Hz, table-lookup aerodynamic coefficients, rigid aircraft |"
        )
    out += [f"| {name} (as reported) | {rate} | {what} |" for name, rate, what in PEERS]
    if s is not None:
        out += ["", "morphgym's rows: " + dated(s, "measured")]
    return out


def render(src: dict[str, Source | None]) -> str:
    """The page's Markdown."""
    lines = [
        "# Performance",
        "",
        "<!-- Written by bench/report.py from the benchmarks' JSON files (`make bench` "
        "rewrites it): edit bench/report.py, not this page. -->",
        "",
        "Speeds of the environment, the simulator and the lattice, each with the date and "
        "the machine it was measured on. The benchmarks set no thread variables: the "
        "figures are those a user gets with the defaults. On a shared machine the speed "
        "drifts from one second to the next; compare figures taken in the same run (the "
        "Pendulum-v1 yardstick is timed in the same rounds as the env). How the compiled "
        "path reaches these speeds: [compiled_path.md](compiled_path.md).",
        "",
        "On the development machine timings varied by up to 1.5x between runs when it was "
        "quiet, and by 2-10x under load.",
        "",
        "To regenerate: `make bench` (runs `bench/vlm.py`, `bench/sim.py` and `bench/env.py` "
        "into `out/`, then `bench/report.py`). `python bench/env.py [--steps N] [--rounds R] "
        "[--json FILE] [--cold WORKERS] [--memory STEPS]` takes more: the memory and "
        "cold-start figures need `--memory 1000000 --cold 4` (both long). Committed runs "
        "live in `bench/results/`.",
        "",
        "## Sources",
        "",
        "| figures | file | date | machine |",
        "| --- | --- | --- | --- |",
    ]
    names = {
        "env": "environment speed",
        "memory": "memory over a long run",
        "cold": "cold start",
        "vlm": "lattice",
        "sim": "simulator",
    }
    for key, label in names.items():
        s = src.get(key)
        if s is not None:
            lines.append(f"| {label} | `{rel(s)}` | {s.date} | {s.machine} |")
        elif key in ("vlm", "sim"):
            date, machine = LOADED_2026_12_17
            lines.append(f"| {label} | recorded figures (no JSON file) | {date} | {machine} |")
        else:
            lines.append(f"| {label} | none | | |")
    lines.append("")
    if src.get("env") is not None:
        lines += section_env(src["env"])
    else:
        lines += ["## The environment (`bench/env.py`)", "", "No measurement."]
    lines += ["", "### Spread over repeated runs", "", SPREAD_NOTE, "", *table(SPREAD_ROWS)]
    lines += ["", SPREAD_AFTER, ""]
    lines += section_memory(src.get("memory"))
    lines += section_cold(src.get("cold"))
    lines += section_stages(src.get("stages"))
    lines += section_vlm(src.get("vlm")) + [""]
    lines += section_sim(src.get("sim")) + [""]
    lines += section_peers(src.get("env"))
    return "\n".join(lines).rstrip() + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "performance.md")
    ap.add_argument("--bench-dir", type=Path, default=ROOT / "out",
                    help="where make bench writes bench_*.json")  # fmt: skip
    ap.add_argument("--results", type=Path, default=ROOT / "bench" / "results",
                    help="committed results")  # fmt: skip
    args = ap.parse_args(argv)
    src = find_sources(args.bench_dir, args.results)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(render(src))
    used = ", ".join(f"{k}: {rel(s)} ({s.date})" for k, s in src.items() if s is not None)
    print(f"wrote {os.path.relpath(args.out, ROOT)} from {used or 'recorded figures only'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
