"""Where the first start's compile time goes, per numba function.

Runs warm-up stages (default: the ones a single env needs, ``morphgym.warmup.ENV_STAGES``)
in this process on an empty numba cache of its own (a temporary ``NUMBA_CACHE_DIR``,
unless ``--cache-dir`` names one), records numba's ``numba:compile`` events and prints
each function's compile time, inclusive (with the callees it compiled) and exclusive
(its own typing, lowering and LLVM work), largest first. A function compiled for two
argument types shows as two rows.

    python bench/compile_profile.py                      # ENV_STAGES, top 30
    python bench/compile_profile.py --stages environment --top 50 --json out.json

Run it on a quiet machine: it measures wall time. Stages before the first one named
are run first, untimed, only if ``--with-prior`` is given (the stages share kernels, so
a stage run alone also compiles what the earlier ones would have).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time


def _name(data) -> str:
    disp = data.get("dispatcher")
    fn = getattr(disp, "py_func", None)
    if fn is None:
        return str(disp)
    mod = fn.__module__.replace("morphgym.", "")
    return f"{mod}.{fn.__qualname__}"


def _sig(data) -> str:
    args = data.get("args")
    return ", ".join(str(a) for a in args)[:200] if args else ""


def profile(stage_names, prior=()):
    """Run the stages; return (rows, per-stage seconds). A row: name, signature,
    inclusive and exclusive seconds."""
    from numba.core import event as ev

    from morphgym import warmup

    stages = dict(warmup._stages())
    for nm in prior:
        stages[nm]()
    times = {}
    with ev.install_recorder("numba:compile") as rec:
        for nm in stage_names:
            t0 = time.perf_counter()
            stages[nm]()
            times[nm] = time.perf_counter() - t0
    stack, rows = [], []
    for ts, e in rec.buffer:
        if e.is_start:
            stack.append([_name(e.data), _sig(e.data), ts, 0.0])
        elif stack:
            name, sig, t0, child = stack.pop()
            incl = ts - t0
            rows.append({"function": name, "args": sig, "inclusive_s": incl,
                         "exclusive_s": incl - child})  # fmt: skip
            if stack:
                stack[-1][3] += incl
    return rows, times


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stages", nargs="+", default=None,
                    help="warm-up stages to time (default: ENV_STAGES)")  # fmt: skip
    ap.add_argument("--with-prior", action="store_true",
                    help="run the stages before the first named one first, untimed")  # fmt: skip
    ap.add_argument("--top", type=int, default=30, help="rows to print")
    ap.add_argument("--cache-dir", default=None, help="numba cache (default: a new temp dir)")
    ap.add_argument("--json", default=None, help="write the rows and stage times here")
    args = ap.parse_args(argv)
    if "numba" in sys.modules:
        raise SystemExit("run bench/compile_profile.py as a script: numba is already imported")
    cache = args.cache_dir or tempfile.mkdtemp(prefix="morphgym-compile-")
    os.environ["NUMBA_CACHE_DIR"] = cache  # before numba is imported
    from morphgym import warmup

    names = [nm for nm, _ in warmup._stages()]
    args.stages = args.stages or list(warmup.ENV_STAGES)
    for nm in args.stages:
        if nm not in names:
            ap.error(f"--stages: {nm!r} is not a stage; the stages are {names}")
    first = names.index(args.stages[0])
    prior = names[:first] if args.with_prior else ()
    load0 = os.getloadavg()
    rows, times = profile(args.stages, prior)
    total = sum(times.values())
    print(f"numba cache {cache}; load average {load0[0]:.2f} at start")
    for nm, s in times.items():
        print(f"  stage {nm:12s} {s:7.1f} s")
    own = sum(r["exclusive_s"] for r in rows)
    print(f"  total {total:.1f} s, of which numba compiling {own:.1f} s in {len(rows)} compiles")
    print(f"\n{'exclusive s':>11} {'inclusive s':>11}  function [args]")
    for r in sorted(rows, key=lambda r: -r["exclusive_s"])[: args.top]:
        print(f"{r['exclusive_s']:11.2f} {r['inclusive_s']:11.2f}  {r['function']} "
              f"[{r['args'][:90]}]")  # fmt: skip
    if args.json:
        out = {"stages_s": times, "total_s": total, "compile_s": own, "load_average_start": load0,
               "command": "python " + " ".join([sys.argv[0], *(argv or sys.argv[1:])]),
               "rows": sorted(rows, key=lambda r: -r["exclusive_s"])}  # fmt: skip
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
