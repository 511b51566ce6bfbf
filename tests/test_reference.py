"""The values of an independent implementation of the model (issue #2)."""

import math

import pytest

from cpod import simulate_stride

# height, speed, angle, toe_to_rolling, status, phases, PE, next apex height, speed
REFERENCE = [
    (0.363048, -0.073886, 37.7438, False, "ok", "rolling", 0.880396, 0.325705, -0.821806),
    (0.346101, 1.437387, 43.8381, False, "ok", "rolling>toe", 2.78791, 0.388983, 1.213115),
    (0.354643, -1.058344, -22.6648, False, "ok", "toe", 1e-11, 0.293104, -1.525609),
    (0.354643, -1.058344, -22.6648, True, "ok", "toe>rolling", 2.05093, 0.402536, -0.121488),
    (0.299879, -1.375502, -38.5322, True, "ok", "toe>rolling>toe", 1.08023, 0.381355, 0.457658),
    (0.357784, 0.863759, 29.4233, False, "no_apex", "rolling>toe", None, None, None),
    (0.353819, -1.803467, 36.9872, False, "scuff", "", None, None, None),
    (0.344723, 1.819577, -34.3438, False, "scuff", "", None, None, None),
    (0.353866, -0.320364, -42.4394, False, "fall", "toe", None, None, None),
    (0.30, 1.0, 10.0, False, "infeasible", "", None, None, None),
]


@pytest.mark.parametrize("integrator", ["fast", "scipy"])
@pytest.mark.parametrize("row", REFERENCE, ids=lambda r: f"{r[0]}-{r[2]}-{r[3]}")
def test_reference_values(row, integrator):
    height, speed, angle, ttr, status, phases, pe, apex_h, apex_v = row
    res = simulate_stride(height, speed, angle, toe_to_rolling=ttr, integrator=integrator)
    assert res.status == status
    assert res.phases == phases
    if status != "ok":
        assert math.isnan(res.PE) and res.stride_class is None
        return
    # The reference prints PE to 6 significant digits (toe-only: ~1e-11); our own
    # agreement with it is to the printed digits, and 1e-6 percentage points.
    assert abs(res.PE - pe) <= max(1e-6, 5e-6 * pe)
    assert res.apex_height_next == pytest.approx(apex_h, abs=5e-7)
    assert res.apex_speed_next == pytest.approx(apex_v, abs=5e-7)
