"""Flight quality of an episode from the env's record: the strict success criterion.

One definition, used by the env's ``info["is_success"]`` (single and batched, at the
episode's last step) and by the evaluation's flight-quality metrics
(``agents/metrics.py``), so that what a table reports is what the env rewards.

The record is the env's per-control-step state and commands (row 0: the reset;
row k: the state after step k and the commands held over it), see
:meth:`morphgym.envs.gull_wing.MorphingGullWingEnv.episode_record`. The state layout is
that of :class:`morphgym.dynamics.eom.Layout` (R_e 0:3, quat_eb 3:7, V_b 7:10, omega_b
10:13, q 13:13+n, p 13+n:13+2n, thrust).

Definitions (all over the last ``hold_s`` of the episode, the *hold window*, unless
said otherwise):

- **tracking**: heading within ``heading_tol`` of the target and altitude within
  ``altitude_tol`` of the reference at every step of the window (the env counts it
  step by step; v0's whole criterion);
- **roll peak to peak**: max - min of the body roll angle over the window, deg;
- **stop contact**: a morph variable on a hard stop (the plastic stop puts it exactly
  on its limit; within ``STOP_TOL_RAD``). Over the window: any contact fails the
  criterion. Over the episode: the number of contact onsets (a variable arriving on a
  stop) for the metrics;
- **command rate RMS**: per morph command (gulls and ruddervons), the RMS over the
  window of its change per control step divided by the control period; the criterion
  reads the largest over the channels, deg/s;
- **antisymmetric command rate RMS**: the same of (gull_left - gull_right) / 2;
- **actuator travel**: the summed |change| of each gull's position over the episode,
  deg (both gulls added);
- **heading overshoot**: how far the heading went past the target in the direction of
  the turn, deg (0 if never; NaN without a turn);
- **settling time**: the time (s from the episode start) after which the heading
  stays within ``heading_tol`` of the target to the end (NaN if it never settles).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from morphgym.envs.tasks import wrap

STOP_TOL_RAD = 1e-9  # on the stop: the plastic impact clamps q exactly to the limit


@dataclass(frozen=True)
class SuccessCriterion:
    """The thresholds of ``info["is_success"]`` (env kwargs ``success_*``).

    ``roll_p2p``, ``pitch_p2p`` (rad) and ``cmd_rate`` (rad/s) of None are not checked;
    ``no_stop_contact=False`` does not check the stops (v0's criterion: tracking only).
    """

    heading_tol: float = math.radians(5.0)  # rad
    altitude_tol: float = 30.0  # m
    hold_s: float = 5.0  # s
    roll_p2p: float | None = math.radians(5.0)  # rad
    pitch_p2p: float | None = math.radians(2.0)  # rad: a porpoising limit cycle fails
    cmd_rate: float | None = math.radians(20.0)  # rad/s
    no_stop_contact: bool = True

    def describe(self) -> str:
        """The criterion in words, e.g. for a results table's header."""
        parts = [f"heading within {math.degrees(self.heading_tol):g} deg and altitude "
                 f"within {self.altitude_tol:g} m"]  # fmt: skip
        for name, v in (("roll", self.roll_p2p), ("pitch", self.pitch_p2p)):
            if v is not None:
                parts.append(f"{name} peak to peak <= {math.degrees(v):g} deg")
        if self.no_stop_contact:
            parts.append("no hard-stop contact")
        if self.cmd_rate is not None:
            parts.append(f"command rate RMS <= {math.degrees(self.cmd_rate):g} deg/s")
        return f"over the last {self.hold_s:g} s: " + ", ".join(parts)

    @property
    def strict(self) -> bool:
        return (self.roll_p2p is not None or self.pitch_p2p is not None
                or self.cmd_rate is not None or self.no_stop_contact)  # fmt: skip


def roll_of(Y: np.ndarray) -> np.ndarray:
    """Body roll angle (rad) of each state row (quaternion scalar first, 3:7)."""
    q0, q1, q2, q3 = Y[:, 3], Y[:, 4], Y[:, 5], Y[:, 6]
    return np.arctan2(2.0 * (q0 * q1 + q2 * q3), 1.0 - 2.0 * (q1 * q1 + q2 * q2))


def pitch_of(Y: np.ndarray) -> np.ndarray:
    """Body pitch angle (rad) of each state row."""
    q0, q1, q2, q3 = Y[:, 3], Y[:, 4], Y[:, 5], Y[:, 6]
    return np.arcsin(np.clip(2.0 * (q0 * q2 - q3 * q1), -1.0, 1.0))


def heading_of(Y: np.ndarray) -> np.ndarray:
    """Heading (rad) of each state row."""
    q0, q1, q2, q3 = Y[:, 3], Y[:, 4], Y[:, 5], Y[:, 6]
    return np.arctan2(2.0 * (q1 * q2 + q0 * q3), 1.0 - 2.0 * (q2 * q2 + q3 * q3))


def on_stop(Q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """(rows, n) bool: each morph variable on one of its hard stops."""
    return (Q <= lower + STOP_TOL_RAD) | (Q >= upper - STOP_TOL_RAD)


def window_rows(n_rows: int, hold_s: float, dt: float) -> int:
    """The first record row of the hold window (the last ``hold_s`` of ``n_rows``)."""
    m = int(round(hold_s / dt))
    return max(0, n_rows - 1 - m)


def _rate_rms(QC: np.ndarray, dt: float) -> np.ndarray:
    if QC.shape[0] < 2:
        return np.zeros(QC.shape[1])
    d = np.diff(QC, axis=0) / dt
    return np.sqrt(np.mean(d * d, axis=0))


def window_checks(Y, QC, n: int, lower, upper, dt: float, crit: SuccessCriterion) -> dict:
    """The strict criterion's checks over the hold window of a record (rows 0..k):
    {"roll_p2p": rad, "pitch_p2p": rad, "stop_contact": bool, "cmd_rate_rms": rad/s
    (largest channel)}."""
    i0 = window_rows(Y.shape[0], crit.hold_s, dt)
    Yw = Y[i0:]
    roll = roll_of(Yw)
    pitch = pitch_of(Yw)
    Qw = Yw[:, 13 : 13 + n]
    # the commands' rate over the window: steps i0+1..k (each against the one before)
    rate = _rate_rms(QC[i0:], dt)
    return {
        "roll_p2p": float(roll.max() - roll.min()) if roll.size else 0.0,
        "pitch_p2p": float(pitch.max() - pitch.min()) if pitch.size else 0.0,
        "stop_contact": bool(on_stop(Qw, lower, upper).any()),
        "cmd_rate_rms": float(rate.max()) if rate.size else 0.0,
    }


def is_success(checks: dict, tracking_ok: bool, terminated: bool, crit: SuccessCriterion) -> bool:
    """The criterion from :func:`window_checks` and the env's tracking count."""
    if terminated or not tracking_ok:
        return False
    if crit.roll_p2p is not None and checks["roll_p2p"] > crit.roll_p2p:
        return False
    if crit.pitch_p2p is not None and checks["pitch_p2p"] > crit.pitch_p2p:
        return False
    if crit.no_stop_contact and checks["stop_contact"]:
        return False
    return not (crit.cmd_rate is not None and checks["cmd_rate_rms"] > crit.cmd_rate)


def episode_quality(rec: dict, dt: float, gulls: tuple[int, int], crit: SuccessCriterion,
                    terminated: bool) -> dict:  # fmt: skip
    """Flight-quality metrics of a whole episode (see the module docstring) and its strict
    success under ``crit``, from a record as
    :meth:`~morphgym.envs.gull_wing.MorphingGullWingEnv.episode_record` gives it.

    ``gulls``: the indices of gull_left and gull_right among the morph variables.
    Angles in deg, rates in deg/s, times in s from the episode's start."""
    deg = math.degrees
    Y, QC, lower, upper = rec["y"], rec["q_cmd"], rec["q_lower"], rec["q_upper"]
    t = rec["t"] - rec["t0"]
    n = QC.shape[1]
    target, change = rec["heading_target"], rec["heading_change"]
    w = window_checks(Y, QC, n, lower, upper, dt, crit)
    Q = Y[:, 13 : 13 + n]
    st = on_stop(Q, lower, upper)
    onsets = int(np.count_nonzero(st[1:] & ~st[:-1]) + np.count_nonzero(st[0]))
    i0 = window_rows(Y.shape[0], crit.hold_s, dt)
    iL, iR = gulls
    anti = 0.5 * (QC[:, iL] - QC[:, iR])
    anti_rms = float(_rate_rms(anti[i0:, None], dt)[0])
    anti_rms_all = float(_rate_rms(anti[:, None], dt)[0])
    travel = float(np.abs(np.diff(Q[:, [iL, iR]], axis=0)).sum())
    # a gull command held at its travel limit (the record's command limits when it has
    # them, else the stops): the commands are clipped there exactly
    c_lo = rec.get("cmd_lower", lower)[[iL, iR]]
    c_hi = rec.get("cmd_upper", upper)[[iL, iR]]
    G = QC[1:, [iL, iR]]
    saturated = ((G <= c_lo + 1e-9) | (G >= c_hi - 1e-9)).any(axis=1)
    e = wrap(target - heading_of(Y))
    dh = -Y[:, 2] - rec["altitude_ref"]
    if change != 0.0:
        s = math.copysign(1.0, change)
        overshoot = deg(max(0.0, float(np.max(-s * e))))
    else:
        overshoot = math.nan
    out = np.abs(e) > crit.heading_tol
    if not out.any():
        settle = float(t[0])
    elif out[-1]:
        settle = math.nan
    else:
        settle = float(t[int(np.flatnonzero(out)[-1]) + 1])
    # tracking over the window (the env counts it step by step from its own errors: the
    # same numbers, rows i0+1..k, since row i0 is the state before the window's first step)
    win = slice(i0 + 1, None) if Y.shape[0] > 1 else slice(0, None)
    tracking = bool(
        np.all(np.abs(e[win]) <= crit.heading_tol) and np.all(np.abs(dh[win]) <= crit.altitude_tol)
    )
    tracking = tracking and (Y.shape[0] - 1) * dt >= crit.hold_s - 1e-9
    return {
        "strict_success": is_success(w, tracking, terminated, crit),
        "tracking_hold": tracking,
        "roll_p2p_deg": deg(w["roll_p2p"]),
        "pitch_p2p_deg": deg(w["pitch_p2p"]),
        "stop_contact_hold": w["stop_contact"],
        "cmd_rate_rms_deg_s": deg(w["cmd_rate_rms"]),
        "stop_contacts": onsets,
        "anti_cmd_rate_rms_deg_s": deg(anti_rms),
        "anti_cmd_rate_rms_episode_deg_s": deg(anti_rms_all),
        "gull_travel_deg": deg(travel),
        "gull_saturated_s": float(np.count_nonzero(saturated)) * dt,
        "heading_overshoot_deg": overshoot,
        "settling_time_s": settle,
    }


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score 95 % interval of a success rate k / n (Wilson 1927)."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1.0 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))
