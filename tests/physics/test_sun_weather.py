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


def test_incidence_matches_the_spa_reference(spa_reference):
    """The solar position of the NREL SPA worked example, through the tracker's incidence
    (cos θ = sqrt(1 − (sin z · sin γ)²) for the horizontal E–W axis)."""
    ref = spa_reference
    site = sun.Site(latitude_deg=ref["latitude_deg"], longitude_deg=ref["longitude_deg"],
                    altitude_m=ref["altitude_m"], timezone=ref["timezone"])
    t = pd.DatetimeIndex([pd.Timestamp(ref["time"]).tz_localize(ref["timezone"])])
    z, g = np.deg2rad(ref["topocentric_zenith_deg"]), np.deg2rad(ref["topocentric_azimuth_deg"])
    expected_deg = np.degrees(np.arccos(np.sqrt(1 - (np.sin(z) * np.sin(g)) ** 2)))
    # the reference's pressure (820 mbar) and temperature differ slightly from the site's
    # defaults, which moves the refraction by about 1e-4°
    assert np.degrees(sun.incidence_rad(t, site))[0] == pytest.approx(expected_deg, abs=2e-3)


def test_clear_sky_dni_equals_the_ineichen_perez_formula(ineichen_perez):
    ref = ineichen_perez
    t = sun.local_times("2002-07-17", np.array([14 * 3600.0, 23 * 3600.0]))
    dni = sun.clear_sky_dni_w_m2(t, linke_turbidity=3.0)
    zenith_deg = float(sun.PSA.location().get_solarposition(t[:1])["apparent_zenith"].iloc[0])
    a, z0, k = ref["kasten_young"]
    air_mass = 1.0 / (np.cos(np.deg2rad(zenith_deg)) + a * (z0 - zenith_deg) ** -k)
    air_mass *= (1 - 2.25577e-5 * sun.PSA.altitude_m) ** 5.25588  # absolute: the site's pressure ratio
    day = 2 * np.pi * (t[0].day_of_year - 1) / 365
    c0, c1, s1, c2, s2 = ref["spencer"]
    i0 = ref["solar_constant_w_m2"] * (c0 + c1 * np.cos(day) + s1 * np.sin(day) + c2 * np.cos(2 * day)
                                       + s2 * np.sin(2 * day))
    b = ref["b0"] + ref["b1"] / np.exp(-sun.PSA.altitude_m / ref["scale_height_m"])
    assert dni[0] == pytest.approx(b * i0 * np.exp(-0.09 * air_mass * (3.0 - 1.0)), rel=1e-5)
    assert dni[1] == 0.0  # 23:00, the sun is down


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


@pytest.mark.parametrize("linke_turbidity", [None, 3.0])
def test_a_given_solar_position_gives_what_each_function_computes_alone(linke_turbidity):
    """make_profile computes the solar position once for the incidence and the clear sky:
    both equal, bit for bit, what they compute from the times alone."""
    t = sun.local_times("2002-07-23", np.arange(11 * 3600, 17 * 3600, 15.0))
    position = sun.solar_position(t)
    assert np.array_equal(sun.incidence_rad(t, position=position), sun.incidence_rad(t))
    assert np.array_equal(sun.clear_sky_dni_w_m2(t, linke_turbidity=linke_turbidity, position=position),
                          sun.clear_sky_dni_w_m2(t, linke_turbidity=linke_turbidity))
