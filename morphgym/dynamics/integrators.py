"""Explicit Runge-Kutta integrators for state vectors (paper Fig. 2, Fig. 14).

The paper (Obradovic & Subbarao 2011, section IV.A.3 "Numerics and Timing")
propagates the equations of motion with an adaptive Runge-Kutta-Merson
scheme: the step size keeps the maximum relative truncation error of each
step below a user tolerance, a step with a larger error estimate is
rejected and retried with a smaller step (the "TOL" loop of Fig. 2), and
Fig. 14 plots the relative error and dt of every step. This module is that
loop, written for any right-hand side, plus the classic fixed-step RK4 used
by the RL environment (several substeps per control step).

Everything here works on a state ``y``: a 1-D float64 array of shape
``(n,)`` in whatever units the caller's right-hand side ``f(t, y) -> dy/dt``
uses (shape ``(n,)``, units of y per second); ``t`` is time in seconds.

Conventions shared by every integrator in this module:

- ``f`` receives a fresh array for ``y`` at every call (it may keep a
  reference or a view of it), and its return value is copied into the
  integrator's own stage buffers, so ``f`` may return an internal buffer it
  reuses. ``f`` must not modify its ``y`` argument in place.
- Hooks: ``post_step(t, y) -> y | None`` runs after every accepted step and
  may return a corrected state (e.g. a renormalised quaternion; ``None``
  keeps ``y``, which it may also have corrected in place);
  ``stop(t, y) -> str | None`` runs after ``post_step`` and ends the run
  early with status ``"stopped: <reason>"`` when it returns a non-empty
  reason (e.g. an envelope exit); ``callback(t, y)`` runs at every output
  point (including ``t0``), its return value ignored. The array passed to
  the hooks is never modified by the integrator afterwards.
- Outputs: with ``dt_out`` the steps are shortened to land exactly on the
  output times ``t0 + k*dt_out`` (no dense output / interpolation), and
  ``t_end`` is always the last output time. Without ``dt_out`` every
  accepted step is an output. A run that ends early (stop hook, step-size
  underflow, divergence) appends its last accepted state, so ``t_out[-1] ==
  t_final`` always and outputs never contain non-finite values.

References: R. H. Merson, "An operational method for the study of
integration processes", Proc. Symp. Data Processing, Weapons Research
Establishment, Salisbury, Australia, 1957; E. Hairer, S. P. Norsett,
G. Wanner, "Solving Ordinary Differential Equations I", 2nd ed., Springer
1993, sections II.4 (starting step size, step-size control) and II.5
(Merson's method, Table 4.1).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "IntegrationError",
    "IntegrationResult",
    "RKMerson",
    "integrate_fixed",
    "rk4_step",
    "rk_merson_step",
]

RHS = Callable[[float, np.ndarray], np.ndarray]

STATUS_OK = "ok"
STATUS_UNDERFLOW = "step size underflow"
STATUS_DIVERGED = "diverged"
STATUS_MAX_STEPS = "max steps exceeded"

_THIRD = 1.0 / 3.0
_SIXTH = 1.0 / 6.0
_THIRTIETH = 1.0 / 30.0


class IntegrationError(RuntimeError):
    """Raised on failure only when the caller asks (``raise_on_failure``).

    ``result`` holds the partial :class:`IntegrationResult` up to the last
    accepted step.
    """

    def __init__(self, message: str, result: IntegrationResult):
        super().__init__(message)
        self.result = result


@dataclass
class IntegrationResult:
    """Output of :meth:`RKMerson.integrate` and :func:`integrate_fixed`.

    Attributes:
        t_out: output times, shape ``(m,)`` [s].
        y_out: states at ``t_out``, shape ``(m, n)``; always finite.
        steps_t: start time of every attempted step, shape ``(s,)`` [s].
        steps_h: size of every attempted step, shape ``(s,)`` [s].
        steps_err: error norm of every attempted step, shape ``(s,)``:
            ``max_i |E_i| / (atol_i + rtol * max(|y_i|, |y_new_i|))`` as in
            the paper's Fig. 14 (a step is accepted when it is <= 1); ``inf``
            for a step whose stages were not finite; ``nan`` for fixed-step
            runs, which have no estimate.
        steps_accepted: accepted flag of every attempted step, shape ``(s,)``.
        n_accepted, n_rejected: counts of accepted and rejected steps.
        n_f_evals: number of right-hand-side evaluations.
        status: ``"ok"`` (reached ``t_end``), ``"stopped: <reason>"`` (stop
            hook), ``"step size underflow"`` (h fell below ``h_min``),
            ``"diverged"`` (non-finite right-hand side or state that
            shrinking the step did not cure) or ``"max steps exceeded"``.
        t_final, y_final: time and state of the last accepted step (finite).
        n_forced: steps accepted at h_min although they failed the tolerance
            (``RKMerson(accept_at_h_min=True)``; 0 otherwise).
    """

    t_out: np.ndarray
    y_out: np.ndarray
    steps_t: np.ndarray
    steps_h: np.ndarray
    steps_err: np.ndarray
    steps_accepted: np.ndarray
    n_accepted: int
    n_rejected: int
    n_f_evals: int
    status: str
    t_final: float
    y_final: np.ndarray
    n_forced: int = 0

    @property
    def ok(self) -> bool:
        """True when the run reached ``t_end``."""
        return self.status == STATUS_OK

    @property
    def stop_reason(self) -> str | None:
        """The stop hook's reason, or None if the run was not stopped by it."""
        prefix = "stopped: "
        return self.status[len(prefix) :] if self.status.startswith(prefix) else None


# ---------------------------------------------------------------------------
# argument checks


def _finite_float(name: str, value, *, positive: bool = False, nonneg: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {name}={value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {name}={value!r}")
    if positive and not x > 0.0:
        raise ValueError(f"{name} must be > 0, got {name}={value!r}")
    if nonneg and not x >= 0.0:
        raise ValueError(f"{name} must be >= 0, got {name}={value!r}")
    return x


def _check_span(t0, t_end) -> tuple[float, float]:
    t0 = _finite_float("t0", t0)
    t_end = _finite_float("t_end", t_end)
    if not t_end > t0:
        raise ValueError(f"t_end must be > t0, got t_end={t_end!r} with t0={t0!r}")
    return t0, t_end


def _check_y0(y0) -> np.ndarray:
    try:
        y = np.array(y0, dtype=np.float64)  # always a private copy
    except (TypeError, ValueError):
        raise ValueError(f"y0 must be a 1-D array of real numbers, got y0={y0!r}") from None
    if y.ndim != 1 or y.size == 0:
        raise ValueError(f"y0 must be a non-empty 1-D array, got y0 with shape {y.shape}")
    if not np.isfinite(y).all():
        bad = np.flatnonzero(~np.isfinite(y))
        raise ValueError(f"y0 must be finite, got y0={y0!r} (non-finite at indices {bad})")
    return y


def _output_times(t0: float, t_end: float, dt_out) -> np.ndarray | None:
    """Output grid ``t0 + k*dt_out`` up to ``t_end``, ``t_end`` always last."""
    if dt_out is None:
        return None
    dt = _finite_float("dt_out", dt_out, positive=True)
    n = int(math.floor((t_end - t0) / dt + 1e-9))
    times = t0 + dt * np.arange(n + 1, dtype=np.float64)
    if abs(times[-1] - t_end) <= 1e-9 * dt:
        times[-1] = t_end
    else:
        times = np.append(times, t_end)
    return times


def _call_post_step(post_step, t: float, y: np.ndarray) -> np.ndarray:
    y2 = post_step(t, y)
    if y2 is None:
        return y
    y2 = np.asarray(y2, dtype=np.float64)
    if y2.shape != y.shape:
        raise ValueError(
            f"post_step must return a state of shape {y.shape}, got shape {y2.shape} at t={t!r}"
        )
    return y2


class _Recorder:
    """Output points and the per-attempt step record (plain Python lists)."""

    __slots__ = ("times", "t_list", "y_list", "st", "sh", "se", "sa", "k")

    def __init__(self, times: np.ndarray | None):
        self.times = times
        self.k = 0  # index of the next output time in ``times``
        self.t_list: list[float] = []
        self.y_list: list[np.ndarray] = []
        self.st: list[float] = []
        self.sh: list[float] = []
        self.se: list[float] = []
        self.sa: list[bool] = []

    def output(self, t: float, y: np.ndarray, callback) -> None:
        self.t_list.append(t)
        self.y_list.append(y.copy())
        if callback is not None:
            callback(t, y)

    def result(self, status, t, y, n_acc, n_rej, nfev, raise_on_failure) -> IntegrationResult:
        if not self.t_list or self.t_list[-1] != t:
            self.t_list.append(t)
            self.y_list.append(y.copy())
        res = IntegrationResult(
            t_out=np.array(self.t_list, dtype=np.float64),
            y_out=np.array(self.y_list, dtype=np.float64),
            steps_t=np.array(self.st, dtype=np.float64),
            steps_h=np.array(self.sh, dtype=np.float64),
            steps_err=np.array(self.se, dtype=np.float64),
            steps_accepted=np.array(self.sa, dtype=bool),
            n_accepted=n_acc,
            n_rejected=n_rej,
            n_f_evals=nfev,
            status=status,
            t_final=t,
            y_final=y.copy(),
        )
        if raise_on_failure and status in (STATUS_UNDERFLOW, STATUS_DIVERGED, STATUS_MAX_STEPS):
            raise IntegrationError(f"integration failed at t={t!r}: {status}", res)
        return res


# ---------------------------------------------------------------------------
# Runge-Kutta-Merson


class _MersonWork:
    """Stage buffers for one state size (reused across steps)."""

    __slots__ = ("k1", "k2", "k3", "k4", "k5", "ynew", "err", "s1", "s2")

    def __init__(self, n: int):
        for name in self.__slots__:
            setattr(self, name, np.empty(n))


def _merson_stages(f: RHS, t: float, y: np.ndarray, h: float, f0: np.ndarray, w: _MersonWork):
    """One Merson step into ``w.ynew`` / ``w.err``.

    Returns the number of f evaluations made (4) and whether every stage was
    finite; on a non-finite stage it stops early (fewer evaluations).
    """
    k1, k2, k3, k4, k5 = w.k1, w.k2, w.k3, w.k4, w.k5
    fin = math.isfinite
    np.multiply(f0, h, out=k1)
    # k2 = h f(t + h/3, y + k1/3)
    ys = k1 * _THIRD
    ys += y
    np.multiply(f(t + h * _THIRD, ys), h, out=k2)
    if not fin(k2.dot(k2)):
        return 1, False
    # k3 = h f(t + h/3, y + (k1 + k2)/6)
    ys = k1 + k2
    ys *= _SIXTH
    ys += y
    np.multiply(f(t + h * _THIRD, ys), h, out=k3)
    if not fin(k3.dot(k3)):
        return 2, False
    # k4 = h f(t + h/2, y + (k1 + 3 k3)/8)
    ys = k3 * 3.0
    ys += k1
    ys *= 0.125
    ys += y
    np.multiply(f(t + 0.5 * h, ys), h, out=k4)
    if not fin(k4.dot(k4)):
        return 3, False
    # k5 = h f(t + h, y + (k1 - 3 k3 + 4 k4)/2)   (k2 is free now: scratch)
    ys = k4 * 4.0
    np.multiply(k3, 3.0, out=k2)
    ys -= k2
    ys += k1
    ys *= 0.5
    ys += y
    np.multiply(f(t + h, ys), h, out=k5)
    if not fin(k5.dot(k5)):
        return 4, False
    # y_new = y + (k1 + 4 k4 + k5)/6
    ynew = w.ynew
    np.multiply(k4, 4.0, out=ynew)
    ynew += k1
    ynew += k5
    ynew *= _SIXTH
    ynew += y
    # E = (2 k1 - 9 k3 + 8 k4 - k5)/30
    err = w.err
    np.multiply(k4, 8.0, out=err)
    np.multiply(k3, 9.0, out=k2)
    err -= k2
    np.multiply(k1, 2.0, out=k2)
    err += k2
    err -= k5
    err *= _THIRTIETH
    return 4, fin(ynew.dot(ynew))


def rk_merson_step(f: RHS, t: float, y, h: float, k1=None):
    """One Runge-Kutta-Merson step (Merson 1957) with its error estimate.

    The 5-stage scheme::

        k1 = h f(t, y)
        k2 = h f(t + h/3, y + k1/3)
        k3 = h f(t + h/3, y + (k1 + k2)/6)
        k4 = h f(t + h/2, y + (k1 + 3 k3)/8)
        k5 = h f(t + h,   y + (k1 - 3 k3 + 4 k4)/2)
        y_new = y + (k1 + 4 k4 + k5)/6            (4th order)
        E     = (2 k1 - 9 k3 + 8 k4 - k5)/30      (y_new minus the embedded
                                                  solution (k1 + 3 k3 + 4 k4 + 2 k5)/10)

    For linear constant-coefficient ODEs ``E`` is the exact leading term of
    the local error of ``y_new`` (O(h^5)); for nonlinear problems the
    embedded solution is only 3rd order, so ``E`` is O(h^4) and errs on the
    conservative side for small h.

    Args:
        f: right-hand side ``f(t, y) -> dy/dt``, shape ``(n,)``.
        t: time at the start of the step [s].
        y: state at ``t``, shape ``(n,)``.
        h: step size [s].
        k1: ``f(t, y)`` if already known (the derivative, *not* multiplied
            by h), e.g. to retry a rejected step from the same point.

    Returns:
        ``(y_new, err, f0)``: the 4th-order state at ``t + h`` (shape
        ``(n,)``), the error estimate vector ``E`` (shape ``(n,)``, same units
        as y) and ``f0 = f(t, y)`` (shape ``(n,)``) for reuse as ``k1=`` on a
        retry. Merson's scheme does not evaluate f at ``(t + h, y_new)``, so
        there is no first stage of the next step to hand back. Non-finite
        stages propagate into the returned arrays (the adaptive integrator
        checks them).
    """
    y = np.asarray(y, dtype=np.float64)
    t = float(t)
    h = float(h)
    f0 = np.array(f(t, y) if k1 is None else k1, dtype=np.float64)
    w = _MersonWork(y.size)
    if _merson_stages(f, t, y, h, f0, w)[1]:
        return w.ynew, w.err, f0
    # a stage was not finite: redo the step without early exit so the
    # non-finite values show in the outputs
    with np.errstate(all="ignore"):
        k1_ = h * f0
        k2 = h * np.asarray(f(t + h * _THIRD, y + k1_ * _THIRD), dtype=np.float64)
        k3 = h * np.asarray(f(t + h * _THIRD, y + (k1_ + k2) * _SIXTH), dtype=np.float64)
        k4 = h * np.asarray(f(t + 0.5 * h, y + (k1_ + 3.0 * k3) * 0.125), dtype=np.float64)
        k5 = h * np.asarray(f(t + h, y + (k1_ - 3.0 * k3 + 4.0 * k4) * 0.5), dtype=np.float64)
        ynew = y + (k1_ + 4.0 * k4 + k5) * _SIXTH
        err = (2.0 * k1_ - 9.0 * k3 + 8.0 * k4 - k5) * _THIRTIETH
    return ynew, err, f0


class RKMerson:
    """Adaptive Runge-Kutta-Merson integrator with step rejection (paper Fig. 2).

    Error norm of a step (the "relative error" of the paper's Fig. 14)::

        err = max_i |E_i| / (atol_i + rtol * max(|y_i|, |y_new_i|))

    with ``E`` Merson's error estimate (:func:`rk_merson_step`). A step with
    ``err <= 1`` is accepted, otherwise rejected and retried from the same
    point (f at the start point is reused). The next step size is
    ``h * clip(safety * err**(-1/5), shrink, grow)`` (the exponent assumes
    the O(h^5) estimate of linear problems; for nonlinear ones the estimate
    is O(h^4) and the control errs on the safe side; no growth right after a
    rejection), limited to ``[h_min, h_max]`` (steps landing on an output
    time may be shorter than ``h_min``). A step with a non-finite stage
    or state (tested through ``k.dot(k)``, so entries beyond ~1e154 count as
    non-finite too) counts as rejected with ``err = inf`` and is retried ``shrink``
    times smaller; more than ``max_nonfinite`` such retries in a row, or a
    step that would have to go below ``h_min`` because of them, end the run
    with status ``"diverged"``. A step that would have to go below ``h_min``
    to meet the tolerance ends it with ``"step size underflow"``. Neither
    raises unless ``raise_on_failure`` is set (then :class:`IntegrationError`
    carries the partial result).

    Args:
        rtol: relative tolerance (> 0), the paper's user-defined threshold.
        atol: absolute tolerance, scalar or shape ``(n,)`` (>= 0, same units
            as y). Needed wherever a component passes through zero.
        h_min: smallest step size [s] (> 0) before giving up; the floating
            point spacing of t is also a floor.
        h_max: largest step size [s].
        h_init: first step size [s]; None picks one from f at t0 (Hairer,
            Norsett & Wanner, section II.4; costs one extra f evaluation).
        safety: safety factor in (0, 1].
        grow: largest step growth factor per step (> 1).
        shrink: smallest step reduction factor per step, in (0, 1).
        max_nonfinite: consecutive non-finite retries before "diverged".
        max_steps: cap on attempted steps (None: no cap); reaching it ends
            the run with status "max steps exceeded".
        raise_on_failure: raise :class:`IntegrationError` instead of
            returning a failed status ("stopped: ..." never raises).
        accept_at_h_min: accept a finite step that still fails the tolerance at
            ``h_min`` instead of ending with "step size underflow" (a command
            with a jump makes the right-hand side discontinuous; the error of
            one such step is O(h_min * jump)). Counted in ``n_forced`` (and in
            the result's ``n_forced``); more than ``max_forced_row`` forced steps
            in a row end the run with "step size underflow" all the same.
        max_forced_row: see ``accept_at_h_min`` (default 2).
    """

    order = 4

    def __init__(
        self,
        rtol: float = 1e-6,
        atol=1e-9,
        h_min: float = 1e-12,
        h_max: float = math.inf,
        h_init: float | None = None,
        safety: float = 0.9,
        grow: float = 5.0,
        shrink: float = 0.2,
        max_nonfinite: int = 10,
        max_steps: int | None = None,
        raise_on_failure: bool = False,
        accept_at_h_min: bool = False,
        max_forced_row: int = 2,
    ):
        self.accept_at_h_min = bool(accept_at_h_min)
        if not (isinstance(max_forced_row, int) and max_forced_row >= 1):
            raise ValueError(f"max_forced_row={max_forced_row!r}: must be an integer >= 1")
        self.max_forced_row = max_forced_row
        self.n_forced = 0
        self.rtol = _finite_float("rtol", rtol, positive=True)
        atol_arr = np.array(atol, dtype=np.float64)
        if atol_arr.ndim > 1 or not np.isfinite(atol_arr).all() or (atol_arr < 0).any():
            raise ValueError(f"atol must be a finite scalar or 1-D array >= 0, got atol={atol!r}")
        self.atol = atol_arr
        self.h_min = _finite_float("h_min", h_min, positive=True)
        try:
            h_max_f = float(h_max)
        except (TypeError, ValueError):
            raise ValueError(f"h_max must be a real number, got h_max={h_max!r}") from None
        if not h_max_f > 0.0:  # inf allowed, nan rejected
            raise ValueError(f"h_max must be > 0, got h_max={h_max!r}")
        if self.h_min > h_max_f:
            raise ValueError(f"h_min must be <= h_max, got h_min={h_min!r} > h_max={h_max!r}")
        self.h_max = h_max_f
        self.h_init = None if h_init is None else _finite_float("h_init", h_init, positive=True)
        self.safety = _finite_float("safety", safety, positive=True)
        if self.safety > 1.0:
            raise ValueError(f"safety must be in (0, 1], got safety={safety!r}")
        self.grow = _finite_float("grow", grow)
        if not self.grow > 1.0:
            raise ValueError(f"grow must be > 1, got grow={grow!r}")
        self.shrink = _finite_float("shrink", shrink, positive=True)
        if not self.shrink < 1.0:
            raise ValueError(f"shrink must be in (0, 1), got shrink={shrink!r}")
        if int(max_nonfinite) != max_nonfinite or max_nonfinite < 1:
            raise ValueError(f"max_nonfinite must be an integer >= 1, got {max_nonfinite!r}")
        self.max_nonfinite = int(max_nonfinite)
        if max_steps is not None and (int(max_steps) != max_steps or max_steps < 1):
            raise ValueError(f"max_steps must be None or an integer >= 1, got {max_steps!r}")
        self.max_steps = None if max_steps is None else int(max_steps)
        self.raise_on_failure = bool(raise_on_failure)

    def __repr__(self) -> str:
        return (
            f"RKMerson(rtol={self.rtol!r}, atol={self.atol.tolist()!r}, h_min={self.h_min!r}, "
            f"h_max={self.h_max!r}, h_init={self.h_init!r})"
        )

    def _atol_for(self, n: int) -> np.ndarray:
        if self.atol.ndim == 0:
            return np.full(n, float(self.atol))
        if self.atol.shape != (n,):
            raise ValueError(
                f"atol must be a scalar or have the state's shape ({n},), "
                f"got atol with shape {self.atol.shape}"
            )
        return self.atol.copy()

    def _initial_step(self, f, t0, y0, f0, scale, span) -> tuple[float, int, bool]:
        """Starting step of Hairer, Norsett & Wanner (II.4) in the max norm."""
        d0 = float(np.max(np.abs(y0) / scale))
        d1 = float(np.max(np.abs(f0) / scale))
        h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
        h0 = min(h0, self.h_max, span)
        f1 = np.asarray(f(t0 + h0, y0 + h0 * f0), dtype=np.float64)
        if not np.isfinite(f1).all():
            return max(min(h0, self.h_max, span) * self.shrink, self.h_min), 1, False
        d2 = float(np.max(np.abs(f1 - f0) / scale)) / h0
        dmax = max(d1, d2)
        if dmax <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / dmax) ** (1.0 / (self.order + 1))
        return max(min(100.0 * h0, h1, self.h_max, span), self.h_min), 1, True

    def integrate(
        self,
        f: RHS,
        t0: float,
        y0,
        t_end: float,
        *,
        dt_out: float | None = None,
        callback: Callable[[float, np.ndarray], object] | None = None,
        stop: Callable[[float, np.ndarray], str | None] | None = None,
        post_step: Callable[[float, np.ndarray], np.ndarray | None] | None = None,
    ) -> IntegrationResult:
        """Integrate ``y' = f(t, y)`` from ``(t0, y0)`` to ``t_end``.

        Args:
            f: right-hand side ``f(t, y) -> dy/dt`` (shape ``(n,)``).
            t0, t_end: start and end times [s], ``t_end > t0``.
            y0: initial state, shape ``(n,)``, finite.
            dt_out: output spacing [s]; steps are shortened to land exactly on
                ``t0 + k*dt_out`` (and on ``t_end``), no interpolation. None:
                output at every accepted step.
            callback: ``callback(t, y)`` at every output point.
            stop: ``stop(t, y) -> reason | None`` after every accepted step;
                a non-empty reason ends the run with ``"stopped: <reason>"``.
            post_step: ``post_step(t, y) -> y | None`` after every accepted
                step, to correct the state (e.g. renormalise a quaternion).

        Returns:
            :class:`IntegrationResult` with outputs and the record of every
            attempted step (t, h, error norm, accepted), as in Fig. 14.
        """
        t0, t_end = _check_span(t0, t_end)
        y = _check_y0(y0)
        n = y.size
        atol = self._atol_for(n)
        floor_scale = bool((atol == 0.0).any())
        rtol, safety, grow, shrink = self.rtol, self.safety, self.grow, self.shrink
        h_max, h_min = self.h_max, self.h_min
        max_steps = self.max_steps
        expo = -1.0 / (self.order + 1)
        tiny = np.finfo(np.float64).tiny

        times = _output_times(t0, t_end, dt_out)
        rec = _Recorder(times)
        st, sh, se, sa = rec.st, rec.sh, rec.se, rec.sa
        w = _MersonWork(n)
        s1, s2 = w.s1, w.s2
        n_acc = n_rej = 0
        t = t0

        rec.output(t, y, callback)
        if times is not None:
            rec.k = 1
        t_next = t_end if times is None else float(times[1])

        f0 = np.array(f(t, y), dtype=np.float64)
        nfev = 1
        if f0.shape != (n,):
            raise ValueError(f"f must return shape ({n},), got shape {f0.shape} at t={t!r}")
        if not np.isfinite(f0).all():
            return rec.result(STATUS_DIVERGED, t, y, 0, 0, nfev, self.raise_on_failure)

        span = t_end - t0
        if self.h_init is not None:
            h = min(self.h_init, h_max, span)
        else:
            np.abs(y, out=s1)
            s1 *= rtol
            s1 += atol
            if floor_scale:
                np.maximum(s1, tiny, out=s1)
            h, nev, _ = self._initial_step(f, t, y, f0, s1, span)
            nfev += nev

        status = STATUS_OK
        last_rejected = False
        n_nonfinite = 0
        n_attempts = 0
        n_forced_now = 0  # this run's forced steps, and how many in a row
        n_forced_row = 0
        while True:
            if max_steps is not None and n_attempts >= max_steps:
                status = STATUS_MAX_STEPS
                break
            n_attempts += 1
            if f0 is None:
                f0 = np.array(f(t, y), dtype=np.float64)
                nfev += 1
                if not np.isfinite(f0).all():
                    # the state itself is finite (checked on acceptance) but f is
                    # not: nothing a smaller step can fix
                    status = STATUS_DIVERGED
                    break
            h_wanted = h
            remaining = t_next - t
            land = remaining <= 1.1 * h and remaining <= h_max
            if land:
                h = remaining
            nev, finite = _merson_stages(f, t, y, h, f0, w)
            nfev += nev
            if finite:
                ynew = w.ynew
                np.abs(y, out=s1)
                np.abs(ynew, out=s2)
                np.maximum(s1, s2, out=s1)
                s1 *= rtol
                s1 += atol
                if floor_scale:
                    np.maximum(s1, tiny, out=s1)
                np.abs(w.err, out=s2)
                s2 /= s1
                err = float(s2.max())
            else:
                err = math.inf
            st.append(t)
            sh.append(h)
            se.append(err)
            accepted = err <= 1.0
            forced = False
            if not accepted and finite and self.accept_at_h_min:
                h_floor = max(8.0 * math.ulp(t), h_min)
                # a landing step counts too: a command that jumps at an output time
                # makes the step that lands there fail at every size. A jump needs
                # one forced step; forced steps in a row mean a problem too stiff or
                # unstable for h_min, which must end in underflow, not pass as "ok"
                if h <= h_floor * (1.0 + 1e-12) and n_forced_row < self.max_forced_row:
                    accepted = True
                    self.n_forced += 1
                    n_forced_now += 1
                    n_forced_row += 1
                    forced = True
            sa.append(accepted)

            if accepted:
                n_acc += 1
                if not forced:
                    n_forced_row = 0
                if err == 0.0:
                    fac = grow
                else:
                    fac = safety * err**expo
                    fac = grow if fac > grow else (shrink if fac < shrink else fac)
                if last_rejected and fac > 1.0:
                    fac = 1.0
                h_new = h * fac
                if land and h_new < h_wanted:
                    h_new = h_wanted  # the landing step was shortened, not the controller
                t = t_next if land else t + h
                y = ynew
                w.ynew = np.empty(n)  # y is handed to hooks: never overwritten later
                f0 = None
                if post_step is not None:
                    y = _call_post_step(post_step, t, y)
                    if not np.isfinite(y).all():
                        raise ValueError(f"post_step returned a non-finite state at t={t!r}")
                at_end = False
                if land:
                    rec.output(t, y, callback)
                    if times is None:
                        at_end = True
                    else:
                        rec.k += 1
                        at_end = rec.k >= times.size
                        if not at_end:
                            t_next = float(times[rec.k])
                elif times is None:
                    rec.output(t, y, callback)
                if stop is not None:
                    reason = stop(t, y)
                    if reason:
                        status = f"stopped: {reason}"
                        break
                if at_end:
                    break
                h_floor = 8.0 * math.ulp(t)
                if h_floor < h_min:
                    h_floor = h_min
                # clamp to [h_floor, h_max]; a step at h_floor that is still
                # rejected ends the run (below)
                h = h_max if h_new > h_max else (h_floor if h_new < h_floor else h_new)
                last_rejected = False
                n_nonfinite = 0
            else:
                n_rej += 1
                last_rejected = True
                h_floor = 8.0 * math.ulp(t)
                if h_floor < h_min:
                    h_floor = h_min
                if h <= h_floor:  # already at the smallest step: give up
                    status = STATUS_UNDERFLOW if finite else STATUS_DIVERGED
                    break
                if finite:
                    fac = safety * err**expo
                    h = h * (fac if fac > shrink else shrink)
                else:
                    n_nonfinite += 1
                    h = h * shrink
                if h < h_floor:
                    h = h_floor  # one last try at the smallest step
                if n_nonfinite > self.max_nonfinite:
                    status = STATUS_DIVERGED
                    break

        res = rec.result(status, t, y, n_acc, n_rej, nfev, self.raise_on_failure)
        res.n_forced = n_forced_now
        return res


# ---------------------------------------------------------------------------
# classic RK4


class _RK4Work:
    __slots__ = ("k1", "k2", "k3", "k4", "ynew")

    def __init__(self, n: int):
        for name in self.__slots__:
            setattr(self, name, np.empty(n))


def _rk4_stages(f: RHS, t: float, y: np.ndarray, h: float, w: _RK4Work):
    """Classic RK4 into ``w.ynew``; returns (f evaluations, all finite)."""
    k1, k2, k3, k4 = w.k1, w.k2, w.k3, w.k4
    fin = math.isfinite
    np.multiply(f(t, y), h, out=k1)
    if not fin(k1.dot(k1)):
        return 1, False
    ys = k1 * 0.5
    ys += y
    np.multiply(f(t + 0.5 * h, ys), h, out=k2)
    if not fin(k2.dot(k2)):
        return 2, False
    ys = k2 * 0.5
    ys += y
    np.multiply(f(t + 0.5 * h, ys), h, out=k3)
    if not fin(k3.dot(k3)):
        return 3, False
    ys = k3 + y
    np.multiply(f(t + h, ys), h, out=k4)
    if not fin(k4.dot(k4)):
        return 4, False
    # y_new = y + (k1 + 2 k2 + 2 k3 + k4)/6
    ynew = w.ynew
    np.add(k2, k3, out=ynew)
    ynew *= 2.0
    ynew += k1
    ynew += k4
    ynew *= _SIXTH
    ynew += y
    return 4, fin(ynew.dot(ynew))


def rk4_step(f: RHS, t: float, y, h: float) -> np.ndarray:
    """One classic 4th-order Runge-Kutta step.

    Args:
        f: right-hand side ``f(t, y) -> dy/dt``, shape ``(n,)``.
        t: time at the start of the step [s].
        y: state at ``t``, shape ``(n,)``.
        h: step size [s].

    Returns:
        The state at ``t + h``, shape ``(n,)`` (4 f evaluations; non-finite
        values propagate).
    """
    y = np.asarray(y, dtype=np.float64)
    t = float(t)
    h = float(h)
    w = _RK4Work(y.size)
    if _rk4_stages(f, t, y, h, w)[1]:
        return w.ynew
    with np.errstate(all="ignore"):  # non-finite stage: let it propagate
        k1 = h * np.asarray(f(t, y), dtype=np.float64)
        k2 = h * np.asarray(f(t + 0.5 * h, y + 0.5 * k1), dtype=np.float64)
        k3 = h * np.asarray(f(t + 0.5 * h, y + 0.5 * k2), dtype=np.float64)
        k4 = h * np.asarray(f(t + h, y + k3), dtype=np.float64)
        return y + (k1 + 2.0 * (k2 + k3) + k4) * _SIXTH


def integrate_fixed(
    f: RHS,
    t0: float,
    y0,
    t_end: float,
    h: float,
    *,
    dt_out: float | None = None,
    callback: Callable[[float, np.ndarray], object] | None = None,
    stop: Callable[[float, np.ndarray], str | None] | None = None,
    post_step: Callable[[float, np.ndarray], np.ndarray | None] | None = None,
    raise_on_failure: bool = False,
) -> IntegrationResult:
    """Integrate ``y' = f(t, y)`` with classic RK4 at (at most) step ``h``.

    Each output interval (``[t0, t_end]`` without ``dt_out``) is split into
    ``ceil(interval / h)`` equal steps, so steps are ``h`` or slightly shorter
    and land exactly on every output time. Hooks, outputs and the result
    follow the same rules as :meth:`RKMerson.integrate`; ``steps_err`` is
    ``nan`` (RK4 has no error estimate). A non-finite stage or state ends the
    run with status ``"diverged"`` (that attempt is recorded as rejected).

    Args:
        f: right-hand side ``f(t, y) -> dy/dt`` (shape ``(n,)``).
        t0, t_end: start and end times [s], ``t_end > t0``.
        y0: initial state, shape ``(n,)``, finite.
        h: largest step size [s], > 0.
        dt_out: output spacing [s] (None: output at every step).
        callback, stop, post_step: hooks as in :meth:`RKMerson.integrate`.
        raise_on_failure: raise :class:`IntegrationError` on "diverged".

    Returns:
        :class:`IntegrationResult`.
    """
    t0, t_end = _check_span(t0, t_end)
    y = _check_y0(y0)
    h = _finite_float("h", h, positive=True)
    n = y.size
    times = _output_times(t0, t_end, dt_out)
    segments = np.array([t0, t_end]) if times is None else times
    rec = _Recorder(times)
    st, sh, se, sa = rec.st, rec.sh, rec.se, rec.sa
    w = _RK4Work(n)
    nan = math.nan
    n_acc = n_rej = nfev = 0
    status = STATUS_OK
    t = t0
    rec.output(t, y, callback)
    done = False
    for i in range(segments.size - 1):
        ta, tb = float(segments[i]), float(segments[i + 1])
        m = max(1, int(math.ceil((tb - ta) / h - 1e-9)))
        hs = (tb - ta) / m
        for j in range(1, m + 1):
            nev, finite = _rk4_stages(f, t, y, hs, w)
            nfev += nev
            st.append(t)
            sh.append(hs)
            se.append(nan)
            sa.append(finite)
            if not finite:
                n_rej += 1
                status = STATUS_DIVERGED
                done = True
                break
            n_acc += 1
            t = tb if j == m else ta + j * hs
            y = w.ynew
            w.ynew = np.empty(n)
            if post_step is not None:
                y = _call_post_step(post_step, t, y)
                if not np.isfinite(y).all():
                    raise ValueError(f"post_step returned a non-finite state at t={t!r}")
            if times is None or j == m:
                rec.output(t, y, callback)
            if stop is not None:
                reason = stop(t, y)
                if reason:
                    status = f"stopped: {reason}"
                    done = True
                    break
        if done:
            break
    return rec.result(status, t, y, n_acc, n_rej, nfev, raise_on_failure)
