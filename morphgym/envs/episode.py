"""The env's episode bookkeeping: the record of the episode, the step's info dict, the
termination's name and text, and the success verdict.

Used alike by :class:`~morphgym.envs.gull_wing.MorphingGullWingEnv` and by the batched
env (:mod:`morphgym.envs.vector`), whose rows hold the same arrays:
:class:`~morphgym.envs._kernels.StepArrays` (with the compiled step's other records, in
:mod:`morphgym.envs._kernels`) names the arrays one env's compiled step writes in place,
:class:`EpisodeCounters` its per-episode numbers.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from morphgym.dynamics.status import TERMINATION, Status
from morphgym.envs import _kernels as K
from morphgym.envs.quality import is_success, window_checks
from morphgym.envs.tasks import REWARD_SHAPES, REWARD_TERMS

# the diagnostics of a step (step_diagnostics=True), in the rows of its (10, 3) array:
# the morphing moments and forces, then the aerodynamic force and moment (body axes)
DIAG_KEYS = ("M1", "M2", "M3", "M4", "F1", "F2", "F3", "F4", "F_aero_b", "M_aero_b")
# the float entries of a step's info, in order (then commands, wind_e, reward_terms,
# termination); INFO_FROM_AUX: those that are the compiled step's aux entry of that name
STEP_INFO_FLOATS = (
    "t", "psi_ref", "r_ref", "heading", "heading_target", "heading_error",
    "heading_error_target", "altitude_error", "airspeed_error", "alpha", "beta", "airspeed",
    "roll", "pitch", "climb_rate", "morph_velocity_ratio", "peak_morph_velocity_ratio",
)  # fmt: skip
INFO_FROM_AUX = ("heading", "heading_error", "heading_error_target", "altitude_error",
                 "alpha", "beta", "airspeed", "roll", "pitch", "climb_rate",
                 "morph_velocity_ratio")  # fmt: skip


class EpisodeRecord:
    """The episode's record, one row per control step from the reset (row 0: the reset
    state): ``y`` the state vectors (layout of :class:`morphgym.dynamics.eom.Layout`),
    ``q_cmd`` the morph commands (rad), ``throttle``, ``wind_e`` (NED, m/s), ``t`` (s,
    absolute). The compiled step writes row k of :attr:`arrays` in place."""

    def __init__(self, capacity: int, n_state: int, n_morph: int):
        self.bind(np.zeros((capacity, n_state)), np.zeros((capacity, n_morph)),
                  np.zeros(capacity), np.zeros((capacity, 3)), np.zeros(capacity))  # fmt: skip

    def bind(self, y, q_cmd, throttle, wind_e, t) -> None:
        """Record into these arrays (the batched env's rows) from now on."""
        self.y, self.q_cmd, self.throttle, self.wind_e, self.t = y, q_cmd, throttle, wind_e, t
        self.arrays = (y, q_cmd, throttle, wind_e, t)

    @property
    def capacity(self) -> int:
        return self.t.shape[0]

    def grow(self) -> None:
        """Double the capacity (stepped on past the episode's end)."""
        self.bind(*(np.concatenate((a, np.zeros_like(a))) for a in self.arrays))

    def write(self, k: int, y, q_cmd, throttle, wind_e, t) -> None:
        if k >= self.capacity:
            self.grow()
        self.y[k] = y
        self.q_cmd[k] = q_cmd
        self.throttle[k] = throttle
        self.wind_e[k] = wind_e
        self.t[k] = t

    def rows(self, k: int) -> dict:
        """Copies of rows 0..k: ``t``, ``y``, ``q_cmd``, ``throttle``, ``wind_e``."""
        names = ("t", "y", "q_cmd", "throttle", "wind_e")
        return {name: getattr(self, name)[: k + 1].copy() for name in names}

    def history(self, sim, k: int, termination=None):
        """Rows 0..k as a :class:`~morphgym.History` of ``sim`` (M1-M4, F1-F4 and the
        loads from its exact lattice at each state, in each row's wind; the wind of row k
        is left set); ``termination``: (name, detail) of an episode that ended so."""
        outs = []
        try:
            for j in range(k + 1):
                sim.set_wind(self.wind_e[j])
                y = self.y[j]
                qc = self.q_cmd[j]
                thr = float(self.throttle[j])
                _, d = sim.eom.evaluate(float(self.t[j]), y, qc, thr, diagnostics=True)
                outs.append((float(self.t[j]), y.copy(), qc.copy(), thr, d))
            hist = sim._history(outs)
        finally:
            sim.set_wind(self.wind_e[k])
        if termination is not None:
            hist.status = "stopped"
            hist.reason = f"{termination[0]}: {termination[1]}"
        return hist


class EpisodeDraws(NamedTuple):
    """An episode's random draws (:func:`draw_episode`)."""

    airspeed: float  # m/s, before the trims' grid
    altitude: float  # m
    heading: float  # rad, initial
    heading_change: float  # rad, signed
    perturbations: np.ndarray  # (8,) in [-1, 1] times perturbation_scale
    turbulence_seed: int
    mass_scale: float | None  # None: not randomised
    inertia_scale: float | None
    actuator_omega: float | None  # rad/s; None: the aircraft's


def draw_episode(rng, config) -> EpisodeDraws:
    """An episode's draws from ``rng`` for the env's ``config``: the same draws in the
    same order whatever the reset options, so that fixing one option leaves the others'
    draws unchanged."""
    cfg = config
    u = rng.random(6)
    pert = rng.uniform(-1.0, 1.0, 8) * cfg.perturbation_scale
    turb_seed = int(rng.integers(0, 2**63 - 1))
    lo, hi = cfg.airspeed_range
    V_draw = lo + (hi - lo) * u[0]
    h = cfg.altitude_range[0] + (cfg.altitude_range[1] - cfg.altitude_range[0]) * u[1]
    psi0 = -math.pi + 2.0 * math.pi * u[2]
    a, b = cfg.heading_change
    change = math.radians(a + (b - a) * u[3]) * (1.0 if u[4] < 0.5 else -1.0)

    def draw(r, uu):
        return None if r is None else r[0] + (r[1] - r[0]) * uu

    u2 = rng.random(3)
    om = draw(cfg.actuator_omega_range, u2[2])
    return EpisodeDraws(V_draw, h, psi0, change, pert, turb_seed,
                        draw(cfg.mass_scale_range, u2[0]), draw(cfg.inertia_scale_range, u2[1]),
                        cfg.actuator_omega if om is None else om)  # fmt: skip


class EpisodeCounters(NamedTuple):
    """One env's per-episode numbers beside its StepArrays: the command map's trim,
    the times, the heading profile and the step counters."""

    q_trim: np.ndarray  # (n,) rad, the trim's morph commands
    thr_trim: float  # the trim's throttle
    t: float  # s, absolute time of the state
    t0: float  # s, absolute time of the reset
    profile_params: np.ndarray  # (8,) HeadingProfile.params
    k: int  # control steps since the reset
    peak_ratio: float  # the episode's largest morph velocity ratio
    in_tol: int  # consecutive steps within the success tolerances


class StepConstants(NamedTuple):
    """One env's constants of its compiled step, the same for every episode: the
    action -> command map (morph commands ``q_trim + command_matrix a[:-1]``) and the
    observation's morph scaling."""

    command_matrix: np.ndarray  # (n, n_actions - 1) rad per unit action
    command_pinv: np.ndarray | None  # its pseudo-inverse (action_mode="rate")
    rate_step: np.ndarray | None  # action units per control step at a unit rate action
    cmd_lower: np.ndarray  # (n,) rad, the command limits (the stops less the margin)
    cmd_upper: np.ndarray
    q_mid: np.ndarray  # (n,) rad, their mid-point and half-range (observation scaling)
    q_half: np.ndarray
    lever: np.ndarray  # (n,) m per rad, the morph velocity's lever arms


def step_parameters(airspeed_ref, altitude_ref, thrust_max, heading_target, config):
    """The (K.N_PAR,) parameters of an episode's compiled step (K.P_*): its references,
    the env's limits and success tolerances (``config``: an EnvConfig) and the reward
    weights; the step fills in its own reference heading, rate and action change."""
    cfg = config
    par = np.zeros(K.N_PAR)
    par[K.P_VREF] = airspeed_ref
    par[K.P_HREF] = altitude_ref
    par[K.P_TMAX] = thrust_max
    par[K.P_TARGET] = heading_target
    par[K.P_ALTBAND] = cfg.altitude_band
    par[K.P_VBAND] = cfg.airspeed_band
    par[K.P_MAXROLL] = cfg.max_roll
    par[K.P_MAXPITCH] = cfg.max_pitch
    par[K.P_MAXRATIO] = (
        np.inf if cfg.max_morph_velocity_ratio is None else cfg.max_morph_velocity_ratio
    )
    par[K.P_HTOL] = cfg.success_heading_tol
    par[K.P_ATOL] = cfg.success_altitude_tol
    par[K.P_W : K.P_SHAPE] = [cfg.weights[k] for k in REWARD_TERMS]
    par[K.P_SHAPE] = REWARD_SHAPES.index(cfg.reward_shape)
    return par


def step_info(t, psi_ref, r_ref, aux, heading_target, airspeed_ref, peak_ratio, commands,
              wind_e, terms, termination=None, diag=None) -> dict:  # fmt: skip
    """A step's info dict (the README's info table) from the compiled step's ``aux`` (a
    list in K.AUX order) and reward ``terms`` (an array in REWARD_TERMS order).
    ``termination``: None, or (name, detail) of termination_of; ``diag``: the
    diagnostics' rows in DIAG_KEYS order, or None without step_diagnostics.
    ``commands`` is put in as given, ``wind_e`` copied."""
    V, alpha, beta, roll, pitch, yaw, e_psi, dh, climb, ratio, _, e_target, _ = aux
    info = {
        "t": t,
        "psi_ref": psi_ref,
        "r_ref": r_ref,
        "heading": yaw,
        "heading_target": heading_target,
        "heading_error": e_psi,
        "heading_error_target": e_target,
        "altitude_error": dh,
        "airspeed_error": V - airspeed_ref,
        "alpha": alpha,
        "beta": beta,
        "airspeed": V,
        "roll": roll,
        "pitch": pitch,
        "climb_rate": climb,
        "morph_velocity_ratio": ratio,
        "peak_morph_velocity_ratio": peak_ratio,
        "commands": commands,
        "wind_e": wind_e.copy(),
        "reward_terms": dict(zip(REWARD_TERMS, terms.tolist(), strict=True)),
        "termination": None if termination is None else termination[0],
    }
    if termination is not None:
        info["termination_detail"] = termination[1]
    if diag is not None:  # each row a view of one copy, or the arrays of a list as given
        info.update(zip(DIAG_KEYS, diag.copy() if isinstance(diag, np.ndarray) else diag,
                        strict=True))  # fmt: skip
    return info


def reset_info(psi_ref, heading_target, heading_change, airspeed_ref, altitude_ref,
               turbulence_seed, trim_commands) -> dict:  # fmt: skip
    """The info dict of a reset."""
    return {
        "t": 0.0,
        "psi_ref": psi_ref,
        "heading_target": heading_target,
        "heading_change": heading_change,
        "airspeed_ref": airspeed_ref,
        "altitude_ref": altitude_ref,
        "turbulence_seed": turbulence_seed,
        "trim": dict(trim_commands),
    }


def termination_of(code: int, status: str, aux, altitude: float, config, airspeed_ref):
    """(reason, detail) for a termination status of the compiled step
    (:class:`~morphgym.dynamics.status.Status`, named by ``status.TERMINATION``): the
    physics' own, whose detail is the simulator's ``status`` text, or the task's, from
    the step's ``aux`` list, the ``altitude`` (m) and the env's limits (``config``: an
    EnvConfig)."""
    code = Status(code)
    if code.stopped:
        return TERMINATION[code], status
    V, _, _, roll, pitch, _, _, dh, _, ratio = aux[:10]
    deg = math.degrees
    cfg = config
    detail = {
        Status.GROUND: f"below the ground (altitude {altitude:.1f} m)",
        Status.ALTITUDE: f"altitude error {dh:.1f} m beyond +-{cfg.altitude_band} m",
        Status.AIRSPEED_BAND: (
            f"airspeed {V:.1f} m/s more than {cfg.airspeed_band} m/s from {airspeed_ref}"
        ),
        Status.ROLL: f"roll {deg(roll):.1f} deg beyond +-{deg(cfg.max_roll):.0f} deg",
        Status.PITCH: f"pitch {deg(pitch):.1f} deg beyond +-{deg(cfg.max_pitch):.0f} deg",
        Status.MORPH_VELOCITY: (
            f"morph velocity ratio {ratio:.3f} > {cfg.max_morph_velocity_ratio}"
        ),
    }[code]
    return TERMINATION[code], detail


def episode_success(terminated: bool, info: dict, in_tol: int, dt: float, criterion,
                    record: EpisodeRecord, k: int, q_lower, q_upper) -> bool:  # fmt: skip
    """The episode's ``is_success`` (:mod:`morphgym.envs.quality`) after k steps, of
    which the last ``in_tol`` within the tracking tolerances; with a strict criterion its
    window checks go in ``info["success_checks"]``."""
    tracking = in_tol * dt >= criterion.hold_s - 1e-9
    if not criterion.strict:
        return bool(not terminated and tracking)
    m = k + 1
    checks = window_checks(record.y[:m], record.q_cmd[:m], q_lower.shape[0], q_lower, q_upper,
                           dt, criterion)  # fmt: skip
    checks["tracking"] = bool(tracking)
    info["success_checks"] = checks
    return is_success(checks, tracking, terminated, criterion)


__all__ = ["DIAG_KEYS", "EpisodeRecord", "step_info", "termination_of"]
