import numpy as np
import pytest

from cpod import Params

R0 = 0.19
L0 = np.pi * R0


@pytest.fixture(scope="session")
def params() -> Params:
    return Params()


def table2_domain_sample(n: int, seed: int = 0) -> np.ndarray:
    """(height, speed, angle) uniformly from the paper's Table 2 domain."""
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [rng.uniform(R0, 2 * R0, n), rng.uniform(-10 * R0, 10 * R0, n), rng.uniform(-45, 45, n)]
    )
