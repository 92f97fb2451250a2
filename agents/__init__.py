"""Controllers, training helpers and shipped policies for MorphingGullWing-v0.

``agents.controllers`` holds the classical controllers (``make_controller(name, env)``),
``agents.sb3`` the Stable-Baselines3 env factory, VecNormalize and callbacks,
``agents.metrics`` the per-episode metrics of ``eval.py``, ``agents.policies`` the
loader of saved SB3 models; ``agents/hyperparams`` the rl-zoo style YAML files and
``agents/pretrained`` the shipped policies.
"""
