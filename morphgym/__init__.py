"""morphgym: a morphing gull-wing aircraft as a reinforcement-learning problem.

Physics after Obradovic & Subbarao, "Modeling of Flight Dynamics of
Morphing-Wing Aircraft", Journal of Aircraft, 2011. Design notes: docs/design.md.
"""

from morphgym.aero.flow import FlowCondition
from morphgym.aero.tunnel import WindTunnelResult, wind_tunnel
from morphgym.aero.vlm import AeroLoads, VortexLattice
from morphgym.aircraft import (
    Aircraft,
    Joint,
    MassPart,
    MorphVariable,
    Planform,
    Section,
    load_aircraft,
)
from morphgym.analysis.linearize import Linearization, linearize
from morphgym.analysis.trim import TrimResult, trim
from morphgym.sim import Envelope, History, Simulator, State

__version__ = "0.1.0"

ENV_ID = "MorphingGullWing-v0"


def _register_envs() -> None:
    """Register the Gymnasium environment's versions (morphgym.registry; the env
    module is imported by gym.make only)."""
    import gymnasium

    from morphgym.registry import SPEC_LIMITS, VERSIONS

    for env_id, kwargs in VERSIONS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="morphgym.envs.gull_wing:MorphingGullWingEnv",
            # gym.make_vec(..., vectorization_mode="vector_entry_point"): N aircraft per
            # compiled call (morphgym.envs.vector)
            vector_entry_point="morphgym.envs.vector:make_vector_env",
            kwargs=dict(kwargs),
            **SPEC_LIMITS[env_id],
        )


_register_envs()

__all__ = [
    "AeroLoads",
    "Aircraft",
    "Envelope",
    "FlowCondition",
    "History",
    "Linearization",
    "Simulator",
    "State",
    "TrimResult",
    "Joint",
    "MassPart",
    "MorphVariable",
    "Planform",
    "Section",
    "VortexLattice",
    "WindTunnelResult",
    "linearize",
    "load_aircraft",
    "trim",
    "wind_tunnel",
]
