"""Batched MorphingGullWing-v0: N aircraft per compiled control step.

:class:`MorphingGullWingVectorEnv` is a :class:`gymnasium.vector.VectorEnv`
whose physics is one call of
:class:`~morphgym.dynamics.control_step.BatchTableStepper` (numba threads over
the N aircraft, each row bit for bit the single env's compiled step). Everything
else of a step (commands from actions, observation, reward, termination, info)
is the single env's own code: each sub-env is a
:class:`~morphgym.envs.gull_wing.MorphingGullWingEnv` whose ``_advance`` (the
physics of one control step) is handed the batched result. So a batched
trajectory equals that of N single envs (``gym.make_vec(...,
vectorization_mode="sync")``) bit for bit (tests/env/test_vector_env.py).

Autoreset: ``autoreset_mode="next_step"`` (default, as gymnasium's built-in
vector envs): the step after an episode ends returns the reset observation with
reward 0, terminated = truncated = False, and ignores that env's action.
``"same_step"``: the env is reset in the step that ends its episode, the
returned observation is the reset one and ``info["final_obs"]``,
``info["final_info"]`` hold the last ones (the SB3 adapter uses this). Info is
gymnasium's vector format: per key an array over the envs and a boolean mask
``info["_key"]``. ``reset(seed=s)`` seeds sub-env i with s + i.

Limits: ``integrator="rk4"`` on the default table aero, box observations, one
wind for all (no turbulence) and no per-episode mass, inertia or actuator
randomisation (all envs share one Simulator); other settings raise ValueError.
The stable-baselines3 adapter is :class:`morphgym.envs.vector_sb3.SB3VecEnv`.
"""

from __future__ import annotations

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from morphgym.envs.gull_wing import MorphingGullWingEnv

_MODES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}


def _mode(m) -> AutoresetMode:
    if isinstance(m, AutoresetMode) and m in _MODES.values():
        return m
    if isinstance(m, str) and m in _MODES:
        return _MODES[m]
    raise ValueError(f"autoreset_mode={m!r}: allowed: 'next_step', 'same_step'")


class MorphingGullWingVectorEnv(VectorEnv):
    """N MorphingGullWing-v0 aircraft stepped together (module docstring).

    Args:
        num_envs: N, in [1, 4096].
        autoreset_mode: "next_step" (default) or "same_step" (or the AutoresetMode).
        max_episode_steps: time limit in control steps (as gymnasium's TimeLimit,
            which ``gym.make`` puts on the single env); None: the env's own.
        **env_kwargs: the single env's keyword arguments (same validation).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, autoreset_mode="next_step", max_episode_steps=None,
                 **env_kwargs):  # fmt: skip
        from morphgym.dynamics.control_step import BatchTableStepper, TableFastPath

        ok = isinstance(num_envs, int | np.integer) and not isinstance(num_envs, bool)
        if not ok or not 1 <= num_envs <= 4096:
            raise ValueError(f"num_envs={num_envs!r}: allowed: an integer in [1, 4096]")
        self.num_envs = int(num_envs)
        self.autoreset_mode = _mode(autoreset_mode)
        self.metadata = dict(self.metadata, autoreset_mode=self.autoreset_mode)
        if env_kwargs.get("render_mode") is not None:
            raise ValueError(
                f"render_mode={env_kwargs['render_mode']!r}: the vector env does not render; "
                "allowed: None"
            )
        env_kwargs.pop("render_mode", None)
        self.envs = [MorphingGullWingEnv(**env_kwargs) for _ in range(self.num_envs)]
        e0 = self.envs[0]
        for name, bad in (
            ("integrator", e0.integrator != "rk4"),
            ("turbulence", e0.w20 > 0),
            ("observation", e0.observation != "box"),
            ("mass_scale_range", e0.mass_scale_range is not None),
            ("inertia_scale_range", e0.inertia_scale_range is not None),
            ("actuator_omega_range", e0.actuator_omega_range is not None),
        ):
            if bad:
                raise ValueError(
                    f"{name}={getattr(e0, name, env_kwargs.get(name))!r}: not supported by the "
                    "batched env (allowed: integrator 'rk4', turbulence 'none', observation "
                    "'box', no *_range randomisation); use gym.make_vec(..., "
                    "vectorization_mode='sync')"
                )
        if max_episode_steps is None:
            self.max_episode_steps = e0.max_steps
        else:
            ok = isinstance(max_episode_steps, int | np.integer)
            if not ok or isinstance(max_episode_steps, bool) or max_episode_steps < 1:
                raise ValueError(
                    f"max_episode_steps={max_episode_steps!r}: allowed: an integer >= 1 or None"
                )
            self.max_episode_steps = int(max_episode_steps)
        # one Simulator for all, made as the env's reset would make it
        sim = e0._make_sim(e0.ac, e0.actuator_omega)
        if not isinstance(sim.fast, TableFastPath):
            raise ValueError("the batched env needs the compiled path with table aero")
        key = (None, None, e0.actuator_omega)
        for i, e in enumerate(self.envs):
            e.sim = sim
            e._stepper = sim.fast.stepper
            e._sim_key = key
            e._advance = self._advance_of(i, e)
        self.sim = sim
        self.n_sub = e0.substeps
        self.stepper = BatchTableStepper(sim, self.num_envs, sim.fast.table, mesh=e0.mesh)
        self.single_observation_space = e0.observation_space
        self.single_action_space = e0.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n = e0.n
        ny = 14 + 2 * n
        self._Y = np.zeros((self.num_envs, ny))
        self._QC = np.zeros((self.num_envs, n))
        self._THR = np.zeros(self.num_envs)
        self._pending: list = [None] * self.num_envs
        self._cmds: list = [None] * self.num_envs
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._obs = np.zeros((self.num_envs,) + e0.observation_space.shape, np.float32)
        self.env_infos: list[dict] = [{} for _ in range(self.num_envs)]
        # the SB3 adapter reads env_infos / final_infos and not gymnasium's batched info
        self.batch_infos = True
        self.final_infos: list = [None] * self.num_envs
        self.final_obs: list = [None] * self.num_envs

    # ------------------------------------------------------------------ physics
    def _advance_of(self, i, env):
        """Sub-env i's physics: the batched result that step() prepared for it."""

        def advance(cmd):
            res = self._pending[i]
            self._pending[i] = None
            if res is None:  # not prepared (a direct env.step): its own step
                return MorphingGullWingEnv._advance(env, cmd)
            return res

        return advance

    def _batch(self, rows, actions):
        """Run the compiled batch for ``rows`` and leave each row's physics result."""
        if not rows:
            return
        n = self.envs[0].n
        for e in self.envs:  # left over from a step that raised: never reused
            e._pre_command = None
        for i in rows:
            e = self.envs[i]
            a, cmd, da_sq = e._command(actions[i])  # raises ValueError on a bad action
            self._cmds[i] = (a, cmd, da_sq)
            self._Y[i] = e._y
            self._QC[i] = cmd[:n]
            self._THR[i] = cmd[n]
        # rows not stepped here keep a valid copy of a stepped row (their result is unused)
        j = rows[0]
        stepped = set(rows)
        for i in range(self.num_envs):
            if i not in stepped:
                self._Y[i] = self._Y[j]
                self._QC[i] = self._QC[j]
                self._THR[i] = self._THR[j]
        diag_on = self.envs[0].step_diagnostics
        codes, done = self.stepper.step(self._Y, self._QC, self._THR, self.n_sub, diag_on)
        for i in rows:
            e = self.envs[i]
            y = self._Y[i].copy()
            t, status = e._step_outcome(int(codes[i]), int(done[i]), y)
            self._pending[i] = (y, t, status, self.stepper.diag[i])
            e._pre_command = self._cmds[i]

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed=None, options=None):
        """Reset all sub-envs (sub-env i with seed + i); returns (obs (N, n_obs), info)."""
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        elif isinstance(seed, list | tuple) and len(seed) == self.num_envs:
            seeds = list(seed)
        else:
            raise ValueError(
                f"seed={seed!r}: allowed: None, an int, or a list of {self.num_envs} seeds"
            )
        super().reset(seed=seeds[0])  # the vector env's own np_random (unused by the envs)
        for i, e in enumerate(self.envs):
            self._obs[i], info = e.reset(seed=seeds[i], options=options)
            self.env_infos[i] = info
        self._autoreset[:] = False
        self._elapsed[:] = 0
        return self._obs.copy(), self._stack_infos(self.env_infos)

    def step(self, actions):
        """One control step of every sub-env: (obs, rewards, terminations, truncations,
        infos) arrays over the envs, with the autoreset of ``autoreset_mode``."""
        actions = np.asarray(actions, dtype=np.float64)
        N = self.num_envs
        if actions.shape != (N,) + self.single_action_space.shape:
            raise ValueError(
                f"actions shape {actions.shape}: expected {(N,) + self.single_action_space.shape}"
            )
        next_step = self.autoreset_mode == AutoresetMode.NEXT_STEP
        rows = [i for i in range(N) if not (next_step and self._autoreset[i])]
        self._batch(rows, actions)
        rewards = np.zeros(N)
        terms = np.zeros(N, dtype=bool)
        truncs = np.zeros(N, dtype=bool)
        row_infos: list = [None] * N
        for i, e in enumerate(self.envs):
            self.final_obs[i] = self.final_infos[i] = None
            if next_step and self._autoreset[i]:
                self._obs[i], info = e.reset()
                self._elapsed[i] = 0
            else:
                obs, r, te, tr, info = e.step(actions[i])
                self._elapsed[i] += 1
                if self._elapsed[i] >= self.max_episode_steps:
                    tr = True  # gymnasium's TimeLimit
                self._obs[i], rewards[i], terms[i], truncs[i] = obs, r, te, tr
                if not next_step and (te or tr):
                    self.final_obs[i], self.final_infos[i] = obs, info
                    self._obs[i], info = e.reset()
                    self._elapsed[i] = 0
                    # as gymnasium adds them: the final pair, then the reset info over it
                    row_infos[i] = {"final_obs": obs, "final_info": self.final_infos[i], **info}
            self.env_infos[i] = info
            if row_infos[i] is None:
                row_infos[i] = info
        self._autoreset = terms | truncs
        infos = self._stack_infos(row_infos) if self.batch_infos else {}
        return self._obs.copy(), rewards, terms, truncs, infos

    def _stack_infos(self, rows: list) -> dict:
        """Gymnasium's vector info (``VectorEnv._add_info`` over the envs in order: per
        key an array over the envs, typed by the first env that has the key, and the
        mask ``_key``) built key by key instead of env by env."""
        N = self.num_envs
        keys: dict = {}
        for d in rows:
            if d:
                keys.update(dict.fromkeys(d))
        out: dict = {}
        for key in keys:
            idx = [i for i, d in enumerate(rows) if d is not None and key in d]
            vals = [rows[i][key] for i in idx]
            v0 = vals[0]
            if key == "final_obs":
                arr = np.full(N, None, dtype=object)
                for i, v in zip(idx, vals, strict=True):
                    arr[i] = v
            elif isinstance(v0, dict):
                sub = [None] * N
                for i, v in zip(idx, vals, strict=True):
                    sub[i] = v
                arr = self._stack_infos(sub)
            elif type(v0) in (int, float, bool) or issubclass(type(v0), np.number):
                arr = np.zeros(N, dtype=type(v0))
                arr[idx] = vals
            elif isinstance(v0, np.ndarray):
                arr = np.zeros((N, *v0.shape), dtype=v0.dtype)
                arr[idx] = vals
            else:
                arr = np.full(N, None, dtype=object)
                for i, v in zip(idx, vals, strict=True):
                    arr[i] = v
            mask = np.zeros(N, dtype=np.bool_)
            mask[idx] = True
            out[key] = arr
            out[f"_{key}"] = mask
        return out

    def close_extras(self, **kwargs):
        for e in self.envs:
            e.close()


def make_vector_env(num_envs: int = 1, **kwargs) -> MorphingGullWingVectorEnv:
    """The ``vector_entry_point`` of MorphingGullWing-v0 (``gym.make_vec(...,
    vectorization_mode="vector_entry_point")``)."""
    return MorphingGullWingVectorEnv(num_envs=num_envs, **kwargs)


__all__ = ["MorphingGullWingVectorEnv", "make_vector_env"]
