"""Tests of the crystallisation study's steps: the one-call learned recipe, typed results."""

import doctest

import pytest

import crystallization
from casadi_oed.errors import InputTypeError
from crystallization.study import learn_recipe, run_steps


def test_learn_recipe_example_runs():
    runner = doctest.DocTestRunner()
    for test in doctest.DocTestFinder().find(learn_recipe, "learn_recipe"):
        runner.run(test)
    assert runner.summarize(verbose=False).attempted >= 4
    assert runner.summarize(verbose=False).failed == 0


def test_learn_recipe_is_exported_and_checks_its_arguments():
    assert crystallization.learn_recipe is learn_recipe
    with pytest.raises(InputTypeError, match="rng"):
        learn_recipe(1, rng=0)
    with pytest.raises(InputTypeError, match="rng"):
        run_steps(0)
