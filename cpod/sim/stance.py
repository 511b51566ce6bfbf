"""A stance phase as an ODE, over any model: right-hand side and guard functions.

During stance the state is (xi, y, vx, vy) and the energy ledger's integrals
(cpod.sim.codes.S_*), xi = x - x_ref, where x_ref is the phase's contact (the model's
touchdown contact, its toe, its foot).  Measuring x from the contact makes every
stance computation independent of where the stride started, and keeps the tolerance
scale (atol + rtol |xi|) the same for every stride.  Every function takes the model's
compiled face ``model`` (cpod.models.protocol.ModelKernel) and the phase as a
``StancePhase`` record.

A guard that is zero by construction where a phase starts (liftoff at touchdown, the
switch guard after a switch) is only zero to rounding there, and a root finder may
converge onto that spurious root at t0.  Such a guard is *desingularized*: tracked as
g(t) / (t - t0), which has the same sign and the same later roots, and whose value at
t0 is the guard's analytic rate (the model's guard_rate), strictly on the quiet side.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from cpod.models._jit import compiled
from cpod.models.protocol import typed_once


@typed_once
class StancePhase(NamedTuple):
    """One stance phase as the integrator sees it: the model's ``phase`` and contact
    datum ``c``, the parameter record ``p``, the fall height ``fall_y`` [m], the mask
    of guards zero by construction at its start (bit k: guard k), and ``x_ref`` [m]."""

    phase: int
    c: float
    p: Any
    fall_y: float
    zero_guards: int
    x_ref: float


@compiled
def stance_rhs(model, st: StancePhase, s: np.ndarray, out: np.ndarray) -> None:
    """d/dt of the stance state into ``out[:9]`` (the model's derivatives on arrays)."""
    motion = (s[0], s[1], s[2], s[3])
    d = model.derivatives(st.phase, st.c, st.p, motion, True, False)
    out[0], out[1], out[2], out[3], out[4] = d[:5]
    out[5], out[6], out[7], out[8] = d[5:9]


@compiled
def stance_ground_reaction(model, st: StancePhase, s: np.ndarray) -> tuple[float, float, float]:
    """The normal force F_y [N], the friction ratio and the deflection rate [m/s] at
    stance state ``s``."""
    d = model.derivatives(st.phase, st.c, st.p, (s[0], s[1], s[2], s[3]), True, True)
    return d[9], d[10], d[11]


@compiled
def note_ground_reaction(ground: np.ndarray, fy: float, ratio: float) -> None:
    """Keep the smallest normal force F_y in ground[0] and the largest friction ratio
    in ground[1] (of the reaction applied: the torque is cut to the friction cone, so
    F_y >= 0 and the ratio is at most mu)."""
    if fy < ground[0]:
        ground[0] = fy
    if ratio > ground[1]:
        ground[1] = ratio


@compiled
def note_reaction_at(model, st: StancePhase, s: np.ndarray, ground: np.ndarray) -> float:
    """note_ground_reaction of the reaction at stance state ``s``; returns the
    deflection rate there."""
    fy, ratio, rate = stance_ground_reaction(model, st, s)
    note_ground_reaction(ground, fy, ratio)
    return rate


@compiled
def stance_guard(model, st: StancePhase, k: int, s: np.ndarray) -> float:
    """Value of guard ``k`` at state ``s``."""
    return model.guard_values(st.phase, st.c, st.p, st.fall_y, (s[0], s[1], s[2], s[3]))[k]


@compiled
def guard_crossed(direction: int, before: float, after: float) -> bool:
    """A crossing in ``direction`` during a step.  The value before must be strictly on
    the quiet side: a guard that is zero where a phase starts does not fire there."""
    if direction < 0:
        return before > 0.0 and after <= 0.0
    return before < 0.0 and after >= 0.0


@compiled
def desingularized(g: float, elapsed: float, rate_at_start: float) -> float:
    """g / (t - t0) for a guard that is zero at the phase start t0; its limit there,
    the guard's rate, at t = t0."""
    if elapsed > 0.0:
        return g / elapsed
    return rate_at_start


@compiled
def as_seen(g: float, k: int, elapsed: float, zero_guards: int, rate_at_start: float) -> float:
    """Guard k's value as the event locator sees it: desingularized if bit k of
    ``zero_guards`` says it was zero by construction at the phase start."""
    if zero_guards & (1 << k):
        return desingularized(g, elapsed, rate_at_start)
    return g


@compiled
def phase_guard(
    model, st: StancePhase, k: int, s: np.ndarray, elapsed: float, rate_at_start: float
) -> float:
    """Guard k at state s, ``elapsed`` s into the phase, as the event locator sees it
    (as_seen)."""
    return as_seen(stance_guard(model, st, k, s), k, elapsed, st.zero_guards, rate_at_start)
