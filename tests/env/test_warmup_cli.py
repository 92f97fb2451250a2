"""``python -m morphgym.warmup`` runs its whole workload and exits.

Run as a script the module is loaded twice (as ``__main__`` and, through the env's
own import, as ``morphgym.warmup``). Before this was fixed the env's import saw no
warm-up in progress and waited for the file lock its own process held: on a fresh
machine ``make install`` hung at "[3/4] environment" for ever.
"""

import subprocess
import sys


def test_warmup_command_runs_every_stage_and_exits():
    r = subprocess.run(
        [sys.executable, "-m", "morphgym.warmup", "--force"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "[4/4]" in r.stderr and "done in" in r.stderr, r.stderr[-2000:]
