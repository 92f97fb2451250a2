"""The env's per-step arithmetic in one compiled call (observation and tracking errors).

Kept apart from the physics: it reads the simulator's state vector (layout of
``morphgym.dynamics.eom.Layout``: R_e 0:3, quat_eb 3:7, V_b 7:10, omega_b
10:13, q, p, thrust) and writes the normalised observation and the flight
quantities the reward and the termination checks need.
"""

from __future__ import annotations

import math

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

# observation scales (divisors); see the env docstring's observation table
S_AIRSPEED = 10.0  # m/s
S_ANGLE = 0.35  # rad (20 deg)
S_P = 2.0  # rad/s
S_QR = 1.0  # rad/s
S_RREF = 0.2  # rad/s
S_ALT = 50.0  # m
S_CLIMB = 10.0  # m/s
S_MORPH_RATE = 5.0  # rad/s
OBS_CLIP = 10.0
N_FLIGHT = 15  # observation entries before the morph block

# aux entries
AUX = ("airspeed", "alpha", "beta", "roll", "pitch", "heading", "heading_error",
       "altitude_error", "climb_rate", "morph_velocity_ratio", "p_sq_mean",
       "heading_error_target", "in_tolerance")  # fmt: skip


@njit(cache=True)
def observe_into(y, n, V_ref, h_ref, psi_ref, r_ref, wind_e, q_mid, q_half, lever, tmax,
                 prev_a, obs, aux):  # fmt: skip
    """Fill obs (15 + 2n + 1 + n_act,) float32 and aux (11,) float64 from state y."""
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
    e = psi_ref - yaw
    e = (e + math.pi) % (2.0 * math.pi) - math.pi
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
    for i in range(prev_a.shape[0]):
        obs[k0 + i] = prev_a[i]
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


# par: the scalar inputs of post_step_into, by index
P_VREF, P_HREF, P_PSIREF, P_RREF, P_TMAX, P_TARGET = 0, 1, 2, 3, 4, 5
P_ALTBAND, P_VBAND, P_MAXROLL, P_MAXPITCH, P_MAXRATIO = 6, 7, 8, 9, 10
P_HTOL, P_ATOL, P_DASQ, P_SIMSTOP, P_W = 11, 12, 13, 14, 15  # weights from P_W, 10 of them
N_PAR = P_W + 10
# reward error scales: one definition, in morphgym.envs.tasks
R_HEADING = _tasks.HEADING_SCALE
R_ALT = _tasks.ALTITUDE_SCALE
R_V = _tasks.AIRSPEED_SCALE
R_BETA = _tasks.SIDESLIP_SCALE
R_P = _tasks.MORPH_RATE_SCALE
R_ROLLRATE = _tasks.ROLL_RATE_SCALE
R_PITCHRATE = _tasks.PITCH_RATE_SCALE


@njit(cache=True)
def _sat(e, s):
    x = e / s
    return min(x * x, 1.0)


@njit(cache=True)
def post_step_into(y, n, par, wind_e, q_mid, q_half, lever, prev_a, obs, aux, terms):
    """After a control step: observation, aux (AUX + heading error to the target and
    the in-tolerance flag), the reward terms (REWARD_TERMS order) and the termination
    status (:class:`~morphgym.dynamics.status.Status`, OK for none): par[P_SIMSTOP] the
    physics' status of the step, which ends the episode when not OK, else the task's
    checks."""
    observe_into(y, n, par[P_VREF], par[P_HREF], par[P_PSIREF], par[P_RREF], wind_e, q_mid,
                 q_half, lever, par[P_TMAX], prev_a, obs, aux)  # fmt: skip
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
    w = par[P_W:]
    terms[0] = w[0]
    terms[1] = -w[1] * _sat(e, R_HEADING)
    terms[2] = -w[2] * _sat(dh, R_ALT)
    terms[3] = -w[3] * _sat(V - par[P_VREF], R_V)
    terms[4] = -w[4] * _sat(beta, R_BETA)
    terms[5] = -w[5] * min(par[P_DASQ] / 4.0, 1.0)
    terms[6] = -w[6] * min(aux[10] / (R_P * R_P), 1.0)
    terms[7] = -w[7] if code != OK else 0.0
    terms[8] = -w[8] * _sat(y[10], R_ROLLRATE) if w[8] != 0.0 else 0.0  # p, the roll rate
    terms[9] = -w[9] * _sat(y[11], R_PITCHRATE) if w[9] != 0.0 else 0.0  # q, the pitch rate
    et = par[P_TARGET] - yaw
    et = (et + math.pi) % (2.0 * math.pi) - math.pi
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
def _post_row(
    y,
    code,
    done,
    da_sq,
    t_prev,
    t0,
    prf,
    dt,
    h,
    n_sub,
    cmd,
    a_c,
    par,
    wind_e,
    q_mid,
    q_half,
    lever,
    obs,
    aux,
    terms,
    rec_y,
    rec_qc,
    rec_thr,
    rec_w,
    rec_t,
    k,
):
    """After a row's physics: time, history row k, reference at the step's own time,
    :func:`post_step_into` and the reward (the terms summed in REWARD_TERMS order)."""
    n = q_mid.shape[0]
    t = t_prev + dt if done == n_sub else t_prev + done * h
    for i in range(y.shape[0]):
        rec_y[k, i] = y[i]
    for i in range(n):
        rec_qc[k, i] = cmd[i]
    rec_thr[k] = cmd[n]
    for i in range(3):
        rec_w[k, i] = wind_e[i]
    rec_t[k] = t
    psi_ref, r_ref = profile_at(prf, t - t0)
    par[P_PSIREF] = psi_ref
    par[P_RREF] = r_ref
    par[P_DASQ] = da_sq
    par[P_SIMSTOP] = float(code)
    pcode = post_step_into(y, n, par, wind_e, q_mid, q_half, lever, a_c, obs, aux, terms)
    r = 0.0
    for i in range(terms.shape[0]):
        r += terms[i]
    return pcode, r, t, psi_ref, r_ref


@njit(cache=True)
def fused_step(action, q_trim, B, lo, hi, thr_trim, thr_scale, prev_a, a_c, cmd, y, t_prev,
               t0, prf, dt, h, n_sub, model, src, scr, diag_on, diag, par, wind_e, q_mid,
               q_half, lever, obs, aux, terms, rec, k):  # fmt: skip
    """The env's whole control step in one compiled call (constant wind):
    :func:`command_into`, the physics of
    :func:`morphgym.dynamics.control_step.control_step_diag` on y in place (model, src,
    scr: its records), the history row k, the reference heading at the step's end
    (prf: the profile's params, t0 the episode's start) and :func:`post_step_into`, with
    the arithmetic of the separate calls.

    rec = (Y, QC, THR, W, T), the episode record, with row k inside it. Returns
    (physics status, steps done, termination status, reward, t, psi_ref, r_ref), the
    physics status BAD_ACTION for a non-finite action (nothing else done).
    """
    n = q_trim.shape[0]
    da_sq = command_into(action, q_trim, B, lo, hi, thr_trim, thr_scale, prev_a, a_c, cmd)
    if da_sq < 0.0:
        return BAD_ACTION, 0, 0, 0.0, t_prev, 0.0, 0.0
    code, done = control_step_diag(y, cmd[:n], cmd[n], h, n_sub, model, src, scr, diag_on,
                                   diag)  # fmt: skip
    Y, QC, THR, W, T = rec
    pcode, r, t, psi_ref, r_ref = _post_row(
        y, code, done, da_sq, t_prev, t0, prf, dt, h, n_sub, cmd, a_c, par, wind_e, q_mid,
        q_half, lever, obs, aux, terms, Y, QC, THR, W, T, k,
    )  # fmt: skip
    return code, done, pcode, r, t, psi_ref, r_ref


@njit(cache=True)
def fused_step_packed(action, q_trim, B, lo, hi, thr_trim, thr_scale, prev_a, a_c, cmd, y,
                      t_prev, t0, prf, dt, h, n_sub, F, Ix, U8, T32, meta, S, diag_on, diag,
                      par, wind_e, q_mid, q_half, lever, obs, aux, terms, rec, k):  # fmt: skip
    """:func:`fused_step` with the model packed by
    :func:`morphgym.dynamics.control_step.pack_step_model` (five arrays to unbox per
    call instead of ~37): the same arithmetic on the same numbers."""
    model, src, scr = unpack_step_model(F, Ix, U8, T32, meta, S, wind_e)
    return fused_step(action, q_trim, B, lo, hi, thr_trim, thr_scale, prev_a, a_c, cmd, y,
                      t_prev, t0, prf, dt, h, n_sub, model, src, scr, diag_on, diag, par,
                      wind_e, q_mid, q_half, lever, obs, aux, terms, rec, k)  # fmt: skip


@njit(cache=True, parallel=True)
def fused_steps_batch(run, ACT, QT, B, lo, hi, THT, thr_scale, PREV, AC, CMD, Y, T, T0, PRF, dt,
                      h, n_sub, model, src, BB, diag_on, D, PAR, wind_e, q_mid, q_half, lever,
                      OBS, AUX, TERMS, RY, RQC, RTHR, RW, RT, KK, OI, OF):  # fmt: skip
    """:func:`fused_step` for the rows k of N aircraft with run[k], in parallel over
    the rows (numba threads); every per-row input and output is row k of an (N, ...)
    array; model, src: the single step's records (src of kind TABLE), BB =
    :func:`morphgym.dynamics.control_step.batch_buffers` (each numba thread's scratch: a
    row's arithmetic is exactly that of one env's step). OI (N, 4) int64 receives
    (BAD_ACTION or OK, physics status, steps done, termination status), OF (N, 4)
    (reward, t, psi_ref, r_ref); PREV[k] becomes the clipped action AC[k]."""
    n = QT.shape[1]
    # a parallel loop captures plain tuples of arrays and scalars, not records: the
    # records travel as such and each row builds its own from them
    act, thrust, m12, env, limits = model.act[:], model.thrust[:], model.mass[:12], \
        model.env[:], model.limits[:]  # fmt: skip
    bm0, bm1, bm2 = model.mass.bm
    table, rho, cA, seg = src.table[:], src.rho, src.basis.cA, src.seg[:]
    for k in prange(Y.shape[0]):
        if not run[k]:
            continue
        ck = CMD[k]
        da_sq = command_into(ACT[k], QT[k], B, lo, hi, THT[k], thr_scale, PREV[k], AC[k], ck)
        if da_sq < 0.0:
            OI[k, 0] = BAD_ACTION
            continue
        model_k = model_of(act, thrust, m12, bm0, bm1, bm2, env, limits)
        src_k, scr_k = thread_scratch(BB, get_thread_id(), table, rho, cA, seg)
        code, done = control_step_diag(Y[k], ck[:n], ck[n], h, n_sub, model_k, src_k, scr_k,
                                       diag_on, D[k])  # fmt: skip
        pcode, r, t, psi_ref, r_ref = _post_row(
            Y[k], code, done, da_sq, T[k], T0[k], PRF[k], dt, h, n_sub, ck, AC[k], PAR[k],
            wind_e, q_mid, q_half, lever, OBS[k], AUX[k], TERMS[k], RY[k], RQC[k], RTHR[k],
            RW[k], RT[k], KK[k],
        )  # fmt: skip
        for i in range(AC.shape[1]):
            PREV[k, i] = AC[k, i]
        OI[k, 0] = OK
        OI[k, 1] = code
        OI[k, 2] = done
        OI[k, 3] = pcode
        OF[k, 0] = r
        OF[k, 1] = t
        OF[k, 2] = psi_ref
        OF[k, 3] = r_ref


@njit(cache=True)
def batch_books(run, OI, OF, AUX, KK, T, PEAK, INTOL, elapsed, max_steps, max_episode_steps,
                rewards, terms, truncs, ended, t_prev, peak_before, intol_before):  # fmt: skip
    """The batched env's per-row bookkeeping after :func:`fused_steps_batch`, in place:
    rewards, terminations (a termination code), truncations (the env's step limit
    without a termination, or the TimeLimit's count whether or not it ended) and their
    union ``ended``, each 0 where run is False; the step count KK, time T, peak morph
    velocity ratio PEAK and in-tolerance count INTOL of the rows that ran, and the time
    limit's count ``elapsed``; t_prev, peak_before, intol_before: T, PEAK, INTOL
    before."""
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
        r = AUX[i, 9]
        if r > PEAK[i]:
            PEAK[i] = r
        INTOL[i] = INTOL[i] + 1 if AUX[i, 12] != 0.0 else 0
        T[i] = OF[i, 1]
        KK[i] = k_new


@njit(cache=True)
def vector_info_rows(normal, T, T0, OF, PAR, AUX, TERMS, PEAK, CMD, wind_e, D, aux_rows,
                     aux_cols, diag_on, S, cmd, W, DD):  # fmt: skip
    """The batched env's info columns for the rows with normal[i] (a step that did not
    end an episode), zero elsewhere: S (n_scalar + n_terms, N) the scalar keys' rows
    (time, psi_ref, r_ref, AUX columns aux_cols into rows aux_rows, the heading target,
    the airspeed error, the peak ratio) then the reward terms; cmd (N, n + 1) the
    commands; W (N, 3) the wind; with diag_on DD (10, N, 3) the diagnostics' rows."""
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
