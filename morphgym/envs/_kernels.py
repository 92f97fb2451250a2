"""The env's per-step arithmetic in one compiled call (observation and tracking errors).

Kept apart from the physics: it reads the simulator's state vector (layout of
``morphgym.dynamics.eom.Layout``: R_e 0:3, quat_eb 3:7, V_b 7:10, omega_b
10:13, q, p, thrust) and writes the normalised observation and the flight
quantities the reward and the termination checks need.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import get_thread_id, njit, prange

from morphgym.dynamics.control_step import (
    control_step_diag,
    model_of,
    thread_scratch,
    unpack_step_model,
)
from morphgym.dynamics.eom import air_data, dcm_entries
from morphgym.dynamics.status import (
    AIRSPEED_BAND,
    ALTITUDE,
    BAD_ACTION,
    GROUND,
    MORPH_VELOCITY,
    OK,
    PITCH,
    ROLL,
)
from morphgym.envs import tasks as _tasks
from morphgym.envs.actions import rate_row_into

# observation scales (divisors); see the env docstring's observation table
S_AIRSPEED = 10.0  # m/s
S_ANGLE = 0.35  # rad (20 deg)
S_P = 2.0  # rad/s
S_QR = 1.0  # rad/s
S_RREF = 0.2  # rad/s
S_ALT = 50.0  # m
S_CLIMB = 10.0  # m/s
S_MORPH_RATE = 5.0  # rad/s
S_TOGO = 1.0  # rad, the heading to go (observe_heading_to_go)
OBS_CLIP = 10.0
N_FLIGHT = 15  # observation entries before the morph block

# tasks.wrap (an angle to [-pi, pi)) compiled: one definition for Python and the kernels
wrap = njit(cache=True, inline="always")(_tasks.wrap)

# aux entries
AUX = ("airspeed", "alpha", "beta", "roll", "pitch", "heading", "heading_error",
       "altitude_error", "climb_rate", "morph_velocity_ratio", "p_sq_mean",
       "heading_error_target", "in_tolerance")  # fmt: skip

# par: the scalar inputs of observe_into and post_step_into, by index
P_VREF, P_HREF, P_PSIREF, P_RREF, P_TMAX, P_TARGET = 0, 1, 2, 3, 4, 5
P_ALTBAND, P_VBAND, P_MAXROLL, P_MAXPITCH, P_MAXRATIO = 6, 7, 8, 9, 10
P_HTOL, P_ATOL, P_DASQ, P_SIMSTOP, P_W = 11, 12, 13, 14, 15  # weights from P_W, N_W of them
N_W = len(_tasks.REWARD_TERMS)
P_SHAPE = P_W + N_W  # the index of reward_shape in tasks.REWARD_SHAPES (0 quadratic)
N_PAR = P_SHAPE + 1


# The kernels' arguments as named records (NamedTuples of arrays and scalars: numba
# compiles and caches a kernel taking them like one taking the arrays). The env builds
# them once per reset, the batched env once (over its (N, ...) rows, the per-row
# fields then carrying a leading axis of N); a parallel loop builds each row's own.
class StepArrays(NamedTuple):
    """The arrays of one env that its compiled step reads and writes in place; the
    batched env makes them views of its rows (``MorphingGullWingEnv.bind_step_arrays``)
    and steps the (N, ...) rows themselves as one StepArrays."""

    y: np.ndarray  # (14 + 2n,) the state vector (layout of morphgym.dynamics.eom.Layout)
    prev_action: np.ndarray  # (n_actions,) the last applied (clipped) action
    par: np.ndarray  # (N_PAR,) the episode's parameters of the compiled step (P_*)
    obs: np.ndarray  # (n_obs,) float32, the observation before noise
    aux: np.ndarray  # (len(AUX),) the step's flight quantities
    terms: np.ndarray  # (len(REWARD_TERMS),) the reward terms
    diag: np.ndarray  # (10, 3) the diagnostics (rows of episode.DIAG_KEYS)
    record: tuple  # EpisodeRecord.arrays: (y, q_cmd, throttle, wind_e, t) by row


class CommandMap(NamedTuple):
    """The action -> command map of :func:`command_into`: morph commands
    ``clip(q_trim + B a[:-1], lower, upper)`` (rad), throttle
    ``clip(thr_trim + thr_scale a[-1], 0, 1)``."""

    q_trim: np.ndarray  # (n,) rad, the episode's trim commands
    B: np.ndarray  # (n, n_actions - 1) rad per unit action
    lower: np.ndarray  # (n,) rad, the servos' travel limits
    upper: np.ndarray
    thr_trim: float  # the episode's trim throttle
    thr_scale: float  # throttle per unit action


class TaskArrays(NamedTuple):
    """What the step's reference, observation and record read besides
    :class:`StepArrays`: the episode's heading profile and start, the wind and the
    observation's morph scaling."""

    profile: np.ndarray  # (8,) HeadingProfile.params (see profile_at)
    t0: float  # s, absolute time of the reset
    wind_e: np.ndarray  # (3,) m/s NED, the wind held over the step
    q_mid: np.ndarray  # (n,) rad, mid-point of the morph stops
    q_half: np.ndarray  # (n,) rad, their half-range
    lever: np.ndarray  # (n,) m per rad, the morph velocity's lever arms


class StepSettings(NamedTuple):
    """The control step's timing and diagnostics switch, the same for every step."""

    dt: float  # s, the control step
    h: float  # s, the RK4 substep
    n_sub: int  # substeps per control step
    diagnostics: bool  # fill StepArrays.diag (step_diagnostics)


class BatchRows(NamedTuple):
    """The batched env's per-row arrays beside its StepArrays rows: the counters, their
    values before the step, the step's clipped actions and commands and its returns."""

    t: np.ndarray  # (N,) s, absolute time of each row's state
    k: np.ndarray  # (N,) int64, control steps since the row's reset
    peak: np.ndarray  # (N,) the episode's largest morph velocity ratio
    in_tol: np.ndarray  # (N,) int64, consecutive steps within the success tolerances
    elapsed: np.ndarray  # (N,) int64, the time limit's step count
    t_before: np.ndarray  # (N,) t, peak and in_tol before the step (batch_books)
    peak_before: np.ndarray
    in_tol_before: np.ndarray
    a_c: np.ndarray  # (N, n_actions) the clipped actions
    cmd: np.ndarray  # (N, n + 1) the commands: morph (rad)..., throttle
    oi: np.ndarray  # (N, 4) int64: BAD_ACTION or OK, physics status, steps, termination
    of: np.ndarray  # (N, 4): reward, t (s), psi_ref (rad), r_ref (rad/s)


@njit(cache=True)
def observe_into(y, n, par, psi_ref, r_ref, task, prev_a, obs, aux):
    """Fill obs (15 + 2n + 1 + n_act,) float32 and aux (11,) float64 from state y, at
    the reference heading psi_ref (rad) and rate r_ref (rad/s); par: the episode's
    parameters (its reference airspeed and altitude, the full thrust, the target
    heading), task: a :class:`TaskArrays` (the wind and the morph scaling). An obs one
    entry longer (``observe_heading_to_go``) ends with the reference's heading still to
    turn, wrap(target - psi_ref) / S_TOGO."""
    V_ref, h_ref, tmax = par[P_VREF], par[P_HREF], par[P_TMAX]
    wind_e, q_mid, q_half, lever = task.wind_e, task.q_mid, task.q_half, task.lever
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = dcm_entries(y[3], y[4], y[5], y[6])
    u, v, ww = y[7], y[8], y[9]
    # air-relative velocity in body axes: V_b - C_eb^T wind_e
    ua = u - (c00 * wind_e[0] + c10 * wind_e[1] + c20 * wind_e[2])
    va = v - (c01 * wind_e[0] + c11 * wind_e[1] + c21 * wind_e[2])
    wa = ww - (c02 * wind_e[0] + c12 * wind_e[1] + c22 * wind_e[2])
    V, alpha, beta = air_data(ua, va, wa)
    roll = math.atan2(c21, c22)
    pitch = -math.asin(min(1.0, max(-1.0, c20)))
    yaw = math.atan2(c10, c00)
    climb = -(c20 * u + c21 * v + c22 * ww)
    e = wrap(psi_ref - yaw)
    dh = -y[2] - h_ref
    obs[0] = (V - V_ref) / S_AIRSPEED
    obs[1] = alpha / S_ANGLE
    obs[2] = beta / S_ANGLE
    obs[3] = y[10] / S_P
    obs[4] = y[11] / S_QR
    obs[5] = y[12] / S_QR
    obs[6] = math.sin(roll)
    obs[7] = math.cos(roll)
    obs[8] = math.sin(pitch)
    obs[9] = math.cos(pitch)
    obs[10] = math.sin(e)
    obs[11] = math.cos(e)
    obs[12] = r_ref / S_RREF
    obs[13] = dh / S_ALT
    obs[14] = climb / S_CLIMB
    ratio = 0.0
    psq = 0.0
    for i in range(n):
        qi = y[13 + i]
        pi_ = y[13 + n + i]
        obs[N_FLIGHT + i] = (qi - q_mid[i]) / q_half[i]
        obs[N_FLIGHT + n + i] = pi_ / S_MORPH_RATE
        r = abs(pi_) * lever[i]
        if r > ratio:
            ratio = r
        psq += pi_ * pi_
    obs[N_FLIGHT + 2 * n] = y[13 + 2 * n] / tmax
    k0 = N_FLIGHT + 2 * n + 1
    m = prev_a.shape[0]
    for i in range(m):
        obs[k0 + i] = prev_a[i]
    if obs.shape[0] > k0 + m:
        obs[k0 + m] = wrap(par[P_TARGET] - psi_ref) / S_TOGO
    for i in range(obs.shape[0]):
        if obs[i] > OBS_CLIP:
            obs[i] = OBS_CLIP
        elif obs[i] < -OBS_CLIP:
            obs[i] = -OBS_CLIP
    aux[0] = V
    aux[1] = alpha
    aux[2] = beta
    aux[3] = roll
    aux[4] = pitch
    aux[5] = yaw
    aux[6] = e
    aux[7] = dh
    aux[8] = climb
    aux[9] = ratio / V if V > 0 else np.inf
    aux[10] = psq / n


@njit(cache=True)
def command_into(a, q_trim, B, lo, hi, thr_trim, thr_scale, prev, a_out, cmd):
    """Actions -> commands: a clipped to [-1, 1] into a_out; cmd[:n] = clip(q_trim + B a[:-1],
    lo, hi) (rad), cmd[n] = clip(thr_trim + thr_scale a[-1], 0, 1). Returns the mean squared
    change of the clipped action from prev, or -1 if an action is not finite."""
    m = a.shape[0]
    n = q_trim.shape[0]
    d2 = 0.0
    for j in range(m):
        x = a[j]
        if not math.isfinite(x):
            return -1.0
        x = min(max(x, -1.0), 1.0)
        a_out[j] = x
        d = x - prev[j]
        d2 += d * d
    for i in range(n):
        c = q_trim[i]
        for j in range(m - 1):
            c += B[i, j] * a_out[j]
        cmd[i] = min(max(c, lo[i]), hi[i])
    cmd[n] = min(max(thr_trim + thr_scale * a_out[m - 1], 0.0), 1.0)
    return d2 / m


# reward error scales: one definition, in morphgym.envs.tasks
R_HEADING = _tasks.HEADING_SCALE
R_ALT = _tasks.ALTITUDE_SCALE
R_V = _tasks.AIRSPEED_SCALE
R_BETA = _tasks.SIDESLIP_SCALE
R_P = _tasks.MORPH_RATE_SCALE
R_ROLLRATE = _tasks.ROLL_RATE_SCALE
R_PITCHRATE = _tasks.PITCH_RATE_SCALE


@njit(cache=True)
def _sat(e, s, shape):
    """tasks.penalty: shape 0 quadratic min(x^2, 1), 1 asymptotic |x| / (1 + |x|)."""
    x = e / s
    if shape == 1:
        return abs(x) / (1.0 + abs(x))
    return min(x * x, 1.0)


@njit(cache=True)
def post_step_into(y, n, par, task, prev_a, obs, aux, terms):
    """After a control step: observation, aux (AUX + heading error to the target and
    the in-tolerance flag), the reward terms (REWARD_TERMS order) and the termination
    status (:class:`~morphgym.dynamics.status.Status`, OK for none): par[P_SIMSTOP] the
    physics' status of the step, which ends the episode when not OK, else the task's
    checks. task: a :class:`TaskArrays`."""
    observe_into(y, n, par, par[P_PSIREF], par[P_RREF], task, prev_a, obs, aux)
    V, beta, roll, pitch, yaw, e, dh, ratio = aux[0], aux[2], aux[3], aux[4], aux[5], aux[6], \
        aux[7], aux[9]  # fmt: skip
    code = OK
    if par[P_SIMSTOP] != 0.0:
        code = int(par[P_SIMSTOP])
    elif -y[2] < 0.0:
        code = GROUND
    elif abs(dh) > par[P_ALTBAND]:
        code = ALTITUDE
    elif abs(V - par[P_VREF]) > par[P_VBAND]:
        code = AIRSPEED_BAND
    elif abs(roll) > par[P_MAXROLL]:
        code = ROLL
    elif abs(pitch) > par[P_MAXPITCH]:
        code = PITCH
    elif ratio > par[P_MAXRATIO]:
        code = MORPH_VELOCITY
    w = par[P_W : P_W + N_W]
    sh = int(par[P_SHAPE])
    terms[0] = w[0]
    terms[1] = -w[1] * _sat(e, R_HEADING, sh)
    terms[2] = -w[2] * _sat(dh, R_ALT, sh)
    terms[3] = -w[3] * _sat(V - par[P_VREF], R_V, sh)
    terms[4] = -w[4] * _sat(beta, R_BETA, sh)
    terms[5] = -w[5] * min(par[P_DASQ] / 4.0, 1.0)
    terms[6] = -w[6] * min(aux[10] / (R_P * R_P), 1.0)
    terms[7] = -w[7] if code != OK else 0.0
    terms[8] = -w[8] * _sat(y[10], R_ROLLRATE, sh) if w[8] != 0.0 else 0.0  # p, roll rate
    terms[9] = -w[9] * _sat(y[11], R_PITCHRATE, sh) if w[9] != 0.0 else 0.0  # q, pitch rate
    et = wrap(par[P_TARGET] - yaw)
    aux[11] = et
    aux[12] = 1.0 if (abs(et) <= par[P_HTOL] and abs(dh) <= par[P_ATOL]) else 0.0
    return code


@njit(cache=True)
def profile_at(prf, t):
    """(psi_ref, rate) of a :class:`~morphgym.envs.tasks.HeadingProfile` at t (s), from
    its :attr:`~morphgym.envs.tasks.HeadingProfile.params`: the arithmetic of
    :meth:`~morphgym.envs.tasks.HeadingProfile.at`, operation for operation."""
    psi0, sign, D, a, r, tr, tc, start = (prf[0], prf[1], prf[2], prf[3], prf[4], prf[5],
                                          prf[6], prf[7])  # fmt: skip
    tau = t - start
    if tau <= 0.0 or D == 0.0:
        return psi0, 0.0
    if tau < tr:
        s, v = 0.5 * a * tau * tau, a * tau
    elif tau < tr + tc:
        s, v = 0.5 * r * tr + r * (tau - tr), r
    elif tau < 2 * tr + tc:
        u = 2 * tr + tc - tau
        s, v = D - 0.5 * a * u * u, a * u
    else:
        s, v = D, 0.0
    return psi0 + sign * s, sign * v


@njit(cache=True)
def _post_row(code, done, da_sq, t_prev, k, cmd, a_c, arrays, task, settings):
    """After a row's physics (status code, substeps done) from t_prev (s): time, history
    row k of arrays.record, reference at the step's own time, :func:`post_step_into`
    and the reward (the terms summed in REWARD_TERMS order)."""
    n = task.q_mid.shape[0]
    y, par, terms = arrays.y, arrays.par, arrays.terms
    rec_y, rec_qc, rec_thr, rec_w, rec_t = arrays.record
    wind_e = task.wind_e
    dt, h, n_sub = settings.dt, settings.h, settings.n_sub
    t = t_prev + dt if done == n_sub else t_prev + done * h
    for i in range(y.shape[0]):
        rec_y[k, i] = y[i]
    for i in range(n):
        rec_qc[k, i] = cmd[i]
    rec_thr[k] = cmd[n]
    for i in range(3):
        rec_w[k, i] = wind_e[i]
    rec_t[k] = t
    psi_ref, r_ref = profile_at(task.profile, t - task.t0)
    par[P_PSIREF] = psi_ref
    par[P_RREF] = r_ref
    par[P_DASQ] = da_sq
    par[P_SIMSTOP] = float(code)
    pcode = post_step_into(y, n, par, task, a_c, arrays.obs, arrays.aux, terms)
    r = 0.0
    for i in range(terms.shape[0]):
        r += terms[i]
    return pcode, r, t, psi_ref, r_ref


@njit(cache=True, inline="always")
def fused_step(action, a_c, cmd, t_prev, k, arrays, cmap, task, settings, model, src, scr):
    """The env's whole control step in one compiled call (constant wind):
    :func:`command_into` of action by cmap (a :class:`CommandMap`) into a_c and cmd,
    the physics of :func:`morphgym.dynamics.control_step.control_step_diag` on arrays.y
    in place from t_prev (s) (model, src, scr: its records; settings: a
    :class:`StepSettings`), the history row k, the reference heading at the step's end
    (task: a :class:`TaskArrays`) and :func:`post_step_into` into arrays (a
    :class:`StepArrays`), with the arithmetic of the separate calls; then
    arrays.prev_action becomes a_c.

    Returns (physics status, steps done, termination status, reward, t, psi_ref, r_ref),
    the physics status BAD_ACTION for a non-finite action (nothing else done).
    """
    n = cmap.q_trim.shape[0]
    prev_a = arrays.prev_action
    da_sq = command_into(action, cmap.q_trim, cmap.B, cmap.lower, cmap.upper, cmap.thr_trim,
                         cmap.thr_scale, prev_a, a_c, cmd)  # fmt: skip
    if da_sq < 0.0:
        return BAD_ACTION, 0, 0, 0.0, t_prev, 0.0, 0.0
    code, done = control_step_diag(arrays.y, cmd[:n], cmd[n], settings.h, settings.n_sub,
                                   model, src, scr, settings.diagnostics,
                                   arrays.diag)  # fmt: skip
    pcode, r, t, psi_ref, r_ref = _post_row(code, done, da_sq, t_prev, k, cmd, a_c, arrays,
                                            task, settings)  # fmt: skip
    for i in range(a_c.shape[0]):
        prev_a[i] = a_c[i]
    return code, done, pcode, r, t, psi_ref, r_ref


@njit(cache=True)
def fused_step_packed(action, a_c, cmd, t_prev, k, arrays, cmap, task, settings, packed):
    """:func:`fused_step` as the env calls it from Python, at the least cost per call: the
    model packed by :func:`morphgym.dynamics.control_step.pack_step_model` (packed =
    (F, Ix, U8, T32, meta, S): six arrays to unbox instead of ~37), and arrays, cmap,
    task, settings the fields of a :class:`StepArrays`, :class:`CommandMap`,
    :class:`TaskArrays` and :class:`StepSettings` as plain tuples (``tuple(record)``),
    made records again here: numba fingerprints a NamedTuple argument by its class and
    field names at every call (~0.2 us a field, ~5 us for these four). The same
    arithmetic on the same numbers."""
    F, Ix, U8, T32, meta, S = packed
    task = TaskArrays(*task)
    model, src, scr = unpack_step_model(F, Ix, U8, T32, meta, S, task.wind_e)
    return fused_step(action, a_c, cmd, t_prev, k, StepArrays(*arrays), CommandMap(*cmap),
                      task, StepSettings(*settings), model, src, scr)  # fmt: skip


@njit(cache=True)
def fused_rate_step_packed(
    rate, a_abs, c, step, P, a_c, cmd, t_prev, k, arrays, cmap, task, settings, packed
):
    """:func:`fused_step_packed` for ``action_mode="rate"``: the rate action ``rate``
    integrated from arrays.prev_action into a_abs (n_actions,) by
    :func:`~morphgym.envs.actions.rate_row_into` (c (n,) its scratch; ``step``: the
    action units per control step at a unit rate; P the pseudo-inverse of cmap.B), then
    the step on a_abs: the bits of :func:`~morphgym.envs.actions.rate_to_absolute` then
    the step, in one call. BAD_ACTION for a non-finite rate (nothing done)."""
    for j in range(rate.shape[0]):
        if not math.isfinite(rate[j]):
            return BAD_ACTION, 0, 0, 0.0, t_prev, 0.0, 0.0
    q_trim, B, lower, upper, thr_trim, thr_scale = cmap
    rate_row_into(arrays[1], rate, step, q_trim, B, P, lower, upper, thr_trim, thr_scale,
                  a_abs, c)  # fmt: skip
    return fused_step_packed(a_abs, a_c, cmd, t_prev, k, arrays, cmap, task, settings, packed)


@njit(cache=True)
def _row_records(k, A, C, R, S):
    """Row k's records of the batched env's rows, from their fields as plain tuples:
    A of StepArrays (its record's five arrays in line), C of CommandMap, R of
    TaskArrays, S of StepSettings."""
    Y, PREV, PAR, OBS, AUX, TERMS, D, RY, RQC, RTHR, RW, RT = A
    QT, B, lower, upper, THT, thr_scale = C
    PRF, T0, wind_e, q_mid, q_half, lever = R
    dt, h, n_sub, diag_on = S
    arrays = StepArrays(Y[k], PREV[k], PAR[k], OBS[k], AUX[k], TERMS[k], D[k],
                        (RY[k], RQC[k], RTHR[k], RW[k], RT[k]))  # fmt: skip
    return (arrays, CommandMap(QT[k], B, lower, upper, THT[k], thr_scale),
            TaskArrays(PRF[k], T0[k], wind_e, q_mid, q_half, lever),
            StepSettings(dt, h, n_sub, diag_on))  # fmt: skip


@njit(cache=True, parallel=True)
def fused_steps_batch(run, actions, arrays, cmap, task, settings, rows, model, src, BB):
    """:func:`fused_step` for the rows i of N aircraft with run[i], in parallel over
    the rows (numba threads): arrays (:class:`StepArrays`), cmap (:class:`CommandMap`),
    task (:class:`TaskArrays`) and rows (:class:`BatchRows`) hold (N, ...) rows (cmap's
    B, lower, upper and task's wind and morph scaling shared), actions (N, n_actions)
    those of the rows; step k of row i is rows.k[i] + 1; model, src: the single step's
    records (src of kind TABLE), BB = :func:`morphgym.dynamics.control_step.batch_buffers`
    (each numba thread's scratch: a row's arithmetic is exactly that of one env's
    step). rows.oi[i] receives (BAD_ACTION or OK, physics status, steps done,
    termination status), rows.of[i] (reward, t, psi_ref, r_ref)."""
    # a parallel loop captures plain tuples of arrays and scalars, not records: the
    # records travel as such and each row builds its own from them
    Y, PREV, PAR, OBS, AUX, TERMS, D, rec = arrays
    RY, RQC, RTHR, RW, RT = rec
    A = (Y, PREV, PAR, OBS, AUX, TERMS, D, RY, RQC, RTHR, RW, RT)
    C = (cmap.q_trim, cmap.B, cmap.lower, cmap.upper, cmap.thr_trim, cmap.thr_scale)
    R = (task.profile, task.t0, task.wind_e, task.q_mid, task.q_half, task.lever)
    S = (settings.dt, settings.h, settings.n_sub, settings.diagnostics)
    T, KK, AC, CMD, OI, OF = rows.t, rows.k, rows.a_c, rows.cmd, rows.oi, rows.of
    act, thrust, m12, env, limits = model.act[:], model.thrust[:], model.mass[:12], \
        model.env[:], model.limits[:]  # fmt: skip
    bm0, bm1, bm2 = model.mass.bm
    table, rho, cA, seg = src.table[:], src.rho, src.basis.cA, src.seg[:]
    for i in prange(Y.shape[0]):
        if not run[i]:
            continue
        arrays_i, cmap_i, task_i, settings_i = _row_records(i, A, C, R, S)
        model_i = model_of(act, thrust, m12, bm0, bm1, bm2, env, limits)
        src_i, scr_i = thread_scratch(BB, get_thread_id(), table, rho, cA, seg)
        code, done, pcode, r, t, psi_ref, r_ref = fused_step(
            actions[i], AC[i], CMD[i], T[i], KK[i] + 1, arrays_i, cmap_i, task_i, settings_i,
            model_i, src_i, scr_i,
        )  # fmt: skip
        if code == BAD_ACTION:
            OI[i, 0] = BAD_ACTION
            continue
        OI[i, 0] = OK
        OI[i, 1] = code
        OI[i, 2] = done
        OI[i, 3] = pcode
        OF[i, 0] = r
        OF[i, 1] = t
        OF[i, 2] = psi_ref
        OF[i, 3] = r_ref


@njit(cache=True)
def batch_books(run, aux, rows, max_steps, max_episode_steps, rewards, terms, truncs, ended):
    """The batched env's per-row bookkeeping after :func:`fused_steps_batch`, in place:
    rewards, terminations (a termination code), truncations (the env's step limit
    without a termination, or the TimeLimit's count whether or not it ended) and their
    union ``ended``, each 0 where run is False; of rows (:class:`BatchRows`) the step
    count k, time t, peak morph velocity ratio peak and in-tolerance count in_tol of
    the rows that ran (aux: their (N, len(AUX)) flight quantities), the time limit's
    count elapsed, and t_before, peak_before, in_tol_before: t, peak, in_tol before."""
    OI, OF, KK, T, PEAK, INTOL = rows.oi, rows.of, rows.k, rows.t, rows.peak, rows.in_tol
    elapsed, t_prev = rows.elapsed, rows.t_before
    peak_before, intol_before = rows.peak_before, rows.in_tol_before
    for i in range(run.shape[0]):
        t_prev[i] = T[i]
        peak_before[i] = PEAK[i]
        intol_before[i] = INTOL[i]
        if not run[i]:
            rewards[i] = 0.0
            terms[i] = False
            truncs[i] = False
            ended[i] = False
            continue
        rewards[i] = OF[i, 0]
        k_new = KK[i] + 1
        term = OI[i, 3] != OK
        elapsed[i] += 1
        trunc = ((not term) and k_new >= max_steps) or elapsed[i] >= max_episode_steps
        terms[i] = term
        truncs[i] = trunc
        ended[i] = term or trunc
        r = aux[i, 9]
        if r > PEAK[i]:
            PEAK[i] = r
        INTOL[i] = INTOL[i] + 1 if aux[i, 12] != 0.0 else 0
        T[i] = OF[i, 1]
        KK[i] = k_new


@njit(cache=True)
def vector_info_rows(normal, arrays, task, rows, diag_on, aux_rows, aux_cols, S, cmd, W, DD):
    """The batched env's info columns for the rows with normal[i] (a step that did not
    end an episode), zero elsewhere, from its rows (arrays: :class:`StepArrays`, task:
    :class:`TaskArrays`, rows: :class:`BatchRows`): S (n_scalar + n_terms, N) the scalar
    keys' rows (time, psi_ref, r_ref, AUX columns aux_cols into rows aux_rows, the
    heading target, the airspeed error, the peak ratio) then the reward terms; cmd
    (N, n + 1) the commands; W (N, 3) the wind; with diag_on DD (10, N, 3) the
    diagnostics' rows."""
    T, T0, OF, PEAK, CMD = rows.t, task.t0, rows.of, rows.peak, rows.cmd
    PAR, AUX, TERMS, D, wind_e = arrays.par, arrays.aux, arrays.terms, arrays.diag, task.wind_e
    ns = S.shape[0] - TERMS.shape[1]
    for i in range(normal.shape[0]):
        if not normal[i]:
            for r in range(S.shape[0]):
                S[r, i] = 0.0
            for c in range(cmd.shape[1]):
                cmd[i, c] = 0.0
            for a in range(3):
                W[i, a] = 0.0
            if diag_on:
                for j in range(DD.shape[0]):
                    for a in range(3):
                        DD[j, i, a] = 0.0
            continue
        S[0, i] = T[i] - T0[i]
        S[1, i] = OF[i, 2]
        S[2, i] = OF[i, 3]
        S[4, i] = PAR[i, P_TARGET]
        S[8, i] = AUX[i, 0] - PAR[i, P_VREF]
        for j in range(aux_rows.shape[0]):
            S[aux_rows[j], i] = AUX[i, aux_cols[j]]
        S[16, i] = PEAK[i]
        for j in range(TERMS.shape[1]):
            S[ns + j, i] = TERMS[i, j]
        for c in range(cmd.shape[1]):
            cmd[i, c] = CMD[i, c]
        for a in range(3):
            W[i, a] = wind_e[a]
        if diag_on:
            for j in range(DD.shape[0]):
                for a in range(3):
                    DD[j, i, a] = D[i, j, a]
