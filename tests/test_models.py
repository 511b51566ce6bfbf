"""The full C-Pod (damping, hip torque), the SLIP baseline and the energy ledger:
physics checked against what each model conserves, dissipates or is known to do."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from cpod import ParameterError, Params, SlipParams, simulate_stride

# Strides of the lossless C-Pod as cpod computed them before damping, torque and the
# ledger existed: (height, speed, angle, toe_to_rolling, phases, E1, next apex height,
# next apex speed), the floats as float.hex.
LOSSLESS_BEFORE = [
    (0.37654983571963363, -0.7660753525358726, -16.74125981690969, False, "toe",
     "0x1.7eca164bd7fe0p+2", "0x1.599b9b0704bd5p-2", "-0x1.29c31aece231dp+0"),
    (0.3368604673344161, 1.4619169334445532, 44.98227254566784, False, "rolling>toe",
     "0x1.ae41ecb54b9ccp+2", "0x1.8919118ddb0aap-2", "0x1.32552c9337beap+0"),
    (0.3199774650458883, -1.865927401648344, -39.21747105167621, True, "toe>rolling>toe",
     "0x1.c4d5d7ce79794p+2", "0x1.e1fe3031b8f89p-2", "0x1.c8cfb5ef7744cp-2"),
    (0.3470766498803117, -1.6563466660441606, -25.8722835995043, True, "toe>rolling",
     "0x1.b940bac3ee85ep+2", "0x1.999266e2ab0c3p-2", "-0x1.28ed778fcd33cp+0"),
    (0.36756345263513723, 0.02349319312976328, 29.437992089877355, True, "rolling",
     "0x1.58865e14ec5d5p+2", "0x1.6ae05c60fe844p-2", "-0x1.e58b9c8973a27p-2"),
    (0.3622395704544912, 1.554737967947097, 36.767270465657504, True, "rolling>toe",
     "0x1.d7654c720be52p+2", "0x1.6018677eadd86p-2", "0x1.c0e1437062eacp+0"),
]  # fmt: skip


@pytest.mark.parametrize("case", LOSSLESS_BEFORE, ids=lambda c: c[4])
def test_without_damping_and_torque_strides_are_bit_for_bit_as_before(case):
    height, speed, angle, ttr, phases, e1, apex_h, apex_v = case
    for params in (None, Params(damping=0.0, hip_torque=0.0)):
        r = simulate_stride(height, speed, angle, params, toe_to_rolling=ttr)
        assert r.phases == phases
        assert (r.E1.hex(), r.apex_height_next.hex(), r.apex_speed_next.hex()) == (
            e1,
            apex_h,
            apex_v,
        )
        assert r.W_damping == 0.0 and r.W_torque == 0.0
        assert r.E_model == r.E1 - r.E0  # the paper's PE is 100 |E_model| / E0
        assert pytest.approx(100 * abs(r.E_model) / r.E0, rel=1e-12) == r.PE


def _sample(n, seed, angles, damping=1.0, torque=0.1):
    rng = np.random.default_rng(seed)
    return zip(
        rng.uniform(0.28, 0.38, n),
        rng.uniform(-1.9, 1.9, n),
        rng.uniform(*angles, n),
        rng.uniform(0.0, damping, n),
        rng.uniform(-torque, torque, n),
        strict=True,
    )


def test_toe_only_ledgers_close():
    """Toe stance is a radial spring and damper about a fixed toe: E1 - E0 is exactly
    the torque's work less the damper's loss and the energy the leg still held at
    liftoff, so E_model vanishes, and so do both its parts."""
    checked = 0
    for h, v, a, c, tau in _sample(600, 1, (-45.0, -1.0)):
        r = simulate_stride(h, v, a, Params(damping=c, hip_torque=tau))
        if r.status != "ok" or r.phases != "toe":
            continue
        checked += 1
        assert r.W_damping >= 0.0
        assert abs(r.E_model) <= 1e-9 * r.E0
        assert abs(r.E_spring) <= 1e-9 * r.E0 and abs(r.E_damper) <= 1e-9 * r.E0
        ledger = r.W_torque - r.W_damping - r.W_release
        assert pytest.approx(ledger, abs=1e-9 * r.E0) == r.E1 - r.E0
    assert checked > 30


def test_a_damped_toe_stance_loses_what_the_damper_dissipates():
    for c in (0.1, 0.3, 1.0):
        r = simulate_stride(0.3326779, -1.7279543, -38.29348, Params(damping=c))
        assert r.status == "ok" and r.phases == "toe"
        assert r.W_torque == 0.0 and r.W_damping > 0.0 and r.W_release > 0.0
        assert pytest.approx(r.W_damping + r.W_release, abs=1e-9 * r.E0) == r.E0 - r.E1


def test_slip_ledgers_close():
    checked = 0
    for h, v, a, c, tau in _sample(400, 2, (-30.0, 30.0), damping=3.0, torque=0.3):
        r = simulate_stride(h + 0.05, v, a, SlipParams(damping=c, hip_torque=tau))
        if r.status != "ok":
            continue
        checked += 1
        assert r.phases == "stance" and r.stride_class == ""
        assert abs(r.E_model) <= 1e-9 * r.E0
        ledger = r.W_torque - r.W_damping - r.W_release
        assert pytest.approx(ledger, abs=1e-9 * r.E0) == r.E1 - r.E0
    assert checked > 40


def test_a_lossless_slip_conserves_energy():
    r = simulate_stride(0.42, 1.2, 15.0, SlipParams())
    assert r.status == "ok"
    assert abs(r.E1 - r.E0) <= 1e-10 * r.E0


def vertical_hop_stance_time(m, k, g, v):
    """Stance time of a vertical linear spring-mass hop landing at speed v: the
    compression d = (g/w^2)(1 - cos wt) + (v/w) sin wt returns to 0 at
    t = (2/w)(pi - atan(v w / g)), w = sqrt(k/m)."""
    w = math.sqrt(k / m)
    return 2.0 / w * (math.pi - math.atan(v * w / g))


@pytest.mark.parametrize("drop", [1e-4, 0.01, 0.05])
def test_a_vertical_slip_hop_has_the_spring_mass_stance_time(drop):
    p = SlipParams()
    r = simulate_stride(p.leg_length + drop, 0.0, 0.0, p)
    assert r.status == "ok"
    expected = vertical_hop_stance_time(p.mass, p.stiffness, p.g, math.sqrt(2 * p.g * drop))
    assert r.t_stance == pytest.approx(expected, rel=1e-9)
    assert r.apex_height_next == pytest.approx(p.leg_length + drop, rel=1e-10)


def test_slip_stance_time_tends_to_half_the_spring_period_for_small_compressions():
    # A stiff leg landing fast: the compression is small and gravity's part vanishes.
    p = SlipParams(mass=1.0, leg_length=1.0, stiffness=1e6)
    half_period = math.pi * math.sqrt(p.mass / p.stiffness)
    errors = []
    for drop in (0.05, 0.2, 0.8):
        r = simulate_stride(p.leg_length + drop, 0.0, 0.0, p)
        errors.append(abs(r.t_stance / half_period - 1.0))
    assert errors[0] > errors[1] > errors[2] and errors[2] < 2e-3


def seyfarth_apex_map(y, alpha0):
    """One apex-to-apex stride of Seyfarth et al. (2002): m = 80 kg, l0 = 1 m, k = 20
    kN/m, the energy of 5 m/s at 1 m apex height; alpha0 is from the horizontal."""
    p = SlipParams(mass=80.0, leg_length=1.0, stiffness=20e3, g=9.81)
    energy = 0.5 * 5.0**2 + 9.81 * 1.0  # per kg
    speed = math.sqrt(2 * (energy - 9.81 * y))
    return simulate_stride(y, speed, 90.0 - alpha0, p)


def test_slip_runs_self_stably_at_the_published_angle_of_attack():
    """Seyfarth, Geyer, Guenther & Blickhan, J. Biomech. 35:649 (2002): at 5 m/s with
    k = 20 kN/m the spring-mass runner is self-stable for alpha0 = 68 deg: its apex
    height map has a fixed point of slope inside (-1, 1)."""
    low = math.sin(math.radians(68.0)) + 1e-3  # above the touchdown height

    def excess(y):
        return seyfarth_apex_map(y, 68.0).apex_height_next - y

    fixed = brentq(excess, low, 1.0, xtol=1e-12)
    h = 1e-5
    slope = (
        seyfarth_apex_map(fixed + h, 68.0).apex_height_next
        - seyfarth_apex_map(fixed - h, 68.0).apex_height_next
    ) / (2 * h)
    assert -1.0 < slope < 1.0
    # and the run returns to it: ten strides from 3 cm above it end within 1 mm
    y = fixed + 0.03
    for _ in range(10):
        r = seyfarth_apex_map(y, 68.0)
        assert r.status == "ok"
        y = r.apex_height_next
    assert abs(y - fixed) < 1e-3


@pytest.mark.parametrize(
    "params, args",
    [
        (Params(damping=2.0, hip_torque=0.1), (0.36, 0.7, 35.0)),
        (Params(damping=1.0, hip_torque=-0.05), (0.354643, -1.058344, -22.6648)),
        (Params(damping=3.0), (0.3368604673344161, 1.4619169334445532, 44.98)),
        (SlipParams(damping=3.0, hip_torque=0.2), (0.4, 0.9, 15.0)),
    ],
)
def test_the_scipy_path_agrees_on_the_full_models(params, args):
    fast = simulate_stride(*args, params)
    slow = simulate_stride(*args, params, integrator="scipy")
    assert (fast.status, fast.phases) == (slow.status, slow.phases)
    for name in ("W_damping", "W_torque", "t_stance", "min_normal_force"):
        assert getattr(fast, name) == pytest.approx(getattr(slow, name), rel=1e-7, abs=1e-9)
    if fast.status == "ok":
        assert fast.E_model == pytest.approx(slow.E_model, abs=1e-8 * fast.E0)
        assert fast.apex_height_next == pytest.approx(slow.apex_height_next, abs=1e-8)


def test_a_lossless_slip_needs_the_friction_of_its_steepest_leg():
    """Without torque the ground reaction lies along the leg: |F_x / F_y| is the slope
    of the leg, which sweeps monotonically, so it is largest at touchdown or liftoff;
    the normal force falls to 0 at liftoff."""
    p = SlipParams()
    for speed, angle in ((0.8, 10.0), (1.2, 20.0), (-1.0, -18.0)):
        r = simulate_stride(0.42, speed, angle, p)
        assert r.status == "ok"
        foot = r.touchdown.x + p.leg_length * math.sin(math.radians(angle))
        at_liftoff = abs(foot - r.liftoff.x) / r.liftoff.y
        steepest = max(abs(math.tan(math.radians(angle))), at_liftoff)
        assert r.max_friction_ratio == pytest.approx(steepest, rel=1e-9)
        assert abs(r.min_normal_force) < 1e-9


def test_a_damped_leg_lifts_off_where_its_force_falls_to_zero_short_of_rest_length():
    p = SlipParams(damping=2.0)
    r = simulate_stride(0.45, 0.0, 0.0, p)
    assert r.status == "ok" and r.min_normal_force == 0.0
    delta = p.leg_length - r.liftoff.y  # vertical: the leg is the hip's height
    assert delta > 1e-3  # the damper's pull would have begun at delta = c rho' / k
    assert p.stiffness * delta - p.damping * r.liftoff.vy == pytest.approx(0.0, abs=1e-9)
    assert r.W_release == pytest.approx(0.5 * p.stiffness * delta**2, rel=1e-12)
    assert r.max_friction_ratio < 1e-9


def test_a_torque_is_cut_where_the_ground_would_pull():
    """Without a friction limit the ground still only pushes: near liftoff, where the
    leg's force no longer balances the torque's pull, the torque is cut to R_y = 0
    (a friction ratio of inf there, for a while)."""
    r = simulate_stride(0.4174324723568622, -0.2204213699737864, -0.367148571919703,
                        Params(hip_torque=0.3))  # fmt: skip
    assert r.status == "ok" and r.min_normal_force == 0.0
    assert r.max_friction_ratio == math.inf and 0.0 < r.torque_limited_time < r.t_stance


def test_the_virtual_leg_reading_sets_the_hip_contact_line_at_touchdown():
    for angle in (-30.0, 10.0, 30.0):
        r = simulate_stride(0.37, 0.5, angle, touchdown_angle="virtual_leg", trajectory=True)
        stance = r.trajectory[r.trajectory.phase != "flight"].iloc[0]
        line = math.degrees(math.atan2(stance.contact_x - stance.x, stance.y))
        assert line == pytest.approx(angle, abs=1e-9)
        leg = simulate_stride(0.37, 0.5, 2 * angle if angle > 0 else angle)
        assert repr((r.status, r.phases, r.E1)) == repr((leg.status, leg.phases, leg.E1))


def test_slip_has_no_toe_to_rolling():
    with pytest.raises(ParameterError, match="toe_to_rolling is a C-Pod option"):
        simulate_stride(0.4, 0.7, 20.0, SlipParams(), toe_to_rolling=True)


def test_slip_has_no_virtual_leg_reading_of_the_touchdown_angle():
    with pytest.raises(ParameterError, match="touchdown_angle is a C-Pod option"):
        simulate_stride(0.4, 0.7, 20.0, SlipParams(), touchdown_angle="virtual_leg")


def test_the_damper_force_jumps_where_the_contact_stops_rolling():
    """delta is continuous at rolling -> toe, but its rate is not: in rolling stance
    the contact rolls forward at dl/dt, on the toe it stands.  The spring's force is
    continuous; the damper's jumps."""
    jumps = []
    for c in (0.0, 1.0, 2.0):
        r = simulate_stride(0.3368604673344161, 1.4619169334445532, 44.98, Params(damping=c),
                            trajectory=True)  # fmt: skip
        traj = r.trajectory
        switch = int(np.flatnonzero((traj.phase == "toe").to_numpy())[0])
        before, after = traj.iloc[switch - 1], traj.iloc[switch]
        assert before.t == after.t and (before.x, before.vx) == (after.x, after.vx)
        jumps.append(after.force - before.force)
    assert abs(jumps[0]) < 1e-9
    assert abs(jumps[1]) > 1e-3 and abs(jumps[2]) > abs(jumps[1])


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"damping": -1.0}, "damping must be >= 0"),
        ({"damping": math.inf}, "damping must be finite"),
        ({"hip_torque": math.nan}, "hip_torque must be finite"),
        ({"hip_torque": "x"}, "hip_torque must be a number"),
    ],
)
def test_bad_damping_and_torque_are_parameter_errors(kwargs, words):
    for cls in (Params, SlipParams):
        with pytest.raises(ParameterError, match=words):
            cls(**kwargs)


def test_slip_params_default_to_the_c_pods_equivalent():
    c, s = Params(), SlipParams()
    assert s.mass == c.mass and s.leg_length == 2 * c.r0 and s.g == c.g
    assert s.stiffness == pytest.approx(2 * c.EI / (math.pi * c.r0**3), rel=1e-15)
    assert s.stiffness == pytest.approx(258.6, abs=0.05)
