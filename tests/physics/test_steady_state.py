"""The batched steady state: against an adaptive integration of the same equation, under
step halving, and batched against one field at a time."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.physics.reference_steady_state import reference_outlet_c
from workbench.errors import ConfigError
from workbench.physics import distributed
from workbench.physics.field import NOMINAL_FIELD
from workbench.physics.pump import ACUREX_PUMP
from workbench.physics.steady_state import (steady_flow_in_pump_range, steady_state_flow_l_s,
                                            steady_state_flows_l_s, steady_state_nodes, steady_state_profile)

RNG = np.random.default_rng(20021)
CASES = np.column_stack([RNG.uniform(200.0, 1000.0, 12), RNG.uniform(140.0, 190.0, 12), RNG.uniform(15.0, 35.0, 12),
                         RNG.uniform(2.0, 12.0, 12)])


def test_the_profile_agrees_with_an_adaptive_integration_of_the_same_equation():
    """Against scipy's DOP853 (rtol 1e-10) along the loop: 2e-6 °C, that method's own error
    where it steps across the end of the active section."""
    x = np.array([1.0, 71.0, 142.0, 150.0, 172.0])
    for irr, t_in, t_amb, q in CASES:
        tf, _ = steady_state_profile(NOMINAL_FIELD, irr, t_in, t_amb, q, x)
        np.testing.assert_allclose(tf, reference_outlet_c(NOMINAL_FIELD, irr, t_in, t_amb, q, x), rtol=0, atol=2e-6)


def test_halving_the_step_moves_the_outlet_by_less_than_2e_9():
    """The step is half a cell: on a grid of half the cell length it is halved."""
    fine = dataclasses.replace(NOMINAL_FIELD, cell_length_m=NOMINAL_FIELD.cell_length_m / 2)
    irr, t_in, t_amb, q = CASES.T
    coarse_out = steady_state_nodes(NOMINAL_FIELD, irr, t_in, t_amb, q)[1][:, -1]
    fine_out = steady_state_nodes(fine, irr, t_in, t_amb, q)[1][:, -1]
    np.testing.assert_allclose(coarse_out, fine_out, rtol=0, atol=2e-9)


def test_batched_fields_equal_fields_alone():
    irr, t_in, t_amb, q = CASES.T
    _, tf, tm = steady_state_nodes(NOMINAL_FIELD, irr, t_in, t_amb, q)
    for i in range(len(irr)):
        _, tf_i, tm_i = steady_state_nodes(NOMINAL_FIELD, irr[i], t_in[i], t_amb[i], q[i])
        np.testing.assert_array_equal(tf[i], tf_i[0])
        np.testing.assert_array_equal(tm[i], tm_i[0])


def test_the_grid_state_holds_the_profile_at_the_cell_centres():
    tf, tm = distributed.steady_state(NOMINAL_FIELD, 900.0, 180.0, 25.0, 6.0)
    x = distributed.cell_centres_m(NOMINAL_FIELD)
    want_f, want_m = steady_state_profile(NOMINAL_FIELD, 900.0, 180.0, 25.0, 6.0, x)
    for loop in range(NOMINAL_FIELD.n_loops):
        np.testing.assert_array_equal(tf[0, loop], want_f)
        np.testing.assert_array_equal(tm[0, loop], want_m[: NOMINAL_FIELD.n_active_cells])
    assert np.all(tm[0, 0] > tf[0, 0, : NOMINAL_FIELD.n_active_cells])  # the sun heats the metal above the oil


def test_batched_flows_equal_the_flows_one_by_one_and_meet_their_outlets():
    irr, t_in, t_amb = CASES[:, 0], CASES[:, 1], CASES[:, 2]
    t_out = RNG.uniform(230.0, 290.0, len(irr))
    t_out[0], irr[0] = 300.0, 60.0  # too little sun for that rise
    q, ok = steady_state_flows_l_s(NOMINAL_FIELD, irr, t_in, t_amb, t_out)
    assert not ok[0] and np.isnan(q[0]) and ok[1:].sum() >= 8
    for i in np.flatnonzero(ok):
        assert q[i] == pytest.approx(steady_state_flow_l_s(NOMINAL_FIELD, irr[i], t_in[i], t_amb[i], t_out[i]),
                                     abs=1e-8)
        outlet = steady_state_nodes(NOMINAL_FIELD, irr[i], t_in[i], t_amb[i], q[i])[1][0, -1]
        assert outlet == pytest.approx(t_out[i], abs=1e-7)
    in_range = steady_flow_in_pump_range(NOMINAL_FIELD, ACUREX_PUMP, irr, t_in, t_amb, t_out)
    assert in_range[0] == ACUREX_PUMP.min_total_l_s
    assert np.all((in_range >= ACUREX_PUMP.min_total_l_s) & (in_range <= ACUREX_PUMP.max_total_l_s))


def test_an_outlet_below_its_inlet_is_refused_and_starts_the_pump_at_its_minimum():
    with pytest.raises(ConfigError, match="must exceed t_in_c"):
        steady_state_flows_l_s(NOMINAL_FIELD, [900.0, 900.0], [180.0, 200.0], 25.0, [250.0, 190.0])
    q = steady_flow_in_pump_range(NOMINAL_FIELD, ACUREX_PUMP, [900.0, 900.0], [180.0, 200.0], 25.0, [250.0, 190.0])
    assert q[1] == ACUREX_PUMP.min_total_l_s and q[0] > ACUREX_PUMP.min_total_l_s


@pytest.mark.parametrize("x", [[0.3], [-1.0], [173.0]])
def test_a_position_off_the_nodes_is_refused(x):
    with pytest.raises(ConfigError, match="x_m must be multiples"):
        steady_state_profile(NOMINAL_FIELD, 900.0, 180.0, 25.0, 6.0, np.array(x))


def test_a_flow_that_is_not_positive_is_refused():
    with pytest.raises(ConfigError, match="flow_total_l_s must be positive"):
        steady_state_nodes(NOMINAL_FIELD, 900.0, 180.0, 25.0, [6.0, 0.0])
