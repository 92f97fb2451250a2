"""Aerodynamics: the vortex lattice, the flow condition and the wind-tunnel solve."""

from morphgym.aero.flow import FlowCondition
from morphgym.aero.tunnel import WindTunnelResult, wind_tunnel

__all__ = ["FlowCondition", "WindTunnelResult", "wind_tunnel"]
