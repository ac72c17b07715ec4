"""Design values of the ACUREX field: geometry, materials, optics and the numerical grid.

The field has :data:`N_LOOPS` parallel loops; each is a 142 m active absorber tube followed
by 30 m of passive (insulated, non-collecting) piping. :class:`FieldParameters` holds
the values of the literature, with their sources; :data:`NOMINAL_FIELD` is the field as
designed. Models of the field (the simulator, the diagnosis' field model, the exact-model
bound) take a parameter object explicitly: a plant that differs from the design is a
different object, never a silent change of this one.

Examples
--------
>>> NOMINAL_FIELD.n_loops == N_LOOPS == 10
True
>>> round(NOMINAL_FIELD.loop_volume_m3 * 1000, 1)  # oil in one loop [l]
87.2
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from workbench.errors import ConfigError

__all__ = ["N_LOOPS", "CALIBRATED_OPTICAL_EFFICIENCY", "L_S_PER_M3_S", "FieldParameters", "NOMINAL_FIELD"]

#: Parallel loops of the ACUREX field fed by one pump (Camacho, Berenguel and Rubio,
#: *Advanced Control of Solar Plants*, 1997).
N_LOOPS = 10

#: Optical efficiency n0 [-] at which the field needs 7.0 l/s at the literature's operating
#: point: effective irradiance 920 W/m², inlet 185 °C, ambient 25 °C, outlet 260 °C (found
#: by :func:`workbench.physics.steady_state.calibrate_optical_efficiency`).
CALIBRATED_OPTICAL_EFFICIENCY = 0.5488

#: Litres per second in one cubic metre per second.
L_S_PER_M3_S = 1000.0


@dataclass(frozen=True)
class FieldParameters:
    """Physical and numerical parameters of the ACUREX field.

    Attributes
    ----------
    n_loops : int
        Independent loops fed by the pump [-]. ACUREX: 10 (Camacho et al. 1997).
    active_length_m : float
        Collecting length of a loop's absorber [m]: 142 m of the 172 m loop.
    passive_length_m : float
        Non-collecting piping between the active section and the field outlet [m]: 30 m.
    aperture_width_m : float
        Collector aperture width G [m]: 1.82 m (public ACUREX simulators).
    inner_diameter_m, outer_diameter_m : float
        Absorber tube diameters [m]: 0.0254 and 0.031 (Af = 5.07e-4 m², Am = 2.48e-4 m²).
    metal_density_kg_m3, metal_heat_capacity_j_kg_k : float
        Steel absorber ρm [kg/m³] and Cm [J/(kg·K)]: 7800 and 550 (handbook values for carbon
        steel; Incropera, *Fundamentals of Heat and Mass Transfer*, table A.1: 7854, 434–560).
    optical_efficiency : float
        Overall optical efficiency n0 [-], calibrated (:data:`CALIBRATED_OPTICAL_EFFICIENCY`).
    passive_loss_w_m_k : float
        Heat loss of the insulated passive piping per metre and kelvin above ambient
        [W/(m·K)]. Assumption: 0.5 W/(m·K), a well-insulated DN25 line; it costs about 3 % of
        the collected power at the calibration point.
    cell_length_m : float
        Target cell length of the spatial grid [m]; the active and passive lengths are divided
        into whole cells of equal length.
    max_courant : float
        Upper bound on v·Δt/Δx of a sub-step [-], in (0, 1].
    max_substep_s : float
        Upper bound on the sub-step [s], for the accuracy of the metal–fluid exchange.
    ht_min_flow_m3_s : float
        Flow [m³/s] below which Ht = Hv·q^0.8 is evaluated at this floor: stagnant oil still
        exchanges heat with the tube by conduction and natural convection (assumption:
        5e-5 m³/s = 0.05 l/s).
    """

    n_loops: int = N_LOOPS
    active_length_m: float = 142.0
    passive_length_m: float = 30.0
    aperture_width_m: float = 1.82
    inner_diameter_m: float = 0.0254
    outer_diameter_m: float = 0.031
    metal_density_kg_m3: float = 7800.0
    metal_heat_capacity_j_kg_k: float = 550.0
    optical_efficiency: float = CALIBRATED_OPTICAL_EFFICIENCY
    passive_loss_w_m_k: float = 0.5
    cell_length_m: float = 2.0
    max_courant: float = 0.9
    max_substep_s: float = 1.0
    ht_min_flow_m3_s: float = 5e-5

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"FieldParameters.{f.name} must be a finite number, got {value!r}")
            if f.name != "passive_loss_w_m_k" and value <= 0:
                raise ConfigError(f"FieldParameters.{f.name} must be positive, got {value!r}")
        if self.passive_loss_w_m_k < 0:
            raise ConfigError(f"FieldParameters.passive_loss_w_m_k must be >= 0, got {self.passive_loss_w_m_k!r}")
        if self.max_courant > 1:
            raise ConfigError(f"FieldParameters.max_courant must be <= 1, got {self.max_courant!r}")
        if self.outer_diameter_m <= self.inner_diameter_m:
            raise ConfigError(
                f"FieldParameters.outer_diameter_m ({self.outer_diameter_m}) must exceed "
                f"inner_diameter_m ({self.inner_diameter_m})"
            )
        if not float(self.n_loops).is_integer():
            raise ConfigError(f"FieldParameters.n_loops must be an integer, got {self.n_loops!r}")

    # Derived geometry -------------------------------------------------------------------------
    @property
    def fluid_area_m2(self) -> float:
        """Af: inner cross-section of the absorber [m²]."""
        return math.pi / 4.0 * self.inner_diameter_m**2

    @property
    def metal_area_m2(self) -> float:
        """Am: cross-section of the tube wall [m²]."""
        return math.pi / 4.0 * (self.outer_diameter_m**2 - self.inner_diameter_m**2)

    @property
    def metal_capacity_j_m_k(self) -> float:
        """ρm·Cm·Am: heat capacity of the tube wall per metre [J/(m·K)]."""
        return self.metal_density_kg_m3 * self.metal_heat_capacity_j_kg_k * self.metal_area_m2

    @property
    def inner_perimeter_m(self) -> float:
        """Li = π·Di [m]."""
        return math.pi * self.inner_diameter_m

    @property
    def n_active_cells(self) -> int:
        """Cells of the active section [-]."""
        return max(1, round(self.active_length_m / self.cell_length_m))

    @property
    def dx_m(self) -> float:
        """Actual cell length [m] (the active length divided into whole cells)."""
        return self.active_length_m / self.n_active_cells

    @property
    def n_passive_cells(self) -> int:
        """Cells of the passive section [-], of the active section's length."""
        return max(1, round(self.passive_length_m / self.dx_m))

    @property
    def loop_volume_m3(self) -> float:
        """Oil volume of one loop, active plus passive [m³] (about 87 l)."""
        return self.fluid_area_m2 * (self.active_length_m + self.passive_length_m)

    @property
    def aperture_area_m2(self) -> float:
        """Collecting aperture of the whole field [m²]."""
        return self.n_loops * self.active_length_m * self.aperture_width_m


#: The ACUREX field as designed.
NOMINAL_FIELD = FieldParameters()
