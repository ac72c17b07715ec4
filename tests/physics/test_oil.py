import numpy as np
from scipy.integrate import quad

from workbench.physics import oil


def test_volumetric_enthalpy_is_integral_of_heat_capacity():
    # closed form against numerical quadrature of the product of the two correlations
    for t1, t2 in [(0.0, 100.0), (185.0, 260.0), (150.0, 300.0)]:
        exact = oil.volumetric_enthalpy_j_m3(t2) - oil.volumetric_enthalpy_j_m3(t1)
        numeric, _ = quad(lambda t: float(oil.volumetric_heat_capacity_j_m3_k(t)), t1, t2)
        assert np.isclose(exact, numeric, rtol=1e-12)


def test_reference_values_of_the_correlations():
    # the correlations of Camacho et al. (1997) evaluated by hand at 200 °C
    assert np.isclose(oil.density_kg_m3(200.0), 903 - 0.672 * 200)
    assert np.isclose(oil.specific_heat_j_kg_k(200.0), 1820 + 3.478 * 200)
    assert np.isclose(oil.hv(200.0), 2.17e6 - 5.01e4 * 200 + 4.53e2 * 200**2 - 1.64 * 200**3 + 2.1e-3 * 200**4)
    # ρc near the anchor's mean temperature matches the lumped model's 1.924 kJ/(l·K) within 2 %
    assert abs(oil.volumetric_heat_capacity_j_m3_k(222.5) / 1.924e6 - 1) < 0.02


def test_loss_coefficient_never_negative():
    dt = np.linspace(-50, 400, 200)
    assert np.all(oil.thermal_loss_coefficient_w_m2_k(25 + dt, 25.0) >= 0)
