"""MorphingGullWing-v0: the Gymnasium environment (README, "The environment").

The env's pieces, one module each: its keywords and their checks
(:mod:`morphgym.envs.config`), its actions (:mod:`morphgym.envs.actions`), its aircraft,
trims and wind (:mod:`morphgym.envs.vehicle`), the episode's record, info and termination
text (:mod:`morphgym.envs.episode`), its spaces (:mod:`morphgym.envs.spaces`), the
task's reference and reward terms
(:mod:`morphgym.envs.tasks`, compiled in :mod:`morphgym.envs._kernels`) and the success
criterion (:mod:`morphgym.envs.quality`). This module ties them to the physics.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from morphgym.dynamics.eom import quat_to_dcm
from morphgym.dynamics.status import Status
from morphgym.envs import _kernels as K
from morphgym.envs.actions import (
    MORPH,
    THROTTLE_SCALE,
    action_array,
    command_matrix,
    raise_non_finite,
    rate_to_absolute,
)
from morphgym.envs.config import ENV_ATTRIBUTES, EnvConfig, check_number
from morphgym.envs.episode import (
    DIAG_KEYS,
    EpisodeCounters,
    EpisodeRecord,
    StepConstants,
    draw_episode,
    episode_success,
    reset_info,
    step_info,
    step_parameters,
    termination_of,
)
from morphgym.envs.spaces import observation_groups, observation_size, observation_space
from morphgym.envs.tasks import REWARD_TERMS, HeadingProfile
from morphgym.envs.turbulence import DrydenTurbulence, low_altitude_params
from morphgym.envs.vehicle import (
    check_initial_state,
    env_trim,
    load_env_aircraft,
    morph_levers,
    scaled_aircraft,
    start_state,
    step_diagnostics,
    trim_speed,
)

RESET_OPTIONS = ("heading_change_deg", "initial_state", "turbulence_seed")


class MorphingGullWingEnv(gym.Env):
    """Fly the morphing gull-wing UAV of Obradovic & Subbarao (2011) with its wings.

    ## Description
    A 50 kg, 2 m span UAV with no ailerons and no elevator, steered by folding its
    wings (a gull angle per side, hinged at the root and at mid-semispan), by twin
    all-moving ruddervons and by a throttle. The physics is morphgym's: a vortex-lattice
    solve of the current shape (``mesh``, default "coarse", 148 panels) with the panels'
    morphing velocity in the boundary condition, and the full morphing equations of
    motion (time-varying inertia, moving CM, morphing moments M1-M4 and forces F1-F4,
    second-order actuators), by the compiled RK4 path (``substeps`` per control step,
    by default the fewest of at most 20 ms; the load basis from the table over the
    morph box, ``aero="table"``, or at the exact shape, ``"exact"``) or by adaptive
    RK-Merson (``integrator="rkm"``). With the table and constant wind a step is one
    compiled call (:meth:`_fused_call`; rate actions integrated inside it), else one
    physics call (:meth:`_advance`).
    Folding a wing first rolls the body the *wrong* way (the adverse M4 roll, strongest
    with ``actuation="antisymmetric"``): that is what makes the problem hard.
    ``task="turn"`` follows a heading change drawn in ``heading_change_deg`` from
    ``turn_start_s`` (a trapezoidal rate profile), altitude and airspeed held;
    ``"hold"`` holds the trim through moderate Dryden turbulence. docs/env.md is the
    reference.

    ## Action Space
    ``Box(-1, 1, (5,) or (4,))``, commands about the episode's trim
    (:mod:`morphgym.envs.actions`): ``"independent"`` (gull_left, gull_right,
    ruddervon_left, ruddervon_right, throttle) or ``"antisymmetric"`` (a positive
    antisymmetric gull moves the right wing toward the inverted gull: the paper's right
    turn). Clipped to [-1, 1], then to the servos' travel limits and the throttle's
    [0, 1]; NaN or inf raises ValueError naming the channel. ``action_mode="rate"``:
    each action is a command rate, integrated to the command inside the step.

    ## Observation Space
    ``Box(-10, 10, (15 + 2 n + 1 + n_act,))`` (29 independent, 28 antisymmetric) of
    normalised flight, rates, attitude, tracking, morph, thrust and previous-action
    entries (``observation="dict"``: the same as groups), with ``sensor_noise`` on all
    but the previous action. ``observe_heading_to_go=True`` appends one noise-free
    entry, the reference's heading still to turn (target - psi_ref, rad).

    ## Rewards
    ``sum(info["reward_terms"].values())`` exactly: the terms of
    :data:`~morphgym.envs.tasks.REWARD_TERMS` weighted by ``reward_weights``. The error
    penalties are ``min((e / scale)^2, 1)``, or with ``reward_shape="asymptotic"``
    ``|e / scale| / (1 + |e / scale|)``, which keeps a slope at zero error.

    ## Starting State
    The level trim at the reference airspeed on the env's mesh (on a 1 m/s grid,
    cached; ``trim_gull_deg``), at an altitude drawn from ``altitude_range`` and a random
    heading, perturbed by ``perturbation_scale``. ``reset(options=...)`` takes
    ``heading_change_deg``, ``initial_state`` and ``turbulence_seed``.

    ## Episode End
    Terminated when the aircraft leaves the validity envelope (``info["termination"]``
    names it, ``info["termination_detail"]`` says more); truncated after ``episode_s``.
    ``info["is_success"]`` on the last step (:mod:`morphgym.envs.quality`).

    ## Arguments
    Every keyword is checked by :class:`~morphgym.envs.config.EnvConfig` (ValueError
    naming it, its value and the allowed range); :attr:`config` holds them, and the env
    keeps each as an attribute too (``env.dt``). docs/env.md tables them.

    ## Version History
    - v1: this class with :data:`morphgym.registry.V1_KWARGS`: the settled success
      criterion (roll and pitch peak to peak, stop contact, command rate), rate-limited
      actuators, servo travel limits 2 deg inside the stops, and the episode's own time
      limit only (docs/env.md, "Version history").
    - v0: the class defaults, unchanged.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(
        self,
        render_mode: str | None = None,
        aircraft="gull_wing",
        model: str = "full",
        actuation: str = "independent",
        task: str = "turn",
        mesh="coarse",
        integrator: str = "rk4",
        substeps: int | None = None,
        aero: str = "table",
        rtol: float = 1e-6,
        control_hz: float = 50.0,
        episode_s: float = 30.0,
        heading_change_deg=(30.0, 120.0),
        turn_rate_deg_s: float = 6.0,
        turn_accel_deg_s2: float = 3.0,
        turn_start_s: float = 1.0,
        airspeed_range=(90.0, 90.0),
        altitude_range=(150.0, 250.0),
        perturbation_scale: float = 1.0,
        actuator_omega: float | None = None,
        actuator_omega_range=None,
        mass_scale_range=None,
        inertia_scale_range=None,
        wind_e=(0.0, 0.0, 0.0),
        turbulence="task",
        sensor_noise: float = 0.0,
        reward_weights: dict | None = None,
        reward_shape: str = "quadratic",
        observation: str = "box",
        observe_heading_to_go: bool = False,
        step_diagnostics: bool = False,
        max_morph_velocity_ratio: float | None = None,
        altitude_band_m: float = 100.0,
        airspeed_band: float = 30.0,
        max_roll_deg: float = 85.0,
        max_pitch_deg: float = 60.0,
        success_heading_tol_deg: float = 5.0,
        success_altitude_tol_m: float = 30.0,
        success_hold_s: float = 5.0,
        success_roll_p2p_deg: float | None = None,
        success_pitch_p2p_deg: float | None = None,
        success_cmd_rate_deg_s: float | None = None,
        success_no_stop_contact: bool = False,
        actuator_rate_limit_deg_s=None,
        command_margin_deg: float = 0.0,
        trim_gull_deg: float | str | None = "auto",
        action_mode: str = "absolute",
        action_rate=None,
    ):
        # every keyword as the env's configuration (each checked: ValueError naming it)
        cfg = self.config = EnvConfig(**{k: v for k, v in locals().items() if k != "self"})
        for name in ENV_ATTRIBUTES:  # env.dt is env.config.dt, and so on
            setattr(self, name, getattr(cfg, name))

        from morphgym.warmup import ensure_compiled, env_stages

        # a one-line notice while this configuration's kernels compile (first run only);
        # turbulence steps by separate calls, the rest by the fused one
        ensure_compiled(need=env_stages(aero, integrator, stepwise=self.w20 > 0))

        self.ac, self._ac_key = load_env_aircraft(aircraft, mesh, self.actuator_rate_limit)
        self.mesh = mesh
        self.n = n = self.ac.n_morph
        self._idx = np.array([self.ac.morph_names.index(m) for m in MORPH])
        self.tmax = float(self.ac.propulsion.thrust_max)
        self.q_lo = self.ac.q_lower.copy()
        self.q_hi = self.ac.q_upper.copy()
        self._q_mid = 0.5 * (self.q_lo + self.q_hi)
        self._q_half = 0.5 * (self.q_hi - self.q_lo)
        # the servos' travel limits: every command stops command_margin_deg inside the stops
        self.cmd_lo = self.q_lo + cfg.command_margin
        self.cmd_hi = self.q_hi - cfg.command_margin
        self._lever = morph_levers(self.ac, self._ac_key, mesh)

        # action -> command map: q_cmd = q_trim + B @ a[:-1], throttle = thr_trim + s a[-1]
        self._B = command_matrix(self.actuation, self._idx, n)
        self._na = na = len(self.action_names)
        if self.action_rate is not None:
            self._P = np.linalg.pinv(self._B)  # commands back to actions (rate mode's clip)
            self._rate_step = self.action_rate * self.dt
            # the compiled step's scratch: the integrated action, the unclipped commands
            self._rate_scratch = (np.empty(na), np.empty(n))
        self.action_space = spaces.Box(-1.0, 1.0, (na,), np.float32)
        self._groups = observation_groups(n, na, self.observe_heading_to_go)
        self._n_noisy = self._groups["prev_action"].start  # noise on all entries before it
        n_obs = observation_size(self._groups)
        self.observation_space = observation_space(self._groups, self.observation)
        self.metadata = dict(self.metadata, render_fps=int(round(self.control_hz)))
        self._sim_key = None
        self.sim = None
        self._obs = np.zeros(n_obs, np.float32)
        self._aux = np.zeros(len(K.AUX))
        self._terms = np.zeros(len(REWARD_TERMS))
        self._renderer = None
        self._y = None  # the state vector (layout of morphgym.dynamics.eom.Layout)
        self._st = None  # the State of _y, built when asked for
        self._stepper = None
        self._packed = None
        # the compiled step's records (_kernels): made at each reset (_bind_records)
        self._arrays = self._cmap = self._task = self._settings = self._call_records = None
        self._diag = np.zeros((10, 3))
        self._k = 0
        self._fuse = False
        self._trim_angles: dict = {}
        self.record: EpisodeRecord | None = None

    # ------------------------------------------------------------------ physics
    @property
    def _state(self):
        """The current :class:`~morphgym.State` (None before reset)."""
        if self._st is None and self._y is not None:
            from morphgym.sim import State

            c = self._st_cmd
            self._st = State.from_vector(self._t, self._y, c[: self.n], c[self.n])
        return self._st

    @_state.setter
    def _state(self, st):
        if st is None:
            self._st = None
            self._y = None
            return
        self._set_y(st.vector().copy(), st.t, st.q_cmd, st.throttle, st)

    def _set_y(self, y, t, q_cmd, thr, st=None):
        """Make y (layout of morphgym.dynamics.eom.Layout) the state at time t (s), with
        commands q_cmd (rad) and throttle thr; st: its State, or None to build it only
        when asked for (:attr:`_state`)."""
        self._st = st
        self._y = y
        self._t = float(t)
        self._st_cmd = np.append(np.asarray(q_cmd, np.float64), float(thr))  # (morph..., thr)

    def _make_sim(self, ac, omega):
        from morphgym.dynamics.control_step import TableFastPath
        from morphgym.sim import Simulator

        sim = Simulator(
            ac, model=self.model, integrator=self.integrator, rtol=self.rtol,
            dt=self.dt / self.substeps, mesh=self.mesh, wind_e=tuple(self.wind_e),
            actuator_omega=omega, fast_aero=self.aero,
        )  # fmt: skip
        # the compiled control step (tabulated aero): the env calls it directly, without
        # sim.step's State objects and checks (they cost five times the physics)
        self._stepper = sim.fast.stepper if isinstance(sim.fast, TableFastPath) else None
        if self._stepper is not None:
            from morphgym.dynamics.control_step import pack_step_model

            sim.fast.set_envelope(sim.envelope)
            # the step's model in five arrays (each array argument costs at every call)
            self._packed = pack_step_model(self._stepper)
        return sim

    def _advance(self, cmd: np.ndarray):
        """The physics of one control step: commands held for dt, from ``self._y`` at
        ``self._t``. Returns (y, t, (Status, status text), diagnostics (10, 3) or None).

        One call, so that the batched env can hand in its result instead."""
        stp = self._stepper
        if stp is None or stp.sim is not self.sim:
            st = self.sim.step(self._state, cmd, self.dt)
            return st.vector(), st.t, (self.sim.last_status, self.sim.last_result.status), None
        n = self.n
        y = self._y.copy()
        code, done = stp.step_diag(y, cmd[:n], cmd[n], self.substeps, self._diag,
                                   self.step_diagnostics)  # fmt: skip
        t, text = self._step_outcome(code, done, y)
        return y, t, (Status(code), text), self._diag

    def _step_outcome(self, code, done, y, t_prev=None):
        """(t, status) after the compiled step from t_prev (default: the env's time)
        returned (code, steps done) with y, as sim.step would report them."""
        t_prev = self._t if t_prev is None else t_prev
        t = t_prev + self.dt if done == self.substeps else t_prev + done * self._stepper.h
        if code == Status.OK:
            return t, "ok"
        if code == Status.DIVERGED:
            return t, "diverged: non-finite state"
        why = self.sim._stop_reason(t, y)
        return t, f"stopped: {why or f'left envelope at t={t:.4f} s'}"

    def _trim(self, airspeed: float):
        return env_trim(self.ac, self._ac_key, self.mesh, airspeed, self.trim_gull_deg,
                        self.airspeed_range)  # fmt: skip

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        opts = {} if options is None else options
        if not isinstance(opts, dict):
            raise ValueError(f"options={options!r}: expected a dict")
        for k in opts:
            if k not in RESET_OPTIONS:
                raise ValueError(f"options[{k!r}]: unknown; allowed: {', '.join(RESET_OPTIONS)}")
        d = draw_episode(self.np_random, self.config)
        V_draw, h, psi0, change, pert, turb_seed, ms, js, om = d
        sim_key = (ms, js, om)
        if self.sim is None or sim_key != self._sim_key:
            ac = (
                self.ac
                if ms is None and js is None
                else scaled_aircraft(self.ac, 1.0 if ms is None else ms, 1.0 if js is None else js)
            )
            self.sim = self._make_sim(ac, om)
            self._sim_key = sim_key
        self.sim.set_wind(self.wind_e)

        if "turbulence_seed" in opts:
            ts = opts["turbulence_seed"]
            if not isinstance(ts, int | np.integer) or isinstance(ts, bool) or ts < 0:
                raise ValueError(f"options['turbulence_seed']={ts!r}: expected an int >= 0")
            turb_seed = int(ts)
        if "heading_change_deg" in opts:
            hc = check_number(
                "options['heading_change_deg']", opts["heading_change_deg"], -180, 180
            )
            change = math.radians(hc)
        if self.task == "hold":
            change = 0.0

        if "initial_state" in opts:
            st = check_initial_state(
                opts["initial_state"], self.ac, self.sim.envelope, self.wind_e
            )
            v_air = st.V_b - quat_to_dcm(st.quat_eb).T @ self.wind_e
            V_ref = float(np.linalg.norm(v_air))
            h = float(-st.R_e[2])
            psi0 = float(st.euler[2])
            tr = self._trim(trim_speed(V_ref))
        else:
            V_ref = trim_speed(V_draw)
            tr = self._trim(V_ref)
            st = None
        self._trim_result = tr
        self.V_ref = V_ref if st is not None else float(tr.airspeed)
        self.h_ref = float(h)
        self.profile = HeadingProfile(psi0, change, self.turn_rate, self.turn_accel,
                                      self.turn_start)  # fmt: skip
        self._prf = self.profile.params
        self._q_trim = tr.state.q_cmd.copy()
        self._thr_trim = float(tr.state.throttle)

        self.turb = None
        self._turb_seed = turb_seed
        if self.w20 > 0:
            sig, L = low_altitude_params(self.h_ref, self.w20)
            rng = np.random.default_rng(turb_seed)
            self.turb = DrydenTurbulence(sig, L, self.V_ref, self.dt, rng)
        wind0 = self._wind_now(psi0).copy()
        self._wind = wind0
        if st is None:  # the state vector at once (its State is built when asked for)
            y, q_cmd, thr = start_state(tr, h, psi0, pert, wind0, self._trim_angles)
            self._set_y(y, 0.0, q_cmd, thr)
        else:
            self._state = st
            y = self._y
            q_cmd, thr = st.q_cmd, st.throttle
        self._t0 = self._t
        self._k = 0
        self._prev_a = np.zeros(self.action_space.shape[0])
        self._peak_ratio = 0.0
        self._in_tol = 0
        self._done = False
        cap = self.max_steps + 1
        if self.record is None or self.record.capacity < cap:
            self.record = EpisodeRecord(cap, y.shape[0], self.n)
        # else the last episode's record is overwritten (history() reads rows 0..k only)
        self._termination = None
        # one compiled call per step: table aero, constant wind, and no per-instance
        # physics (the batched env and the benchmark replace _advance)
        self._fuse = (
            self._stepper is not None
            and self._stepper.sim is self.sim
            and self.turb is None
            and "_advance" not in vars(self)
        )
        self.record.write(0, y, q_cmd, thr, wind0, self._t0)
        par = step_parameters(self.V_ref, self.h_ref, self.tmax, self.profile.target,
                              self.config)  # fmt: skip
        self._par = par
        self._bind_records()
        psi_ref, r_ref = self.profile.at(0.0)
        obs = self._observe(y, psi_ref, r_ref)
        info = reset_info(psi_ref, self.profile.target, change, self.V_ref, self.h_ref,
                          turb_seed, tr.commands)  # fmt: skip
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action):
        if self._y is None:
            raise RuntimeError("step() before reset()")
        if self._fuse:  # rate actions too: integrated inside the one compiled call
            return self._step_fused(action)
        if self.action_mode == "rate":
            action = self._rate_action(action)
        a, cmd, da_sq = self._command(action)
        n = self.n
        wind = self._wind  # held over the step (sampled at its start)
        if self.turb is not None:
            self.sim.set_wind(wind)
        y, t_abs, (phys, status), diag = self._advance(cmd)
        self._y = y
        self._t = t_abs
        self._st_cmd = cmd
        self._st = None
        self._k += 1
        t = t_abs - self._t0
        if self.turb is not None:
            qt = y[3:7]
            yaw = math.atan2(2 * (qt[1] * qt[2] + qt[0] * qt[3]),
                             1 - 2 * (qt[2] * qt[2] + qt[3] * qt[3]))  # fmt: skip
            self._wind = self._wind_now(yaw)
            self._task = self._task._replace(wind_e=self._wind)
        self.record.write(self._k, y, cmd[:n], cmd[n], self._wind, t_abs)
        psi_ref, r_ref = self.profile.at(t)
        par = self._par
        par[K.P_PSIREF] = psi_ref
        par[K.P_RREF] = r_ref
        par[K.P_DASQ] = da_sq
        par[K.P_SIMSTOP] = float(phys)
        code = K.post_step_into(y, self.n, par, self._task, a, self._obs, self._aux,
                                self._terms)  # fmt: skip
        self._prev_a = a
        reward = 0.0
        for v in self._terms.tolist():  # = tasks.total(terms): the terms in REWARD_TERMS order
            reward += v
        return self.finish_step(cmd, wind, t, psi_ref, r_ref, status, code, reward, diag)

    def _rate_action(self, action) -> np.ndarray:
        """``action_mode="rate"``: the absolute action that the rate action gives from the
        last applied one (:func:`rate_to_absolute`; ValueError naming a non-finite
        channel)."""
        a = action_array(action, self.action_names)
        if not np.isfinite(a).all():
            self._bad_action(a)
        u = rate_to_absolute(
            np.asarray(self._prev_a, np.float64)[None, :], a[None, :], self._rate_step,
            self._q_trim[None, :], self._B, self._P, self.cmd_lo, self.cmd_hi,
            np.array([self._thr_trim]), THROTTLE_SCALE,
        )  # fmt: skip
        return u[0]

    def _step_fused(self, action):
        """:meth:`step` through one compiled call (:func:`_kernels.fused_step`; with
        ``action_mode="rate"`` :func:`_kernels.fused_rate_step_packed`, the rate
        integrated inside it): the table-aero path in constant wind, with the arithmetic
        of the separate calls."""
        a_in = action_array(action, self.action_names)
        k = self._k + 1
        if k >= self.record.capacity:
            self.record.grow()
            self._bind_records()
        na = self._na
        buf = np.empty(na + self.n + 1)  # a fresh clipped action and commands (kept)
        a = buf[:na]
        cmd = buf[na:]
        pc, done, code, reward, t_abs, psi_ref, r_ref = self._fused_call(a_in, a, cmd, k)
        if pc == Status.BAD_ACTION:
            self._bad_action(a_in)
        status = "ok" if pc == Status.OK else self._step_outcome(pc, done, self._y)[1]
        self._k = k
        self._t = t_abs
        self._st_cmd = cmd
        self._st = None
        # the kernel has copied a into self._prev_a (the records' prev_action, in place)
        return self.finish_step(cmd, self._wind, t_abs - self._t0, psi_ref, r_ref, status,
                                code, reward, self._diag)  # fmt: skip

    def _fused_call(self, a_in, a, cmd, k):
        """The one compiled call of :meth:`_step_fused` (state, previous action,
        observation, reward terms and record filled in place); with
        ``action_mode="rate"`` a_in is the rate, integrated inside the same call."""
        if self.action_rate is not None:
            a_abs, c = self._rate_scratch
            return K.fused_rate_step_packed(a_in, a_abs, c, self._rate_step, self._P, a, cmd,
                                            self._t, k, *self._call_records,
                                            self._packed)  # fmt: skip
        return K.fused_step_packed(a_in, a, cmd, self._t, k, *self._call_records,
                                   self._packed)  # fmt: skip

    def _bind_records(self):
        """Make the compiled step's records (:mod:`morphgym.envs._kernels`) of this env's
        current arrays: after a reset, when the arrays are rebound or the record grows.
        The settings (and the fused call's plain tuples of the four) only with the
        compiled path (its substep)."""
        self._arrays = self.step_arrays()
        self._cmap = K.CommandMap(self._q_trim, self._B, self.cmd_lo, self.cmd_hi,
                                  self._thr_trim, THROTTLE_SCALE)  # fmt: skip
        self._task = K.TaskArrays(self._prf, self._t0, self._wind, self._q_mid, self._q_half,
                                  self._lever)  # fmt: skip
        self._settings = self._call_records = None
        if self._stepper is not None:
            self._settings = K.StepSettings(self.dt, self._stepper.h, self.substeps,
                                            self.step_diagnostics)  # fmt: skip
            # fused_step_packed takes them as plain tuples (cheaper to pass than records)
            self._call_records = (tuple(self._arrays), tuple(self._cmap), tuple(self._task),
                                  tuple(self._settings))  # fmt: skip

    def finish_step(self, cmd, wind, t, psi_ref, r_ref, status, code, reward, diag):
        """The step's return once the compiled step has filled the state, observation,
        aux and reward terms (here or in the batched env's row): the peak ratio,
        termination, truncation and tracking counters, and the info
        (:func:`~morphgym.envs.episode.step_info`). ``status``: the simulator's status
        text, ``code`` the termination code, ``diag`` the (10, 3) diagnostics or None."""
        obs = self.returned_observation(self._obs)
        aux = self._aux.tolist()
        ratio, in_tolerance = aux[9], aux[12]
        if ratio > self._peak_ratio:
            self._peak_ratio = ratio
        term = None
        if code:
            altitude = float(-self._y[2])
            term = termination_of(code, status, aux, altitude, self.config, self.V_ref)
        terminated = term is not None
        truncated = (not terminated) and self._k >= self.max_steps
        self._in_tol = self._in_tol + 1 if in_tolerance else 0
        rows = None
        if self.step_diagnostics:  # rows M1..M4, F1..F4, F_aero_b, M_aero_b
            if diag is None:
                n = self.n
                d = step_diagnostics(self.sim, self._y, cmd[:n], cmd[n])
                diag = [d[k] for k in DIAG_KEYS]
            rows = diag
        info = step_info(t, psi_ref, r_ref, aux, self.profile.target, self.V_ref,
                         self._peak_ratio, cmd, wind, self._terms, term, rows)  # fmt: skip
        if terminated:
            self._termination = term
        if terminated or truncated:
            info["is_success"] = episode_success(
                terminated, info, self._in_tol, self.dt, self.criterion, self.record, self._k,
                self.q_lo, self.q_hi,
            )  # fmt: skip
            self._done = True
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    # ------------------------------------------------------------------ rows
    # The batched env (morphgym.envs.vector) steps this env's arrays as rows of its own:
    # it shares one Simulator, copies the arrays and counters in after each reset, binds
    # views of its rows, and hands the counters back after its steps.
    def make_simulator(self):
        """(Simulator, packed step model) for this env's settings without per-episode
        randomisation; this env uses them from now on."""
        sim = self._make_sim(self.ac, self.actuator_omega)
        return sim, self._packed

    def use_simulator(self, sim, packed) -> None:
        """Step with ``sim`` (of :meth:`make_simulator`, compiled table path) and its
        packed step model from now on (every reset keeps it: no randomisation)."""
        self.sim = sim
        self._stepper = sim.fast.stepper
        self._packed = packed
        self._sim_key = (None, None, self.actuator_omega)

    def step_constants(self) -> StepConstants:
        """The constants of this env's compiled step (the same for every episode)."""
        rate = self.action_rate is not None
        return StepConstants(self._B, self._P if rate else None,
                             self._rate_step if rate else None, self.cmd_lo, self.cmd_hi,
                             self._q_mid, self._q_half, self._lever)  # fmt: skip

    def step_arrays(self) -> K.StepArrays:
        """The arrays this env's compiled step reads and writes in place (after reset)."""
        return K.StepArrays(self._y, self._prev_a, self._par, self._obs, self._aux,
                            self._terms, self._diag, self.record.arrays)  # fmt: skip

    def bind_step_arrays(self, arrays: K.StepArrays) -> None:
        """Step in ``arrays`` (holding this env's values) from now on, until the next
        reset makes the state, previous action and parameters afresh."""
        self._y, self._prev_a, self._par = arrays.y, arrays.prev_action, arrays.par
        self._obs, self._aux, self._terms, self._diag = (arrays.obs, arrays.aux,
                                                         arrays.terms, arrays.diag)  # fmt: skip
        self.record.bind(*arrays.record)
        self._bind_records()

    def counters(self) -> EpisodeCounters:
        """The episode's trim, times, heading profile and step counters."""
        return EpisodeCounters(self._q_trim, self._thr_trim, self._t, self._t0, self._prf,
                               self._k, self._peak_ratio, self._in_tol)  # fmt: skip

    def set_counters(self, k: int, t: float, commands, peak_ratio: float, in_tol: int):
        """After a step taken in this env's arrays elsewhere: k steps since the reset, the
        state's time t (s, absolute) and commands (morph (rad)..., throttle)."""
        self._k = k
        self._t = t
        self._st = None
        self._st_cmd = commands
        self._peak_ratio = peak_ratio
        self._in_tol = in_tol

    def step_outcome(self, code: int, done: int, t_prev: float) -> str:
        """The Simulator's status text of a compiled step from t_prev (s) that returned
        (code, steps done), with this env's state after it."""
        return self._step_outcome(code, done, self._y, t_prev)[1]

    # ------------------------------------------------------------------ pieces
    def episode_record(self) -> dict:
        """The episode so far as arrays (copies), one row per control step from the reset:
        ``t`` (s, absolute), ``y`` (state vectors, layout of
        :class:`morphgym.dynamics.eom.Layout`), ``q_cmd`` (morph commands, rad),
        ``throttle``, ``wind_e`` (m/s), and the episode's constants ``t0``,
        ``heading_target``, ``heading_change`` (rad), ``altitude_ref`` (m),
        ``q_lower``/``q_upper`` (rad)."""
        if self._y is None:
            raise RuntimeError("episode_record() before reset()")
        return {
            **self.record.rows(self._k),
            "t0": self._t0,
            "heading_target": self.profile.target,
            "heading_change": self.profile.change,
            "altitude_ref": self.h_ref,
            "q_lower": self.q_lo.copy(),
            "q_upper": self.q_hi.copy(),
            "cmd_lower": self.cmd_lo.copy(),
            "cmd_upper": self.cmd_hi.copy(),
        }

    def _command(self, action):
        """(clipped action, commands [morph (rad)..., throttle], mean squared action change)."""
        a = action_array(action, self.action_names)
        buf = np.empty(self._na + self.n + 1)  # one allocation for both (hot path)
        a_c = buf[: self._na]
        cmd = buf[self._na :]
        da_sq = K.command_into(a, self._q_trim, self._B, self.cmd_lo, self.cmd_hi, self._thr_trim,
                               THROTTLE_SCALE, self._prev_a, a_c, cmd)  # fmt: skip
        if da_sq < 0.0:
            self._bad_action(a)
        return a_c, cmd, da_sq

    def _bad_action(self, a):
        raise_non_finite(a, self.action_names)

    def _wind_now(self, psi: float) -> np.ndarray:
        if self.turb is None:
            return self.wind_e
        g = self.turb.sample()
        c, s = math.cos(psi), math.sin(psi)
        # heading frame -> NED: u along the heading, v to its right, w down
        return self.wind_e + np.array([c * g[0] - s * g[1], s * g[0] + c * g[1], g[2]])

    def _observe(self, y, psi_ref, r_ref):
        """The observation at reset (the step computes it in post_step_into)."""
        K.observe_into(y, self.n, self._par, psi_ref, r_ref, self._task, self._prev_a,
                       self._obs, self._aux)  # fmt: skip
        return self.returned_observation(self._obs)

    def returned_observation(self, obs):
        """The returned observation: a copy, with sensor noise, as a Box or a Dict."""
        out = obs.copy()
        if self.sensor_noise > 0:
            m = self._n_noisy
            out[:m] += (self.sensor_noise * self.np_random.standard_normal(m)).astype(np.float32)
            np.clip(out, -K.OBS_CLIP, K.OBS_CLIP, out=out)
        if self.observation == "dict":
            return {k: out[s].copy() for k, s in self._groups.items()}
        return out

    # ------------------------------------------------------------------ outputs
    def history(self):
        """The episode so far as a :class:`~morphgym.History` (one output per control
        step; M1-M4, F1-F4 and the loads from the exact lattice at each state)."""
        if self._y is None:
            raise RuntimeError("history() before reset()")
        return self.record.history(self.sim, self._k, self._termination)

    def render(self):
        from morphgym.envs.rendering import render_env

        return render_env(self)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):  # the renderer's matplotlib figure is rebuilt on next render()
        return {**self.__dict__, "_renderer": None}


__all__ = ["MorphingGullWingEnv", "REWARD_TERMS"]
