"""The flags of a stride, shared by ``cpod stride`` and ``cpod run`` (typer
annotations: each flag's name, type and help in one place)."""

from __future__ import annotations

from typing import Annotated

from typer import Option

Height = Annotated[float, Option("--height", help="Apex hip height [m], > 0.")]
Speed = Annotated[float, Option("--speed", help="Apex horizontal speed [m/s].")]
Angle = Annotated[
    float, Option("--angle", help="Touchdown leg angle [deg]; > 0 puts the contact ahead.")
]
ToeToRolling = Annotated[
    bool, Option("--toe-to-rolling", help="Let toe stance switch back to rolling.")
]
AsJson = Annotated[bool, Option("--json", help="Print the result as strict JSON.")]
Model = Annotated[str, Option("--model", help="cpod (the half-circular leg) or slip.")]
Mass = Annotated[float, Option("--mass", help="Body mass [kg].")]
R0 = Annotated[
    float | None, Option("--r0", help="C-Pod: uncompressed leg radius [m]. [default: 0.19]")
]
BendingStiffness = Annotated[
    float | None, Option("--EI", help="C-Pod: leg bending stiffness [N m^2]. [default: 2.7859]")
]
LegLength = Annotated[
    float | None, Option("--leg-length", help="SLIP: leg rest length [m]. [default: 0.38]")
]
Stiffness = Annotated[
    float | None,
    Option("--stiffness", help="SLIP: leg stiffness [N/m]. [default: 258.6, 2 EI / (pi r0^3)]"),
]
Gravity = Annotated[float, Option("--g", help="Gravity [m/s^2].")]
Damping = Annotated[float, Option("--damping", help="Leg damping [N s/m], >= 0.")]
HipTorque = Annotated[float, Option("--hip-torque", help="Hip torque in stance [N m].")]
TouchdownAngle = Annotated[
    str,
    Option(
        "--touchdown-angle",
        help="C-Pod: --angle is the leg's (leg) or the hip-contact line's (virtual_leg).",
    ),
]
Integrator = Annotated[str, Option("--integrator", help="fast (compiled) or scipy (solve_ivp).")]
