"""A toy plant for the tests of the controllers and the trainer (not part of the package).

Each inverter is an underdamped second-order loop tracking the issued set point u:
    x'' = omega^2 (u + d - x) - 2 zeta omega x'
integrated with RK4 sub-steps, with decide() called every comm interval exactly as the EMT
kernel calls it (one par/st row per inverter, shared agent tables). zeta = 0.1605 gives
60 % overshoot to a step. At t_event_s the set point jumps x_sp0 -> x_sp1 and the input
disturbance d jumps 0 -> d1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from rlspaace.control.supplementary import decide, end_run
from rlspaace.slots import P_COMM_INTERVAL_S, ST_ACTIVE, ST_TRANSIENTS

ZETA_60_PERCENT = float(-np.log(0.6) / np.sqrt(np.pi**2 + np.log(0.6) ** 2))


@numba.njit(cache=True)
def _deriv(x, v, u, omega, zeta):
    return v, omega * omega * (u - x) - 2.0 * zeta * omega * v


@numba.njit(cache=True)
def toy_run(
    par,
    st,
    q,
    n_sa,
    r_sum,
    head,
    succ_state,
    succ_count,
    succ_next,
    pool_used,
    omega_rad_s,
    zeta,
    x_sp0,
    x_sp1,
    d1,
    t_event_s,
    n_decisions,
    n_sub,
    rng,
    learn,
    epsilon,
    stop_when_done,
    x_trace,
    u_trace,
):
    """Run the toy loop; fills x_trace/u_trace[k, i] (pu) and returns decisions simulated.

    par, st: (n_inv, N_PAR), (n_inv, N_ST); omega_rad_s, zeta, x_sp0, x_sp1, d1: (n_inv,).
    With stop_when_done the run ends once every inverter's transient after the event ended.
    """
    n_inv = par.shape[0]
    T = par[0, P_COMM_INTERVAL_S]  # every inverter shares the loop's interval
    h = T / n_sub
    x = x_sp0.copy()
    v = np.zeros(n_inv)
    k_done = n_decisions
    for k in range(n_decisions):
        t = k * T
        after = t >= t_event_s
        all_done = after
        for i in range(n_inv):
            x_sp = x_sp1[i] if after else x_sp0[i]
            d = d1[i] if after else 0.0
            u = decide(
                par[i],
                st[i],
                q,
                n_sa,
                r_sum,
                head,
                succ_state,
                succ_count,
                succ_next,
                pool_used,
                x_sp,
                x[i],
                t,
                rng,
                learn,
                epsilon,
            )
            x_trace[k, i] = x[i]
            u_trace[k, i] = u
            for _ in range(n_sub):
                k1x, k1v = _deriv(x[i], v[i], u + d, omega_rad_s[i], zeta[i])
                k2x, k2v = _deriv(x[i] + 0.5 * h * k1x, v[i] + 0.5 * h * k1v, u + d, omega_rad_s[i], zeta[i])
                k3x, k3v = _deriv(x[i] + 0.5 * h * k2x, v[i] + 0.5 * h * k2v, u + d, omega_rad_s[i], zeta[i])
                k4x, k4v = _deriv(x[i] + h * k3x, v[i] + h * k3v, u + d, omega_rad_s[i], zeta[i])
                x[i] += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
                v[i] += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            if st[i, ST_TRANSIENTS] == 0.0 or st[i, ST_ACTIVE] != 0.0:
                all_done = False
        if stop_when_done and all_done:
            k_done = k + 1
            break
    for i in range(n_inv):
        end_run(st[i])
    return k_done


@dataclass
class ToyPlant:
    """n_inv independent toy loops; `run_episode` follows the trainer's contract."""

    par: np.ndarray  # (n_inv, N_PAR)
    omega_rad_s: np.ndarray  # (n_inv,)
    zeta: np.ndarray  # (n_inv,)
    t_event_s: float = 0.005
    n_decisions: int = 200
    n_sub: int = 4

    def simulate(self, tables, event, rng, epsilon=0.0, learn=False, stop_when_done=False):
        """(st, x_trace, u_trace) of one run; event: dict of x_sp0, x_sp1, d1 per inverter."""
        from rlspaace.slots import new_state

        n_inv = self.par.shape[0]
        st = new_state(n_inv)
        x_tr = np.zeros((self.n_decisions, n_inv))
        u_tr = np.zeros((self.n_decisions, n_inv))
        ev = {
            k: np.broadcast_to(np.asarray(event.get(k, 0.0), dtype=np.float64), (n_inv,)).copy()
            for k in ("x_sp0", "x_sp1", "d1")
        }
        n = toy_run(
            self.par,
            st,
            *tables.arrays(),
            self.omega_rad_s,
            self.zeta,
            ev["x_sp0"],
            ev["x_sp1"],
            ev["d1"],
            self.t_event_s,
            self.n_decisions,
            self.n_sub,
            rng,
            learn,
            float(epsilon),
            stop_when_done,
            x_tr,
            u_tr,
        )
        return st, x_tr[:n], u_tr[:n]

    def run_episode(self, tables, event, rng, epsilon, learn):
        """Trainer contract: one run, returns EpisodeStats from the final st."""
        from rlspaace.rl.trainer import EpisodeStats

        st, _, _ = self.simulate(tables, event, rng, epsilon, learn, stop_when_done=learn)
        return EpisodeStats.from_state(st)


def step_sampler(x_sp0: float, lo: float, hi: float, n_inv: int = 1):
    """Event generator: set point x_sp0 -> U(lo, hi) per inverter, no disturbance."""

    def sample(rng):
        return {"x_sp0": np.full(n_inv, x_sp0), "x_sp1": rng.uniform(lo, hi, n_inv), "d1": 0.0}

    return sample
