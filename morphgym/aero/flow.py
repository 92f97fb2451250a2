"""``FlowCondition``: the flow a wind-tunnel solve sees (airspeed, angles, rates, air).

One frozen, validated value carries what :func:`morphgym.aero.tunnel.wind_tunnel`
and :func:`morphgym.analysis.sweep.sweep` solve at (after AeroSandbox's
``OperatingPoint``)::

    flow = FlowCondition(airspeed=60.0, alpha_deg=2.0)
    wind_tunnel(ac, flow)
    wind_tunnel(ac, dataclasses.replace(flow, beta_deg=1.0))  # re-validated

The allowed ranges (:data:`AIRSPEED_RANGE`, :data:`ALPHA_RANGE_DEG`,
:data:`BETA_RANGE_DEG`, :data:`RHO_RANGE`, :data:`MACH_RANGE`) live here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from morphgym.aircraft.model import Range, check_number, check_vec3

ALPHA_RANGE_DEG = (-30.0, 30.0)
BETA_RANGE_DEG = (-30.0, 30.0)
AIRSPEED_RANGE = Range(0.0, 500.0, lo_open=True, hi_open=True, unit="m/s")
RHO_RANGE = Range(0.0, 10.0, lo_open=True, unit="kg/m^3")
MACH_RANGE = Range(0.0, 0.7, hi_open=True)


def _finite(name: str, v, lo=None, hi=None, unit="") -> float:
    """A finite number (bool and strings refused), optionally in [lo, hi] (unit for messages)."""
    rng = Range(unit=unit.strip()) if lo is None else Range(lo, hi, unit=unit.strip())
    return check_number(name, v, rng)


def finite_vec3(name: str, v, unit: str = "") -> np.ndarray:
    """Three finite numbers as a (3,) array (the common case checked inline)."""
    if type(v) in (tuple, list) and len(v) == 3:
        try:
            x = [float(c) for c in v if type(c) in (float, int)]
        except OverflowError:  # an int too large for a float: refused below
            x = ()
        if len(x) == 3 and all(math.isfinite(c) for c in x):
            return np.array(x)
    return check_vec3(name, v, max_abs=math.inf, unit=unit)


@dataclass(frozen=True)
class FlowCondition:
    """A steady flow condition, SI units; validated on construction.

    Bad values raise ValueError naming the field, the value and what is allowed
    (e.g. ``airspeed=-1: out of range; allowed: a finite number in (0, 500) m/s``).
    The fields are stored as floats (``rates_b`` as a tuple of 3 floats), so equal
    conditions compare and hash equal. ``dataclasses.replace(flow, alpha_deg=4.0)``
    gives a changed copy, validated again.
    """

    airspeed: float = 90.0
    """Speed of the body origin O relative to the air, m/s, in (0, 500)."""
    alpha_deg: float = 0.0
    """Angle of attack, deg, in [-30, 30] (the linear lattice knows no stall)."""
    beta_deg: float = 0.0
    """Sideslip angle, deg, in [-30, 30]."""
    rates_b: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Body rates (p, q, r), rad/s, body axes, about O; they enter the boundary condition."""
    rho: float = 1.225
    """Air density, kg/m^3, in (0, 10]."""
    mach: float = 0.0
    """Freestream Mach number of the Prandtl-Glauert correction, in [0, 0.7) (0 = off)."""

    def __post_init__(self):
        put = object.__setattr__
        put(self, "airspeed", check_number("airspeed", self.airspeed, AIRSPEED_RANGE))
        put(self, "alpha_deg", _finite("alpha_deg", self.alpha_deg, *ALPHA_RANGE_DEG, "deg"))
        put(self, "beta_deg", _finite("beta_deg", self.beta_deg, *BETA_RANGE_DEG, "deg"))
        put(self, "rates_b", tuple(finite_vec3("rates_b", self.rates_b, unit="rad/s").tolist()))
        put(self, "rho", check_number("rho", self.rho, RHO_RANGE))
        put(self, "mach", check_number("mach", self.mach, MACH_RANGE))


__all__ = [
    "AIRSPEED_RANGE",
    "ALPHA_RANGE_DEG",
    "BETA_RANGE_DEG",
    "MACH_RANGE",
    "RHO_RANGE",
    "FlowCondition",
]
