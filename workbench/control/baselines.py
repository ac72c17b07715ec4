"""Classic ACUREX baseline: series feedforward from the steady-state energy balance plus PI.

The structure is the one used for years at the ACUREX field (Camacho, Berenguel and Rubio,
*Advanced Control of Solar Plants*, 1997, ch. 4): the PI acts on the outlet error and its
output shifts the temperature that the feedforward is asked to reach, so the loop sees a
plant of about unit static gain whatever the operating point. The feedforward inverts the
lumped steady-state balance

    η0·S·I = Hl·(T̄ − Ta) + q·∫_{Tin}^{Tff} ρf·Cf dT,     T̄ = (Tin + Tff)/2,

for the total flow q, with the lumped coefficients of the literature
(:mod:`workbench.physics.lumped`).

Examples
--------
>>> from workbench.loop import Observation
>>> ctrl = PIFeedforward()
>>> obs = Observation(43200.0, t_out_c=250.0, t_in_c=180.0, irradiance_w_m2=900.0, t_amb_c=28.0, flow_l_s=6.0)
>>> action = ctrl.step(obs, 250.0)  # on the set point: the feedforward alone
>>> round(action.flow_per_loop_l_s, 3)
0.729
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from workbench.errors import ConfigError
from workbench.loop import ControlAction, Observation, Reference, reference_now
from workbench.physics.field import N_LOOPS
from workbench.physics.lumped import LUMPED_ACUREX, LumpedField
from workbench.signals import HeldReadings
from workbench.validation import require_int, require_positive

__all__ = ["FeedforwardConfig", "PIFeedforwardConfig", "PIFeedforward"]


@dataclass(frozen=True)
class FeedforwardConfig:
    """Lumped steady-state model used by the feedforward.

    Attributes
    ----------
    lumped : LumpedField
        The lumped field model it inverts (the literature's nominal coefficients).
    min_rise_c : float
        Smallest outlet-minus-inlet rise the inversion will use [K], to keep it finite.
    n_loops : int
        Loops of the field; the flow per loop is the total over this.
    """

    lumped: LumpedField = LUMPED_ACUREX
    min_rise_c: float = 10.0
    n_loops: int = N_LOOPS

    def __post_init__(self) -> None:
        require_positive(self, "min_rise_c")
        require_int(self, "n_loops")

    def flow_total_l_s(self, t_target_c: float, irradiance_w_m2: float, t_in_c: float, t_amb_c: float) -> float:
        """Total flow [l/s] that the lumped balance says holds ``t_target_c`` at the outlet."""
        t_target_c = max(t_target_c, t_in_c + self.min_rise_c)
        return self.lumped.steady_flow_total_l_s(t_target_c, irradiance_w_m2, t_in_c, t_amb_c)


@dataclass(frozen=True)
class PIFeedforwardConfig:
    """Tuning of the PI + feedforward baseline.

    Attributes
    ----------
    kp : float
        Proportional gain [°C of feedforward target per °C of error]. Defaults 0.5 and 250 s
        were chosen on the simulated paper-5.1, paper-5.2 and cloudy-day scenarios: the
        least integrated error without overshooting 290 °C on the 280 °C steps.
    ti_s : float
        Integral time [s].
    integral_limit_c : float
        Bound on the integral term [°C].
    flow_min_l_s, flow_max_l_s : float
        Limits of u, the flow per loop [l/s]: 0.2–1.2 (pump 2–12 l/s).
    sample_time_s : float
        Ts [s].
    feedforward : FeedforwardConfig
    """

    kp: float = 0.5
    ti_s: float = 250.0
    integral_limit_c: float = 60.0
    flow_min_l_s: float = 0.2
    flow_max_l_s: float = 1.2
    sample_time_s: float = 15.0
    feedforward: FeedforwardConfig = FeedforwardConfig()

    def __post_init__(self) -> None:
        require_positive(self, "kp", "ti_s", "integral_limit_c", "flow_min_l_s", "flow_max_l_s", "sample_time_s")
        if self.flow_max_l_s <= self.flow_min_l_s:
            raise ConfigError(f"PIFeedforwardConfig.flow_max_l_s ({self.flow_max_l_s}) must exceed flow_min_l_s")


class PIFeedforward:
    """``step(observation, reference_c) -> ControlAction``: series feedforward + PI, anti-windup.

    Anti-windup by conditional integration: the integral does not move in the direction that
    would push a saturated flow further into its limit. Missing readings (NaN) fall back to the
    last finite one; with no outlet reading the PI holds.
    """

    name = "pi-ff"

    def __init__(self, config: PIFeedforwardConfig | None = None) -> None:
        self.config = config or PIFeedforwardConfig()
        self.integral_c = 0.0
        self._held = HeldReadings("PIFeedforward")

    def step(self, observation: Observation, reference_c: Reference) -> ControlAction:
        """u(k) [l/s per loop] for the readings of sample k and the set point r(k) [°C]."""
        c = self.config
        reference_c = reference_now(reference_c)
        has_outlet = math.isfinite(observation.t_out_c)
        hold = self._held.hold
        y = hold("t_out_c", observation.t_out_c)
        irr = hold("irradiance_w_m2", observation.irradiance_w_m2)
        t_in = hold("t_in_c", observation.t_in_c)
        t_amb = hold("t_amb_c", observation.t_amb_c)
        error = reference_c - y if has_outlet else 0.0
        target = reference_c + c.kp * error + self.integral_c
        u_raw = c.feedforward.flow_total_l_s(target, irr, t_in, t_amb) / c.feedforward.n_loops
        u = min(max(u_raw, c.flow_min_l_s), c.flow_max_l_s)
        # Raising the target lowers the flow: do not integrate further into a limit.
        winding = (u_raw < c.flow_min_l_s and error > 0) or (u_raw > c.flow_max_l_s and error < 0)
        if has_outlet and not winding:
            self.integral_c += c.kp * c.sample_time_s / c.ti_s * error
            self.integral_c = min(max(self.integral_c, -c.integral_limit_c), c.integral_limit_c)
        return ControlAction(
            flow_per_loop_l_s=u,
            info={"ff_target_c": target, "integral_c": self.integral_c, "saturated": float(u != u_raw)},
        )
