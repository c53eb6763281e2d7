"""Optuna samplers built from ``search.sampler``: a factory for each registered settings class.

The sampler names live in one registry, ``tuning.config``'s (the YAML ``type:`` -> the settings
dataclass, loadable without Optuna); this module attaches a factory to each settings class, so
a name is never registered twice. A factory receives the validated settings, the search
section, the coordinate names, the warm-start vector and the worker's seed, and returns an
``optuna.samplers.BaseSampler``. The study asks a whole population of trials before telling
any; every sampler here keeps its state in the trials' system attributes, so any process that
loads the study continues it.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

import numpy as np
import optuna

from tuning.config import (
    CmaesSampler,
    Nsga2Sampler,
    SearchConfig,
    SepCmaesSampler,
    TpeSampler,
    get_sampler_config,
    register_sampler_config,
)

__all__ = ["SamplerFactory", "build_sampler", "get_sampler", "register_sampler"]

SamplerFactory = Callable[
    [object, SearchConfig, Sequence[str], np.ndarray, int], optuna.samplers.BaseSampler
]

_FACTORIES: dict[type, SamplerFactory] = {}  # settings class -> factory


def register_sampler(name: str, settings: type, factory: SamplerFactory) -> None:
    """Make ``search.sampler.type: name`` load ``settings`` and build its sampler with
    ``factory`` (the name goes into ``tuning.config``'s registry)."""
    register_sampler_config(name, settings)
    _FACTORIES[settings] = factory


def get_sampler(name: str) -> SamplerFactory:
    """The factory of the sampler registered as ``name``."""
    settings = get_sampler_config(name)  # KeyError naming the known samplers
    try:
        return _FACTORIES[settings]
    except KeyError:
        raise KeyError(f"sampler {name!r} has settings but no factory") from None


def build_sampler(
    name: str, search: SearchConfig, names: Sequence[str], x0: np.ndarray, seed: int
) -> optuna.samplers.BaseSampler:
    """The sampler ``name`` configured by ``search.sampler`` for a D = len(names) problem."""
    return get_sampler(name)(search.sampler, search, names, np.asarray(x0, float), seed)


def _cmaes(settings: object, search: SearchConfig, names: Sequence[str], x0: np.ndarray,
           seed: int) -> optuna.samplers.BaseSampler:
    assert isinstance(settings, CmaesSampler)
    separable = settings.separable
    if separable is None:
        separable = len(names) > settings.separable_above_dim
    # x0 and sigma0 are deprecated since Optuna 4.9 (removal planned for 6.0) without a
    # replacement; they are still the only way to centre the first population on the warm start.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.samplers.CmaEsSampler(
            x0={name: float(v) for name, v in zip(names, x0, strict=True)},
            sigma0=settings.sigma0,
            popsize=search.population,
            n_startup_trials=1,  # the warm-start trial; CMA-ES proper from the next batch
            use_separable_cma=bool(separable) and len(names) > 1,
            seed=seed,
            warn_independent_sampling=False,
        )


def _tpe(settings: object, search: SearchConfig, names: Sequence[str], x0: np.ndarray,
         seed: int) -> optuna.samplers.BaseSampler:
    assert isinstance(settings, TpeSampler)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.samplers.TPESampler(
            n_startup_trials=settings.n_startup_trials,
            multivariate=settings.multivariate,
            seed=seed,
        )


def _nsga2(settings: object, search: SearchConfig, names: Sequence[str], x0: np.ndarray,
           seed: int) -> optuna.samplers.BaseSampler:
    assert isinstance(settings, Nsga2Sampler)
    return optuna.samplers.NSGAIISampler(
        population_size=search.population,
        crossover_prob=settings.crossover_prob,
        mutation_prob=settings.mutation_prob,
        seed=seed,
    )


_FACTORIES.update({CmaesSampler: _cmaes, SepCmaesSampler: _cmaes, TpeSampler: _tpe,
                   Nsga2Sampler: _nsga2})  # their names: tuning.config
