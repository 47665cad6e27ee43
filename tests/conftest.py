"""Shared fixtures: small hand-checkable models and the preset."""

import numpy as np
import pytest

import jaxclunk
from jaxclunk import presets


@pytest.fixture(scope="session")
def preset():
    return presets.at_second_gear()


@pytest.fixture(scope="session")
def preset_modes(preset):
    return jaxclunk.modal_analysis(preset)


@pytest.fixture(scope="session")
def preset_modes_high_drag(preset):
    return jaxclunk.modal_analysis(preset, turbine_drag=2.0, drag_node="turbine")


def np_(x):
    """A JAX array as a float64 numpy array."""
    return np.asarray(x, dtype=float)

