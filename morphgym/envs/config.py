"""The configuration of :class:`~morphgym.envs.gull_wing.MorphingGullWingEnv`.

:class:`EnvConfig` holds every constructor keyword of the env with its default, checks
each one when it is made (a ValueError naming the keyword, the value and what is
allowed), normalises it (a single number for a range becomes a pair, ``"auto"`` and
``"task"`` are resolved, ``substeps=None`` becomes the number of RK4 steps) and adds
the quantities derived from them (:attr:`EnvConfig.dt`, the radian forms of the degree
settings, the success criterion, ...). What needs the aircraft (its name, its mesh
presets, its morph variables) is checked by :mod:`morphgym.envs.vehicle`.

Keyword names carry their unit (``_deg``, ``_s``, ``_m``); the derived fields that drop
the suffix are in SI units (rad, rad/s, s, m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from morphgym.dynamics.eom import check_wind_e
from morphgym.envs.actions import ACTION_MODES, ACTION_NAMES, DEFAULT_ACTION_RATE
from morphgym.envs.quality import SuccessCriterion
from morphgym.envs.tasks import REWARD_SHAPES, HeadingProfile, check_weights
from morphgym.envs.turbulence import w20_of

RENDER_MODES = ("human", "rgb_array")
MODELS = ("full", "inertia_only", "rigid")
ACTUATIONS = ("independent", "antisymmetric")
TASKS = ("turn", "hold")
INTEGRATORS = ("rk4", "rkm")
AEROS = ("table", "exact")
OBSERVATIONS = ("box", "dict")
MAX_RK4_STEP_S = 0.02  # the default substeps: RK4 steps of at most this (s)
WIND_MAX = 50.0  # m/s, largest |wind_e| component


# ---------------------------------------------------------------------- validators
def check_number(name, v, lo=-math.inf, hi=math.inf, lo_open=False, unit=""):
    """``v`` as a float in [lo, hi] (or (lo, hi] with ``lo_open``), else ValueError
    naming ``name``, the value and the interval."""
    ok = isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)
    if ok:
        v = float(v)
        ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi
    if not ok:
        a = "(" if lo_open else "["
        raise ValueError(f"{name}={v!r}: must be a finite number in {a}{lo}, {hi}] {unit}")
    return v


def check_range(name, v, lo, hi, unit="", positive=False):
    """A (low, high) pair inside [lo, hi] (``positive``: (lo, hi]); a single number
    means (v, v)."""
    if isinstance(v, int | float) and not isinstance(v, bool):
        v = (v, v)
    if not isinstance(v, tuple | list) or len(v) != 2:
        raise ValueError(f"{name}={v!r}: expected (low, high) in [{lo}, {hi}] {unit}")
    a = check_number(f"{name}[0]", v[0], lo, hi, lo_open=positive, unit=unit)
    b = check_number(f"{name}[1]", v[1], lo, hi, lo_open=positive, unit=unit)
    if b < a:
        raise ValueError(f"{name}={v!r}: low > high")
    return (a, b)


def check_choice(name, v, allowed):
    """``v`` if it is one of ``allowed``, else ValueError listing them."""
    if v not in allowed:
        raise ValueError(f"{name}={v!r}; allowed: {', '.join(map(repr, allowed))}")
    return v


def check_flag(name, v) -> bool:
    if not isinstance(v, bool):
        raise ValueError(f"{name}={v!r}: expected True or False")
    return v


def _optional(check, name, v, *args, **kw):
    return None if v is None else check(name, v, *args, **kw)


def check_rate_limits(v) -> dict | None:
    """``actuator_rate_limit_deg_s``: None (the aircraft file's), or (gull, ruddervon) deg/s
    -> None or a dict morph name -> rad/s."""
    if v is None:
        return None
    if not isinstance(v, tuple | list) or len(v) != 2:
        raise ValueError(
            f"actuator_rate_limit_deg_s={v!r}: expected None or (gull, ruddervon) in "
            "(0, 10000] deg/s"
        )
    g = check_number("actuator_rate_limit_deg_s[0]", v[0], 0.0, 1e4, True, "deg/s")
    r = check_number("actuator_rate_limit_deg_s[1]", v[1], 0.0, 1e4, True, "deg/s")
    g, r = math.radians(g), math.radians(r)
    return {"gull_left": g, "gull_right": g, "ruddervon_left": r, "ruddervon_right": r}


def check_action_rates(v, mode, names) -> np.ndarray | None:
    """``action_rate``: None (the defaults of DEFAULT_ACTION_RATE), one number or one per
    action channel (action units per second at a unit action); only with
    ``action_mode="rate"``."""
    if mode != "rate":
        if v is not None:
            raise ValueError(f"action_rate={v!r}: only with action_mode='rate'; allowed: None")
        return None
    if v is None:
        kind = [("gull" if "gull" in m else "ruddervon" if "ruddervon" in m else "throttle")
                for m in names]  # fmt: skip
        return np.array([DEFAULT_ACTION_RATE[k] for k in kind])
    if isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool):
        v = [v] * len(names)
    if not isinstance(v, tuple | list | np.ndarray) or len(v) != len(names):
        raise ValueError(
            f"action_rate={v!r}: expected None, a number or {len(names)} numbers in (0, 100] "
            f"per second ({', '.join(names)})"
        )
    return np.array([check_number(f"action_rate[{i}]", x, 0.0, 100.0, True, "per s")
                     for i, x in enumerate(v)])  # fmt: skip


def check_wind(v) -> np.ndarray:
    """The env's wind: the simulator's check (:func:`morphgym.dynamics.eom.check_wind_e`)
    and at most WIND_MAX m/s on each axis."""
    w = check_wind_e(v)
    if np.abs(w).max() > WIND_MAX:
        raise ValueError(f"wind_e={v!r}: expected 3 finite numbers (NED, m/s), |w| <= 50")
    return w


# ---------------------------------------------------------------------- the config
@dataclass
class EnvConfig:
    """Every keyword of MorphingGullWingEnv, validated and normalised when made, plus
    the quantities derived from them (the fields after ``action_rate``). The README's
    kwargs table and the env's docstring say what each does."""

    render_mode: str | None = None
    aircraft: object = "gull_wing"  # a bundled name or an Aircraft (checked by vehicle)
    model: str = "full"
    actuation: str = "independent"
    task: str = "turn"
    mesh: object = "coarse"  # a preset name or a mesh spec (checked by vehicle)
    integrator: str = "rk4"
    substeps: int | None = None  # None: the fewest RK4 steps of at most MAX_RK4_STEP_S
    aero: str = "table"
    rtol: float = 1e-6
    control_hz: float = 50.0
    episode_s: float = 30.0
    heading_change_deg: tuple = (30.0, 120.0)
    turn_rate_deg_s: float = 6.0
    turn_accel_deg_s2: float = 3.0
    turn_start_s: float = 1.0
    airspeed_range: tuple = (90.0, 90.0)  # m/s
    altitude_range: tuple = (150.0, 250.0)  # m
    perturbation_scale: float = 1.0
    actuator_omega: float | None = None  # rad/s
    actuator_omega_range: tuple | None = None  # rad/s
    mass_scale_range: tuple | None = None
    inertia_scale_range: tuple | None = None
    wind_e: object = (0.0, 0.0, 0.0)  # NED, m/s; an array once made
    turbulence: object = "task"  # "task" -> "moderate" for hold, else "none"
    sensor_noise: float = 0.0
    reward_weights: dict | None = None
    reward_shape: str = "quadratic"  # the error penalties' form (tasks.REWARD_SHAPES)
    observation: str = "box"
    # append the reference's heading still to turn (target - psi_ref) to the observation
    observe_heading_to_go: bool = False
    step_diagnostics: bool = False
    max_morph_velocity_ratio: float | None = None
    altitude_band_m: float = 100.0
    airspeed_band: float = 30.0  # m/s
    max_roll_deg: float = 85.0
    max_pitch_deg: float = 60.0
    success_heading_tol_deg: float = 5.0
    success_altitude_tol_m: float = 30.0
    success_hold_s: float = 5.0
    success_roll_p2p_deg: float | None = None
    success_pitch_p2p_deg: float | None = None
    success_cmd_rate_deg_s: float | None = None
    success_no_stop_contact: bool = False
    actuator_rate_limit_deg_s: tuple | None = None
    command_margin_deg: float = 0.0  # the servos' travel limits this far inside the stops
    trim_gull_deg: float | str | None = "auto"  # "auto": 0 antisymmetric, None independent
    action_mode: str = "absolute"
    action_rate: object = None  # an array per action channel with action_mode="rate"

    # derived
    dt: float = field(init=False)  # s, the control period
    max_steps: int = field(init=False)  # control steps per episode
    heading_change: tuple = field(init=False)  # deg, (low, high) of the turn's magnitude
    turn_rate: float = field(init=False)  # rad/s
    turn_accel: float = field(init=False)  # rad/s^2
    turn_start: float = field(init=False)  # s
    altitude_band: float = field(init=False)  # m
    max_roll: float = field(init=False)  # rad
    max_pitch: float = field(init=False)  # rad
    success_heading_tol: float = field(init=False)  # rad
    success_altitude_tol: float = field(init=False)  # m
    weights: dict = field(init=False)  # reward term -> weight, defaults filled in
    w20: float = field(init=False)  # m/s, the turbulence's wind at 20 ft
    criterion: SuccessCriterion = field(init=False)
    actuator_rate_limit: dict | None = field(init=False)  # morph name -> rad/s
    command_margin: float = field(init=False)  # rad
    action_names: tuple = field(init=False)

    def __post_init__(self):
        given = {f.name: getattr(self, f.name) for f in fields(self) if f.init}
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode={self.render_mode!r}; allowed: None, 'human', 'rgb_array'"
            )
        self.model = check_choice("model", self.model, MODELS)
        self.actuation = check_choice("actuation", self.actuation, ACTUATIONS)
        # The antisymmetric layout flies about the flat wing, as the paper's antisymmetric
        # turn does: only there does a positive antisymmetric command turn the aircraft
        # right (first rolling left, the adverse M4 roll). About the seagull trim (~34 deg)
        # the same command flattens the right wing, whose added lift rolls the aircraft left.
        g = self.trim_gull_deg
        if isinstance(g, str) and g == "auto":
            g = 0.0 if self.actuation == "antisymmetric" else None
        self.trim_gull_deg = _optional(check_number, "trim_gull_deg", g, -35.0, 45.0, unit="deg")
        self.task = check_choice("task", self.task, TASKS)
        self.integrator = check_choice("integrator", self.integrator, INTEGRATORS)
        self.aero = check_choice("aero", self.aero, AEROS)
        self.observation = check_choice("observation", self.observation, OBSERVATIONS)
        self.rtol = check_number("rtol", self.rtol, 0.0, 1e-2, lo_open=True)
        self.control_hz = check_number("control_hz", self.control_hz, 1.0, 1000.0, unit="Hz")
        self.dt = 1.0 / self.control_hz
        sub = self.substeps
        if sub is None:
            # the fewest RK4 steps of at most MAX_RK4_STEP_S (README: their measured error)
            sub = max(1, math.ceil(round(self.dt / MAX_RK4_STEP_S, 9)))
        if not isinstance(sub, int | np.integer) or isinstance(sub, bool):
            raise ValueError(f"substeps={sub!r}: must be an integer in [1, 100] or None")
        self.substeps = int(check_number("substeps", sub, 1, 100))
        self.episode_s = check_number("episode_s", self.episode_s, 0.0, 3600.0, True, "s")
        self.max_steps = max(1, int(round(self.episode_s * self.control_hz)))
        self.heading_change_deg = self.heading_change = check_range(
            "heading_change_deg", self.heading_change_deg, 0.0, 180.0, "deg"
        )
        self.turn_rate_deg_s = check_number(
            "turn_rate_deg_s", self.turn_rate_deg_s, 0.0, 30.0, lo_open=True, unit="deg/s"
        )
        self.turn_rate = math.radians(self.turn_rate_deg_s)
        self.turn_accel_deg_s2 = check_number(
            "turn_accel_deg_s2", self.turn_accel_deg_s2, 0.0, 100.0, lo_open=True,
            unit="deg/s^2",
        )  # fmt: skip
        self.turn_accel = math.radians(self.turn_accel_deg_s2)
        self.turn_start_s = self.turn_start = check_number(
            "turn_start_s", self.turn_start_s, 0.0, 3600.0, unit="s"
        )
        self.airspeed_range = check_range(
            "airspeed_range", self.airspeed_range, 30.0, 200.0, "m/s"
        )
        self.altitude_range = check_range(
            "altitude_range", self.altitude_range, 10.0, 10000.0, "m"
        )
        self.perturbation_scale = check_number(
            "perturbation_scale", self.perturbation_scale, 0.0, 10.0
        )
        self.actuator_omega = _optional(
            check_number, "actuator_omega", self.actuator_omega, 0.0, 500.0, True, "rad/s"
        )
        self.actuator_omega_range = _optional(
            check_range, "actuator_omega_range", self.actuator_omega_range, 0.0, 500.0,
            "rad/s", True,
        )  # fmt: skip
        self.mass_scale_range = _optional(
            check_range, "mass_scale_range", self.mass_scale_range, 0.5, 2.0
        )
        self.inertia_scale_range = _optional(
            check_range, "inertia_scale_range", self.inertia_scale_range, 0.5, 2.0
        )
        self.wind_e = check_wind(self.wind_e)
        turbulence = self.turbulence
        if turbulence == "task":
            turbulence = "moderate" if self.task == "hold" else "none"
        if turbulence is None:
            turbulence = "none"
        self.w20 = w20_of(turbulence)
        self.turbulence = turbulence
        self.sensor_noise = check_number("sensor_noise", self.sensor_noise, 0.0, 10.0)
        self.weights = check_weights(self.reward_weights)
        self.reward_shape = check_choice("reward_shape", self.reward_shape, REWARD_SHAPES)
        self.step_diagnostics = check_flag("step_diagnostics", self.step_diagnostics)
        self.observe_heading_to_go = check_flag("observe_heading_to_go",
                                                self.observe_heading_to_go)  # fmt: skip
        self.max_morph_velocity_ratio = _optional(
            check_number, "max_morph_velocity_ratio", self.max_morph_velocity_ratio, 0.0,
            10.0, True,
        )  # fmt: skip
        self.altitude_band_m = self.altitude_band = check_number(
            "altitude_band_m", self.altitude_band_m, 0.0, 1e4, True, "m"
        )
        self.airspeed_band = check_number(
            "airspeed_band", self.airspeed_band, 0.0, 200.0, True, "m/s"
        )
        self.max_roll_deg = check_number(
            "max_roll_deg", self.max_roll_deg, 0.0, 180.0, True, "deg"
        )
        self.max_roll = math.radians(self.max_roll_deg)
        self.max_pitch_deg = check_number(
            "max_pitch_deg", self.max_pitch_deg, 0.0, 90.0, True, "deg"
        )
        self.max_pitch = math.radians(self.max_pitch_deg)
        self.success_heading_tol_deg = check_number(
            "success_heading_tol_deg", self.success_heading_tol_deg, 0.0, 180.0, True, "deg"
        )
        self.success_heading_tol = math.radians(self.success_heading_tol_deg)
        self.success_altitude_tol_m = self.success_altitude_tol = check_number(
            "success_altitude_tol_m", self.success_altitude_tol_m, 0.0, 1e4, True, "m"
        )
        self.success_hold_s = check_number(
            "success_hold_s", self.success_hold_s, 0.0, self.episode_s, unit="s"
        )
        self.success_roll_p2p_deg = _optional(
            check_number, "success_roll_p2p_deg", self.success_roll_p2p_deg, 0.0, 180.0, True,
            "deg",
        )  # fmt: skip
        self.success_cmd_rate_deg_s = _optional(
            check_number, "success_cmd_rate_deg_s", self.success_cmd_rate_deg_s, 0.0, 1e5,
            True, "deg/s",
        )  # fmt: skip
        self.success_no_stop_contact = check_flag(
            "success_no_stop_contact", self.success_no_stop_contact
        )
        self.success_pitch_p2p_deg = _optional(
            check_number, "success_pitch_p2p_deg", self.success_pitch_p2p_deg, 0.0, 180.0,
            True, "deg",
        )  # fmt: skip
        roll_tol, rate_tol = self.success_roll_p2p_deg, self.success_cmd_rate_deg_s
        pitch_tol = self.success_pitch_p2p_deg
        self.criterion = SuccessCriterion(
            heading_tol=self.success_heading_tol,
            altitude_tol=self.success_altitude_tol,
            hold_s=self.success_hold_s,
            roll_p2p=None if roll_tol is None else math.radians(roll_tol),
            pitch_p2p=None if pitch_tol is None else math.radians(pitch_tol),
            cmd_rate=None if rate_tol is None else math.radians(rate_tol),
            no_stop_contact=self.success_no_stop_contact,
        )
        self.actuator_rate_limit = check_rate_limits(self.actuator_rate_limit_deg_s)
        self.command_margin_deg = check_number(
            "command_margin_deg", self.command_margin_deg, 0.0, 10.0, unit="deg"
        )
        self.command_margin = math.radians(self.command_margin_deg)
        if self.task == "turn":
            t_turn = self.turn_start + HeadingProfile.duration_of(
                math.radians(self.heading_change[1]), self.turn_rate, self.turn_accel
            )
            if t_turn + self.success_hold_s > self.episode_s + 1e-9:
                raise ValueError(
                    f"heading_change_deg={given['heading_change_deg']!r}: the largest turn "
                    f"ends at {t_turn:.2f} s (turn_start_s + profile at turn_rate_deg_s="
                    f"{given['turn_rate_deg_s']}, turn_accel_deg_s2="
                    f"{given['turn_accel_deg_s2']}), leaving less than success_hold_s="
                    f"{given['success_hold_s']} s of the episode_s={given['episode_s']} s"
                )
        self.action_names = ACTION_NAMES[self.actuation]
        self.action_mode = check_choice("action_mode", self.action_mode, ACTION_MODES)
        self.action_rate = check_action_rates(self.action_rate, self.action_mode,
                                              self.action_names)  # fmt: skip


# the settings MorphingGullWingEnv exposes as attributes of its own (env.dt is
# env.config.dt): the names it has always had
ENV_ATTRIBUTES = (
    "render_mode", "model", "actuation", "trim_gull_deg", "task", "integrator", "aero",
    "observation", "observe_heading_to_go", "rtol", "control_hz", "dt", "substeps",
    "episode_s", "max_steps",
    "heading_change", "turn_rate", "turn_accel", "turn_start", "airspeed_range",
    "altitude_range", "perturbation_scale", "actuator_omega", "actuator_omega_range",
    "mass_scale_range", "inertia_scale_range", "wind_e", "w20", "turbulence", "sensor_noise",
    "weights", "reward_shape", "step_diagnostics", "max_morph_velocity_ratio", "altitude_band",
    "airspeed_band", "max_roll", "max_pitch", "success_heading_tol", "success_altitude_tol",
    "success_hold_s", "criterion", "actuator_rate_limit", "action_names", "action_mode",
    "action_rate", "command_margin_deg",
)  # fmt: skip

__all__ = ["ENV_ATTRIBUTES", "EnvConfig", "check_choice", "check_number", "check_range"]
