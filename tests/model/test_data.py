import numpy as np
import pandas as pd
import pytest

from workbench.model.data import load_segments, parse_column_spec, windows


def write(tmp_path, frame, name="log.csv"):
    path = tmp_path / name
    if name.endswith(".parquet"):
        frame.to_parquet(path, index=False)
    else:
        frame.to_csv(path, index=False)
    return path


def ramp(n=300, dt=5.0):
    t = np.arange(n) * dt
    return pd.DataFrame({"time_s": t, "q": 1.0 + 0.001 * t, "y": 100 + 0.1 * t, "on": 1.0})


def test_resample_is_bin_mean_and_expressions_work(tmp_path):
    path = write(tmp_path, ramp())
    segs, summary = load_segments([path], ["q", "q2=q*2"], ["y"], ts_s=15.0, min_samples=10)
    assert len(segs) == 1 and summary.samples_kept == 100
    s = segs[0]
    # 5 s samples at 0, 5, 10 → bin mean at t = 5 for the first 15 s bin (closed form of a ramp)
    assert s.time_s[0] == 0.0 and s.outputs[0, 0] == pytest.approx(100.5)
    assert np.allclose(s.inputs[:, 1], 2 * s.inputs[:, 0])


def test_where_and_gaps_split_segments(tmp_path):
    f = ramp()
    f.loc[100:119, "on"] = 0.0  # an off period
    f = f.drop(index=range(200, 230))  # a 150 s gap
    segs, summary = load_segments([write(tmp_path, f, "log.parquet")], ["q"], ["y"], ts_s=15.0, where="on > 0.5",
                                  min_samples=10)
    assert len(segs) == 3 and summary.rows_selected == len(f) - 20
    segs, summary = load_segments([write(tmp_path, f, "log.parquet")], ["q"], ["y"], ts_s=15.0, where="on > 0.5",
                                  min_samples=30)
    assert summary.segments_dropped_short == 2 and len(segs) == 1  # 34, 27 and 24 bins long


def test_windows_shapes():
    from workbench.model.data import Segment

    seg = Segment("x", np.arange(50.0), np.zeros((50, 2)), np.zeros((50, 1)))
    u, y = windows([seg], 20, 10)
    assert u.shape == (4, 20, 2) and y.shape == (4, 20, 1)
    with pytest.raises(ValueError, match="too little data"):
        windows([seg], 60, 10)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda f: f.drop(columns=["y"]), "missing column 'y'"),
        (lambda f: f.assign(q=f["q"].astype(object).where(f.index != 7, "oops")), "non-numeric data at row 7"),
        (lambda f: f.assign(time_s=f["time_s"][::-1].to_numpy()), "must increase"),
        (lambda f: f.iloc[:20], "too little data"),
    ],
)
def test_bad_data_errors(tmp_path, mutate, message):
    path = write(tmp_path, mutate(ramp()))
    with pytest.raises(ValueError, match=message):
        load_segments([path], ["q"], ["y"], ts_s=15.0)


def test_bad_specs_and_files(tmp_path):
    with pytest.raises(ValueError, match="NAME=EXPRESSION"):
        parse_column_spec("2x=q")
    path = write(tmp_path, ramp())
    with pytest.raises(ValueError, match=r"column z: 'nosuch\*2' needs column\(s\) \['nosuch'\]"):
        load_segments([path], ["z=nosuch*2"], ["y"])
    with pytest.raises(ValueError, match="--where"):
        load_segments([path], ["q"], ["y"], where="nosuch > 1")
    with pytest.raises(ValueError, match="unknown data format"):
        load_segments([tmp_path / "x.xlsx"] if (tmp_path / "x.xlsx").write_text("") is not None else [], ["q"], ["y"])
    with pytest.raises(FileNotFoundError):
        load_segments([tmp_path / "none.csv"], ["q"], ["y"])


def test_real_psa_days_load(shared_data):
    path = shared_data / "psa_trough_loop_2016" / "2016_07_01.csv"
    segs, summary = load_segments([path], ["mass_flow_kg_s", "irr=dni_w_m2*cos(incidence_rad)*focus", "t_in_c"],
                                  ["t_out_c"], where="focus > 0.5 and mass_flow_kg_s > 0.5")
    assert summary.segments_kept >= 1 and all(np.isfinite(s.inputs).all() for s in segs)
