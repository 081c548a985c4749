"""N lanes of the cornering scenario: the arrays and the compiled calls behind both envs."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..scenario.draw import Scenario, draw_scenario
from ..scenario.driver import DRIVER, DRIVER_ROW, PHASES, SCENARIO_ROW
from ..scenario.pack import pack_scenario
from ..scenario.track import NTR
from ..vehicle.core import PARALLEL_MIN_CARS, VehicleBatch
from ..vehicle.layout import NT, PARAM, STATE
from ..vehicle.params import G_ACC
from ..vehicle.threads import KernelChooser
from .config import KERNEL_OPTIONS, CornerConfig
from .kernel import (
    ENV,
    ENV_ROW,
    EPISODE,
    EPISODE_ROW,
    NOBS,
    NON_FINITE,
    OUTCOMES,
    RUNNING,
    TERMINATES,
    TIMEOUT,
    TRUNCATES,
    WEIGHT_COLUMNS,
    LaneArrays,
    reset_lane_kernel,
    step_parallel,
    step_serial,
)
from .registration import episode_steps
from .reward import NTERM

#: keys of :meth:`CornerBatch.final_info`, in order
FINAL_INFO_KEYS = ("outcome", "exit_speed", "corner_time", "max_abs_beta", "yaw_rate_rms_error",
                   "clutch_heat", "mean_p")

#: :data:`TERMINATES` and :data:`TRUNCATES` as arrays, indexed by a lane batch's outcomes
_TERMINATES = np.array(TERMINATES)
_TRUNCATES = np.array(TRUNCATES)


class CornerBatch:
    """State of N cornering lanes; :meth:`step` advances the active ones in one call.

    Parameters
    ----------
    n : number of lanes.
    config : options shared by all lanes (a reset may override them per lane).

    :attr:`max_steps` (one per lane, default ``episode_steps(control_hz)``: 30 s) is the
    episode's time limit in control steps, copied into the lane's ``E`` row at its reset:
    the kernel ends a lane still running at that step as ``TIMEOUT`` (the one place the
    limit is decided; :meth:`episode_flags` turns outcomes into Gymnasium's flags).
    """

    def __init__(self, n: int, config: CornerConfig) -> None:
        self.n = int(n)
        self.config = config
        self.vehicle = VehicleBatch(config.vehicle_params(), self.n, dt=config.physics_dt,
                                    actuator=True)
        self.n_sub = config.n_sub
        self.control_dt = 1.0 / config.control_hz
        n, vb = self.n, self.vehicle
        self._kernel = KernelChooser(step_serial, step_parallel, self.n, PARALLEL_MIN_CARS)
        self._set_lanes(LaneArrays(
            P=vb.P, S=vb.S, C=vb.C, mode=vb.mode, gear=vb.gear,
            TR=np.zeros((n, 1024, NTR)), NPTS=np.full(n, 2, dtype=np.int64),
            Q=np.zeros((n, SCENARIO_ROW.size)), D=np.zeros((n, DRIVER_ROW.size)),
            E=np.zeros((n, ENV_ROW.size)), A=np.zeros((n, EPISODE_ROW.size)), act=np.zeros(n),
            active=np.ones(n, dtype=np.uint8),
            noise=np.zeros((n, NOBS)), obs=np.zeros((n, NOBS), dtype=np.float32),
            rew=np.zeros(n), terms=np.zeros((n, NTERM)), outcome=np.zeros(n, dtype=np.int64),
            tel=np.zeros((1, 1, NT))))
        self.noise_std = np.zeros(self.n)
        self.max_steps = np.full(self.n, episode_steps(config.control_hz), dtype=np.int64)
        self.scenarios: list[Scenario | None] = [None] * self.n

    def _set_lanes(self, lanes: LaneArrays) -> None:
        """Hold ``lanes``, each of its arrays also as the attribute of its field name
        (``batch.obs`` is ``batch.lanes.obs``: a plain attribute, read on every step), and
        point the kernel's serial path at the step compiled for them (their types checked
        here, once, not on every step)."""
        self.lanes = lanes
        self.__dict__.update(lanes._asdict())
        self._kernel.bind(lanes, self.n_sub, self.vehicle.dt)

    # ------------------------------------------------------------------------------------
    def reset_lane(self, i: int, rng: np.random.Generator, cfg: CornerConfig | None = None,
                   p0: float = 0.0) -> Scenario:
        """Draw a scenario for lane ``i`` from ``rng`` and put its car at the start.

        The car drives straight at the entry speed in the gear :func:`gear_for_speed`
        picks, wheels rolling, the differential LOCKED (equal rear wheel speeds, which is
        consistent with any clutch force on a straight line) and the actuator at ``p0`` N.
        """
        sc = draw_scenario(rng, self.config if cfg is None else cfg)
        self.load_scenario(i, sc)
        vb = self.vehicle
        vb.reset_car(i, sc.entry_speed, sc.gear, p0)
        self.D[i] = 0.0
        self.D[i, DRIVER.track_index] = 0
        self.noise_std[i] = sc.sensor_noise
        self._draw_noise(i, rng)
        reset_lane_kernel(i, self.lanes)
        self.outcome[i] = 0
        return sc

    def load_scenario(self, i: int, sc: Scenario) -> None:
        """Give lane ``i`` the scenario ``sc``: its car's parameters, the road's table, the
        scenario row and the episode's limits (the car's state is left as it is)."""
        cfg = sc.config  # with a mix: the drawn entry's options
        params = cfg.vehicle_params()
        vb = self.vehicle
        if vb.params[i] is not params:
            vb.set_params(i, params)
        prm_row = vb.P[i]
        prm_row[PARAM.act_tau], prm_row[PARAM.act_rate] = sc.actuator_tau, sc.actuator_rate
        n_pts = sc.geometry.n_points()
        if n_pts > self.TR.shape[1]:
            self._grow_table(n_pts)
        self.NPTS[i] = pack_scenario(sc, self.TR[i], self.Q[i])

        e = self.E[i]
        for name, w in cfg.weights.items():
            e[WEIGHT_COLUMNS[name]] = w
        if tuple(name for name, _ in sc.kernel_values) != KERNEL_OPTIONS:
            raise ValueError(f"scenario's kernel_values name {[n for n, _ in sc.kernel_values]}"
                             f", expected a value for each of KERNEL_OPTIONS "
                             f"{list(KERNEL_OPTIONS)}: draw it with draw_scenario")
        for name, value in sc.kernel_values:
            e[getattr(ENV, name)] = value
        c = params.chassis
        e[ENV.half_car_width] = 0.5 * max(c.t1, c.t2) + 0.1  # half the car's width (track + tyre)
        e[ENV.control_dt] = self.control_dt
        e[ENV.driver_steps] = max(1, int(round(sc.driver.update_dt / cfg.physics_dt)))
        e[ENV.max_steps] = self.max_steps[i]
        assert prm_row[PARAM.g] == G_ACC
        self.scenarios[i] = sc

    def _draw_noise(self, i: int, rng: np.random.Generator) -> None:
        if self.noise_std[i] > 0.0:
            self.noise[i] = rng.normal(0.0, self.noise_std[i], NOBS)
        else:  # no noise this episode, whatever the last one had
            self.noise[i] = 0.0

    def step(self, rngs: list[np.random.Generator] | None = None) -> None:
        """Advance every active lane one control step with the actions in :attr:`act`.

        ``rngs`` (one per lane) are needed only when sensor noise is on.
        """
        if rngs is not None:
            for i in np.flatnonzero(self.noise_std > 0.0):
                if self.active[i]:
                    self._draw_noise(int(i), rngs[i])
        vb = self.vehicle
        self._kernel(self.lanes, self.n_sub, vb.dt)
        # NON_FINITE is the largest outcome code; one lane's needs no reduction
        worst = self.outcome[0] if self.n == 1 else self.outcome.max()
        if worst == NON_FINITE:
            i = int(np.argmax(self.outcome == NON_FINITE))
            raise FloatingPointError(
                f"lane {i}: the car's state became non-finite at t = "
                f"{vb.S[i, STATE.t]:.3f} s in scenario {self.scenarios[i].summary()}; this is a "
                "simulator bug or a vehicle far outside its parameter ranges: please report "
                "it with this scenario")

    # ------------------------------------------------------------------------------------
    def fork(self, src: int, dst: Any, *, source: CornerBatch | None = None,
             scenario: bool = True) -> None:
        """Copy lane ``src``'s complete state into the lanes ``dst``, bit for bit.

        A fork stepped with the same actions as its source plays the same episode (what a
        model-predictive controller plans with: every fork a candidate future).

        Parameters
        ----------
        src : the lane copied, in ``source`` (default: this batch).
        dst : a lane index or a sequence of them, in this batch (``src`` itself is skipped).
        source : the batch ``src`` belongs to; another batch must have the same physics and
            control rates.
        scenario : copy the episode's scenario too (the car, the road, the driver, the time
            limit); False copies only what evolves (the car's state, inputs, mode and gear,
            the driver's memory, the episode's accumulators, the observation and the last
            step's reward), keeping each destination lane's scenario.

        Raises
        ------
        ValueError : a lane out of range, a source lane whose episode has ended (or that
            was never reset), or batches with different rates.
        """
        from_ = self if source is None else source
        lanes = np.unique(np.atleast_1d(np.asarray(dst)))
        if lanes.dtype.kind not in "iu" or lanes.ndim != 1:
            raise ValueError(f"fork: dst = {dst!r} is invalid: expected a lane index or a "
                             f"sequence of lane indices")
        if not (isinstance(src, int | np.integer) and 0 <= src < from_.n):
            raise ValueError(f"fork: source lane {src!r} is out of range: the batch has "
                             f"{from_.n} lanes (0..{from_.n - 1})")
        if lanes.size and not (0 <= lanes[0] and lanes[-1] < self.n):
            raise ValueError(f"fork: destination lanes {lanes.tolist()} are out of range: "
                             f"the batch has {self.n} lanes (0..{self.n - 1})")
        if from_.scenarios[src] is None or int(from_.outcome[src]) != RUNNING:
            state = ("was never reset" if from_.scenarios[src] is None else
                     f"has ended ({OUTCOMES[int(from_.outcome[src])]})")
            raise ValueError(f"fork: lane {src}'s episode {state}: only a running episode "
                             f"can be forked; reset the lane first")
        if (from_.n_sub, from_.vehicle.dt) != (self.n_sub, self.vehicle.dt):
            raise ValueError(f"fork: the source batch steps {from_.n_sub} x {from_.vehicle.dt}"
                             f" s per control step, this one {self.n_sub} x "
                             f"{self.vehicle.dt} s: build both from the same control_hz and "
                             f"physics_dt")
        lanes = lanes[(lanes != src) | (from_ is not self)]
        if lanes.size == 0:
            return
        va, vb = from_.vehicle, self.vehicle
        for name in ("S", "C", "mode", "gear"):
            getattr(vb, name)[lanes] = getattr(va, name)[src]
        for name in self._STATE:
            getattr(self, name)[lanes] = getattr(from_, name)[src]
        if not scenario:
            return
        n_pts = int(from_.NPTS[src])
        if n_pts > self.TR.shape[1]:
            self._grow_table(n_pts)
        self.TR[lanes, :n_pts] = from_.TR[src, :n_pts]
        vb.P[lanes] = va.P[src]
        for i in lanes:
            vb.params[i] = va.params[src]
            self.scenarios[i] = from_.scenarios[src]
        for name in self._SCENARIO:
            getattr(self, name)[lanes] = getattr(from_, name)[src]

    #: per-lane arrays that evolve during an episode (besides the car's ``S``, ``C``,
    #: ``mode`` and ``gear``), and those fixed by its scenario (besides ``P`` and ``TR``)
    _STATE = ("D", "A", "act", "active", "noise", "obs", "rew", "terms", "outcome")
    _SCENARIO = ("NPTS", "Q", "E", "noise_std", "max_steps")

    def _grow_table(self, n_pts: int) -> None:
        grown = np.zeros((self.n, int(n_pts * 1.25) + 1, NTR))
        grown[:, :self.TR.shape[1]] = self.TR
        self._set_lanes(self.lanes._replace(TR=grown))

    # ------------------------------------------------------------------------------------
    def final_info(self, i: int) -> dict[str, float | str]:
        """Episode summary of lane ``i``: the keys :data:`FINAL_INFO_KEYS`. For a lane that
        the kernel has not ended (outcome "running", or "timeout" at the time limit) the
        exit speed and the end of ``corner_time`` are the car's speed and time now."""
        a, st = self.A[i], self.vehicle.S[i]
        tc0 = a[EPISODE.corner_start_time]
        steps = max(a[EPISODE.control_steps], 1.0)
        ended = int(self.outcome[i]) not in (RUNNING, TIMEOUT)
        speed = a[EPISODE.exit_speed] if ended else math.hypot(st[STATE.u], st[STATE.v])
        t_end = a[EPISODE.exit_time] if ended else st[STATE.t]
        return {
            "outcome": OUTCOMES[int(self.outcome[i])],
            "exit_speed": float(speed),
            "corner_time": float(t_end - tc0) if tc0 >= 0.0 else math.nan,
            "max_abs_beta": float(a[EPISODE.max_abs_beta]),
            "yaw_rate_rms_error": float(math.sqrt(a[EPISODE.yaw_error_sq_sum] / steps)),
            "clutch_heat": float(self.vehicle.S[i, STATE.e_clutch] - a[EPISODE.e_clutch_start]),
            "mean_p": float(a[EPISODE.p_share_sum] / steps),
        }

    def set_time_limit(self, i: int, steps: int) -> None:
        """Lane ``i``'s time limit in control steps, from now on (this episode too)."""
        self.max_steps[i] = steps
        self.E[i, ENV.max_steps] = steps

    def episode_flags(self) -> tuple[np.ndarray, np.ndarray]:
        """Gymnasium's ``(terminated, truncated)`` of every lane from its outcome
        (:data:`TERMINATES`, :data:`TRUNCATES`): terminated for exit, spin, off track or
        stalled, truncated at the time limit (``TIMEOUT``)."""
        return _TERMINATES[self.outcome], _TRUNCATES[self.outcome]

    def lane_flags(self, i: int) -> tuple[bool, bool]:
        """:meth:`episode_flags` of lane ``i`` alone, as two bools."""
        out = int(self.outcome[i])
        return TERMINATES[out], TRUNCATES[out]

    def phase(self, i: int) -> int:
        """The driver's phase in lane ``i``: an index into :data:`PHASES`
        (0 braking, 1 end_of_braking, 2 mid_corner, 3 traction)."""
        return int(self.D[i, DRIVER.phase])

    def phases(self) -> np.ndarray:
        """:meth:`phase` of every lane, int64 (N,)."""
        return self.D[:, DRIVER.phase].astype(np.int64)

    def phase_name(self, i: int) -> str:
        """The driver's phase name in lane ``i`` (:data:`PHASES`)."""
        return PHASES[self.phase(i)]
