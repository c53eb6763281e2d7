"""One sampler registry: every name a config accepts builds a sampler, and a new one is
registered once."""

from __future__ import annotations

import dataclasses

import numpy as np
import optuna
import pytest

from tuning import config as config_module
from tuning.config import SearchConfig, get_sampler_config
from tuning.samplers import build_sampler, get_sampler, register_sampler


@pytest.mark.parametrize("name", config_module._SAMPLERS.names())
def test_every_registered_name_builds_its_sampler(name: str) -> None:
    settings = get_sampler_config(name)()
    objectives = ("cost", "collision") if name == "nsga2" else ("cost",)
    search = SearchConfig(sampler=settings, objectives=objectives, population=4)
    sampler = build_sampler(name, search, ["a", "b"], np.array([0.5, 0.5]), 0)
    assert isinstance(sampler, optuna.samplers.BaseSampler)


def test_a_new_sampler_is_registered_once_for_both_the_config_and_the_factory() -> None:
    @dataclasses.dataclass(frozen=True)
    class RandomSettings:
        pass

    def factory(settings, search, names, x0, seed):
        return optuna.samplers.RandomSampler(seed=seed)

    register_sampler("random-test", RandomSettings, factory)
    try:
        assert get_sampler_config("random-test") is RandomSettings
        assert get_sampler("random-test") is factory
    finally:
        config_module._SAMPLERS._classes.pop("random-test")
    with pytest.raises(KeyError, match="unknown sampler"):
        get_sampler("random-test")
