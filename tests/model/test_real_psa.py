"""Learning a plant model from real logged field data (PSA trough loop, 2016; docs/data.md)."""

import numpy as np
import pytest

from workbench.model.data import load_segments
from workbench.model.evaluate import evaluate
from workbench.model.nssnn import NSSNNConfig
from workbench.model.train import TrainConfig, train
from workbench.model.trough_inputs import PSA_OPERATING, PSA_PHYSICS_INPUTS

INPUTS = list(PSA_PHYSICS_INPUTS)
WHERE = PSA_OPERATING


@pytest.mark.slow
def test_train_on_two_real_days_check_the_third(shared_data):
    d = shared_data / "psa_trough_loop_2016"
    train_segs, _ = load_segments([d / "2016_06_30.csv", d / "2016_07_04.csv"], INPUTS, ["t_out_c"], where=WHERE)
    test_segs, _ = load_segments([d / "2016_07_01.csv"], INPUTS, ["t_out_c"], where=WHERE)
    spread = np.concatenate([s.outputs for s in test_segs]).std()
    result = train(train_segs, NSSNNConfig(n_inputs=4, n_states=2),
                   TrainConfig(iterations=300, window=240, stride=60, eval_every=50, seed=0))
    heldout = evaluate(result.model, test_segs)
    # Free run over hours of a day the model never saw. Bound: 5 °C, against an output spread
    # of about 60 °C (the lumped energy balance of the literature reaches about 2.4 °C and an
    # ARX(2) about 3.8 °C with full training; this test trains briefly).
    assert spread > 40.0
    assert heldout["free_run_rmse"] < 5.0
    assert heldout["n_samples"] > 1000
