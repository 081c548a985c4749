"""N lanes of the cornering scenario: the arrays and the compiled calls behind both envs."""

from __future__ import annotations

import math

import numpy as np

from ..scenario.driver import (
    D_IDX,
    D_PHASE,
    ND,
    NQ,
    PHASES,
    Q_DIR,
    Q_HALFW,
    Q_MU,
    Q_MUE,
    Q_PATCH0,
    Q_PATCH1,
    Q_PATCHMU,
    Q_QZM,
    Q_RADIUS,
    Q_S0,
    Q_S1,
    Q_S2,
    Q_S3,
    Q_SAPEX,
    Q_SEXIT,
    Q_SPLIT,
    Q_VAPEX,
    Q_VENTRY,
    Q_VGRIP,
    fill_speed_profile,
    write_driver_row,
)
from ..scenario.track import NTR, build_centreline
from ..vehicle.core import PARALLEL_MIN_CARS, VehicleBatch
from ..vehicle.layout import NT, P_ACT_RATE, P_ACT_TAU, P_G, S_T, S_U, S_V
from ..vehicle.params import G_ACC
from .config import CornerConfig, Scenario, draw_scenario
from .kernel import (
    A_EXIT_SPEED,
    A_EXIT_TIME,
    A_MAXBETA,
    A_NYAW,
    A_TC0,
    A_YAWSQ,
    E_BETA_SPIN,
    E_BETA_TH,
    E_CTRL_DT,
    E_EPSI_SPIN,
    E_HALFCAR,
    E_NDRV,
    E_USTALL,
    E_WBETA,
    E_WCLUTCH,
    E_WEXIT,
    E_WFAIL,
    E_WPROG,
    E_WRATE,
    E_WYAW,
    NA,
    NE,
    NOBS,
    NON_FINITE,
    NTERM,
    OUTCOMES,
    reset_lane_kernel,
    step_parallel,
    step_serial,
)

_WEIGHT_COLS = {"progress": E_WPROG, "exit_speed": E_WEXIT, "yaw_rate": E_WYAW,
                "sideslip": E_WBETA, "clutch_slip": E_WCLUTCH, "action_rate": E_WRATE,
                "failure": E_WFAIL}


class CornerBatch:
    """State of N cornering lanes; :meth:`step` advances the active ones in one call.

    Parameters
    ----------
    n : number of lanes.
    config : options shared by all lanes (a reset may override them per lane).
    """

    def __init__(self, n: int, config: CornerConfig) -> None:
        self.n = int(n)
        self.config = config
        self.vehicle = VehicleBatch(config.vehicle_params(), self.n, dt=config.physics_dt,
                                    actuator=True)
        self.n_sub = config.n_sub
        self.control_dt = 1.0 / config.control_hz
        self.TR = np.zeros((self.n, 1024, NTR))
        self.NPTS = np.full(self.n, 2, dtype=np.int64)
        self.Q = np.zeros((self.n, NQ))
        self.D = np.zeros((self.n, ND))
        self.E = np.zeros((self.n, NE))
        self.A = np.zeros((self.n, NA))
        self.act = np.zeros(self.n)
        self.active = np.ones(self.n, dtype=np.uint8)
        self.noise = np.zeros((self.n, NOBS))
        self.obs = np.zeros((self.n, NOBS), dtype=np.float32)
        self.rew = np.zeros(self.n)
        self.terms = np.zeros((self.n, NTERM))
        self.outcome = np.zeros(self.n, dtype=np.int64)
        self.noise_std = np.zeros(self.n)
        self.scenarios: list[Scenario | None] = [None] * self.n
        self._tel = np.zeros((1, 1, NT))
        self._kernel = step_parallel if self.n >= PARALLEL_MIN_CARS else step_serial

    # ------------------------------------------------------------------------------------
    def reset_lane(self, i: int, rng: np.random.Generator, cfg: CornerConfig | None = None,
                   p0: float = 0.0) -> Scenario:
        """Draw a scenario for lane ``i`` from ``rng`` and put its car at the start.

        The car drives straight at the entry speed in the gear :func:`gear_for_speed`
        picks, wheels rolling, the differential LOCKED (equal rear wheel speeds, which is
        consistent with any clutch force on a straight line) and the actuator at ``p0`` N.
        """
        cfg = self.config if cfg is None else cfg
        sc = draw_scenario(rng, cfg)
        params = cfg.vehicle_params()
        vb = self.vehicle
        if vb.params[i] is not params:
            vb.set_params(i, params)
        prm_row = vb.P[i]
        prm_row[P_ACT_TAU], prm_row[P_ACT_RATE] = sc.actuator_tau, sc.actuator_rate
        geom = sc.geometry
        n_pts = geom.n_points()
        if n_pts > self.TR.shape[1]:
            grown = np.zeros((self.n, int(n_pts * 1.25) + 1, NTR))
            grown[:, :self.TR.shape[1]] = self.TR
            self.TR = grown
        st = geom.stations()
        k0 = geom.direction / geom.radius
        table = self.TR[i]
        build_centreline(table, n_pts, st["s0"], geom.lc, geom.la, k0)
        a = params.aero
        qzm = 0.5 * a.rho * a.S * a.cz / params.chassis.m
        drv = sc.driver
        fill_speed_profile(table, n_pts, sc.mu_eff, qzm, G_ACC, sc.aggressiveness,
                           drv.brake_share, sc.entry_speed, st["s_apex"])
        self.NPTS[i] = n_pts

        q = self.Q[i]
        q[:] = 0.0
        q[Q_DIR] = geom.direction
        q[Q_S0], q[Q_S1], q[Q_SAPEX] = st["s0"], st["s1"], st["s_apex"]
        q[Q_S2], q[Q_S3], q[Q_SEXIT] = st["s2"], st["s3"], st["s_exit"]
        q[Q_HALFW], q[Q_MU], q[Q_MUE], q[Q_QZM] = geom.half_width, sc.mu, sc.mu_eff, qzm
        q[Q_VENTRY], q[Q_VAPEX], q[Q_VGRIP] = sc.entry_speed, sc.v_apex, sc.v_grip
        q[Q_SPLIT], q[Q_RADIUS] = cfg.split_mu, geom.radius
        write_driver_row(q, drv)
        pmu, pat, plen = sc.patch
        q[Q_PATCHMU], q[Q_PATCH0], q[Q_PATCH1] = pmu, st["s_apex"] + pat, st["s_apex"] + pat + plen

        e = self.E[i]
        for name, w in cfg.weights.items():
            e[_WEIGHT_COLS[name]] = w
        e[E_BETA_TH], e[E_BETA_SPIN] = cfg.sideslip_threshold, cfg.spin_sideslip
        e[E_EPSI_SPIN], e[E_USTALL] = cfg.spin_heading, cfg.stall_speed
        c = params.chassis
        e[E_HALFCAR] = 0.5 * max(c.t1, c.t2) + 0.1  # half the car's width (track + tyre)
        e[E_CTRL_DT] = self.control_dt
        e[E_NDRV] = max(1, int(round(drv.update_dt / cfg.physics_dt)))
        assert prm_row[P_G] == G_ACC

        vb.reset_car(i, sc.entry_speed, sc.gear, p0)
        self.D[i] = 0.0
        self.D[i, D_IDX] = 0
        self.noise_std[i] = sc.sensor_noise
        self._draw_noise(i, rng)
        reset_lane_kernel(i, vb.P, vb.S, vb.C, vb.mode, vb.gear, self.TR, self.NPTS, self.Q,
                          self.D, self.A, self.noise, self.obs)
        self.outcome[i] = 0
        self.scenarios[i] = sc
        return sc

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
        self._kernel(vb.P, vb.S, vb.C, vb.mode, vb.gear, self.TR, self.NPTS, self.Q, self.D,
                     self.E, self.A, self.act, self.active, self.noise, self.obs, self.rew,
                     self.terms, self.outcome, self.n_sub, vb.dt, self._tel)
        if self.outcome.max() == NON_FINITE:
            i = int(np.argmax(self.outcome == NON_FINITE))
            raise FloatingPointError(
                f"lane {i}: the car's state became non-finite at t = "
                f"{vb.S[i, S_T]:.3f} s in scenario {self.scenarios[i].summary()}; this is a "
                "simulator bug or a vehicle far outside its parameter ranges: please report "
                "it with this scenario")

    # ------------------------------------------------------------------------------------
    def final_info(self, i: int) -> dict[str, float | str]:
        """Episode summary of lane ``i`` (the final ``info`` keys of DESIGN.md)."""
        a = self.A[i]
        tc0 = a[A_TC0]
        return {
            "outcome": OUTCOMES[int(self.outcome[i])],
            "exit_speed": float(a[A_EXIT_SPEED]),
            "corner_time": float(a[A_EXIT_TIME] - tc0) if tc0 >= 0.0 else math.nan,
            "max_abs_beta": float(a[A_MAXBETA]),
            "yaw_rate_rms_error": float(math.sqrt(a[A_YAWSQ] / max(a[A_NYAW], 1.0))),
        }

    def running_summary(self, i: int) -> None:
        """Fill lane ``i``'s exit speed and time with its current state (for a timeout)."""
        st = self.vehicle.S[i]
        self.A[i, A_EXIT_SPEED] = math.hypot(st[S_U], st[S_V])
        self.A[i, A_EXIT_TIME] = st[S_T]

    def phase(self, i: int) -> str:
        """The driver's phase name in lane ``i``."""
        return PHASES[int(self.D[i, D_PHASE])]
