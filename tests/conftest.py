import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")


@pytest.fixture
def rng():
    return np.random.default_rng(20080224)


@pytest.fixture(scope="session")
def nominal():
    from scara_drake import ScaraParameters

    return ScaraParameters.nominal()
