"""Batched MorphingGullWing-v0: N aircraft per compiled control step.

:class:`MorphingGullWingVectorEnv` is a :class:`gymnasium.vector.VectorEnv`
whose step is one call of :func:`morphgym.envs._kernels.fused_steps_batch`
(numba threads over the N aircraft): per row the single env's compiled step
(commands from the action, actuators, RK4 with the table aero, diagnostics,
episode record, reference heading, observation, reward terms, termination
checks), each row with its own buffers. Each sub-env is a
:class:`~morphgym.envs.gull_wing.MorphingGullWingEnv` whose state, observation
and record arrays are views of its row; the Python after the call is array
arithmetic over the rows (rewards, flags, the vector ``info`` column by
column), and per env only where an episode ends (that env's own code builds
its final info) or restarts (its own reset). The per-env counters (step count,
time, tracking) live in the rows between steps and reach a sub-env when it is
asked for (:attr:`MorphingGullWingVectorEnv.envs`). So a batched trajectory
equals that of N single envs (``gym.make_vec(..., vectorization_mode="sync")``)
bit for bit (tests/env/test_vector_env.py).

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

from morphgym.dynamics.status import Status
from morphgym.envs import _kernels as K
from morphgym.envs.actions import THROTTLE_SCALE, raise_non_finite, rate_to_absolute
from morphgym.envs.episode import DIAG_KEYS, INFO_FROM_AUX, STEP_INFO_FLOATS, step_info
from morphgym.envs.gull_wing import MorphingGullWingEnv
from morphgym.envs.tasks import REWARD_TERMS

_MODES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}


def _mode(m) -> AutoresetMode:
    if isinstance(m, AutoresetMode) and m in _MODES.values():
        return m
    if isinstance(m, str) and m in _MODES:
        return _MODES[m]
    raise ValueError(f"autoreset_mode={m!r}: allowed: 'next_step', 'same_step'")


# the float info keys of a step that did not end its episode, in the single env's
# order, and where the AUX rows hold them (rows 0-2, 4, 8 and 16 are computed)
_SCALAR_KEYS = STEP_INFO_FLOATS
_AUX_ROWS = np.array([STEP_INFO_FLOATS.index(name) for name in INFO_FROM_AUX])
_AUX_COLS = np.array([K.AUX.index(name) for name in INFO_FROM_AUX])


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
        from morphgym.warmup import ensure_compiled, env_stages

        ensure_compiled(need=env_stages(batched=True))  # one notice, the batched kernels too
        self._envs = [MorphingGullWingEnv(**env_kwargs) for _ in range(self.num_envs)]
        self._stale = False
        e0 = self._envs[0]
        cfg = self.config = e0.config  # every sub-env's
        for name, bad in (
            ("integrator", cfg.integrator != "rk4"),
            ("turbulence", cfg.w20 > 0),
            ("observation", cfg.observation != "box"),
            ("mass_scale_range", cfg.mass_scale_range is not None),
            ("inertia_scale_range", cfg.inertia_scale_range is not None),
            ("actuator_omega_range", cfg.actuator_omega_range is not None),
        ):
            if bad:
                raise ValueError(
                    f"{name}={getattr(cfg, name)!r}: not supported by the "
                    "batched env (allowed: integrator 'rk4', turbulence 'none', observation "
                    "'box', no *_range randomisation); use gym.make_vec(..., "
                    "vectorization_mode='sync')"
                )
        if max_episode_steps is None:
            self.max_episode_steps = cfg.max_steps
        else:
            ok = isinstance(max_episode_steps, int | np.integer)
            if not ok or isinstance(max_episode_steps, bool) or max_episode_steps < 1:
                raise ValueError(
                    f"max_episode_steps={max_episode_steps!r}: allowed: an integer >= 1 or None"
                )
            self.max_episode_steps = int(max_episode_steps)
        # one Simulator for all, made as the env's reset would make it
        sim, packed = e0.make_simulator()
        if not isinstance(sim.fast, TableFastPath):
            raise ValueError("the batched env needs the compiled path with table aero")
        for e in self._envs:
            e.use_simulator(sim, packed)
        self.sim = sim
        self.n_sub = cfg.substeps
        self.constants = e0.step_constants()  # the command map and observation scaling
        self.stepper = BatchTableStepper(sim, self.num_envs, sim.fast.table, mesh=e0.mesh)
        self.single_observation_space = e0.observation_space
        self.single_action_space = e0.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        N = self.num_envs
        n = e0.n
        na = len(cfg.action_names)
        ny = 14 + 2 * n
        # the rows of every per-env array of the compiled step; each sub-env's own
        # arrays are views of its row (bound again after each of its resets, _bind)
        self._Y = np.zeros((N, ny))
        self._QT = np.zeros((N, n))
        self._THT = np.zeros(N)
        self._PREV = np.zeros((N, na))
        self._AC = np.zeros((N, na))
        self._CMD = np.zeros((N, n + 1))
        self._T = np.zeros(N)
        self._T0 = np.zeros(N)
        self._PRF = np.zeros((N, 8))
        self._PAR = np.zeros((N, K.N_PAR))
        self._OBSR = np.zeros((N,) + e0.observation_space.shape, np.float32)
        self._AUX = np.zeros((N, len(K.AUX)))
        self._TERMS = np.zeros((N, len(REWARD_TERMS)))
        self._D = np.zeros((N, 10, 3))
        cap = max(cfg.max_steps, self.max_episode_steps) + 1
        self._RY = np.zeros((N, cap, ny))
        self._RQC = np.zeros((N, cap, n))
        self._RTHR = np.zeros((N, cap))
        self._RW = np.zeros((N, cap, 3))
        self._RT = np.zeros((N, cap))
        self._KK = np.zeros(N, dtype=np.int64)
        self._PEAK = np.zeros(N)
        self._INTOL = np.zeros(N, dtype=np.int64)
        # the step's scratch: T, PEAK and INTOL before it
        self._T_B, self._PEAK_B, self._INTOL_B = np.zeros(N), np.zeros(N), np.zeros(N, np.int64)
        self._OI = np.zeros((N, 4), dtype=np.int64)
        self._OF = np.zeros((N, 4))
        self._REC = (self._RY, self._RQC, self._RTHR, self._RW, self._RT)  # EpisodeRecord's
        self._wind = np.array(cfg.wind_e, dtype=float)  # of every row: set_wind changes it
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        # the compiled calls' records (morphgym.envs._kernels) of these rows, made once
        c = self.constants
        self._arrays = K.StepArrays(self._Y, self._PREV, self._PAR, self._OBSR, self._AUX,
                                    self._TERMS, self._D, self._REC)  # fmt: skip
        self._cmap = K.CommandMap(self._QT, c.command_matrix, c.cmd_lower, c.cmd_upper,
                                  self._THT, THROTTLE_SCALE)  # fmt: skip
        self._task = K.TaskArrays(self._PRF, self._T0, self._wind, c.q_mid, c.q_half, c.lever)
        self._settings = K.StepSettings(cfg.dt, self.stepper.single.h, self.n_sub,
                                        cfg.step_diagnostics)  # fmt: skip
        self._rows = K.BatchRows(self._T, self._KK, self._PEAK, self._INTOL, self._elapsed,
                                 self._T_B, self._PEAK_B, self._INTOL_B, self._AC, self._CMD,
                                 self._OI, self._OF)  # fmt: skip
        self._obs = np.zeros((self.num_envs,) + e0.observation_space.shape, np.float32)
        self.env_infos: list[dict] = [{} for _ in range(self.num_envs)]
        # the SB3 adapter reads env_infos / final_infos and not gymnasium's batched info
        self.batch_infos = True
        self.final_infos: list = [None] * self.num_envs
        self.final_obs: list = [None] * self.num_envs

    # ------------------------------------------------------------------ rows
    @property
    def envs(self) -> list:
        """The sub-envs, each brought up to date with its row first: between steps the
        rows hold the per-env step count, time, command and tracking counters, and a
        sub-env reads them only when asked for (this property, or a reset)."""
        if self._stale:
            self._sync()
        return self._envs

    def _sync(self):
        for i, e in enumerate(self._envs):
            self._sync_row(i, e)
        self._stale = False

    def _sync_row(self, i, e):
        e.set_counters(int(self._KK[i]), float(self._T[i]), self._CMD[i].copy(),
                       float(self._PEAK[i]), int(self._INTOL[i]))  # fmt: skip

    def _bind(self, i):
        """After sub-env i's reset: copy its episode's arrays and counters into row i and
        make its arrays views of that row (the compiled step writes them in place)."""
        e = self._envs[i]
        a, c = e.step_arrays(), e.counters()
        self._Y[i] = a.y
        self._PREV[i] = a.prev_action
        self._PAR[i] = a.par
        for R, r in zip(self._REC, a.record, strict=True):
            R[i, 0] = r[0]
        self._QT[i] = c.q_trim
        self._THT[i] = c.thr_trim
        self._T[i] = c.t
        self._T0[i] = c.t0
        self._PRF[i] = c.profile_params
        self._KK[i] = c.k
        self._PEAK[i] = c.peak_ratio
        self._INTOL[i] = c.in_tol
        e.bind_step_arrays(K.StepArrays(
            self._Y[i], self._PREV[i], self._PAR[i], self._OBSR[i], self._AUX[i],
            self._TERMS[i], self._D[i], tuple(R[i] for R in self._REC),
        ))  # fmt: skip

    def _reset_row(self, i, **kw):
        obs, info = self._envs[i].reset(**kw)
        self._bind(i)
        return obs, info

    def _run(self, run, actions):
        """The compiled step of the rows with run[i] (one numba-parallel call)."""
        s = self.stepper.single
        K.fused_steps_batch(  # the rows that do not run leave their actions unread
            run, actions, self._arrays, self._cmap, self._task, self._settings, self._rows,
            s.fp.model, s.src, self.stepper.B,
        )  # fmt: skip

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
        obs = np.zeros_like(self._OBSR)
        for i in range(self.num_envs):
            obs[i], info = self._reset_row(i, seed=seeds[i], options=options)
            self.env_infos[i] = info
        self._obs = obs
        self._autoreset[:] = False
        self._elapsed[:] = 0
        return obs.copy(), self._stack_infos(self.env_infos)

    def step(self, actions):
        """One control step of every sub-env: (obs, rewards, terminations, truncations,
        infos) arrays over the envs, with the autoreset of ``autoreset_mode``.

        The rows that step go through one compiled call; the Python that follows is
        array arithmetic over the envs, and per env only where an episode ends or
        restarts (that env's own code builds its info, as a single env's step)."""
        # the compiled step is typed for writable, aligned C arrays: anything else (a
        # read-only or broadcast array) is copied, not given a compile of its own
        actions = np.require(np.asarray(actions, dtype=np.float64), None, ("C", "A", "W"))
        N = self.num_envs
        if actions.shape != (N,) + self.single_action_space.shape:
            raise ValueError(
                f"actions shape {actions.shape}: expected {(N,) + self.single_action_space.shape}"
            )
        next_step = self.autoreset_mode == AutoresetMode.NEXT_STEP
        resetting = self._autoreset if next_step else np.zeros(N, dtype=bool)
        run = ~resetting
        if not np.isfinite(actions).all():  # a resetting row's action is not used
            bad = run & ~np.isfinite(actions).all(axis=1)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise_non_finite(actions[i], self.config.action_names)
        if self.config.action_mode == "rate":
            # the commands integrate the rates: the absolute actions from each row's last
            # applied one (PREV, zero after its reset), as the single env's step makes them
            c = self.constants
            actions = rate_to_absolute(
                self._PREV, actions, c.rate_step, self._QT, c.command_matrix, c.command_pinv,
                c.cmd_lower, c.cmd_upper, self._THT, THROTTLE_SCALE,
            )  # fmt: skip
        self._run(run, actions)
        OI, OF = self._OI, self._OF
        rewards = np.empty(N)
        terms = np.empty(N, dtype=bool)
        truncs = np.empty(N, dtype=bool)
        ended = np.empty(N, dtype=bool)  # kept as the next step's autoreset rows
        peak_before, intol_before, t_prev = self._PEAK_B, self._INTOL_B, self._T_B
        K.batch_books(run, self._AUX, self._rows, self.config.max_steps, self.max_episode_steps,
                      rewards, terms, truncs, ended)  # fmt: skip
        code = OI[:, 3]
        self.final_obs = [None] * N
        self.final_infos = [None] * N
        obs = self._OBSR.copy()
        noisy = self.config.sensor_noise > 0
        special: dict = {}  # env -> its row of the vector info (as gymnasium adds it)
        own: dict = {}  # env -> its own info (env_infos: the step's, or the reset's)
        self._stale = True  # the sub-envs' scalars: synced when asked for (envs)
        for i in np.flatnonzero(ended).tolist():
            e = self._envs[i]
            status = "ok" if OI[i, 1] == Status.OK else e.step_outcome(
                int(OI[i, 1]), int(OI[i, 2]), float(t_prev[i])
            )  # fmt: skip
            # the counters as this step found them: its own bookkeeping moves them on
            cmd = self._CMD[i].copy()
            e.set_counters(int(self._KK[i]), float(self._T[i]), cmd, float(peak_before[i]),
                           int(intol_before[i]))  # fmt: skip
            ob, _, _, _, info = e.finish_step(
                cmd, self._wind, float(self._T[i]) - float(self._T0[i]), float(OF[i, 2]),
                float(OF[i, 3]), status, int(code[i]), float(OF[i, 0]),
                self._D[i] if self.config.step_diagnostics else None,
            )  # fmt: skip
            obs[i] = ob
            if next_step:
                special[i] = own[i] = info
            else:
                self.final_obs[i], self.final_infos[i] = ob, info
                obs[i], own[i] = self._reset_row(i)
                self._elapsed[i] = 0
                # as gymnasium adds them: the final pair, then the reset info over it
                special[i] = {"final_obs": ob, "final_info": info, **own[i]}
        if noisy:  # each env's own noise draws, as its step makes them
            for i in np.flatnonzero(run & ~ended).tolist():
                obs[i] = self._envs[i].returned_observation(self._OBSR[i])
        for i in np.flatnonzero(resetting).tolist():
            obs[i], special[i] = self._reset_row(i)
            own[i] = special[i]
            self._elapsed[i] = 0
        normal = run & ~ended
        infos = self._vector_info(normal, special, own)
        self._autoreset = ended
        self._obs = obs
        return obs.copy(), rewards, terms, truncs, infos

    def _row_info(self, i) -> dict:
        """Sub-env i's step info from the rows (a step that did not end its episode)."""
        e = self._envs[i]
        return step_info(
            float(self._T[i]) - float(self._T0[i]), float(self._OF[i, 2]),
            float(self._OF[i, 3]), self._AUX[i].tolist(), e.profile.target, e.V_ref,
            float(self._PEAK[i]), self._CMD[i].copy(), self._wind, self._TERMS[i], None,
            self._D[i] if self.config.step_diagnostics else None,
        )  # fmt: skip

    def _add_info(self, vector_infos: dict, env_info: dict, env_num: int) -> dict:
        """gymnasium's ``VectorEnv._add_info`` (gymnasium 1.x): the same arrays, dtypes
        and masks, without building a default mask for every key that has one."""
        N = self.num_envs
        for key, value in env_info.items():
            if key == "final_obs":
                array = vector_infos.get("final_obs")
                if array is None:
                    array = np.full(N, fill_value=None, dtype=object)
                array[env_num] = value
            elif isinstance(value, dict):
                array = self._add_info(vector_infos.get(key, {}), value, env_num)
            else:
                if key in vector_infos:
                    array = vector_infos[key]
                elif type(value) in (int, float, bool) or issubclass(type(value), np.number):
                    array = np.zeros(N, dtype=type(value))
                elif isinstance(value, np.ndarray):
                    array = np.zeros((N, *value.shape), dtype=value.dtype)
                else:
                    array = np.full(N, fill_value=None, dtype=object)
                array[env_num] = value
            mkey = f"_{key}"
            mask = vector_infos.get(mkey)
            if mask is None:
                mask = np.zeros(N, dtype=np.bool_)
            mask[env_num] = True
            vector_infos[key], vector_infos[mkey] = array, mask
        return vector_infos

    def _vector_info(self, normal, special, own) -> dict:
        """Gymnasium's vector info (``VectorEnv._add_info`` over the envs in order) from
        the rows: the steps that did not end an episode as arrays over the envs (zero
        and unmasked elsewhere, as ``_add_info`` leaves them), then each other env's
        own info dict through ``_add_info``. With ``batch_infos`` off (the SB3
        adapter) only ``env_infos`` (a dict per env) is made."""
        N = self.num_envs
        if not self.batch_infos:
            for i in np.flatnonzero(normal).tolist():
                self.env_infos[i] = self._row_info(i)
            for i, d in own.items():
                self.env_infos[i] = d
            return {}
        out: dict = {}
        if normal.any():
            # the columns as rows of a few fresh arrays (each key its own row: what
            # _add_info later writes into one key's row touches no other key)
            S = np.empty((len(_SCALAR_KEYS) + len(REWARD_TERMS), N))
            cmd = np.empty_like(self._CMD)
            wind = np.empty((N, 3))
            diag = self.config.step_diagnostics
            D = np.empty((self._D.shape[1], N, 3) if diag else (0, 0, 3))
            K.vector_info_rows(normal, self._arrays, self._task, self._rows, diag, _AUX_ROWS,
                               _AUX_COLS, S, cmd, wind, D)  # fmt: skip
            nk = len(_SCALAR_KEYS) + 2 + len(REWARD_TERMS) + 2 + (len(DIAG_KEYS) if diag else 0)
            M = np.empty((nk, N), dtype=np.bool_)
            M[:] = normal
            m = iter(M)
            for j, key in enumerate(_SCALAR_KEYS):
                out[key] = S[j]
                out[f"_{key}"] = next(m)
            out["commands"], out["_commands"] = cmd, next(m)
            out["wind_e"], out["_wind_e"] = wind, next(m)
            rt = {}
            for j, name in enumerate(REWARD_TERMS):
                rt[name] = S[len(_SCALAR_KEYS) + j]
                rt[f"_{name}"] = next(m)
            out["reward_terms"] = rt
            out["_reward_terms"] = next(m)
            out["termination"] = np.full(N, None, dtype=object)
            out["_termination"] = next(m)
            if diag:
                for j, key in enumerate(DIAG_KEYS):
                    out[key] = D[j]
                    out[f"_{key}"] = next(m)
        for i in sorted(special):
            out = self._add_info(out, special[i], i)
        return out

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
        for e in self._envs:
            e.close()


def make_vector_env(num_envs: int = 1, **kwargs) -> MorphingGullWingVectorEnv:
    """The ``vector_entry_point`` of MorphingGullWing-v0 (``gym.make_vec(...,
    vectorization_mode="vector_entry_point")``)."""
    return MorphingGullWingVectorEnv(num_envs=num_envs, **kwargs)


__all__ = ["MorphingGullWingVectorEnv", "make_vector_env"]
