"""Online estimates of an episode's static hidden draws: a multiple-model estimator.

Each real lane runs a bank of model lanes, one per hypothesis on a grid of friction
``mu`` x aggressiveness (x the car, where the id mixes cars; ranges from the id's options,
:func:`agents.mpc.knowledge.draw_range`). At every control step each model lane is set to
the real car's state (the measured state, :meth:`CornerBatch.fork` with
``scenario=False``), stepped one control interval with the action the controller takes,
and its observation compared with the real car's next one: the squared difference summed
over the observation's entries accumulates per hypothesis. The estimate is the hypothesis
of least accumulated error (ties, as at the start before the data say anything: the one
nearest the grid's centre).

What identifies what (noise-free sensors, the driver model known):

* the car: how the car answers the throttle that holds the entry speed on the straight,
  before the first braking (the car is chosen on that stretch's error alone: later, the
  grid's spacing in friction and aggressiveness would drown its signal);
* friction and aggressiveness: the driver brakes to the target speed profile that both
  set (:func:`lsdiff_env.scenario.driver.fill_speed_profile`), so the braking point and
  the pedal through the braking zone separate them; the tyres' slip near the friction
  limit adds friction's own signature.

The bank stops once the real car passes the apex: after it come the unmodelled events
(a patch, a lift-off, split friction) that would blame the wrong draw, and the
estimate is frozen. Resolution: the grid's spacing (``mu_points`` and
``aggressiveness_points`` values over each range).
"""

from __future__ import annotations

import itertools

import numpy as np

from lsdiff_env.envs import OBS_NAMES
from lsdiff_env.envs.batch import CornerBatch
from lsdiff_env.envs.config import CornerConfig
from lsdiff_env.scenario.driver import DRIVER

from .knowledge import Hypothesis, cars, draw_range, model_scenario

#: the driver's phase from which the estimate is frozen (3: traction, after the apex)
FREEZE_PHASE = 3
_BRAKE = OBS_NAMES.index("brake")


def hypothesis_grid(env_id: str, mu_points: int, aggressiveness_points: int
                    ) -> list[Hypothesis]:
    """The grid of hypotheses of ``env_id``: for each car it may drive, ``mu_points`` x
    ``aggressiveness_points`` values spread evenly over the car's ranges."""
    grid = []
    for car in cars(env_id):
        mus = np.linspace(*draw_range(env_id, car, "mu"), mu_points)
        aggrs = np.linspace(*draw_range(env_id, car, "aggressiveness"), aggressiveness_points)
        grid += [Hypothesis(float(m), float(a), car) for m, a in itertools.product(mus, aggrs)]
    return list(dict.fromkeys(grid))  # a fixed draw gives one value


class HiddenDrawEstimator:
    """Estimates of the static hidden draws of ``n`` real lanes (see the module docstring).

    Parameters
    ----------
    env_id : the scenario id the lanes play (its options give the grid).
    n : number of real lanes.
    config : the environment's options (its control and physics rates).
    mu_points, aggressiveness_points : grid values per range (>= 1).
    """

    def __init__(self, env_id: str, n: int, config: CornerConfig, mu_points: int = 17,
                 aggressiveness_points: int = 7) -> None:
        self.env_id = env_id
        self.hypotheses = hypothesis_grid(env_id, mu_points, aggressiveness_points)
        self.n, self.h = int(n), len(self.hypotheses)
        self.bank = CornerBatch(self.n * self.h, config)
        self.error = np.zeros((self.n, self.h))
        self.cruise_error = np.zeros((self.n, self.h))  # before the first braking
        self.braked = np.zeros(self.n, dtype=bool)
        self._car = np.array([hyp.car for hyp in self.hypotheses])
        self.running = np.zeros(self.n, dtype=bool)  # the bank predicts this lane
        self._predicted = np.zeros(self.n, dtype=bool)
        centre = np.array([[hyp.mu, hyp.aggressiveness] for hyp in self.hypotheses])
        spread = np.ptp(centre, axis=0)
        offset = (centre - centre.mean(axis=0)) / np.where(spread > 0.0, spread, 1.0)
        self._centrality = -np.hypot(offset[:, 0], offset[:, 1])

    def _rows(self, j: int) -> np.ndarray:
        return np.arange(j * self.h, (j + 1) * self.h)

    def start(self, j: int, real: CornerBatch, lane: int) -> None:
        """Lane ``j`` starts an episode (``real``'s lane ``lane``, just reset): one model lane
        per hypothesis, on the real road."""
        sc = real.scenarios[lane]
        for k, hyp in zip(self._rows(j), self.hypotheses, strict=True):
            self.bank.fork(lane, k, source=real)
            self.bank.load_scenario(int(k), model_scenario(sc, hyp, self.env_id))
        self.error[j] = self.cruise_error[j] = 0.0
        self.braked[j] = False
        self.running[j] = True
        self._predicted[j] = False

    def observe(self, real: CornerBatch, lanes: np.ndarray) -> None:
        """Score the last predictions against ``real``'s observations now (lane ``j`` of
        this estimator is ``real``'s lane ``lanes[j]``); freeze lanes past the apex."""
        for j in np.flatnonzero(self._predicted):
            rows = self._rows(j)
            diff = self.bank.obs[rows].astype(np.float64) - real.obs[lanes[j]]
            err = np.einsum("ij,ij->i", diff, diff)
            self.error[j] += err
            self.braked[j] |= real.obs[lanes[j], _BRAKE] > 0.0
            if not self.braked[j]:
                self.cruise_error[j] += err
        self._predicted[:] = False
        self.running &= real.D[lanes, DRIVER.phase] < FREEZE_PHASE

    def predict(self, real: CornerBatch, lanes: np.ndarray, actions: np.ndarray) -> None:
        """Step every running lane's bank one control interval from ``real``'s state now with
        the lane's action (``actions[j]`` in [-1, 1])."""
        live = np.flatnonzero(self.running)
        if live.size == 0:
            return
        self.bank.active[:] = 0
        for j in live:
            rows = self._rows(j)
            self.bank.fork(int(lanes[j]), rows, source=real, scenario=False)
            self.bank.act[rows] = actions[j]
            self.bank.active[rows] = 1
        self.bank.step()
        self._predicted[live] = True

    def estimate(self, j: int) -> Hypothesis:
        """Lane ``j``'s estimate: the car of least error before the first braking, then its
        hypothesis of least accumulated error (ties: nearest the grid's centre)."""
        car = self._car[int(np.argmin(self.cruise_error[j]))]
        err = np.where(self._car == car, self.error[j], np.inf)
        best = np.flatnonzero(err <= err.min() * (1.0 + 1e-9) + 1e-12)
        return self.hypotheses[int(best[np.argmax(self._centrality[best])])]
