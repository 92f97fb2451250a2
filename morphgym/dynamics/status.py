"""The one status scheme of a control step, and the termination names it maps to.

:class:`Status` is what the compiled step returns (its integer constants below are
the ones the kernels compare against: numba freezes module globals when it
compiles, so a kernel imports these names, never the enum) and what the env's task
checks add to it. :data:`TERMINATION` names every status that ends an episode,
once; nothing searches the text of a status message.
"""

from __future__ import annotations

from enum import IntEnum


class Status(IntEnum):
    """The outcome of a control step (the physics) or of an env step (the task)."""

    OK = 0
    OFF_SEGMENT = 1  # knot aero: the mid-step shape left the knot segment (not done)
    SHAPE_HELD = 2  # knot aero: the shape sits on its command (not done)
    DIVERGED = 3  # a non-finite state (the state is the last finite one)
    OMEGA = 4  # left the validity envelope: |omega_b| > omega_max
    AIRSPEED = 5  # left the validity envelope: airspeed outside its range
    ALPHA = 6  # left the validity envelope: |alpha| > alpha_max_deg
    BETA = 7  # left the validity envelope: |beta| > beta_max_deg
    INTEGRATOR = 8  # the RK-Merson integrator stopped (step size underflow)
    BAD_ACTION = 9  # env: a non-finite action (nothing done)
    # the env's task checks, after a step the physics finished
    GROUND = 10  # below the ground
    ALTITUDE = 11  # altitude error beyond the band
    AIRSPEED_BAND = 12  # airspeed error beyond the band
    ROLL = 13  # |roll| > max_roll
    PITCH = 14  # |pitch| > max_pitch
    MORPH_VELOCITY = 15  # morph velocity ratio > max_morph_velocity_ratio

    @property
    def stopped(self) -> bool:
        """True when the physics ended the step early (divergence, envelope, integrator)."""
        return Status.DIVERGED <= self <= Status.INTEGRATOR


# the kernels' constants (the same integers)
OK = int(Status.OK)
OFF_SEGMENT = int(Status.OFF_SEGMENT)
SHAPE_HELD = int(Status.SHAPE_HELD)
DIVERGED = int(Status.DIVERGED)
OMEGA = int(Status.OMEGA)
AIRSPEED = int(Status.AIRSPEED)
ALPHA = int(Status.ALPHA)
BETA = int(Status.BETA)
INTEGRATOR = int(Status.INTEGRATOR)
BAD_ACTION = int(Status.BAD_ACTION)
GROUND = int(Status.GROUND)
ALTITUDE = int(Status.ALTITUDE)
AIRSPEED_BAND = int(Status.AIRSPEED_BAND)
ROLL = int(Status.ROLL)
PITCH = int(Status.PITCH)
MORPH_VELOCITY = int(Status.MORPH_VELOCITY)

# the env's termination name of each status that ends an episode
TERMINATION = {
    Status.DIVERGED: "diverged",
    Status.OMEGA: "rates",
    Status.AIRSPEED: "airspeed",
    Status.ALPHA: "alpha",
    Status.BETA: "beta",
    Status.INTEGRATOR: "simulator",
    Status.GROUND: "altitude",
    Status.ALTITUDE: "altitude",
    Status.AIRSPEED_BAND: "airspeed",
    Status.ROLL: "roll",
    Status.PITCH: "pitch",
    Status.MORPH_VELOCITY: "morph_velocity",
}
