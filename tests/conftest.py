import numpy as np
import pytest

import shoal


@pytest.fixture(scope="session")
def sim1():
    return shoal.load_scenario("paper-sim1")


@pytest.fixture
def rng():
    return np.random.default_rng(20241213)
