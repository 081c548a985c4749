"""Controllers and learning glue for the lsdiff-env environments.

This package is the only one that imports stable-baselines3 (``lsdiff_env`` never does):
:mod:`agents.vec_env` adapts the native vector environment to stable-baselines3's ``VecEnv``.
"""
