"""The searches' samplers start quietly on every optuna the project admits (issue 23's floors
check, `make test-floors`, runs this on optuna's lowest admitted version)."""

from __future__ import annotations

import warnings

import pytest

optuna = pytest.importorskip("optuna", reason="the searches are optuna's: the tune extra")

from ubot_env.tuning.search import SAMPLERS, make_sampler, tpe_sampler  # noqa: E402


def test_the_tpe_sampler_warns_of_nothing_and_keeps_its_options() -> None:
    # optuna before 5.0 calls multivariate and constant_liar experimental and warns at each
    # start; this project picks them on purpose, so a tool starts without that noise
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sampler = make_sampler("tpe", 3)
        plain = tpe_sampler(multivariate=True)
    assert isinstance(sampler, optuna.samplers.TPESampler)
    assert sampler._multivariate and sampler._constant_liar
    assert plain._multivariate


def test_the_silence_ends_with_the_sampler() -> None:
    # the filter is the sampler's own: an ExperimentalWarning of anything else still shows
    tpe_sampler(seed=0, multivariate=True)
    with pytest.warns(optuna.exceptions.ExperimentalWarning, match="elsewhere"):
        warnings.warn("elsewhere", optuna.exceptions.ExperimentalWarning, stacklevel=1)


def test_an_unknown_sampler_is_named() -> None:
    with pytest.raises(ValueError, match="sampler must be one of"):
        make_sampler("grid", 0)
    assert "tpe" in SAMPLERS
