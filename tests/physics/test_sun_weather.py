import numpy as np
import pandas as pd
import pytest

from workbench.physics import sun
from workbench.sim.weather import (
    DisturbanceProfile,
    WeatherSpec,
    clear_sky_index,
    load_logged_profile,
    make_profile,
)


def test_incidence_matches_closed_form_for_horizontal_east_west_axis():
    # For a horizontal E–W axis with ideal tracking, cos θ = sqrt(1 − (sin z · sin γ)²), with
    # z the zenith and γ the azimuth from north (Duffie & Beckman, Solar Engineering of Thermal
    # Processes, eq. 1.7.4 for the E–W axis).
    t = sun.local_times("2002-07-17", np.arange(9 * 3600, 19 * 3600, 900.0))
    sp = sun.PSA.location().get_solarposition(t)
    z = np.deg2rad(sp["apparent_zenith"].to_numpy())
    az = np.deg2rad(sp["azimuth"].to_numpy())
    closed = np.sqrt(1 - (np.sin(z) * np.sin(az)) ** 2)
    assert np.allclose(np.cos(sun.incidence_rad(t)), closed, atol=1e-6)


def test_clear_sky_dni_is_plausible_in_july_at_psa():
    t = sun.local_times("2002-07-17", np.array([14 * 3600.0, 23 * 3600.0]))
    dni = sun.clear_sky_dni_w_m2(t)
    assert 750 < dni[0] < 1050  # solar noon ≈ 14:15 CEST
    assert dni[1] == 0.0


def test_clouds_are_seeded_and_bounded():
    t = np.arange(12 * 3600, 16 * 3600, 15.0)
    a = clear_sky_index(t, "cloudy", np.random.default_rng(7))
    b = clear_sky_index(t, "cloudy", np.random.default_rng(7))
    assert np.array_equal(a, b)
    assert np.all((a >= 0) & (a <= 1)) and a.min() < 0.5
    assert np.all(clear_sky_index(t, "clear", np.random.default_rng(7)) == 1.0)
    # fast transients: some 15 s steps change the beam by more than 20 %
    assert np.abs(np.diff(a)).max() > 0.2


def test_profile_validation_names_field_and_value():
    t = np.array([0.0, 15.0, 30.0])
    ok = np.ones(3)
    with pytest.raises(ValueError, match="irradiance_w_m2.*sample 1"):
        DisturbanceProfile(t, np.array([1.0, np.nan, 1.0]), ok, ok)
    with pytest.raises(ValueError, match="time_s must increase"):
        DisturbanceProfile(t[::-1], ok, ok, ok)


def test_logged_profile_drives_and_overrides(tmp_path):
    path = tmp_path / "p.csv"
    pd.DataFrame({"time_s": [43200, 43260, 43320], "irradiance_w_m2": [800, 900, 700], "t_in_c": [150, 151, 152]}).to_csv(path, index=False)
    spec = WeatherSpec(logged_profile=str(path))
    prof = make_profile(spec, "2002-07-17", np.array([43200.0, 43230.0, 43320.0]), np.random.default_rng(0))
    assert np.allclose(prof.irradiance_w_m2, [800, 850, 700])
    assert np.allclose(prof.t_in_c, [150, 150.5, 152])
    with pytest.raises(ValueError, match="spans"):
        make_profile(spec, "2002-07-17", np.array([40000.0, 43300.0]), np.random.default_rng(0))


@pytest.mark.parametrize(
    "content, message",
    [
        ("t,irradiance\n1,2\n", "missing column 'time_s'"),
        ("time_s,foo\n1,2\n", "none of the disturbance columns"),
        ("time_s,t_in_c\n1,abc\n2,3\n", "column 't_in_c'.*row 0"),
        ("time_s,t_in_c\n2,1\n1,3\n", "must increase"),
        ("time_s,t_in_c\n1,inf\n2,3\n", "non-finite"),
    ],
)
def test_bad_logged_profiles(tmp_path, content, message):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(ValueError, match=message):
        load_logged_profile(path)


def test_real_acurex_profile_loads(shared_data):
    prof = load_logged_profile(shared_data / "acurex_disturbances" / "day1.csv")
    assert {"irradiance_w_m2", "t_in_c", "t_amb_c"} <= set(prof.columns)
    # day 2 has a 1159 s gap in the log: bridged only when allowed
    spec = WeatherSpec(logged_profile=str(shared_data / "acurex_disturbances" / "day2.csv"), max_gap_s=600.0)
    with pytest.raises(ValueError, match="gap"):
        make_profile(spec, "2002-07-17", np.arange(41000.0, 56000.0, 15.0), np.random.default_rng(0))
