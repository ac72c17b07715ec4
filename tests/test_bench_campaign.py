"""The campaign benchmark times the campaigns a user's spec makes: its specs parse as the
command parses them, with the spec's own default batch size unless it names one."""

from __future__ import annotations

import tomllib

from workbench.experiments.campaign_spec import CampaignSpec, expand, spec_from_dict


def test_a_days_spec_names_no_batch_size_so_the_specs_default_applies(bench_script):
    bench = bench_script("campaign")
    made = bench.days_spec(64, "nmpc-oc")
    spec = spec_from_dict(tomllib.loads(made["toml"]))
    assert "batch_size" not in made["toml"]
    assert spec.batch_size == CampaignSpec.__dataclass_fields__["batch_size"].default == made["batch_size"]
    jobs = expand(spec)
    assert len(jobs) == 64
    assert {j["controller"]["name"] for j in jobs} == {"nmpc-oc"}


def test_a_days_spec_keeps_a_batch_size_it_is_given_and_the_diagnosis_switch(bench_script):
    bench = bench_script("campaign")
    made = bench.days_spec(16, "pi-ff", batch_size=1, diagnosis=True)
    spec = spec_from_dict(tomllib.loads(made["toml"]))
    assert spec.batch_size == made["batch_size"] == 1
    assert all(j["controller"]["diagnosis"] for j in expand(spec))
