"""Classic ACUREX baseline: series feedforward from the steady-state energy balance plus PI.

The structure is the one used for years at the ACUREX field (Camacho, Berenguel and Rubio,
*Advanced Control of Solar Plants*, 1997, ch. 4): the PI acts on the outlet error and its
output shifts the temperature that the feedforward is asked to reach, so the loop sees a
plant of about unit static gain whatever the operating point. The feedforward inverts the
lumped steady-state balance

    η0·S·I = Hl·(T̄ − Ta) + q·∫_{Tin}^{Tff} ρf·Cf dT,     T̄ = (Tin + Tff)/2,

for the total flow q, with the lumped coefficients of the literature (DESIGN.md §2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from workbench.control.base import ControlAction, Observation, Reference, reference_now
from workbench.plant import oil
from workbench.validation import require_positive


@dataclass(frozen=True)
class FeedforwardConfig:
    """Lumped steady-state model used by the feedforward.

    Attributes
    ----------
    optical_area_m2 : float
        η0·S, effective optical area of the whole field [m²]: 1322 (lumped ACUREX model).
    loss_w_k : float
        Lumped loss coefficient Hl of the field [W/K]: 1050.
    min_rise_c : float
        Smallest outlet-minus-inlet rise the inversion will use [K], to keep it finite.
    n_loops : int
        Loops of the field; the flow per loop is the total over this.
    """

    optical_area_m2: float = 1322.0
    loss_w_k: float = 1050.0
    min_rise_c: float = 10.0
    n_loops: int = 10

    def flow_total_l_s(self, t_target_c: float, irradiance_w_m2: float, t_in_c: float, t_amb_c: float) -> float:
        """Total flow [l/s] that the lumped balance says holds ``t_target_c`` at the outlet."""
        t_target_c = max(t_target_c, t_in_c + self.min_rise_c)
        mean_c = 0.5 * (t_in_c + t_target_c)
        net_w = self.optical_area_m2 * max(irradiance_w_m2, 0.0) - self.loss_w_k * (mean_c - t_amb_c)
        per_m3 = float(oil.volumetric_enthalpy_j_m3(t_target_c) - oil.volumetric_enthalpy_j_m3(t_in_c))
        return max(net_w, 0.0) / per_m3 * 1000.0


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
            raise ValueError(f"PIFeedforwardConfig.flow_max_l_s ({self.flow_max_l_s}) must exceed flow_min_l_s")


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
        self._last: dict[str, float] = {}

    def _reading(self, name: str, value: float) -> float:
        if math.isfinite(value):
            self._last[name] = value
            return value
        if name not in self._last:
            raise ValueError(f"PIFeedforward: no finite {name} reading yet (got {value!r})")
        return self._last[name]

    def step(self, observation: Observation, reference_c: Reference) -> ControlAction:
        c = self.config
        reference_c = reference_now(reference_c)
        has_outlet = math.isfinite(observation.t_out_c)
        y = self._reading("t_out_c", observation.t_out_c)
        irr = self._reading("irradiance_w_m2", observation.irradiance_w_m2)
        t_in = self._reading("t_in_c", observation.t_in_c)
        t_amb = self._reading("t_amb_c", observation.t_amb_c)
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
