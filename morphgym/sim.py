"""Simulator, State and History (no gymnasium here; docs/design.md section 9).

>>> sim = Simulator(ac, model="full", integrator="rkm", rtol=1e-6)
>>> hist = sim.run(state, commands, t_end=60.0, dt_out=0.01)

``commands`` is a callable ``t -> {name: value}`` (morph variables in rad,
``"throttle"`` in [0, 1]), a constant dict, or None; names it does not give
hold their current command (the state's ``q_cmd`` / ``throttle``).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from morphgym.dynamics.actuators import MorphActuators, ThrustLag, hard_stops
from morphgym.dynamics.eom import (
    DynamicsConfig,
    Layout,
    MorphingEOM,
    air_data,
    air_data_rows,
    check_wind_e,
    dcm_to_euler,
    euler_to_quat,
    quat_to_dcm,
)
from morphgym.dynamics.integrators import IntegrationResult, RKMerson, integrate_fixed
from morphgym.dynamics.status import Status

INTEGRATORS = ("rkm", "rk4")


@dataclass(frozen=True)
class Envelope:
    """Validity envelope of the model; a run leaving it stops with the reason recorded.

    The linear lattice knows no stall or separation: |alpha| and |beta| beyond
    about 20 deg are outside what it can predict. Airspeed limits apply with
    aero on. ``omega_max`` (rad/s) catches tumbling.
    """

    alpha_max_deg: float = 20.0
    beta_max_deg: float = 20.0
    airspeed_min: float = 10.0
    airspeed_max: float = 250.0
    omega_max: float = 20.0


@dataclass
class State:
    """Full simulator state. Body axes unless the suffix says ``_e`` (NED earth).

    Attributes:
        t: s. R_e: (3,) position of O, m. quat_eb: (4,) body->earth, scalar first.
        V_b: (3,) velocity of O over ground, m/s. omega_b: (3,) rad/s.
        q, p: (n,) morph positions (rad) and rates (rad/s). thrust: N.
        q_cmd: (n,) current actuator commands, rad. throttle: [0, 1].
    """

    t: float
    R_e: np.ndarray
    quat_eb: np.ndarray
    V_b: np.ndarray
    omega_b: np.ndarray
    q: np.ndarray
    p: np.ndarray
    thrust: float
    q_cmd: np.ndarray
    throttle: float = 0.0

    @classmethod
    def from_vector(cls, t: float, y: np.ndarray, q_cmd, throttle: float) -> State:
        """The state of the vector ``y`` (layout of :class:`~morphgym.dynamics.eom.Layout`)
        at time ``t`` (s), with the commands ``q_cmd`` (rad) and ``throttle``; copies."""
        L = Layout((y.shape[0] - 14) // 2)
        return cls(
            float(t), y[L.R].copy(), y[L.quat].copy(), y[L.V].copy(), y[L.w].copy(),
            y[L.q].copy(), y[L.p].copy(), float(y[L.T]), np.array(q_cmd, float), float(throttle),
        )  # fmt: skip

    @classmethod
    def rest(cls, aircraft, morph=None, **kw) -> State:
        """At rest at the earth origin, level, with the given morph shape (reference if None)."""
        q = aircraft.morph_vector(morph)
        n = aircraft.n_morph
        st = cls(
            0.0,
            np.zeros(3),
            np.array([1.0, 0.0, 0.0, 0.0]),
            np.zeros(3),
            np.zeros(3),
            q,
            np.zeros(n),
            0.0,
            q.copy(),
            0.0,
        )
        return replace(st, **kw) if kw else st

    @classmethod
    def flight(
        cls,
        aircraft,
        airspeed: float,
        alpha_deg: float = 0.0,
        beta_deg: float = 0.0,
        euler_deg=(0.0, 0.0, 0.0),
        morph=None,
        omega_b=(0.0, 0.0, 0.0),
        R_e=(0, 0, 0),
        thrust: float = 0.0,
        throttle: float | None = None,
    ) -> State:
        """Flight state from airspeed, alpha, beta (no wind) and 3-2-1 Euler angles (deg)."""
        from morphgym.aero.tunnel import body_velocity

        q = aircraft.morph_vector(morph)
        ph, th, ps = (math.radians(a) for a in euler_deg)
        V = body_velocity(float(airspeed), math.radians(alpha_deg), math.radians(beta_deg))
        tmax = aircraft.propulsion.thrust_max
        thr = (thrust / tmax if tmax > 0 else 0.0) if throttle is None else throttle
        return cls(
            0.0,
            np.asarray(R_e, float),
            euler_to_quat(ph, th, ps),
            V,
            np.asarray(omega_b, float),
            q,
            np.zeros(aircraft.n_morph),
            float(thrust),
            q.copy(),
            float(thr),
        )

    def copy(self) -> State:
        return replace(
            self,
            R_e=self.R_e.copy(),
            quat_eb=self.quat_eb.copy(),
            V_b=self.V_b.copy(),
            omega_b=self.omega_b.copy(),
            q=self.q.copy(),
            p=self.p.copy(),
            q_cmd=self.q_cmd.copy(),
        )

    def vector(self) -> np.ndarray:
        return np.concatenate(
            (self.R_e, self.quat_eb, self.V_b, self.omega_b, self.q, self.p, [self.thrust])
        )

    @property
    def euler(self) -> np.ndarray:
        """(roll, pitch, yaw), rad."""
        return dcm_to_euler(quat_to_dcm(self.quat_eb))

    def validate(self, aircraft) -> None:
        """Raise ValueError naming the first bad field (shape, finiteness, unit
        quaternion, morph limits)."""
        if self._valid_quick(aircraft):
            return
        n = aircraft.n_morph
        shapes = {"R_e": 3, "quat_eb": 4, "V_b": 3, "omega_b": 3, "q": n, "p": n, "q_cmd": n}
        for k, size in shapes.items():
            v = np.asarray(getattr(self, k), dtype=float)
            if v.shape != (size,):
                raise ValueError(f"state.{k}: expected {size} values, got shape {v.shape}")
            if not np.all(np.isfinite(v)):
                raise ValueError(f"state.{k}={v.tolist()}: must be finite")
        for k in ("t", "thrust", "throttle"):
            v = getattr(self, k)
            if not np.isfinite(v):
                raise ValueError(f"state.{k}={v!r}: must be finite")
        nq = float(np.linalg.norm(self.quat_eb))
        if abs(nq - 1.0) > 1e-6:
            raise ValueError(f"state.quat_eb: must be a unit quaternion, |q| = {nq}")
        aircraft.morph_vector(np.asarray(self.q, float), name="state.q")

    def _valid_quick(self, aircraft) -> bool:
        """All of validate's checks at once (this runs at every sim.step); False sends
        validate through them one by one for the error message."""
        n = aircraft.n_morph
        fields = (self.R_e, self.quat_eb, self.V_b, self.omega_b, self.q, self.p, self.q_cmd)
        for x, size in zip(fields, (3, 4, 3, 3, n, n, n), strict=True):
            if not isinstance(x, np.ndarray) or x.shape != (size,) or x.dtype != np.float64:
                return False
        for x in (self.t, self.thrust, self.throttle):
            if not (isinstance(x, float | int) and math.isfinite(x)):
                return False
        v = np.concatenate(fields)
        if not np.isfinite(v).all():
            return False
        qt = self.quat_eb
        nq = math.sqrt(qt[0] * qt[0] + qt[1] * qt[1] + qt[2] * qt[2] + qt[3] * qt[3])
        if abs(nq - 1.0) > 1e-6:
            return False
        q = self.q
        return bool(
            np.all(q >= aircraft.q_lower - 1e-12) and np.all(q <= aircraft.q_upper + 1e-12)
        )


_HIST_VEC = (
    "R_e",
    "quat_eb",
    "euler",
    "V_b",
    "omega_b",
    "M1",
    "M2",
    "M3",
    "M4",
    "F1",
    "F2",
    "F3",
    "F4",
    "F_aero_b",
    "M_aero_b",
    "r_cm",
    "r_cm_dot",
    "r_cm_ddot",
    "h_rel",
)
_HIST_DIAG = _HIST_VEC[5:]  # taken from the right-hand side's diagnostics


@dataclass
class History:
    """Outputs of a run at the ``dt_out`` times (arrays with time as the first axis).

    Vectors are (K, 3) in body axes unless ``_e``; q, p, pdot, q_cmd: (K, n);
    J, Jdot: (K, 3, 3); alpha, beta (rad), airspeed (m/s): (K,). Step record
    (paper Fig. 14): ``step_t``, ``dt`` (accepted step sizes), ``step_err``,
    ``rejected`` (count) and ``n_steps``; ``n_forced``: RK-Merson steps accepted
    at the smallest step size although they failed the tolerance (a command jump
    at an output time makes the step landing there fail at every size; the error
    of one such step is O(1e-9 s x the jump in the derivatives)). ``status``/
    ``reason`` say how the run ended ("ok", or why it stopped).
    """

    morph_names: tuple
    t: np.ndarray
    q: np.ndarray
    p: np.ndarray
    pdot: np.ndarray
    q_cmd: np.ndarray
    thrust: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    airspeed: np.ndarray
    J: np.ndarray
    Jdot: np.ndarray
    vec: dict = field(default_factory=dict)
    step_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    dt: np.ndarray = field(default_factory=lambda: np.zeros(0))
    step_err: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rejected: int = 0
    n_steps: int = 0
    n_forced: int = 0
    n_evals: int = 0
    vlm_builds: int = 0
    status: str = "ok"
    reason: str = ""
    wall_s: float = 0.0

    def __getattr__(self, name):
        vec = self.__dict__.get("vec", {})
        if name in vec:
            return vec[name]
        raise AttributeError(name)

    def save(self, path) -> Path:
        """Write every array to a compressed .npz (loadable with numpy.load)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {k: v for k, v in self.__dict__.items() if isinstance(v, np.ndarray)}
        arrays.update(self.vec)
        meta = np.array([self.status, self.reason, ",".join(self.morph_names)])
        np.savez_compressed(
            path,
            meta=meta,
            rejected=self.rejected,
            n_steps=self.n_steps,
            n_forced=self.n_forced,
            **arrays,
        )
        return path

    def plot(self, path=None):
        """State overview figure (attitude, rates, alpha/beta, morph, moments); saved if path."""
        from morphgym.analysis.plots_sim import plot_history

        return plot_history(self, path)


def _command_fn(aircraft, commands) -> Callable[[float], Mapping]:
    if commands is None:
        return lambda t: {}
    if isinstance(commands, Mapping):
        fixed = dict(commands)
        return lambda t: fixed
    if callable(commands):
        return commands
    try:
        vec = np.asarray(commands, dtype=float)
    except (TypeError, ValueError):
        vec = None
    names = aircraft.morph_names
    if vec is not None and vec.ndim == 1 and vec.shape[0] in (len(names), len(names) + 1):
        # a per-step command vector: morph variables in order (rad), then optionally throttle
        fixed = dict(zip((*names, "throttle"), vec.tolist(), strict=False))
        return lambda t: fixed
    raise ValueError(
        f"commands={commands!r}: expected a callable t -> {{name: value}}, a dict, a vector "
        f"of {len(names)} morph commands (rad) [+ throttle], or None"
    )


def _fixed_step_result(ts, ys, n_steps, status, t, y):
    """IntegrationResult of a fixed-step run (four RHS per RK4 step; no error record)."""
    z = np.zeros(0)
    return IntegrationResult(
        t_out=np.array(ts), y_out=np.array(ys), steps_t=z, steps_h=z, steps_err=z,
        steps_accepted=np.zeros(0, bool), n_accepted=n_steps, n_rejected=0,
        n_f_evals=4 * n_steps, status=status, t_final=t, y_final=y,
    )  # fmt: skip


class Simulator:
    """Morphing-aircraft flight simulator.

    Args:
        aircraft: :class:`~morphgym.aircraft.Aircraft` with mass parts.
        aero, gravity, thrust: external loads on/off.
        model: "full" | "inertia_only" | "rigid" (docs/design.md section 6).
        integrator: "rkm" (adaptive Runge-Kutta-Merson, paper) or "rk4" (fixed step ``dt``).
        rtol, atol: RK-Merson tolerances. h_max: largest adaptive step, s.
        dt: RK4 step, s.
        mesh, wake, wake_tol, mach: lattice options (see VortexLattice); wake "body"
            (default: trailing legs along -x_b, AVL style) keeps the factorised matrices
            valid while the shape is unchanged and gives better-converged sideslip
            derivatives; "freestream" is the paper's choice. ``wake_tol``
            (rad) lets the factorised matrices stand while the freestream direction
            moves less than that; 0 is the exact path (rebuild on any change).
        rho, wind_e: atmosphere. envelope: :class:`Envelope`.
        actuator_omega: override every actuator's natural frequency, rad/s.
        fast: with ``integrator="rk4"``, use the compiled path of
            :mod:`morphgym.dynamics.fast` (commands held over each output interval,
            lattice shape frozen at mid-step); False = the exact path.
        fast_aero: the compiled path's lattice bases: "table" (default) interpolates
            the cached load-basis table of the aircraft and mesh
            (:mod:`morphgym.aero.table`, built on first use; no lattice work while the
            wings move); "exact" builds exact bases at knots along the shape's path.
    """

    def __init__(
        self,
        aircraft,
        aero: bool = True,
        gravity: bool = True,
        thrust: bool = True,
        model: str = "full",
        integrator: str = "rkm",
        rtol: float = 1e-6,
        atol: float | None = None,
        h_max: float = 0.25,
        dt: float = 0.005,
        mesh="paper",
        wake: str = "body",
        wake_tol: float = 0.0,
        mach: float = 0.0,
        rho: float = 1.225,
        wind_e=(0.0, 0.0, 0.0),
        envelope: Envelope | None = None,
        actuator_omega: float | None = None,
        fast: bool = True,
        fast_aero: str = "table",
    ):
        from morphgym.aero.vlm import VortexLattice
        from morphgym.dynamics.mass import MassModel

        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator={integrator!r}; allowed: {', '.join(INTEGRATORS)}")
        if fast_aero not in ("table", "exact"):
            raise ValueError(f"fast_aero={fast_aero!r}; allowed: table, exact")
        for nm, v in (("rtol", rtol), ("h_max", h_max), ("dt", dt)):
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{nm}={v!r}: must be finite and > 0")
        if not aircraft.masses:
            raise ValueError(f"aircraft {aircraft.name!r} has no mass parts: cannot simulate")
        self.ac = aircraft
        self.config = DynamicsConfig(
            model=model, aero=aero, gravity=gravity, thrust=thrust, rho=rho, wind_e=wind_e
        )
        self.integrator = integrator
        self.rtol = float(rtol)
        self.h_max = float(h_max)
        self.dt = float(dt)
        self.envelope = envelope or Envelope()
        L = Layout(aircraft.n_morph)
        self.layout = L
        if atol is None:
            # absolute floors per state group: position 1e-6 m, quaternion 1e-9, velocity 1e-7 m/s,
            # rates 1e-8 rad/s, morph 1e-9 rad and 1e-8 rad/s, thrust 1e-6 N
            atol = np.empty(L.size)
            atol[L.R] = 1e-6
            atol[L.quat] = 1e-9
            atol[L.V] = 1e-7
            atol[L.w] = 1e-8
            atol[L.q] = 1e-9
            atol[L.p] = 1e-8
            atol[L.T] = 1e-6
        self.atol = atol
        omega = None if actuator_omega is None else [float(actuator_omega)] * aircraft.n_morph
        self.actuators = MorphActuators.for_aircraft(aircraft, omega)
        prop = aircraft.propulsion
        self.thrust_model = ThrustLag(prop.thrust_max, prop.tau)
        self.vlm = (
            VortexLattice(aircraft, mesh=mesh, wake=wake, rho=rho, mach=mach, wake_tol=wake_tol)
            if aero
            else None
        )
        self.mass_model = MassModel(aircraft)
        self.eom = MorphingEOM(
            aircraft, self.vlm, self.mass_model, self.actuators, self.thrust_model, self.config
        )
        mm = self.mass_model
        # the arrays of the hard-stop impact (morphgym.dynamics.actuators.hard_stops),
        # the same the compiled path's kernels get
        self.stop_mass = (
            *mm.chain, *mm.lump_set, mm.coupled, float(mm.delta), float(mm.mass),
            self.eom.J_ref.copy(), {"full": 0, "inertia_only": 1, "rigid": 2}[self.config.model],
        )  # fmt: skip
        self.final_state: State | None = None  # where the last run ended
        self.last_status = Status.OK  # how the last run ended (morphgym.dynamics.status)
        self.fast = None
        self.fast_aero = fast_aero
        if integrator == "rk4" and fast:
            if fast_aero == "table":
                from morphgym.dynamics.control_step import TableFastPath

                self.fast = TableFastPath(self, mesh=mesh)
            else:
                from morphgym.dynamics.fast import FastPath

                self.fast = FastPath(self)

    def set_wind(self, wind_e) -> None:
        """Give the simulator the wind ``wind_e`` (NED, m/s) for its next calls.

        The wind is one array, ``config.wind_e``: the exact right-hand side, the
        compiled path's environment record and the envelope checks hold that array
        itself, so one write changes it for all of them.
        """
        self.config.wind_e[:] = check_wind_e(wind_e)

    # ---------------------------------------------------------------- helpers
    def _commands_at(self, cmd_fn, t, base_q, base_thr):
        c = cmd_fn(t)
        if not isinstance(c, Mapping):
            raise ValueError(f"commands({t}) returned {c!r}: expected a dict {{name: value}}")
        q_c = base_q
        thr = base_thr
        if c:
            q_c = base_q.copy()
            names = self.ac.morph_names
            for k, v in c.items():
                if not isinstance(v, int | float | np.floating | np.integer) or isinstance(
                    v, bool
                ):
                    raise ValueError(f"commands[{k!r}]={v!r} at t={t}: expected a number")
                if not math.isfinite(float(v)):
                    raise ValueError(f"commands[{k!r}]={v!r} at t={t}: must be finite")
                if k == "throttle":
                    thr = float(v)
                elif k in names:
                    q_c[names.index(k)] = float(v)
                else:
                    raise ValueError(
                        f"commands: unknown name {k!r}; allowed: {', '.join(names)}, throttle"
                    )
        return q_c, thr

    def _flight_condition(self, y):
        """alpha, beta (rad) and airspeed (m/s) of one state."""
        L = self.layout
        C = quat_to_dcm(y[L.quat] / np.linalg.norm(y[L.quat]))
        v = y[L.V] - C.T @ self.config.wind_e
        V, alpha, beta = air_data(float(v[0]), float(v[1]), float(v[2]))
        return alpha, beta, V

    def _flight_conditions(self, Y):
        """Vectorised alpha, beta (rad) and airspeed (m/s) for states Y (K, ny)."""
        L = self.layout
        qt = Y[:, L.quat] / np.linalg.norm(Y[:, L.quat], axis=1, keepdims=True)
        w, x, y, z = qt.T
        # first three rows of C_eb^T (= columns of C_eb) applied to the wind
        we = self.config.wind_e
        Ct = np.empty((len(Y), 3, 3))
        Ct[:, 0, 0], Ct[:, 1, 0], Ct[:, 2, 0] = (
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
        )
        Ct[:, 0, 1], Ct[:, 1, 1], Ct[:, 2, 1] = (
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
        )
        Ct[:, 0, 2], Ct[:, 1, 2], Ct[:, 2, 2] = (
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        )
        v = Y[:, L.V] - Ct @ we
        V, alpha, beta = air_data_rows(np.ascontiguousarray(v))
        return alpha, beta, V

    def _stop_reason(self, t, y) -> str | None:
        """The text of :meth:`_stop_check`: None inside the envelope."""
        return self._stop_check(t, y)[1]

    def _stop_check(self, t, y) -> tuple[Status, str | None]:
        """(status, text) of state y at time t (s) against the validity envelope, the
        checks of the compiled path's :func:`morphgym.dynamics.fast.outside` in its
        order: (Status.OK, None) inside."""
        L = self.layout
        if not np.all(np.abs(y) < 1e100):  # as the compiled path's check (fast._finite)
            return Status.DIVERGED, "diverged: non-finite state"
        env = self.envelope
        w = float(np.linalg.norm(y[L.w]))
        if w > env.omega_max:
            return Status.OMEGA, (
                f"left envelope: |omega_b| = {w:.2f} rad/s > {env.omega_max} rad/s at t={t:.4f} s"
            )
        if not self.config.aero:
            return Status.OK, None
        alpha, beta, V = self._flight_condition(y)
        if V < env.airspeed_min:
            return Status.AIRSPEED, (
                f"left envelope: airspeed {V:.2f} m/s < {env.airspeed_min} m/s at t={t:.4f} s"
            )
        if V > env.airspeed_max:
            return Status.AIRSPEED, (
                f"left envelope: airspeed {V:.2f} m/s > {env.airspeed_max} m/s at t={t:.4f} s"
            )
        if abs(math.degrees(alpha)) > env.alpha_max_deg:
            return Status.ALPHA, (
                f"left envelope: alpha {math.degrees(alpha):.2f} deg beyond "
                f"+-{env.alpha_max_deg} deg at t={t:.4f} s"
            )
        if abs(math.degrees(beta)) > env.beta_max_deg:
            return Status.BETA, (
                f"left envelope: beta {math.degrees(beta):.2f} deg beyond "
                f"+-{env.beta_max_deg} deg at t={t:.4f} s"
            )
        return Status.OK, None

    def _post_step(self, t, y, q_cmd=None):
        """After each accepted step: unit quaternion, hard stops, and an actuator that
        has settled to within 1e-12 rad and 1e-10 rad/s of its (clipped) command is put
        exactly on it, so that the held shape is bit-for-bit constant and its lattice
        and mass terms are reused.

        Hard stops are plastic impacts (:func:`morphgym.dynamics.actuators.hard_stops`,
        whose docstring gives the model and why): a variable that ended the step beyond
        a limit is put on it with its outward rate zeroed, and the body gets the
        velocity jump (and, for the overshoot, the rotation and CM-keeping shift of O)
        that keep the total earth-frame linear and angular momentum of the model
        variant unchanged. One kernel for RK-Merson, exact RK4 and the compiled path
        (:func:`morphgym.dynamics.fast.post_step`); measured in
        ``tests/validation/test_hard_stops.py``. The settle snap moves q by < 1e-12 rad
        and p by < 1e-10 rad/s without a reaction (a momentum error below 1e-12
        relative)."""
        L = self.layout
        y[L.quat] /= np.linalg.norm(y[L.quat])
        a = self.actuators
        hard_stops(y, L.n, a.lower, a.upper, self.stop_mass)
        q = y[L.q]
        p = y[L.p]
        if q_cmd is not None:
            target = self.actuators.clip(q_cmd)
            done = (np.abs(q - target) < 1e-12) & (np.abs(p) < 1e-10)
            if done.any():
                q[done] = target[done]
                p[done] = 0.0
        return y

    # ---------------------------------------------------------------- runs
    def run(
        self,
        state: State,
        commands=None,
        t_end: float = 10.0,
        dt_out: float = 0.01,
        record: bool = True,
    ) -> History:
        """Integrate from ``state`` for ``t_end`` seconds (relative); outputs every ``dt_out``."""
        res, outs, wall, n_evals, vlm_builds = self._integrate(
            state, commands, t_end, dt_out, record
        )
        hist = self._history(outs)
        acc = np.asarray(res.steps_accepted, bool)
        hist.step_t = np.asarray(res.steps_t)[acc]
        hist.dt = np.asarray(res.steps_h)[acc]
        hist.step_err = np.asarray(res.steps_err)[acc]
        hist.rejected = int(res.n_rejected)
        hist.n_steps = int(res.n_accepted)
        hist.n_forced = int(res.n_forced)
        hist.n_evals = n_evals
        hist.vlm_builds = vlm_builds
        hist.status = "ok" if res.status == "ok" else res.status
        hist.reason = "" if res.status == "ok" else res.status
        hist.wall_s = wall
        return hist

    def _integrate(self, state, commands, t_end, dt_out, record):
        """The run itself: (IntegrationResult, outputs, wall s, RHS evaluations, lattice
        builds); sets ``last_result`` and ``final_state``."""
        import time

        if not isinstance(state, State):
            raise TypeError(
                f"state={state!r}: expected a morphgym State (State.rest, State.flight, "
                f"trim(...).state or a state returned by sim.step), got {type(state).__name__}"
            )
        for nm, v in (("t_end", t_end), ("dt_out", dt_out)):
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{nm}={v!r}: must be finite and > 0 s")
        state.validate(self.ac)
        cmd_fn = _command_fn(self.ac, commands)
        base_q = np.asarray(state.q_cmd, float).copy()
        base_thr = float(state.throttle)
        self._commands_at(cmd_fn, state.t, base_q, base_thr)  # validates names early
        y0 = state.vector()
        reason0 = self._stop_reason(state.t, y0)
        self.last_status = Status.OK
        if reason0 is not None:
            raise ValueError(f"initial state outside the model's envelope: {reason0}")
        eom = self.eom

        def post_step(t, y):
            return self._post_step(t, y, self._commands_at(cmd_fn, t, base_q, base_thr)[0])

        def f(t, y):
            q_c, thr = self._commands_at(cmd_fn, t, base_q, base_thr)
            return eom.evaluate(t, y, q_c, thr)

        outs = []

        def record_output(t, y):
            q_c, thr = self._commands_at(cmd_fn, t, base_q, base_thr)
            _, diag = eom.evaluate(t, y, q_c, thr, diagnostics=True)
            outs.append((t, y.copy(), q_c, thr, diag))

        stopped_by = []  # the status of the envelope check that stopped the run

        def stop(t, y):
            code, why = self._stop_check(t, y)
            if why is not None:
                stopped_by.append(code)
            return why

        n0 = eom.n_evals
        b0 = self.vlm.n_matrix_builds if self.vlm is not None else 0
        t0 = time.perf_counter()
        if self.integrator == "rkm":
            integ = RKMerson(
                rtol=self.rtol, atol=self.atol, h_max=self.h_max, h_min=1e-9, accept_at_h_min=True
            )
            res = integ.integrate(
                f,
                state.t,
                y0,
                state.t + t_end,
                dt_out=dt_out,
                callback=None,
                stop=stop,
                post_step=post_step,
            )
        elif self.fast is not None:
            # the knot segment of the lattice bases depends on the path that built it:
            # kept only when this run continues the last one (sim.step after sim.step),
            # so that the same calls give the same bits on a fresh or a used Simulator
            # (a fresh one started mid-chain differs by the interpolation error)
            prev = self.final_state
            if not (prev is not None and prev.t == state.t and np.array_equal(prev.vector(), y0)):
                self.fast.reset_segment()
            # the duration is passed as given (not as a difference of absolute times, whose
            # rounding would change the step size from one sim.step to the next)
            res = self._run_fast(
                state.t, y0, float(t_end), dt_out, cmd_fn, base_q, base_thr,
                outs if record else None,
            )  # fmt: skip
        else:
            res = self._run_rk4(state.t, y0, float(t_end), dt_out, cmd_fn, base_q, base_thr, stop)
        # the integrator lands on the dt_out grid; diagnostics are evaluated there afterwards
        # (one extra right-hand side per output, none on the integration path)
        if record and self.fast is None:
            for t, y in zip(res.t_out, res.y_out, strict=True):
                record_output(t, y)
        wall = time.perf_counter() - t0
        if self.fast is None and res.status != "ok":
            # the envelope check that stopped the run, else the integrator itself
            self.last_status = stopped_by[-1] if stopped_by else Status.INTEGRATOR
        self.last_result = res
        self.final_state = self._state_from(
            res.t_final, res.y_final, state, cmd_fn, base_q, base_thr
        )
        builds = (self.vlm.n_matrix_builds - b0) if self.vlm is not None else 0
        return res, outs, wall, eom.n_evals - n0, builds

    def _state_from(self, t, y, like: State, cmd_fn, base_q, base_thr) -> State:
        q_c, thr = self._commands_at(cmd_fn, t, base_q, base_thr)
        return State.from_vector(t, y, q_c, thr)

    def _run_rk4(self, t0, y0, T, dt_out, cmd_fn, base_q, base_thr, stop):
        """Exact fixed-step RK4: like the compiled path, the commands are held over each
        output interval (read at its start, not at every stage, so that a command that
        changes at an output time cannot leak into the last stage before it)."""
        eom = self.eom
        n_out = max(1, int(round(T / dt_out)))
        ts, ys = [t0], [y0.copy()]
        y, t, status, n_steps = y0.copy(), t0, "ok", 0
        for k in range(n_out):
            t1 = t0 + (k + 1) * T / n_out
            q_c, thr = self._commands_at(cmd_fn, t, base_q, base_thr)
            res = integrate_fixed(
                lambda tt, yy, q_c=q_c, thr=thr: eom.evaluate(tt, yy, q_c, thr),
                t, y, t1, self.dt, dt_out=t1 - t, stop=stop,
                post_step=lambda tt, yy, q_c=q_c: self._post_step(tt, yy, q_c),
            )  # fmt: skip
            n_steps += res.n_accepted
            y, t = res.y_final.copy(), res.t_final
            ts.append(t)
            ys.append(y.copy())
            if res.status != "ok":
                status = res.status
                break
        return _fixed_step_result(ts, ys, n_steps, status, t, y)

    def _run_fast(self, t0, y0, T, dt_out, cmd_fn, base_q, base_thr, outs=None):
        """Compiled RK4 (:mod:`morphgym.dynamics.fast`): commands are held over each output
        interval (the control step), which is split into equal steps of at most ``dt``.
        Diagnostics at the outputs come from the same compiled model (``outs``)."""

        def rec(t, y):
            if outs is not None:
                q_c, thr = self._commands_at(cmd_fn, t, base_q, base_thr)
                outs.append((t, y.copy(), q_c, thr, self.fast.diagnostics(y, q_c, thr)))

        ts, ys = [t0], [y0.copy()]
        rec(t0, y0)
        y = y0.copy()
        t = t0
        status = "ok"
        n_steps = 0
        n_out = max(1, int(round(T / dt_out)))
        n_sub = max(1, int(np.ceil(T / n_out / self.dt - 1e-9)))
        h = T / n_out / n_sub
        cmds = [self._commands_at(cmd_fn, t0 + k * T / n_out, base_q, base_thr)
                for k in range(n_out)]  # fmt: skip
        fast = self.fast
        fast.set_envelope(self.envelope)  # checked after every step, as on the exact path

        def stop_status(t, y):
            why = self._stop_reason(t, y)
            return f"stopped: {why or f'left envelope at t={t:.4f} s'}"

        k = 0
        while k < n_out:
            q_c, thr = cmds[k]
            if fast.held(y, q_c):
                # a run of intervals with the same commands: one compiled call, batch outputs
                r = 1
                while (
                    k + r < n_out and cmds[k + r][1] == thr and np.array_equal(cmds[k + r][0], q_c)
                ):
                    r += 1
                Y, done, code, y_last, j = fast.run_held(y, q_c, thr, h, n_sub, r)
                times = t0 + (k + 1 + np.arange(done)) * T / n_out
                if done:
                    dgs = fast.diagnostics_held(Y[:done], q_c, thr) if outs is not None else ()
                    for i in range(done):
                        ts.append(times[i])
                        ys.append(Y[i].copy())
                        if outs is not None:
                            # an output is reported under the command in force from its
                            # time on (as on the RK-Merson path): the next one at a change
                            jj = k + 1 + i
                            nq, nthr = (
                                cmds[jj]
                                if jj < n_out
                                else self._commands_at(cmd_fn, times[i], base_q, base_thr)
                            )
                            if nthr == thr and np.array_equal(nq, q_c):
                                outs.append((times[i], Y[i].copy(), q_c, thr, dgs[i]))
                            else:
                                dg = fast.diagnostics(Y[i], nq, nthr)
                                outs.append((times[i], Y[i].copy(), nq, nthr, dg))
                    y, t = Y[done - 1].copy(), times[done - 1]
                n_steps += done * n_sub
                if code != Status.OK:  # diverged or left the envelope in interval k + done
                    n_steps += j
                    kk = k + done
                    t = t0 + (kk + 1) * T / n_out if j == n_sub else t0 + kk * T / n_out + j * h
                    y = y_last.copy()
                    self.last_status = Status(code)
                    status = (
                        "diverged: non-finite state"
                        if code == Status.DIVERGED
                        else stop_status(t, y)
                    )
                    ts.append(t)
                    ys.append(y.copy())
                    rec(t, y)
                    break
                k += done
                continue
            y_new, done, code = fast.advance(y, q_c, thr, h, n_sub)
            n_steps += done
            y = y_new
            t = t0 + (k + 1) * T / n_out if done == n_sub else t0 + k * T / n_out + done * h
            ts.append(t)
            ys.append(y.copy())
            rec(t, y)
            if code == Status.DIVERGED:
                self.last_status = Status.DIVERGED
                status = "diverged: non-finite state"
                break
            # the Python check as well (the same checks, in case of a last-bit difference)
            code_py, reason = self._stop_check(t, y) if code == Status.OK else (code, None)
            if code != Status.OK or reason:
                self.last_status = Status(code if code != Status.OK else code_py)
                status = reason if code_py == Status.DIVERGED else stop_status(t, y)
                break
            k += 1
        return _fixed_step_result(ts, ys, n_steps, status, t, y)

    def step(self, state: State, commands=None, dt: float = 0.01) -> State:
        """Advance one control step of ``dt`` seconds; returns the new state.

        ``self.last_result.status`` tells whether the step ended early (envelope,
        divergence); no History is built. Bad arguments raise errors naming them:
        TypeError for a ``state`` that is not a :class:`State` or a ``dt`` that is not
        a real number, ValueError for ``dt`` <= 0 or not finite, for a bad field of
        ``state`` (``state.<field>``) and for bad ``commands``."""
        if isinstance(dt, bool) or not isinstance(dt, numbers.Real):
            raise TypeError(
                f"dt={dt!r}: sim.step's control step must be a real number of seconds "
                "(finite, > 0)"
            )
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt={dt!r}: sim.step's control step must be finite and > 0 s")
        self._integrate(state, commands, dt, dt, False)
        return self.final_state

    def _history(self, outs) -> History:
        L = self.layout
        K = len(outs)
        n = self.ac.n_morph
        t = np.array([o[0] for o in outs])
        Y = np.array([o[1] for o in outs]) if K else np.zeros((0, L.size))
        vec = {k: np.zeros((K, 3)) for k in _HIST_VEC if k != "quat_eb"}
        vec["quat_eb"] = Y[:, L.quat].copy()
        vec["R_e"] = Y[:, L.R].copy()
        vec["V_b"] = Y[:, L.V].copy()
        vec["omega_b"] = Y[:, L.w].copy()
        alpha = np.zeros(K)
        beta = np.zeros(K)
        V = np.zeros(K)
        pdot = np.zeros((K, n))
        J = np.zeros((K, 3, 3))
        Jdot = np.zeros((K, 3, 3))
        if K:
            alpha, beta, V = self._flight_conditions(Y)
            Cs = np.array([o[4]["C_eb"] for o in outs])
            vec["euler"][:, 0] = np.arctan2(Cs[:, 2, 1], Cs[:, 2, 2])
            vec["euler"][:, 1] = -np.arcsin(np.clip(Cs[:, 2, 0], -1.0, 1.0))
            vec["euler"][:, 2] = np.arctan2(Cs[:, 1, 0], Cs[:, 0, 0])
        if K:  # one stack per field (a Python loop per output and field costs more)
            pdot = np.array([o[4]["pdot"] for o in outs], dtype=float).reshape(K, n)
            J = np.array([o[4]["J"] for o in outs], dtype=float)
            Jdot = np.array([o[4]["Jdot"] for o in outs], dtype=float)
            for k in _HIST_DIAG:
                vec[k] = np.array([o[4][k] for o in outs], dtype=float)
        return History(
            morph_names=self.ac.morph_names,
            t=t,
            q=Y[:, L.q].copy(),
            p=Y[:, L.p].copy(),
            pdot=pdot,
            q_cmd=np.array([o[2] for o in outs]).reshape(K, n),
            thrust=Y[:, L.T].copy(),
            alpha=alpha,
            beta=beta,
            airspeed=V,
            J=J,
            Jdot=Jdot,
            vec=vec,
        )
