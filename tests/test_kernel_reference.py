"""The kernel against its stored outputs: every model variant, bit for bit.

tests/data/kernel_reference.npz holds 1,000 strides of each case of
tests/data/make_kernel_reference.py.  Its lossless cases (the paper's model, the
lossless SLIP) were written by the kernel as it was before models became modules, and
the only change since is min_normal_force's: the rounding-sized pulls at liftoff
(-1e-14 N, where delta reaches 0) are 0 now that the ground only pushes.  The damped
and torqued cases were written when the contact became one-sided (issue 20).
"""

import numpy as np
import pytest

from .data.make_kernel_reference import CASES, LOSSLESS, REFERENCE, case_outputs


@pytest.fixture(scope="module")
def stored():
    return np.load(REFERENCE)


@pytest.mark.parametrize("case", sorted(CASES))
def test_strides_are_bit_identical_to_the_stored_kernel(case, stored):
    outputs = case_outputs(case)
    keys = [k.split("/", 1)[1] for k in stored.files if k.split("/")[0] == case]
    assert keys, case
    for key in keys:
        value, want = outputs[key], stored[f"{case}/{key}"]
        if case in LOSSLESS and key == "min_normal_force":
            assert np.all(want[~np.isnan(want)] > -1e-12)  # rounding, as the docstring says
            want = np.where(want < 0.0, 0.0, want)
        assert value.dtype == want.dtype, key
        same = value.tobytes() == want.tobytes()
        assert same, f"{case}: {key} differs in {np.sum(value != want)} strides"
