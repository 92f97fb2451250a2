"""The warm-up compiles by calling the kernels, not by building envs, and what it
calls is what the envs need: after its stages an env (single, batched, each step path)
compiles no new numba signature. A kernel call site that changes its arguments must
change the warm-up's call with it, or this test names the kernel."""

import ast
import subprocess
import sys
from pathlib import Path

import morphgym.warmup

CHECK = """
import sys
import numpy as np
from numba.core.registry import CPUDispatcher
from morphgym import warmup

def signatures():
    out = {}
    for name, m in list(sys.modules.items()):
        if name.startswith("morphgym"):
            for v in list(vars(m).values()):
                if isinstance(v, CPUDispatcher):
                    out[v.__module__ + "." + v.__name__] = set(map(str, v.signatures))
    return out

from morphgym.dynamics.actuators import hard_stops

stages = dict(warmup._stages())
stages.pop("hard stops")()  # what the second process compiles for the env's stages
stops = set(map(str, hard_stops.signatures))
for name in ("environment", "stepwise env", "batched env"):
    stages.pop(name)()
print("STOPS:" + str(set(map(str, hard_stops.signatures)) == stops))
for stage in stages.values():  # the exact path's own (a plain tuple of the mass arrays)
    stage()
before = signatures()
import gymnasium as gym
import morphgym
from morphgym.envs.vector import MorphingGullWingVectorEnv

rng = np.random.default_rng(0)
for kw in ({}, {"task": "hold", "actuation": "antisymmetric"}, {"step_diagnostics": True},
           {"action_mode": "rate"}, {"aero": "exact", "step_diagnostics": True}):
    for env_id in ("MorphingGullWing-v0", "MorphingGullWing-v1"):
        e = gym.make(env_id, **kw)
        e.reset(seed=0)
        for _ in range(6):
            e.step(rng.uniform(-0.3, 0.3, e.action_space.shape).astype(np.float32))
v = MorphingGullWingVectorEnv(num_envs=2, step_diagnostics=True)
v.reset(seed=0)
for _ in range(3):
    v.step(rng.uniform(-0.3, 0.3, (2, 5)).astype(np.float32))
after = signatures()
new = sorted(k for k in after if after[k] - before.get(k, set()))
print("NEW:" + ",".join(new))
"""


def test_warmup_builds_no_env():
    tree = ast.parse(Path(morphgym.warmup.__file__).read_text(encoding="utf-8"))
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module)
        elif isinstance(node, ast.Import):
            imported.update(a.name for a in node.names)
    assert not imported & {"morphgym.envs.gull_wing", "morphgym.envs.vector", "gymnasium"}


def test_warmup_stages_compile_every_signature_the_envs_use():
    r = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True,
                       timeout=900)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.strip().splitlines()
    new = lines[-1]
    assert new == "NEW:", f"kernels the warm-up does not compile: {new[4:]}"
    # the hard stops compiled alone (in a second process) are the env stages' signature
    assert "STOPS:True" in lines, "the env's stages compile hard stops of another signature"
