"""Model inputs for a parabolic-trough loop from its logged columns, as column specs.

The PSA trough-loop logs (docs/data.md) hold dni_w_m2, incidence_rad, focus,
mass_flow_kg_s, t_in_c, t_out_c. Eq. (7) is linear in its inputs, so the energy balance
of a loop, whose temperature rise goes as η(θ)·I / (ṁ·c_p(T)), is easier to learn and to
extrapolate from a few days when the inputs carry that physics:

* :data:`EFFECTIVE_IRRADIANCE` — DNI · cos θ · focus [W/m²], of the three-input set
  (:data:`PSA_INPUTS`);
* :data:`IAM_EUROTROUGH` — the incidence-angle modifier K(θ) = 1 − 5.25097e-4·θ −
  2.859621e-5·θ² (θ in degrees) quoted for the EuroTrough collector (Geyer et al.,
  "EuroTrough — parabolic trough collector developed for cost efficient solar power
  generation", SolarPACES 2002): optical losses beyond the cosine at a slant sun, about
  12 % at 1 rad (the morning hours of the logs);
* :data:`SYLTHERM800_CP` — the specific heat of the loop's oil, taken as the silicone oil
  Syltherm 800: the linear fit c_p ≈ 1.5765 + 1.715e-3·T [kJ/(kg K)] of the maker's table
  over 40–300 °C (T in °C, the inlet temperature here). What matters is its rise of about
  12 % between 150 and 300 °C, which any thermal oil shares, more than the exact oil;
* :data:`PSA_PHYSICS_INPUTS` — flow, K(θ)-corrected irradiance, the steady-state rise
  term K(θ)·DNI·cos θ·focus / (ṁ·c_p(T_in)) and the inlet temperature;
* :data:`PSA_RISE_INPUTS` — the three inputs of :data:`PSA_INPUTS` and their rise term
  DNI·cos θ·focus / (ṁ·c_p(T_in)), without K(θ): functions of those three signals only.

The coefficients are literature values, not fitted to the logs.
"""

from __future__ import annotations

__all__ = [
    "IAM_EUROTROUGH", "SYLTHERM800_CP", "EFFECTIVE_IRRADIANCE", "IAM_IRRADIANCE", "RISE_TERM",
    "EFFECTIVE_RISE_TERM", "PSA_INPUTS", "PSA_RISE_INPUTS", "PSA_PHYSICS_INPUTS", "PSA_LEVEL_SHIFTS_C",
    "PSA_PHYSICS_LEVEL_INPUTS", "PSA_OPERATING"
]

_THETA_DEG = "(incidence_rad*57.29577951308232)"
#: Incidence-angle modifier of the EuroTrough (θ from ``incidence_rad``) [-].
IAM_EUROTROUGH = f"(1-5.25097e-4*{_THETA_DEG}-2.859621e-5*{_THETA_DEG}**2)"
#: Specific heat of Syltherm 800 at the inlet temperature [kJ/(kg K)].
SYLTHERM800_CP = "(1.5765+1.715e-3*t_in_c)"
#: DNI on the aperture of the focused collectors [W/m²].
EFFECTIVE_IRRADIANCE = "irr_w_m2=dni_w_m2*cos(incidence_rad)*focus"
#: Effective irradiance with the incidence-angle modifier [W/m²].
IAM_IRRADIANCE = f"irr_iam_w_m2=dni_w_m2*cos(incidence_rad)*focus*{IAM_EUROTROUGH}"
#: Steady-state temperature-rise term η(θ)I/(ṁ c_p) up to the constant aperture and
#: efficiency [W/m² per (kg/s · kJ/(kg K))].
RISE_TERM = f"rise_term=dni_w_m2*cos(incidence_rad)*focus*{IAM_EUROTROUGH}/(mass_flow_kg_s*{SYLTHERM800_CP})"
#: Steady-state rise term of the effective irradiance, without the incidence-angle modifier.
EFFECTIVE_RISE_TERM = f"rise_term_eff=dni_w_m2*cos(incidence_rad)*focus/(mass_flow_kg_s*{SYLTHERM800_CP})"
#: The three basic inputs: mass flow, effective irradiance, inlet temperature.
PSA_INPUTS = ("mass_flow_kg_s", EFFECTIVE_IRRADIANCE, "t_in_c")
#: The same three inputs and their rise term (no K(θ)).
PSA_RISE_INPUTS = ("mass_flow_kg_s", EFFECTIVE_IRRADIANCE, EFFECTIVE_RISE_TERM, "t_in_c")
#: The same three signals with the loop's physics: flow, K(θ)-corrected irradiance, the rise
#: term and the inlet temperature.
PSA_PHYSICS_INPUTS = ("mass_flow_kg_s", IAM_IRRADIANCE, RISE_TERM, "t_in_c")
#: Level augmentation for training on the PSA logs (``TrainConfig.level_shifts_c``): copies
#: of the windows with the inlet and outlet temperatures 50 and 100 °C lower. The training
#: days' inlet runs at 230–300 °C; the model should also serve colder operation (1 July's
#: inlet: 150–220 °C).
PSA_LEVEL_SHIFTS_C = (-50.0, -100.0)
#: The input shifted with the outlet: the inlet temperature of :data:`PSA_PHYSICS_INPUTS`.
PSA_PHYSICS_LEVEL_INPUTS = (PSA_PHYSICS_INPUTS.index("t_in_c"),)
#: Operating segments of the logs: collectors focused and oil flowing (docs/data.md).
PSA_OPERATING = "focus > 0.5 and mass_flow_kg_s > 0.5"
