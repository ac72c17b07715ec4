"""The exact-model bound ("oracle"): a performance bound for a day, not a controller a field could run.

A target such as "IAE ≤ 0.6 × pi-ff's" is only meaningful if some controller could reach
it on that day. The pump's range is finite: under a cloud even the least flow cannot hold
the set point, and the oil heated before a step takes the loop's residence time to reach
the outlet. :class:`ExactModelBound` measures what is reachable. It follows the loop's
step signature, but it knows what no real controller does:

* the plant's equations, parameters and state exactly: it runs a noise-free twin of the
  field (the PDE of :mod:`workbench.physics.distributed` with the parameters it is given,
  which must be the simulated plant's), fed with the flow its own twin of the pump
  delivers, so the twin stays on the true trajectory to rounding;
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

Only fault-free days (the twin does not model faults). The logged
``ctrl_oracle_twin_t_out_c`` shows that the twin is on the plant's trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.control.field_twin import FieldTwin
from workbench.errors import ConfigError, DataError
from workbench.loop import ControlAction, Observation, Reference, reference_ahead
from workbench.physics.field import FieldParameters
from workbench.physics.pump import PumpConfig
from workbench.signals import DisturbanceProfile
from workbench.validation import require_int

__all__ = ["ExactModelBoundConfig", "ExactModelBound"]


@dataclass(frozen=True)
class ExactModelBoundConfig:
    """Search settings of the exact-model bound.

    Attributes
    ----------
    horizon_samples : int
        Length of each simulated plan [samples] (default 24: 6 min at Ts = 15 s, longer than
        the loop's residence time at mid flow; longer or shorter horizons, a finer grid and
        more refinement rounds do not lower its IAE on the paper's days, see docs/control.md).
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
        require_int(self, "horizon_samples", "first_move_samples")
        require_int(self, "grid", minimum=2)
        require_int(self, "refine_rounds", minimum=0)
        if not isinstance(self.forecast, bool):
            raise ConfigError(f"ExactModelBoundConfig.forecast must be true or false, got {self.forecast!r}")
        if self.first_move_samples > self.horizon_samples:
            raise ConfigError(
                f"ExactModelBoundConfig.first_move_samples ({self.first_move_samples}) must not exceed "
                f"horizon_samples ({self.horizon_samples})"
            )


class ExactModelBound:
    """The bound of the module docstring; ``step(observation, reference) -> ControlAction``.

    Parameters
    ----------
    params : FieldParameters
        The simulated plant's parameters (exactly: this is what makes it a bound).
    pump : PumpConfig
        The simulated pump's limits.
    disturbances : DisturbanceProfile
        The day's true disturbances at every sample of the run (the world's, before noise).
    initial_reference_c : float
        The first set point [°C]: the field starts in its steady state, as the runner's does.
    sample_time_s : float
        Ts [s].
    config : ExactModelBoundConfig, optional

    Examples
    --------
    >>> import numpy as np
    >>> from workbench.physics import ACUREX_PUMP, NOMINAL_FIELD
    >>> t = 43200.0 + 15.0 * np.arange(8)
    >>> day = DisturbanceProfile(t, np.full(8, 900.0), np.full(8, 180.0), np.full(8, 25.0))
    >>> bound = ExactModelBound(NOMINAL_FIELD, ACUREX_PUMP, day, 250.0, 15.0,
    ...                         ExactModelBoundConfig(horizon_samples=4, first_move_samples=2, grid=3, refine_rounds=1))
    >>> action = bound.step(Observation(t[0], 250.0, 180.0, 900.0, 25.0, 7.0), 250.0)
    >>> 0.2 <= action.flow_per_loop_l_s <= 1.2
    True
    """

    def __init__(self, params: FieldParameters, pump: PumpConfig, disturbances: DisturbanceProfile,
                 initial_reference_c: float, sample_time_s: float,
                 config: ExactModelBoundConfig | None = None) -> None:
        self.config = config or ExactModelBoundConfig()
        self.name = "oracle" if self.config.forecast else "oracle-no-forecast"
        self.params = params
        self.pump_config = pump
        self.ts = sample_time_s
        self.preview_samples = self.config.horizon_samples
        self.profile = disturbances
        self.twin = FieldTwin(params, pump, disturbances, initial_reference_c, sample_time_s, self.config.forecast)
        self._last_plan: tuple[float, float] | None = None

    # plans ----------------------------------------------------------------------------------
    def _plan_costs(self, first: np.ndarray, second: np.ndarray, ahead_c: np.ndarray) -> np.ndarray:
        """Σ_j |r(k+j) − T_out(k+j)|, j = 1…H, of each plan (total flows ``first``, ``second``)."""
        c = self.config
        j = np.arange(c.horizon_samples)
        targets = np.where(j < c.first_move_samples, first[:, None], second[:, None])
        outlets = self.twin.outlet_plans(targets)
        cost = np.zeros(first.size)
        for i in range(c.horizon_samples):
            cost += np.abs(ahead_c[i] - outlets[:, i])
        return cost

    def _best_plan(self, ahead_c: np.ndarray) -> tuple[float, float]:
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
        cost = self._plan_costs(a, b, ahead_c)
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
            cost = self._plan_costs(a, b, ahead_c)
            i = int(np.argmin(cost))
            if cost[i] < best[2]:
                best = (float(a[i]), float(b[i]), float(cost[i]))
        self._last_plan = best[:2]
        return best[0], best[2]

    # the loop's step ------------------------------------------------------------------------
    def step(self, observation: Observation, reference_c: Reference) -> ControlAction:
        """Choose u(k) by the plan search, then advance the twin over the sample."""
        k = self.twin.k
        if k >= len(self.profile.time_s):
            raise DataError(f"the exact-model bound's day has {len(self.profile.time_s)} samples; step {k} is past its end")
        if abs(observation.time_s - self.profile.time_s[k]) > 1e-6:
            raise DataError(
                f"the exact-model bound is at t={self.profile.time_s[k]:.0f} s but observation.time_s={observation.time_s!r}: "
                "it must see every sample of its scenario, in order"
            )
        twin_t_out_c = self.twin.t_out_c
        ahead = reference_ahead(reference_c, self.config.horizon_samples)  # checks r(k) as well
        command_total, cost = self._best_plan(ahead)
        self.twin.advance(command_total)
        return ControlAction(
            command_total / self.params.n_loops,
            info={"oracle_twin_t_out_c": twin_t_out_c, "oracle_plan_iae_c_samples": cost},
        )
