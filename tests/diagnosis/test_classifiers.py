"""Fault sets and isolation classifiers."""

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
import torch

from workbench.diagnosis.classifier_training import train_classifier
from workbench.diagnosis.classifiers import (
    Classifier, ClassifierConfig, Ensemble, load_classifier, save_classifier,
)
from workbench.datasets.faultset import load_faultset, make_case, make_faultset, run_cases
from workbench.diagnosis.features import CLASSES, FEATURES, RAW_COLUMNS, features, table_features
from workbench.diagnosis.metrics import classification_metrics, detection_metrics, latency_excused_macro_f1
from workbench.errors import DataError


@pytest.fixture(scope="module")
def small_sets(tmp_path_factory):
    root = tmp_path_factory.mktemp("faultsets")
    make_faultset(14, seed=11, out_dir=root / "train", workers=2)
    make_faultset(6, seed=12, out_dir=root / "test", workers=1)
    return root


def load(path):
    fs = load_faultset(path)
    return fs.table, fs.x, fs.y


def test_faultset_is_reproducible_from_its_seed(small_sets, tmp_path):
    make_faultset(3, seed=11, out_dir=tmp_path / "again", workers=1)
    first = pd.read_parquet(small_sets / "train" / "faultset.parquet")
    again = pd.read_parquet(tmp_path / "again" / "faultset.parquet")
    pd.testing.assert_frame_equal(first[first["case_id"] < 3].reset_index(drop=True), again)
    assert set(first["label"]) <= set(CLASSES) and np.isfinite(load(small_sets / "train")[1]).all()


@pytest.mark.parametrize("kind", ["neural", "fuzzy", "recurrent"])
def test_classifier_beats_chance_on_held_out_cases(small_sets, tmp_path, kind):
    train_table, x, y = load(small_sets / "train")
    table, xt, yt = load(small_sets / "test")
    config = ClassifierConfig(kind=kind, epochs=60 if kind == "recurrent" else 30, cases_per_batch=4, seed=0)
    clf = train_classifier(x, y, FEATURES, CLASSES, config, case_ids=train_table["case_id"].to_numpy())
    back = load_classifier(save_classifier(clf, tmp_path / f"{kind}.pt"))
    pred = back.predict(xt, case_ids=table["case_id"].to_numpy())
    assert np.array_equal(pred, clf.predict(xt, case_ids=table["case_id"].to_numpy()))
    m = classification_metrics(yt, pred, CLASSES)
    # chance: a uniform guess has macro-F1 ≈ 1/12; demand twice that, and half the samples right
    assert m["accuracy"] > 0.5 and m["macro_f1"] > 2.0 / len(CLASSES)
    d = detection_metrics(table, yt, pred)
    assert d["faulty_cases"] >= 1 and 0.0 <= d["false_alarm_rate"] <= 1.0


def test_recurrent_classifier_is_causal_and_reads_cases_apart(small_sets):
    table, x, y = load(small_sets / "train")
    ids = table["case_id"].to_numpy()
    clf = train_classifier(x, y, FEATURES, CLASSES, ClassifierConfig(kind="recurrent", hidden=16, epochs=2, seed=0),
                           case_ids=ids)
    pred = clf.predict(x, case_ids=ids)
    # the class at sample k depends on samples <= k only: scrambling a case's later rows
    # leaves its earlier predictions alone
    first = np.flatnonzero(ids == ids[0])
    cut = first[len(first) // 2]
    scrambled = x.copy()
    scrambled[cut : first[-1] + 1] = np.random.default_rng(0).normal(size=scrambled[cut : first[-1] + 1].shape)
    again = clf.predict(scrambled, case_ids=ids)
    assert np.array_equal(again[first[0] : cut], pred[first[0] : cut])
    # and cases do not leak into each other: another case alone is classified as in the pool
    other = np.flatnonzero(ids == ids[-1])
    assert np.array_equal(clf.predict(x[other], case_ids=ids[other]), pred[other])
    with pytest.raises(ValueError, match="case_ids"):
        clf.predict(x)
    with pytest.raises(ValueError, match="case_ids"):
        train_classifier(x, y, FEATURES, CLASSES, ClassifierConfig(kind="recurrent", epochs=1))
    with pytest.raises(ValueError, match="kind"):
        ClassifierConfig(kind="lstm")


def test_fuzzy_rules_are_readable(small_sets):
    _, x, y = load(small_sets / "train")
    clf = train_classifier(x, y, FEATURES, CLASSES, ClassifierConfig(kind="fuzzy", n_rules=6, epochs=3))
    rules = clf.rules(top=2)
    assert len(rules) == 6
    for r in rules:
        assert r.startswith("rule ") and " IF " in r and " AND " in r and " THEN " in r
        assert any(f in r for f in FEATURES) and any(f" THEN {c} " in r for c in CLASSES)


def test_metrics_closed_form():
    y = np.array([0, 0, 1, 1, 2, 2])
    p = np.array([0, 1, 1, 1, 2, 0])
    m = classification_metrics(y, p, ["none", "a", "b"])
    assert m["accuracy"] == pytest.approx(4 / 6)
    assert m["per_class"]["a"]["precision"] == pytest.approx(2 / 3) and m["per_class"]["b"]["recall"] == 0.5
    table = pd.DataFrame({"case_id": [0, 0, 0, 1, 1, 1]})
    d = detection_metrics(table, np.array([0, 1, 1, 0, 0, 0]), np.array([0, 0, 1, 1, 0, 0]))
    assert d["detection_delay_mean_samples"] == 1.0 and d["missed_detection_rate"] == 0.0
    assert d["false_alarm_rate"] == pytest.approx(1 / 4)


def test_latency_excused_macro_f1_closed_form():
    """Two cases: case 0's fault is named one sample late, case 1's is named wrong. Excusing one
    sample of latency turns case 0's miss into a hit (the per-sample scores become exact), and
    never excuses a wrong fault class; zero latency is the plain macro-F1."""
    table = pd.DataFrame({"case_id": [0, 0, 0, 1, 1, 1]})
    y, p = np.array([0, 1, 1, 0, 2, 2]), np.array([0, 0, 1, 0, 1, 2])
    classes = ["none", "a", "b"]
    assert latency_excused_macro_f1(table, y, p, classes, 0) == classification_metrics(y, p, classes)["macro_f1"]
    # with case 0's first faulty sample excused: none 2/2, a tp 2 fp 1, b tp 1 fn 1
    want = np.mean([1.0, 2 * 2 / (2 * 2 + 1), 2 * 1 / (2 * 1 + 1)])
    assert latency_excused_macro_f1(table, y, p, classes, 1) == pytest.approx(want)
    assert latency_excused_macro_f1(table, y, p, classes, 3) == pytest.approx(want)  # a wrong class stays wrong
    with pytest.raises(ValueError, match="latency_samples"):
        latency_excused_macro_f1(table, y, p, classes, -1)


def test_decision_divides_the_class_weights_out(tmp_path):
    # scores of a linear model that returns its input: x = (2.0, 1.5, 0.0) → class 0; with
    # weights (e², 1, 1) the adjusted scores are (0.0, 1.5, 0.0) → class 1 (closed form)
    model = torch.nn.Linear(3, 3, bias=False)
    with torch.no_grad():
        model.weight.copy_(torch.eye(3))
    config = ClassifierConfig(kind="neural")
    clf = Classifier(model, config, ["a", "b", "c"], ["p", "q", "r"], torch.zeros(3), torch.ones(3), {},
                     torch.tensor([np.e**2, 1.0, 1.0]))
    x = np.array([[2.0, 1.5, 0.0]])
    assert clf.predict(x).tolist() == [1]
    assert Classifier(model, config, clf.features, clf.classes, clf.mean, clf.std, {}).predict(x).tolist() == [0]
    # a class never seen in training (weight 0) is not forced on every sample
    clf.class_weights = torch.tensor([1.0, 1.0, 0.0])
    assert clf.predict(x).tolist() == [0]


def test_valve_states_decide_the_disconnection_and_nothing_else():
    # identity scores over (none, loop_disconnection, optical_efficiency_loss): rows where the
    # valve states report loops out are a disconnection whatever the scores; elsewhere the
    # disconnection is never taken, and the next highest score wins (closed form)
    model = torch.nn.Linear(3, 3, bias=False)
    with torch.no_grad():
        model.weight.copy_(torch.eye(3))
    classes = ["none", "loop_disconnection", "optical_efficiency_loss"]
    clf = Classifier(model, ClassifierConfig(kind="neural"), ["a", "b", "c"], classes, torch.zeros(3), torch.ones(3),
                     {})
    x = np.array([[2.0, 0.0, 1.0], [0.0, 2.0, 1.0], [0.0, 2.0, 1.0], [3.0, 2.0, 1.0]])
    out = np.array([True, False, True, False])
    assert clf.predict(x).tolist() == [0, 1, 1, 0]
    assert clf.predict(x, loops_out=out).tolist() == [1, 2, 1, 0]
    with pytest.raises(ValueError, match="loops_out"):
        clf.predict(x, loops_out=out[:3])
    # a classifier without the class ignores them
    other = replace(clf, classes=["none", "sensor_offset", "optical_efficiency_loss"])
    assert other.predict(x, loops_out=out).tolist() == other.predict(x).tolist()


def test_recurrent_classifier_takes_each_cases_valve_states(small_sets):
    fs = load_faultset(small_sets / "train")
    ids = fs.table["case_id"].to_numpy()
    clf = train_classifier(fs.x, fs.y, FEATURES, CLASSES, ClassifierConfig(kind="recurrent", hidden=8, epochs=1, seed=0),
                           case_ids=ids)
    k = CLASSES.index("loop_disconnection")
    out = np.zeros(len(ids), dtype=bool)
    out[np.flatnonzero(ids == ids[-1])[-10:]] = True  # the last case's last rows only
    alone, valves = clf.predict(fs.x, case_ids=ids), clf.predict(fs.x, case_ids=ids, loops_out=out)
    assert np.all(valves[out] == k) and not np.any(valves[~out] == k)
    assert np.array_equal(valves[~out & (alone != k)], alone[~out & (alone != k)])


def test_faultset_records_the_valve_states_of_its_disconnections(small_sets, tmp_path):
    case = make_case(0, np.random.default_rng(11))
    onset_s = case.scenario["faults"][0]["start_s"]
    fault = {"kind": "loop_disconnection", "start_s": onset_s, "duration_s": 600.0, "loops": [3, 7]}
    rows = run_cases([replace(case, scenario={**case.scenario, "faults": [fault]})])[0]
    # the valve states count the loops open: 8 while the two are out, 10 before and after
    out = rows["label"] == "loop_disconnection"
    assert out.sum() == 40 and set(rows.loc[out, "loops_open"]) == {8} and set(rows.loc[~out, "loops_open"]) == {10}
    fs = load_faultset(small_sets / "train")
    assert fs.loops_out is not None and np.array_equal(fs.loops_out, fs.y == CLASSES.index("loop_disconnection"))
    table = pd.read_parquet(small_sets / "train" / "faultset.parquet")
    bad = tmp_path / "bad"
    bad.mkdir()
    table.assign(loops_open=np.where(np.arange(len(table)) == 5, 11, table["loops_open"])).to_parquet(
        bad / "faultset.parquet")
    with pytest.raises(DataError, match=r"loops_open .* got 11 in row 5"):
        load_faultset(bad)
    # a set made before the valve states were recorded loads without them
    table.drop(columns="loops_open").to_parquet(bad / "faultset.parquet")
    assert load_faultset(bad).loops_out is None


def test_cosine_schedule_anneals_to_zero(small_sets, tmp_path):
    _, x, y = load(small_sets / "train")
    for schedule, final in (("constant", 3e-3), ("cosine", 0.0)):
        config = ClassifierConfig(kind="neural", hidden=8, epochs=3, lr=3e-3, lr_schedule=schedule)
        clf = train_classifier(x[:2000], y[:2000], FEATURES, CLASSES, config)
        # cosine annealing over the epochs: lr·(1 + cos(π·epoch/epochs))/2, 0 after the last
        assert clf.info["lr_final"] == pytest.approx(final, abs=1e-12)
        assert load_classifier(save_classifier(clf, tmp_path / f"{schedule}.pt")).config.lr_schedule == schedule
    with pytest.raises(ValueError, match="lr_schedule"):
        ClassifierConfig(lr_schedule="step")
    with pytest.raises(ValueError, match="lr"):
        ClassifierConfig(lr=0.0)


@pytest.mark.parametrize("kind", ["neural", "recurrent"])
def test_ensemble_members_are_the_models_of_their_seeds(small_sets, tmp_path, kind):
    """Two implementations agree: member i of an ensemble is the single model of seed
    ``seed + i``, whether trained in this process or in worker processes; the ensemble's
    scores are the mean of its members' log-probabilities."""
    table, x, y = load(small_sets / "train")
    ids = table["case_id"].to_numpy()
    base = ClassifierConfig(kind=kind, hidden=8, epochs=2, cases_per_batch=4, seed=5)
    ens = train_classifier(x, y, FEATURES, CLASSES, replace(base, members=2), case_ids=ids)
    assert isinstance(ens.model, Ensemble) and len(ens.model.members) == 2 and len(ens.info["member_final_loss"]) == 2
    for i, member in enumerate(ens.model.members):
        single = train_classifier(x, y, FEATURES, CLASSES, replace(base, seed=5 + i),
                                  case_ids=ids)
        for key, value in single.model.state_dict().items():
            assert torch.equal(member.state_dict()[key], value), key
    pooled = train_classifier(x, y, FEATURES, CLASSES, replace(base, members=2),
                              case_ids=ids, workers=2)
    for key, value in ens.model.state_dict().items():  # workers have one torch thread: rounding may differ
        torch.testing.assert_close(pooled.model.state_dict()[key], value, rtol=1e-4, atol=1e-5)
    rows = torch.tensor(x[:360], dtype=torch.float32)
    xt = rows.unsqueeze(0) if kind == "recurrent" else rows
    with torch.no_grad():
        mean = torch.stack([torch.log_softmax(m(xt), -1) for m in ens.model.members]).mean(0)
        torch.testing.assert_close(ens.model(xt), mean)
    back = load_classifier(save_classifier(ens, tmp_path / "ens.pt"))
    assert back.config.members == 2 and np.array_equal(back.predict(x, case_ids=ids), ens.predict(x, case_ids=ids))
    with pytest.raises(ValueError, match="members"):
        ClassifierConfig(members=0)
    with pytest.raises(ValueError, match="workers"):
        train_classifier(x, y, FEATURES, CLASSES, base, case_ids=ids, workers=0)


def test_fuzzy_ensemble_rules_name_their_member(small_sets):
    _, x, y = load(small_sets / "train")
    clf = train_classifier(x, y, FEATURES, CLASSES, ClassifierConfig(kind="fuzzy", n_rules=3, epochs=1, members=2))
    rules = clf.rules(top=2)
    assert len(rules) == 6 and rules[0].startswith("member 1, rule 1: IF ") and rules[-1].startswith("member 2, rule 3: IF ")


def test_bad_classifier_files(tmp_path):
    (tmp_path / "x.pt").write_bytes(b"junk")
    with pytest.raises(ValueError, match="not a readable classifier"):
        load_classifier(tmp_path / "x.pt")
    with pytest.raises(ValueError, match="kind"):
        ClassifierConfig(kind="svm")


def test_features_are_causal_and_per_case():
    """A case's features do not depend on the case before it in the table, nor a sample's on later ones."""
    rng = np.random.default_rng(0)
    n = 40
    raw = {c: rng.normal(size=2 * n) for c in RAW_COLUMNS}
    raw["t_in_c"][n + 5] = np.nan
    table = pd.DataFrame({"case_id": np.repeat([3, 1], n), "label": "none", **raw})
    feats = table_features(table)
    second = features(table.iloc[n:].reset_index(drop=True))
    np.testing.assert_array_equal(feats.iloc[n:].to_numpy(), second.to_numpy())
    head = features(table.iloc[:10].reset_index(drop=True))
    np.testing.assert_array_equal(feats.iloc[:10].to_numpy(), head.to_numpy())
    assert list(feats.columns) == list(FEATURES) and np.isfinite(feats.to_numpy()).all()


def test_load_faultset_rejects_bad_tables(tmp_path):
    with pytest.raises(FileNotFoundError, match="make-faultset"):
        load_faultset(tmp_path)
    pd.DataFrame({"case_id": [0], "label": ["none"], "innovation_last": [0.0]}).to_parquet(tmp_path / "faultset.parquet")
    with pytest.raises(ValueError, match="missing columns.*res_innovation"):
        load_faultset(tmp_path)
    bad = pd.DataFrame({"case_id": [0], "label": ["meteor"], **{c: [0.0] for c in RAW_COLUMNS}})
    bad.to_parquet(tmp_path / "faultset.parquet")
    with pytest.raises(ValueError, match="unknown labels.*meteor"):
        load_faultset(tmp_path)


def test_relative_features_read_the_share_of_heat_and_flow_missing():
    """Closed form: a field-model residual of −20 % of the rise reads −0.2 at any operating
    point; a pump delivering 80 % of the modelled flow reads a constant −0.2 (spread 0),
    while a constant flow bias on a varying flow does not."""
    n = 40
    k = np.arange(n)
    rise_c = 60.0 + k  # a rising operating point
    modelled_l_s = 4.0 + 0.05 * k
    frame = pd.DataFrame({c: np.zeros(n) for c in RAW_COLUMNS})
    frame["t_in_c"], frame["t_out_c"] = 180.0, 180.0 + rise_c
    frame["res_field_model_c"] = -0.2 * rise_c
    frame["flow_l_s"] = 0.8 * modelled_l_s
    frame["res_flow_l_s"] = frame["flow_l_s"] - modelled_l_s
    got = features(frame)
    np.testing.assert_allclose(got["field_model_rel_mean32"], -0.2, rtol=1e-12)
    np.testing.assert_allclose(got["field_model_rel_mean8"], -0.2, rtol=1e-12)
    # the ratio's denominator is the modelled flow: measured minus the flow residual
    np.testing.assert_allclose(got["flow_rel_mean8"], -0.2, rtol=1e-12)
    np.testing.assert_allclose(got["flow_rel_std32"], 0.0, atol=1e-12)
    frame["flow_l_s"] = modelled_l_s - 1.0
    frame["res_flow_l_s"] = -1.0
    assert got["flow_rel_std32"].iloc[-1] < 1e-12 < features(frame)["flow_rel_std32"].iloc[-1]


def test_present_sample_features_see_a_stuck_reading_and_a_burst_end_at_once():
    """Closed form: a reading that repeats is ``unchanged`` from its first repeat (while
    ``frozen`` waits for four), a missing one is not; ``d_s_abs`` is the size of this
    sample's change alone, so a burst of noise that ends leaves it at the very next sample."""
    n = 20
    frame = pd.DataFrame({c: np.zeros(n) for c in RAW_COLUMNS})
    frame["t_out_c"] = 200.0 + 0.1 * np.arange(n)
    frame.loc[10:, "t_out_c"] = frame.loc[10, "t_out_c"]  # stuck from sample 10: repeats from 11
    frame["t_in_c"] = 180.0 + 0.01 * np.arange(n)
    frame.loc[4, "t_in_c"] = np.nan
    frame["irradiance_w_m2"] = 800.0 + np.where(np.arange(n) % 2, 30.0, -30.0) * (np.arange(n) < 8)  # burst until 7
    got = features(frame)
    assert got["t_out_c_unchanged"].tolist() == [0.0] * 11 + [1.0] * 9
    assert got["t_out_c_frozen"].tolist() == [0.0] * 14 + [1.0] * 6
    assert got["t_in_c_unchanged"].tolist() == [0.0] * n  # missing (and next to missing) is not unchanged
    assert got["d_irradiance_w_m2_abs"].tolist() == [0.0] + [60.0] * 7 + [30.0] + [0.0] * 11
    assert got["d_irradiance_w_m2_absmax"].iloc[14] == 60.0  # the window (8 samples) still holds the burst
