"""The trough-loop input specs: closed-form values, and the same numbers from pandas
(training) and from the controller's evaluator."""

import math

import numpy as np
import pandas as pd
import pytest

from workbench.model.data import parse_column_spec
from workbench.model.features import InputMap
from workbench.model.trough_inputs import (
    IAM_EUROTROUGH, PSA_INPUTS, PSA_PHYSICS_INPUTS, SYLTHERM800_CP,
)

ROW = {"dni_w_m2": 800.0, "incidence_rad": 1.0, "focus": 1.0, "mass_flow_kg_s": 2.0, "t_in_c": 200.0}


def test_iam_and_cp_closed_form():
    def iam(theta_rad: float) -> float:
        return pd.eval(IAM_EUROTROUGH, local_dict={"incidence_rad": theta_rad}, engine="python")

    assert iam(0.0) == pytest.approx(1.0, abs=1e-15)
    deg = math.degrees(1.0)  # 57.2958°: 1 − 0.030085 − 0.093875
    assert iam(1.0) == pytest.approx(1 - 5.25097e-4 * deg - 2.859621e-5 * deg**2, rel=1e-12)
    cp = pd.eval(SYLTHERM800_CP, local_dict={"t_in_c": 200.0}, engine="python")
    assert cp == pytest.approx(1.5765 + 0.343, rel=1e-12)  # kJ/(kg K) at 200 °C


def test_rise_term_closed_form_and_pandas_agrees_with_the_controller_evaluator():
    frame = pd.DataFrame([ROW, {**ROW, "incidence_rad": 0.2, "mass_flow_kg_s": 3.1, "t_in_c": 150.0}])
    for specs in (PSA_INPUTS, PSA_PHYSICS_INPUTS):
        exprs = [parse_column_spec(s) for s in specs]
        expected = np.column_stack([frame[n] if e is None else frame.eval(e, engine="python") for n, e in exprs])
        m = InputMap(specs, "mass_flow_kg_s", ["dni_w_m2", "incidence_rad", "focus", "t_in_c"])
        for i in range(len(frame)):
            row = frame.iloc[i].to_dict()
            assert np.allclose(m.values(row, row["mass_flow_kg_s"]), expected[i], rtol=1e-12)
    k = 1 - 5.25097e-4 * math.degrees(1.0) - 2.859621e-5 * math.degrees(1.0) ** 2
    rise = 800.0 * math.cos(1.0) * k / (2.0 * (1.5765 + 1.715e-3 * 200.0))
    m = InputMap(PSA_PHYSICS_INPUTS, "mass_flow_kg_s", ["dni_w_m2", "incidence_rad", "focus", "t_in_c"])
    assert m.values(ROW, 2.0)[2] == pytest.approx(rise, rel=1e-12)
