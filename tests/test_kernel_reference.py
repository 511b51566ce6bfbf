"""The kernel against its stored outputs: every model variant, bit for bit.

tests/data/kernel_reference.npz holds 1,000 strides of each case of
tests/data/make_kernel_reference.py, written by the kernel as it was before models
became modules; a restructuring must not change one bit of them.
"""

import numpy as np
import pytest

from .data.make_kernel_reference import CASES, REFERENCE, case_outputs


@pytest.fixture(scope="module")
def stored():
    return np.load(REFERENCE)


@pytest.mark.parametrize("case", sorted(CASES))
def test_strides_are_bit_identical_to_the_stored_kernel(case, stored):
    for key, value in case_outputs(case).items():
        want = stored[f"{case}/{key}"]
        assert value.dtype == want.dtype, key
        same = value.tobytes() == want.tobytes()
        assert same, f"{case}: {key} differs in {np.sum(value != want)} strides"
