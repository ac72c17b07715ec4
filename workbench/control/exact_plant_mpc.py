"""The neural controllers' MPC on the exact plant's predictions: what the MPC itself can reach.

A bound for the decomposition of the gap between a controller and the exact-model bound
(:mod:`workbench.control.exact_model_bound`), not a controller a field could run. It
solves the very problem of :class:`~workbench.control.mpc.MPC` — the same horizons, weights,
bounds and presets — but its predictions ŷ = F + G·U come from a noise-free twin of the
simulated plant (:class:`~workbench.control.field_twin.FieldTwin`), not from a learned model
and an estimated state:

* F: the twin's outlet over the horizon with the flow held at u(k−1), from its exact state;
* G: the response to each free move, by a finite difference of ``delta_l_s`` per loop on
  the twin (a linearisation of the exact plant along its free trajectory), and the affine
  model ŷ = F + G·(U − u(k−1)).

Whatever it loses against the exact-model bound comes from the MPC's structure (one
linearisation per sample, the horizon, the weights, Δu = 0 beyond M); whatever the neural
MPC loses against it comes from the model and the state estimate.

Examples
--------
>>> import numpy as np
>>> from workbench.physics import ACUREX_PUMP, NOMINAL_FIELD
>>> from workbench.control.mpc import mpc_preset
>>> t = 43200.0 + 15.0 * np.arange(40)
>>> day = DisturbanceProfile(t, np.full(40, 900.0), np.full(40, 180.0), np.full(40, 25.0))
>>> ctrl = ExactPlantMPC(NOMINAL_FIELD, ACUREX_PUMP, day, 250.0, 15.0, mpc_preset("paper"))
>>> action = ctrl.step(Observation(t[0], 250.0, 180.0, 900.0, 25.0, 7.0), 260.0)
>>> action.flow_per_loop_l_s < 0.7  # a higher set point: less flow than the steady one
True
"""

from __future__ import annotations

import numpy as np

from workbench.control.field_twin import FieldTwin
from workbench.control.mpc import MPC, MPCConfig, move_expansion
from workbench.errors import ConfigError, DataError
from workbench.loop import ControlAction, Observation, Reference, reference_ahead, reference_now
from workbench.physics.field import FieldParameters
from workbench.physics.pump import PumpConfig
from workbench.signals import DisturbanceProfile

__all__ = ["ExactPlantMPC"]


class ExactPlantMPC:
    """``step(observation, reference) -> ControlAction``: the MPC on the twin's predictions.

    Parameters
    ----------
    params, pump, disturbances, initial_reference_c, sample_time_s
        As :class:`~workbench.control.field_twin.FieldTwin` (the simulated plant's, exactly).
    config : MPCConfig
        The MPC's settings (e.g. a preset of :data:`~workbench.control.mpc.MPC_PRESETS`).
    forecast : bool
        The twin's plans see the day's future disturbances (default: the current ones held,
        as the neural MPC's linearisation holds its measured disturbances).
    delta_l_s : float
        Finite-difference step of the move responses [l/s per loop].
    passes : int
        Linearisations per sample: the first along u(k−1) held, each further one along the
        last solution's plan (real-time iteration).
    """

    def __init__(self, params: FieldParameters, pump: PumpConfig, disturbances: DisturbanceProfile,
                 initial_reference_c: float, sample_time_s: float, config: MPCConfig,
                 forecast: bool = False, delta_l_s: float = 0.02, passes: int = 1) -> None:
        if not (np.isfinite(delta_l_s) and delta_l_s > 0):
            raise ConfigError(f"ExactPlantMPC.delta_l_s must be positive, got {delta_l_s!r}")
        self.config = config
        self.name = "mpc-exact-plant"
        self.mpc = MPC(config)
        self.twin = FieldTwin(params, pump, disturbances, initial_reference_c, sample_time_s, forecast)
        self.delta_l_s = float(delta_l_s)
        if not (isinstance(passes, int) and passes >= 1):
            raise ConfigError(f"ExactPlantMPC.passes must be a positive integer, got {passes!r}")
        self.passes = passes
        self.preview_samples = config.horizon_p if config.reference_preview else 0
        self._n_loops = params.n_loops
        self._u_prev = min(max(self.twin.flow_l_s / self._n_loops, config.u_min_l_s), config.u_max_l_s)
        self._expansion = move_expansion(config.horizon_p, config.control_m)

    def predictions(self, moves: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """F (P,) and G (P×M) of ŷ = F + G·U from the twin's state, U the free moves [l/s per
        loop], linearised along the plan ``moves`` (default u(k−1) held)."""
        c, E = self.config, self._expansion
        center = np.full(c.control_m, self._u_prev) if moves is None else np.asarray(moves, dtype=float)
        plan = E @ center
        plans = np.vstack([plan, plan + self.delta_l_s * E.T])
        outlets = self.twin.outlet_plans(plans * self._n_loops)
        G = (outlets[1:] - outlets[0]).T / self.delta_l_s
        F = outlets[0] - G @ center
        return F, G

    def step(self, observation: Observation, reference_c: Reference) -> ControlAction:
        """u(k) [l/s per loop] of the MPC on the exact predictions; then advance the twin."""
        twin, c = self.twin, self.config
        if twin.k >= len(twin.profile.time_s) or abs(observation.time_s - twin.profile.time_s[twin.k]) > 1e-6:
            raise DataError(f"the exact-plant MPC must see every sample of its scenario in order; at sample {twin.k} "
                            f"it got observation.time_s={observation.time_s!r}")
        r_now = reference_now(reference_c)
        target = reference_ahead(reference_c, c.horizon_p) if self.preview_samples else r_now
        F, G = self.predictions()
        result = self.mpc.solve_affine(F, G, target, self._u_prev)
        for _ in range(self.passes - 1):  # real-time iterations: linearise again along the plan
            F, G = self.predictions(result.moves)
            result = self.mpc.solve_affine(F, G, target, self._u_prev)
        self._u_prev = result.u
        twin_t_out_c = twin.t_out_c
        twin.advance(result.u * self._n_loops)
        return ControlAction(result.u, {"mpc_ok": float(result.ok), "oracle_twin_t_out_c": twin_t_out_c,
                                        "y_pred_next_c": float(result.y_pred[0])})
