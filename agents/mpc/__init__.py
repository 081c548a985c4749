"""Model-predictive control of the clutch on the package's own simulator (``mpc``,
``mpc_privileged``): the knowledge model, the online estimator of the hidden draws and the
sampling-based planner."""

from .controller import MPCController, Timing, privileged_mpc
from .estimator import HiddenDrawEstimator
from .knowledge import KNOWLEDGE, Hypothesis
from .planner import MPCSettings

__all__ = ["KNOWLEDGE", "HiddenDrawEstimator", "Hypothesis", "MPCController", "MPCSettings",
           "Timing", "privileged_mpc"]
