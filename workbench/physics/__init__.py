"""Physics of the ACUREX field: oil properties, sun geometry, design parameters, the pump's
limits, the lumped energy balance and the distributed PDE — pure functions and parameter
dataclasses, shared by the simulated world and the agents' models of it."""

from workbench.physics.field import N_LOOPS, NOMINAL_FIELD, FieldParameters
from workbench.physics.lumped import LUMPED_ACUREX, LumpedField
from workbench.physics.pump import ACUREX_PUMP, PumpConfig

__all__ = ["N_LOOPS", "NOMINAL_FIELD", "FieldParameters", "LUMPED_ACUREX", "LumpedField", "ACUREX_PUMP",
           "PumpConfig"]
