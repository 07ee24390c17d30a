"""mjxgrasp: tactile grasp refinement with deep RL and analytic grasp metrics in JAX/MJX."""

__version__ = "0.1.0"
