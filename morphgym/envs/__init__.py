"""Gymnasium environments (the physics core imports nothing from here)."""

from morphgym.envs.gull_wing import MorphingGullWingEnv

__all__ = ["MorphingGullWingEnv"]
