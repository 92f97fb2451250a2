"""Per-episode metrics of a turn, from the env's per-step ``info`` (no physics here).

Definitions (the eval table and the experiment use these):

- success: the env's own ``info["is_success"]`` on the last step;
- strict success and the flight-quality figures (roll peak to peak over the hold
  window, hard-stop contacts, command-rate RMS, gull travel, heading overshoot,
  settling time): :func:`morphgym.envs.quality.episode_quality` on the env's episode
  record, under the protocol's criterion (:func:`protocol_criterion`), whatever the
  env's own version; rates with their Wilson 95 % interval;
- heading RMSE: RMS over the episode of psi_ref(t) - psi(t), deg;
- time to 5 deg: first time (s from the episode start) at which the heading is
  within 5 deg of the final target heading (NaN if never);
- altitude loss: the largest drop below the reference altitude, m (0 if none);
- peak sideslip: max |beta|, deg;
- bank RMSE: RMS over the episode of the roll against the coordinated-turn bank of the
  reference turn rate, atan(V r_ref / g), deg (how well the roll follows the turn:
  a policy that rocks its bank while it turns shows here, not in the hold window);
  peak roll: max |roll|, deg;
- adverse roll: the largest roll *opposite* to the commanded turn during the
  first ``ADVERSE_WINDOW_S`` = 2 s of the turn (from the step at which the
  reference heading starts to move), measured from the roll at that step (so the
  start perturbation does not count), deg; 0 if the aircraft never rolls the
  wrong way; NaN on a task without a turn;
- peak |M4| and peak aero roll moment: max over the episode of the body-x
  components of the morphing moment M4 and the aerodynamic moment, N m (NaN when
  the env runs with ``step_diagnostics=False``);
- how the morphing is shaped, from ``info["commands"]`` (gull_left, gull_right,
  ruddervon_left, ruddervon_right, throttle): the peak rate of the antisymmetric
  gull command (gull_left - gull_right) / 2, deg/s; the mean |change| of the
  symmetric gull and ruddervon commands from their first values, deg; the mean
  |change| of the throttle.
"""

from __future__ import annotations

import math

import numpy as np

ADVERSE_WINDOW_S = 2.0
# the evaluation protocol's seed sets (first seed, episodes): tune on the validation
# set; report the test set, never tuned on. Episode i is reset with seed first + i.
SEED_SETS = {"validation": (1_000, 20), "test": (100_000, 100)}
WITHIN_DEG = 5.0
SERIES = (
    "t",
    "roll",
    "heading",
    "psi_ref",
    "beta",
    "alpha",
    "altitude_error",
    "airspeed_error",
    "M4_x",
    "M_aero_x",
)


class EpisodeOutcome:
    """What one episode's ``info`` dicts say of its outcome, at little cost per step:
    success, the termination reason and the sum of each reward term (the keys of
    :meth:`summary` that :class:`EpisodeTracker`, which adds every flight figure, shares)."""

    def __init__(self):
        self.terms: dict[str, float] = {}
        self.success = None
        self.termination = None

    def add(self, info: dict, reward: float | None = None) -> None:
        for k, v in info.get("reward_terms", {}).items():
            self.terms[k] = self.terms.get(k, 0.0) + float(v)
        if "is_success" in info:
            self.success = bool(info["is_success"])
        if info.get("termination"):
            self.termination = info["termination"]

    def summary(self) -> dict:
        return {
            "success": bool(self.success) if self.success is not None else False,
            "termination": self.termination,
            "termination_counts": {self.termination: 1} if self.termination else {},
            "reward_terms": dict(self.terms),
        }


class EpisodeTracker(EpisodeOutcome):
    """Accumulates one episode's ``info`` dicts; :meth:`summary` gives the metrics.

    With ``record=True`` it also keeps the time series for plots (:attr:`series`),
    including the morph commands and, when given, positions from the env.
    """

    def __init__(self, record: bool = False):
        super().__init__()
        self.record = record
        self.n = 0
        self.sq_heading = 0.0
        self.turn_sign = 0.0
        self.t_turn = None
        self.roll_turn = 0.0
        self.adverse = 0.0
        self.t_within = math.nan
        self.alt_loss = 0.0
        self.peak_beta = 0.0
        self.sq_bank = 0.0
        self.peak_roll = 0.0
        self.peak_m4 = math.nan
        self.peak_aero = math.nan
        self.ret = 0.0
        self.t_end = 0.0
        self.cmd0 = None
        self.cmd_prev = None
        self.anti_rate = 0.0
        self.use = np.zeros(3)
        self.series: dict[str, list] = {k: [] for k in SERIES} if record else {}

    def add(self, info: dict, reward: float | None = None) -> None:
        if "heading_error" not in info:  # a reset info or a foreign env
            return
        self.n += 1
        t = float(info["t"])
        self.t_end = t
        e = float(info["heading_error"])
        self.sq_heading += e * e
        e_target = float(info["heading_error_target"])
        if self.n == 1:
            # the first step is 20 ms into the episode: the heading has not moved yet
            self.turn_sign = (
                0.0 if abs(e_target) < math.radians(1.0) else math.copysign(1.0, e_target)
            )
        roll = float(info["roll"])
        if self.t_turn is None and float(info.get("r_ref", 0.0)) != 0.0:
            self.t_turn = t
            self.roll_turn = roll
        if self.t_turn is not None and t <= self.t_turn + ADVERSE_WINDOW_S:
            self.adverse = max(self.adverse, -self.turn_sign * (roll - self.roll_turn))
        if math.isnan(self.t_within) and abs(e_target) <= math.radians(WITHIN_DEG):
            self.t_within = t
        self.alt_loss = max(self.alt_loss, -float(info["altitude_error"]))
        self.peak_beta = max(self.peak_beta, abs(float(info["beta"])))
        bank = math.atan(float(info["airspeed"]) * float(info.get("r_ref", 0.0)) / 9.80665)
        self.sq_bank += (roll - bank) ** 2
        self.peak_roll = max(self.peak_roll, abs(roll))
        if "M4" in info:
            m4 = abs(float(np.asarray(info["M4"])[0]))
            ma = abs(float(np.asarray(info["M_aero_b"])[0]))
            self.peak_m4 = m4 if math.isnan(self.peak_m4) else max(self.peak_m4, m4)
            self.peak_aero = ma if math.isnan(self.peak_aero) else max(self.peak_aero, ma)
        if "commands" in info:
            c = np.asarray(info["commands"], float)
            sym = np.array([0.5 * (c[0] + c[1]), 0.5 * (c[2] + c[3]), c[4]])
            if self.cmd0 is None:
                self.cmd0 = sym
            elif self.cmd_prev is not None:
                dt = max(t - self.t_prev, 1e-9)
                rate = abs(0.5 * ((c[0] - c[1]) - (self.cmd_prev[0] - self.cmd_prev[1]))) / dt
                self.anti_rate = max(self.anti_rate, rate)
            self.use += np.abs(sym - self.cmd0)
            self.cmd_prev = c
            self.t_prev = t
        super().add(info)
        if reward is not None:
            self.ret += float(reward)
        if self.record:
            s = self.series
            s["t"].append(t)
            s["roll"].append(roll)
            s["heading"].append(float(info["heading"]))
            s["psi_ref"].append(float(info["psi_ref"]))
            s["beta"].append(float(info["beta"]))
            s["alpha"].append(float(info["alpha"]))
            s["altitude_error"].append(float(info["altitude_error"]))
            s["airspeed_error"].append(float(info["airspeed_error"]))
            s["M4_x"].append(float(np.asarray(info["M4"])[0]) if "M4" in info else math.nan)
            s["M_aero_x"].append(
                float(np.asarray(info["M_aero_b"])[0]) if "M_aero_b" in info else math.nan
            )

    def summary(self) -> dict:
        deg = math.degrees
        out = super().summary()
        return {
            "success": out["success"],
            "heading_rmse_deg": deg(math.sqrt(self.sq_heading / max(self.n, 1))),
            "time_to_5deg_s": self.t_within,
            "altitude_loss_m": self.alt_loss,
            "peak_beta_deg": deg(self.peak_beta),
            "bank_rmse_deg": deg(math.sqrt(self.sq_bank / max(self.n, 1))),
            "peak_roll_deg": deg(self.peak_roll),
            "adverse_roll_deg": deg(self.adverse) if self.turn_sign != 0.0 else math.nan,
            "turn_sign": self.turn_sign,
            "peak_M4_roll_Nm": self.peak_m4,
            "peak_aero_roll_Nm": self.peak_aero,
            "return": self.ret,
            "length_s": self.t_end,
            "termination": out["termination"],
            "termination_counts": out["termination_counts"],
            "reward_terms": out["reward_terms"],
            "anti_cmd_rate_peak_deg_s": deg(self.anti_rate),
            "sym_gull_use_deg": deg(self.use[0] / max(self.n, 1)),
            "ruddervon_use_deg": deg(self.use[1] / max(self.n, 1)),
            "throttle_use": float(self.use[2] / max(self.n, 1)),
        }


def protocol_criterion(env):
    """The strict criterion of the evaluation protocol for ``env``: the env's own when it
    is strict (v1), else v1's thresholds over the env's tracking tolerances (so a v0 env
    is judged as v1 would judge it)."""
    from dataclasses import replace

    from morphgym.envs.quality import SuccessCriterion

    c = env.unwrapped.criterion
    if c.strict:
        return c
    d = SuccessCriterion()
    return replace(c, roll_p2p=d.roll_p2p, pitch_p2p=d.pitch_p2p, cmd_rate=d.cmd_rate,
                   no_stop_contact=d.no_stop_contact)  # fmt: skip


def flight_quality(env, terminated: bool) -> dict:
    """The ended episode's flight-quality figures and strict success (module docstring)."""
    from morphgym.envs.quality import episode_quality

    u = env.unwrapped
    names = list(u.ac.morph_names)
    gulls = (names.index("gull_left"), names.index("gull_right"))
    return episode_quality(u.episode_record(), float(u.dt), gulls, protocol_criterion(env),
                           terminated)  # fmt: skip


def aggregate(episodes: list[dict]) -> dict:
    """Means over episodes (success as a rate; NaN-aware for optional metrics)."""

    def mean(key):
        v = np.array([e[key] for e in episodes], float)
        v = v[np.isfinite(v)]
        return float(v.mean()) if v.size else math.nan

    def peak(key):
        v = np.array([e[key] for e in episodes], float)
        v = v[np.isfinite(v)]
        return float(v.max()) if v.size else math.nan

    def median(key):
        v = np.array([e.get(key, math.nan) for e in episodes], float)
        v = v[np.isfinite(v)]
        return float(np.median(v)) if v.size else math.nan

    from morphgym.envs.quality import wilson

    n = len(episodes)
    k_strict = sum(bool(e.get("strict_success", False)) for e in episodes)
    lo, hi = wilson(k_strict, n)
    quality = {
        "strict_success_rate": k_strict / n if n else math.nan,
        "strict_success_ci95": [lo, hi],
        "strict_successes": k_strict,
        "roll_p2p_deg": median("roll_p2p_deg"),
        "pitch_p2p_deg": median("pitch_p2p_deg"),
        "bank_rmse_deg": median("bank_rmse_deg"),
        "peak_roll_deg": median("peak_roll_deg"),
        "stop_contact_episodes": sum(e.get("stop_contacts", 0) > 0 for e in episodes),
        "stop_contacts_per_episode": mean("stop_contacts"),
        "anti_cmd_rate_rms_deg_s": median("anti_cmd_rate_rms_deg_s"),
        "cmd_rate_rms_deg_s": median("cmd_rate_rms_deg_s"),
        "gull_travel_deg": median("gull_travel_deg"),
        "gull_saturated_s": median("gull_saturated_s"),
        "heading_overshoot_deg": median("heading_overshoot_deg"),
        "settling_time_s": median("settling_time_s"),
    }
    reasons: dict[str, int] = {}
    for e in episodes:
        if e["termination"]:
            reasons[e["termination"]] = reasons.get(e["termination"], 0) + 1
    return {
        "n_episodes": n,
        "success_rate": float(np.mean([e["success"] for e in episodes])) if n else math.nan,
        "heading_rmse_deg": mean("heading_rmse_deg"),
        "time_to_5deg_s": mean("time_to_5deg_s"),
        "reached_5deg_rate": float(np.mean([math.isfinite(e["time_to_5deg_s"]) for e in episodes]))
        if n
        else math.nan,
        "altitude_loss_m": mean("altitude_loss_m"),
        "peak_beta_deg": mean("peak_beta_deg"),
        "adverse_roll_deg": mean("adverse_roll_deg"),
        "adverse_roll_max_deg": peak("adverse_roll_deg"),
        "peak_M4_roll_Nm": mean("peak_M4_roll_Nm"),
        "peak_aero_roll_Nm": mean("peak_aero_roll_Nm"),
        "return": mean("return"),
        "anti_cmd_rate_peak_deg_s": mean("anti_cmd_rate_peak_deg_s"),
        "sym_gull_use_deg": mean("sym_gull_use_deg"),
        "ruddervon_use_deg": mean("ruddervon_use_deg"),
        "throttle_use": mean("throttle_use"),
        "terminations": reasons,
        **quality,
    }
