"""benchmarks/ablation.py: how a variant's settings are split."""

from __future__ import annotations

import pytest
from script_modules import load_script


@pytest.fixture(scope="module")
def ablation():
    return load_script("benchmarks/ablation.py")


def test_settings_split_at_each_key(ablation):
    assert ablation.settings_of("hac.top.algo=td3,hac.bottom.algo=td3") == ["hac.top.algo=td3", "hac.bottom.algo=td3"]


def test_a_list_value_keeps_its_commas(ablation):
    spec = "env.goal_low=[-1.0,-0.2,0.0],env.reward_low=-200.0,hac.state_half_width=[1.0,0.5]"
    assert ablation.settings_of(spec) == ["env.goal_low=[-1.0,-0.2,0.0]", "env.reward_low=-200.0",
                                          "hac.state_half_width=[1.0,0.5]"]


def test_an_empty_variant_has_no_settings(ablation):
    assert ablation.settings_of("") == []
