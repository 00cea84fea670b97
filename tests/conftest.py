import os

import matplotlib
import numpy as np
import pytest
from hypothesis import settings

# One BLAS thread per test process. The suite's matrices are small (6 x 6 to a few
# hundred), where OpenBLAS's threads cost more than they give; with `-n auto` on two
# cores they also spin against the other worker: one flexible-fit test file took 54 s
# as two threaded copies side by side and 24 s single-threaded. Set before the xdist
# workers start, so they inherit it (the controller imported numpy already, through
# the plugin); a user's own setting wins.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

matplotlib.use("Agg")

# reproducible property tests: the same examples on every run and machine (brief: every
# random source takes a seed); the failing examples Hypothesis finds stay in its database
settings.register_profile("scara", derandomize=True, print_blob=True)
settings.load_profile("scara")


@pytest.fixture
def rng():
    return np.random.default_rng(20080224)


@pytest.fixture(scope="session")
def nominal():
    from scara_drake import ScaraParameters

    return ScaraParameters.nominal()
