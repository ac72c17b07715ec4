"""The oracle: a performance bound for a scenario, not a controller a field could run.

Targets such as "IAE ≤ 0.6 × pi-ff's" (issue 5 item 7) are only meaningful if some controller
could reach them on that day. The pump's range is finite: under a cloud even the least flow
cannot hold the set point, and the oil heated before a step takes the loop's residence time
to reach the outlet. :class:`OracleController` measures what is reachable. It follows the
runner's step signature, but it knows what no real controller does:

* the plant's equations, parameters and state exactly: it runs a noise-free twin of the
  field (the same :class:`~workbench.plant.acurex.AcurexField`), fed with the flow its own
  twin of the pump delivers, so the twin stays on the true trajectory to rounding;
* the set-point schedule ahead (``preview_samples``) and, with ``forecast=True``, the day's
  future irradiance, inlet and ambient temperature (the run's own clouds).

Each sample it searches, over a coarse grid and then by pattern search, flow plans of two
moves (a total flow held for ``first_move_samples``, then a second one to the horizon's end),
simulates every plan on the twin's state with the true plant, and applies the first move of
the plan of least Σ|r − T_out| over the horizon — the IAE the metrics report. Its IAE is
reached, so the best possible IAE on that day is at most this; it is not proven optimal (the
plans have two moves and recede), but a controller that does better would have to beat an
exact model with perfect foresight. With ``forecast=False`` it is what a causal controller
with a perfect model reaches within the same plans.

Only fault-free scenarios (the twin does not model faults), and the runner's plant and pump
parameters: pass the same ``params`` and ``pump`` as to the runner. The logged
``ctrl_oracle_twin_t_out_c`` shows that the twin is on the plant's trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from workbench.control.base import ControlAction, Observation, Reference, reference_ahead
from workbench.experiments.runner import initial_flow_l_s, scenario_profile
from workbench.experiments.scenarios import Scenario
from workbench.plant.acurex import AcurexField, AcurexParameters
from workbench.plant.actuators import Pump, PumpConfig
from workbench.validation import require_positive


@dataclass(frozen=True)
class OracleConfig:
    """Search settings of the oracle.

    Attributes
    ----------
    horizon_samples : int
        Length of each simulated plan [samples] (default 24: 6 min at Ts = 15 s, longer than
        the loop's residence time at mid flow). On paper-5.2 from 12:00 to 13:30 (seed 0) the
        oracle's IAE was 9.80 °C·h with 24 samples, 9.96 with 32, 10.68 with 16, and 10.02 and
        10.38 with 24 and 40 samples and a first move of 8. The search is converged there:
        a coarse grid of 8, or 7 refinement rounds, changed it by less than 0.3 %.
    first_move_samples : int
        Samples the plan's first flow is held before its second [samples].
    grid : int
        Flows per move on the coarse grid, from the pump's least to its largest (grid² plans).
    refine_rounds : int
        Rounds of pattern search after the coarse grid: each tries the 3 × 3 plans around the
        best so far, at half the previous round's spacing (the last spacing is
        (max − min) / (grid − 1) / 2^refine_rounds of total flow).
    forecast : bool
        True: the plans see the day's future disturbances. False: the disturbances of the
        current sample held over the horizon (what a controller without forecasts knows).
    """

    horizon_samples: int = 24
    first_move_samples: int = 4
    grid: int = 6
    refine_rounds: int = 5
    forecast: bool = True

    def __post_init__(self) -> None:
        require_positive(self, "horizon_samples", "first_move_samples", "grid")
        for name in ("horizon_samples", "first_move_samples", "grid", "refine_rounds"):
            if not isinstance(getattr(self, name), int):
                raise ValueError(f"OracleConfig.{name} must be an integer, got {getattr(self, name)!r}")
        if self.first_move_samples > self.horizon_samples:
            raise ValueError(
                f"OracleConfig.first_move_samples ({self.first_move_samples}) must not exceed "
                f"horizon_samples ({self.horizon_samples})"
            )
        if self.grid < 2:
            raise ValueError(f"OracleConfig.grid must be >= 2, got {self.grid}")
        if self.refine_rounds < 0:
            raise ValueError(f"OracleConfig.refine_rounds must be >= 0, got {self.refine_rounds}")


class OracleController:
    """The oracle of the module docstring; ``step(observation, reference) -> ControlAction``.

    Parameters
    ----------
    scenario : Scenario
        The scenario the runner runs (fault-free).
    seed : int
        The run's seed: it fixes the clouds the twin sees.
    params : AcurexParameters, optional
        The plant's parameters (the runner's default if omitted).
    pump : PumpConfig, optional
        The pump's limits (the runner's default if omitted).
    config : OracleConfig, optional
    """

    def __init__(self, scenario: Scenario, seed: int, params: AcurexParameters | None = None,
                 pump: PumpConfig | None = None, config: OracleConfig | None = None) -> None:
        if scenario.faults:
            raise ValueError(f"the oracle needs a fault-free scenario; {scenario.name!r} has faults")
        self.config = config or OracleConfig()
        self.name = "oracle" if self.config.forecast else "oracle-no-forecast"
        self.params = params or AcurexParameters()
        self.pump_config = pump or PumpConfig()
        self.ts = scenario.sample_time_s
        self.preview_samples = self.config.horizon_samples
        self.profile = scenario_profile(scenario, seed)
        p0 = self.profile
        q0 = initial_flow_l_s(self.params, self.pump_config, p0, float(scenario.reference_c(p0.time_s[:1])[0]))
        self.twin = AcurexField(self.params, batch_size=1)
        self.twin.set_steady_state(p0.irradiance_w_m2[0], p0.t_in_c[0], p0.t_amb_c[0], q0)
        self.twin_pump = Pump(self.pump_config, initial_l_s=q0)
        # all loops are open and alike, so one loop carries the field's outlet: the plans are
        # simulated on a one-loop field with a tenth of the flow
        self._loop_params = replace(self.params, n_loops=1)
        self._k = 0
        self._last_plan: tuple[float, float] | None = None

    # plans ----------------------------------------------------------------------------------
    def _disturbances(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Irradiance, inlet and ambient temperature over samples k … k+H−1 of the plan."""
        p, h = self.profile, self.config.horizon_samples
        idx = np.arange(k, k + h) if self.config.forecast else np.full(h, k)
        idx = np.minimum(idx, len(p.time_s) - 1)
        return p.irradiance_w_m2[idx], p.t_in_c[idx], p.t_amb_c[idx]

    def _plan_costs(self, k: int, first: np.ndarray, second: np.ndarray, ahead_c: np.ndarray) -> np.ndarray:
        """Σ_j |r(k+j) − T_out(k+j)|, j = 1…H, of each plan (total flows ``first``, ``second``)."""
        c, pc = self.config, self.pump_config
        n = first.size
        field = AcurexField(self._loop_params, batch_size=n)
        field.t_fluid_c = np.repeat(self.twin.t_fluid_c[:, :1], n, axis=0)
        field.t_metal_c = np.repeat(self.twin.t_metal_c[:, :1], n, axis=0)
        irr, t_in, t_amb = self._disturbances(k)
        delivered = np.full(n, self.twin_pump.flow_total_l_s)
        max_change = pc.max_rate_l_s2 * self.ts
        n_loops = self.params.n_loops
        cost = np.zeros(n)
        for j in range(c.horizon_samples):
            target = first if j < c.first_move_samples else second
            delivered = delivered + np.clip(target - delivered, -max_change, max_change)
            out = field.step(delivered / n_loops, irr[j], t_in[j], t_amb[j], dt_s=self.ts)
            cost += np.abs(ahead_c[j] - out.t_out_c)
        return cost

    def _best_plan(self, k: int, ahead_c: np.ndarray) -> tuple[float, float]:
        """Coarse grid, then pattern search; returns (first total flow [l/s], plan cost [°C·samples]).

        The coarse round also tries the previous sample's plan and that plan shifted on (its
        second flow from now on), so a good plan is not lost between samples.
        """
        c, pc = self.config, self.pump_config
        lo, hi = pc.min_total_l_s, pc.max_total_l_s
        coarse = np.linspace(lo, hi, c.grid)
        a, b = (g.ravel() for g in np.meshgrid(coarse, coarse, indexing="ij"))
        if self._last_plan is not None:
            pa, pb = self._last_plan
            a, b = np.append(a, [pa, pb]), np.append(b, [pb, pb])
        cost = self._plan_costs(k, a, b, ahead_c)
        i = int(np.argmin(cost))
        best = (float(a[i]), float(b[i]), float(cost[i]))
        spacing = (hi - lo) / (c.grid - 1)
        offsets = np.array([-1.0, 0.0, 1.0])
        for _ in range(c.refine_rounds):
            spacing *= 0.5
            da, db = (g.ravel() for g in np.meshgrid(offsets, offsets, indexing="ij"))
            keep = (da != 0) | (db != 0)  # the centre is the best plan already costed
            a = np.clip(best[0] + spacing * da[keep], lo, hi)
            b = np.clip(best[1] + spacing * db[keep], lo, hi)
            cost = self._plan_costs(k, a, b, ahead_c)
            i = int(np.argmin(cost))
            if cost[i] < best[2]:
                best = (float(a[i]), float(b[i]), float(cost[i]))
        self._last_plan = best[:2]
        return best[0], best[2]

    # the runner's step ----------------------------------------------------------------------
    def step(self, observation: Observation, reference_c: Reference) -> ControlAction:
        """Choose u(k) by the plan search, then advance the twin over the sample."""
        k = self._k
        if k >= len(self.profile.time_s):
            raise ValueError(f"the oracle's scenario has {len(self.profile.time_s)} samples; step {k} is past its end")
        if abs(observation.time_s - self.profile.time_s[k]) > 1e-6:
            raise ValueError(
                f"the oracle is at t={self.profile.time_s[k]:.0f} s but observation.time_s={observation.time_s!r}: "
                "it must see every sample of its scenario, in order"
            )
        twin_t_out_c = float(self.twin.t_fluid_c[0, 0, -1])
        ahead = reference_ahead(reference_c, self.config.horizon_samples)  # checks r(k) as well
        command_total, cost = self._best_plan(k, ahead)
        delivered = self.twin_pump.step(command_total, self.ts).flow_total_l_s
        p = self.profile
        self.twin.step(delivered, p.irradiance_w_m2[k], p.t_in_c[k], p.t_amb_c[k], dt_s=self.ts)
        self._k += 1
        n_loops = self.params.n_loops
        return ControlAction(
            command_total / n_loops,
            info={"oracle_twin_t_out_c": twin_t_out_c, "oracle_plan_iae_c_samples": cost},
        )
