"""fisher: multi-AUV underwater target tracking with classical experts and the FISHER learners.

``fisher.make_env`` builds an environment; the subpackages hold the rest:
``fisher.dynamics`` (Fossen model), ``fisher.sim`` (sensing, scenarios, envs),
``fisher.experts`` (controllers), ``fisher.eval`` (metrics, plots).
"""
__version__ = "0.1.0"
__all__ = ["make_env", "TrackingEnv", "__version__"]


def __getattr__(name):
    # Lazy, so that importing fisher.dynamics does not compile the simulator.
    if name in ("make_env", "TrackingEnv"):
        from fisher.sim import env
        return getattr(env, name)
    raise AttributeError(f"module 'fisher' has no attribute {name!r}")
