"""Plant descriptions: parsing, bad input, draws, and that each parameter changes what it should."""

import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from workbench.errors import ConfigError, DataError
from workbench.experiments.closed_loop import run_experiment
from workbench.loop import ControlAction
from workbench.physics.field import NOMINAL_FIELD
from workbench.sim.inlet import real_inlet_c
from workbench.sim.plant_spec import PLANT_PARAMETERS, PLANT_PRESETS, PlantSpec, load_plant
from workbench.sim.run_world import draw_for_run
from workbench.sim.runner import run_scenario
from workbench.sim.scenarios import get_scenario

SHORT = replace(get_scenario("paper-5.1"), start="12:00", end="12:30")


class _Fixed:
    """A constant flow per loop: the plant's answer is not fed back."""

    name = "fixed"

    def __init__(self, flow_per_loop_l_s: float = 0.6) -> None:
        self.q = flow_per_loop_l_s

    def step(self, observation, reference_c):
        return ControlAction(self.q)


def _run(parameters: dict, seed: int = 0, inlet: str = "smooth", scenario=SHORT) -> pd.DataFrame:
    plant = PlantSpec.from_dict({"name": "test", "parameters": parameters, "inlet": inlet})
    return run_scenario(scenario, _Fixed(), seed=seed, plant=plant).signals


@pytest.fixture(scope="module")
def nominal() -> pd.DataFrame:
    return _run({})


# parsing and bad input -------------------------------------------------------------------------
def test_a_file_round_trips_and_presets_load(tmp_path):
    spec = PLANT_PRESETS["realistic"]
    path = tmp_path / "p.json"
    path.write_text(json.dumps(spec.to_dict()))
    assert load_plant(path) == spec
    assert load_plant("nominal").is_nominal and not load_plant("realistic").is_nominal


def test_the_drifted_preset_is_one_fixed_aged_field():
    draw = PLANT_PRESETS["drifted"].draw(np.random.default_rng(5), 10)
    assert draw.optical_efficiency_factor.tolist() == [0.87] * 10
    assert draw.heat_loss_factor.tolist() == [1.35] * 10 and draw.flow_meter_gain == 1.03
    assert draw.to_dict() == PLANT_PRESETS["drifted"].draw(np.random.default_rng(6), 10).to_dict()  # nothing drawn


def test_the_soiling_event_equals_a_plant_with_that_optics_after_it():
    """The scenario's optical loss is the plant's optics: after 12:00 the loss of factor 0.9 on
    a fixed flow heats the oil as a plant of optics 0.9 does (the state at 12:00 aside, the
    outlets meet once the loop's oil has been replaced)."""
    from workbench.sim.scenarios import SCENARIOS

    event = replace(SCENARIOS["soiling-event"], start="11:50", end="12:40", reference=(("11:50", 250.0),))
    lost = run_scenario(event, _Fixed(), seed=0).signals
    plant = PlantSpec.from_dict({"name": "dim", "parameters": {"optical_efficiency_factor": 0.9}})
    dim = run_scenario(replace(event, faults=()), _Fixed(), seed=0, plant=plant).signals
    t = lost["time_s"].to_numpy()
    assert (lost["faults"].astype(str).str.len()[t >= 43200.0] > 0).all()
    np.testing.assert_allclose(lost["t_out_true_c"][t > 43200.0 + 1800.0], dim["t_out_true_c"][t > 43200.0 + 1800.0],
                               atol=0.05)


@pytest.mark.parametrize("parameters, message", [
    ({"optics_factor": 1.0}, "unknown plant parameter 'optics_factor'"),
    ({"heat_loss_factor": {"normal": [1.0, -0.1]}}, "standard deviation must be >= 0"),
    ({"heat_loss_factor": {"normal": [1.0, float("nan")]}}, "must be finite"),
    ({"optical_efficiency_factor": 0.0}, "outside its physical range"),
    ({"optical_efficiency_factor": 1.6}, "outside its physical range"),
    ({"flow_meter_gain": {"uniform": [1.1, 1.0]}}, "low <= high"),
    ({"flow_meter_gain": {"gauss": [1.0, 0.1]}}, "must be a number"),
    ({"flow_meter_gain": {"normal": [1.0]}}, "needs two numbers"),
    ({"flow_meter_gain": "1.03"}, "must be a number"),
    ({"flow_meter_gain": True}, "must be a number"),
])
def test_bad_descriptions_name_the_key_and_the_value(parameters, message):
    with pytest.raises(ConfigError, match=message) as info:
        PlantSpec.from_dict({"name": "bad", "parameters": parameters})
    assert next(iter(parameters)) in str(info.value) or "optics_factor" in str(info.value)


def test_bad_files_and_names(tmp_path):
    with pytest.raises(ConfigError, match="unknown plant 'dusty'"):
        load_plant("dusty")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(DataError, match="not valid JSON"):
        load_plant(bad)
    bad.write_text(json.dumps({"name": "x", "parameters": {}, "colour": "red"}))
    with pytest.raises(ConfigError, match="unknown key 'colour'"):
        load_plant(bad)
    bad.write_text(json.dumps({"name": "x", "inlet": "wavy"}))
    with pytest.raises(ConfigError, match="inlet must be one of"):
        load_plant(bad)


# draws ----------------------------------------------------------------------------------------
def test_draws_are_per_loop_where_per_loop_clipped_and_reproducible():
    spec = PlantSpec("s", {"heat_loss_factor": PlantSpec.from_dict(
        {"name": "t", "parameters": {"heat_loss_factor": {"normal": [1.0, 3.0]}}}).parameters["heat_loss_factor"]})
    a = spec.draw(np.random.default_rng(4), 10)
    b = spec.draw(np.random.default_rng(4), 10)
    assert a.heat_loss_factor.shape == (10,) and np.array_equal(a.heat_loss_factor, b.heat_loss_factor)
    info = PLANT_PARAMETERS["heat_loss_factor"]
    assert a.heat_loss_factor.min() >= info.low and a.heat_loss_factor.max() <= info.high
    assert len(set(a.heat_loss_factor.tolist())) > 1  # drawn per loop
    assert isinstance(a.flow_meter_gain, float) and a.flow_meter_gain == 1.0


def test_realistic_draws_have_the_stated_spreads():
    """Over many draws the sample standard deviations are those of the preset (5 % optics,
    20 % heat loss, 2 % loop shares and flow-meter gain, 0.5 °C biases)."""
    draws = [PLANT_PRESETS["realistic"].draw(np.random.default_rng(i), 10) for i in range(400)]
    for name, sd in (("optical_efficiency_factor", 0.05), ("heat_loss_factor", 0.2), ("loop_flow_share_factor", 0.02)):
        values = np.concatenate([d.values[name] for d in draws])
        assert np.std(values) == pytest.approx(sd, rel=0.08)
    for name, sd in (("flow_meter_gain", 0.02), ("outlet_sensor_bias_c", 0.5), ("flow_meter_offset_l_s", 0.05)):
        assert np.std([d.values[name] for d in draws]) == pytest.approx(sd, rel=0.15)


def test_the_run_records_its_draw(nominal):
    plant = PLANT_PRESETS["realistic"]
    result = run_scenario(SHORT, _Fixed(), seed=7, plant=plant)
    assert result.config["plant"] == draw_for_run(plant, 7, NOMINAL_FIELD.n_loops).to_dict()
    json.dumps(result.config)  # plain data


# each parameter changes what it should ---------------------------------------------------------
def test_flow_meter_gain_reads_the_flow_high_and_leaves_the_true_flow(nominal):
    s = _run({"flow_meter_gain": 1.03})
    assert np.array_equal(s["flow_true_l_s"], nominal["flow_true_l_s"])
    assert np.array_equal(s["t_out_true_c"], nominal["t_out_true_c"])
    ratio = s["flow_l_s"].mean() / nominal["flow_l_s"].mean()
    assert ratio == pytest.approx(1.03, abs=1e-3)


def test_flow_meter_offset_shifts_the_reading(nominal):
    s = _run({"flow_meter_offset_l_s": 0.1})
    np.testing.assert_allclose(s["flow_l_s"] - nominal["flow_l_s"], 0.1, atol=1e-12)
    assert np.array_equal(s["flow_true_l_s"], nominal["flow_true_l_s"])


@pytest.mark.parametrize("name, column", [("outlet_sensor_bias_c", "t_out_c"), ("inlet_sensor_bias_c", "t_in_c")])
def test_temperature_biases_shift_their_reading_only(nominal, name, column):
    s = _run({name: 0.8})
    np.testing.assert_allclose(s[column] - nominal[column], 0.8, atol=1e-9)
    other = "t_in_c" if column == "t_out_c" else "t_out_c"
    assert np.array_equal(s[other], nominal[other])
    assert np.array_equal(s["t_out_true_c"], nominal["t_out_true_c"])


def test_irradiance_sensor_gain(nominal):
    s = _run({"irradiance_sensor_gain": 0.98})
    mean_true = nominal["irradiance_true_w_m2"].mean()
    assert (s["irradiance_w_m2"] - nominal["irradiance_w_m2"]).mean() == pytest.approx(-0.02 * mean_true, rel=1e-6)


def test_optics_and_soiling_cool_the_outlet_by_the_same_amount_when_equal(nominal):
    """A 4 % lower optical efficiency and 0.4 %/day for 10 days of soiling take the same
    share of the sun (the run's half hour adds 0.008 % of soiling)."""
    optics = _run({"optical_efficiency_factor": 0.96})
    soiled = _run({"soiling_loss_per_day": 0.004, "days_since_cleaning": 10.0})
    assert optics["t_out_true_c"].iloc[-1] < nominal["t_out_true_c"].iloc[-1] - 2.0
    np.testing.assert_allclose(soiled["t_out_true_c"], optics["t_out_true_c"], atol=0.02)


def test_heat_loss_factor_cools_the_outlet_and_zero_losses_heat_it(nominal):
    lossy = _run({"heat_loss_factor": 2.0})
    lossless = _run({"heat_loss_factor": 0.0})
    end = nominal["t_out_true_c"].iloc[-1]
    assert lossy["t_out_true_c"].iloc[-1] < end - 1.0 < end + 1.0 < lossless["t_out_true_c"].iloc[-1]


def test_unequal_flow_shares_leave_the_total_and_spread_the_loop_outlets(nominal):
    s = _run({"loop_flow_share_factor": {"normal": [1.0, 0.1]}})
    assert np.array_equal(s["flow_true_l_s"], nominal["flow_true_l_s"])
    loops = s[[f"loop{i}_t_out_c" for i in range(1, 11)]].iloc[-1]
    nominal_loops = nominal[[f"loop{i}_t_out_c" for i in range(1, 11)]].iloc[-1]
    assert loops.std() > 2.0 > 100 * nominal_loops.std()


def test_coloured_noise_has_its_correlation_and_quantisation_its_step(nominal):
    tau = 600.0
    s = _run({"temperature_noise_c": 0.5, "temperature_noise_correlation_s": tau}, scenario=replace(SHORT, end="14:00"))
    noise = (s["t_in_c"] - s["t_in_true_c"]).to_numpy()
    lag1 = np.corrcoef(noise[:-1], noise[1:])[0, 1]
    assert lag1 == pytest.approx(np.exp(-15.0 / tau), abs=0.02)
    white = (nominal["t_in_c"] - nominal["t_in_true_c"]).to_numpy()
    assert abs(np.corrcoef(white[:-1], white[1:])[0, 1]) < 0.25
    q = _run({"temperature_quantisation_c": 0.5})
    np.testing.assert_allclose(q["t_out_c"] / 0.5, np.round(q["t_out_c"] / 0.5), atol=1e-9)


def test_real_inlet_wobbles_with_the_stated_statistics():
    t = np.arange(0.0, 200 * 3600.0, 15.0)
    base = np.full(t.size, 170.0)
    t_in = real_inlet_c(base, t, np.random.default_rng(3))
    wobble = t_in - base
    calm = wobble > -5.0  # outside the drops
    assert np.std(wobble[calm]) == pytest.approx(1.3, rel=0.15)
    assert wobble.min() < -30.0  # ~14 drops in 200 h
    s = _run({}, inlet="real")
    assert 0.2 < np.std(s["t_in_true_c"].diff().dropna()) < 2.0


def test_start_flow_factor_starts_away_from_the_steady_state(nominal):
    s = run_scenario(SHORT, _Fixed(0.66), seed=0,
                     plant=PlantSpec.from_dict({"name": "t", "parameters": {"start_flow_factor": 1.3}})).signals
    assert s["flow_true_l_s"].iloc[0] > nominal["flow_true_l_s"].iloc[0]
    assert s["t_out_true_c"].iloc[0] < nominal["t_out_true_c"].iloc[0] - 5.0


def test_the_nominal_description_is_the_default_plant_bit_for_bit(nominal):
    explicit = {name: info.nominal for name, info in PLANT_PARAMETERS.items()}
    s = _run(explicit)
    pd.testing.assert_frame_equal(s.drop(columns=["sample_wall_ms"]), nominal.drop(columns=["sample_wall_ms"]))


def test_the_oracle_refuses_a_plant_it_does_not_model():
    with pytest.raises(ConfigError, match="nominal plant only"):
        run_experiment(SHORT, "oracle", plant=PLANT_PRESETS["realistic"])
