"""Write tests/data/kernel_reference.npz: strides of every model variant through the
public API, the reference the kernel must reproduce bit for bit
(tests/test_kernel_reference.py).

    python tests/data/make_kernel_reference.py          # rewrite the damped, torqued cases
    python tests/data/make_kernel_reference.py --check  # compare, write nothing

Each case is 1,000 random apex states (height 1.8-2.8 r0, speed +-6 r0/s, angle
+-45 deg, seeded) of one model, lossless, damped or torqued.  The LOSSLESS cases (the
paper's model and the lossless SLIP) are kept as the kernel before models became
modules wrote them, and never rewritten; the others were rewritten when the contact
became one-sided with friction (issue 20), which changed them on purpose.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from cpod import Params, SlipParams, simulate_stride

HERE = Path(__file__).resolve().parent
REFERENCE = HERE / "kernel_reference.npz"
R0 = 0.19
N = 1000
FIELDS = (
    "E0", "E1", "PE", "W_damping", "W_torque", "E_model", "min_normal_force",
    "max_friction_ratio", "apex_height_next", "apex_speed_next", "t_stance",
    "n_switches", "n_steps", "W_release", "E_spring", "E_damper", "torque_limited_time",
)  # fmt: skip
STATES = ("touchdown", "liftoff")
CASES = {
    "cpod": (Params(), {}),
    "cpod_damped": (Params(damping=1.0), {}),
    "cpod_torqued": (Params(damping=0.3, hip_torque=0.05), {}),
    "cpod_toe_to_rolling": (Params(), {"toe_to_rolling": True}),
    "cpod_virtual_leg": (Params(damping=0.5), {"touchdown_angle": "virtual_leg"}),
    "slip": (SlipParams(), {}),
    "slip_damped": (SlipParams(damping=1.0), {}),
    "slip_torqued": (SlipParams(damping=0.3, hip_torque=-0.05), {}),
    "cpod_friction": (Params(damping=0.3, hip_torque=0.05, friction=0.6), {}),
    "slip_friction": (SlipParams(hip_torque=-0.05, friction=0.4), {}),
}
LOSSLESS = ("cpod", "cpod_toe_to_rolling", "slip")


def case_inputs(name: str) -> np.ndarray:
    """The case's (height, speed, angle) rows, from a seed of its own."""
    rng = np.random.default_rng(sum(map(ord, name)))
    return np.column_stack(
        [
            rng.uniform(1.8 * R0, 2.8 * R0, N),
            rng.uniform(-6 * R0, 6 * R0, N),
            rng.uniform(-45.0, 45.0, N),
        ]
    )


def case_outputs(name: str) -> dict[str, np.ndarray]:
    """Every stride of a case through simulate_stride, its results as columns."""
    params, options = CASES[name]
    rows = [simulate_stride(*ic, params=params, **options) for ic in case_inputs(name)]
    out = {
        "status": np.array([r.status for r in rows]),
        "phases": np.array([r.phases for r in rows]),
    }
    for field in FIELDS:
        out[field] = np.array([float(getattr(r, field)) for r in rows])
    for state in STATES:
        out[state] = np.array(
            [
                [math.nan] * 5
                if getattr(r, state) is None
                else list(vars(getattr(r, state)).values())
                for r in rows
            ]
        )
    return out


def all_outputs(names) -> dict[str, np.ndarray]:
    return {f"{name}/{k}": v for name in names for k, v in case_outputs(name).items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true")
    args = parser.parse_args()
    stored = dict(np.load(REFERENCE))
    outputs = all_outputs([name for name in CASES if name not in LOSSLESS])
    if args.check:
        bad = [k for k in outputs if k not in stored or stored[k].tobytes() != outputs[k].tobytes()]
        print("identical" if not bad else f"differ: {bad}")
        raise SystemExit(1 if bad else 0)
    kept = {k: v for k, v in stored.items() if k.split("/")[0] in LOSSLESS}
    np.savez_compressed(REFERENCE, **kept, **outputs)
    print(f"wrote {REFERENCE} ({REFERENCE.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
