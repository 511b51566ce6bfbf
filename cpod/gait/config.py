"""``cpod gaits CONFIG.yaml``: a gait family's config, and the lines the command prints
(cpod.report.gaits follows the family into gaits.csv and gaits.png).

    name: slip-seyfarth-angle          # results go to results/<name>/
    model: {kind: slip}                # model, params and solver as in a sweep config
    params: {mass: 80, leg_length: 1.0, stiffness: 20000}
    gait: {angle: 22.0, energy: 1784.8, guess: 0.94}
    family: {parameter: angle, start: 22.0, stop: 26.0, step: 0.25}

``gait`` holds the fixed touchdown ``angle`` [deg] and either an ``energy`` [J] or a
``speed`` [m/s] for a leg without damper or hip torque (the height map on that
level), or neither (the full map); ``guess`` is ``[height, speed]``, or on a level
an apex height (running forward) or ``[height, speed]`` (the speed's sign gives the
direction).  ``family.parameter`` is ``angle``, ``energy``, ``speed`` or a parameter
of the model; ``family.start`` must be a value it can take.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd

from cpod.config_file import (
    ConfigError,
    Refused,
    checked_mapping,
    checked_name,
    checked_number,
    read_sections,
)
from cpod.gait.families import FAMILY_PARAMETERS, FamilySpec
from cpod.gait.stride_config import PARAM_DEFAULTS, options_from, resolve_stride_sections
from cpod.models import model_module
from cpod.params import ANGLE, ParameterError, checked_float

TOP_KEYS = ("name", "params", "model", "solver", "gait", "family")
GAIT_KEYS = ("angle", "energy", "speed", "guess")
FAMILY_KEYS = ("parameter", "start", "stop", "step")


@dataclasses.dataclass(frozen=True)
class GaitsConfig:
    """A validated gaits config: its name, model parameters, stride options (as
    simulate_stride's keywords) and the family to follow."""

    source: str
    name: str
    params: object
    options: dict
    spec: FamilySpec


def load_gaits_config(path: str | Path) -> GaitsConfig:
    """Read and validate a gaits config; ConfigError (one line: file, key, problem)."""
    path = Path(path)
    data = read_sections(path)
    try:
        checked_mapping("", data, TOP_KEYS, ("gait", "family"))
        gait = checked_mapping("gait", data["gait"], GAIT_KEYS, ("angle", "guess"))
        family = checked_mapping("family", data["family"], FAMILY_KEYS, FAMILY_KEYS)
        name = checked_name("name", data.get("name", path.stem))
        # model, params and solver as in a sweep config
        sections = resolve_stride_sections(data)
        kind = sections["model"]["kind"]
        guess = gait["guess"] if isinstance(gait["guess"], list) else [gait["guess"]]
        spec = _spec(gait, family, guess, kind)
        params = model_module(kind).Params(**sections["params"])
    except Refused as error:
        raise ConfigError(str(path), error.key, error.problem) from None
    except ParameterError as error:  # (the values were checked one by one above)
        raise ConfigError(str(path), "params", str(error)) from None
    options = dataclasses.asdict(options_from(sections["model"], sections["solver"]))
    for key in ("model", "max_switches"):
        options.pop(key)
    return GaitsConfig(str(path), name, params, options, spec)


def _spec(gait: dict, family: dict, guess: list, kind: str) -> FamilySpec:
    parameter = family["parameter"]
    choices = (*FAMILY_PARAMETERS, *PARAM_DEFAULTS[kind])
    if parameter not in choices:
        raise Refused("family.parameter", f"must be one of {', '.join(choices)}, got {parameter!r}")
    start, stop = (checked_number(f"family.{k}", family[k]) for k in ("start", "stop"))
    step = checked_number("family.step", family["step"], positive=True)
    energy = checked_number("gait.energy", gait["energy"], True) if "energy" in gait else None
    speed = checked_number("gait.speed", gait["speed"]) if "speed" in gait else None
    if energy is not None and speed is not None:
        raise Refused("gait", "give energy or speed (a conservative model's level), not both")
    level = energy is not None or speed is not None or parameter in ("energy", "speed")
    if len(guess) not in ((1, 2) if level else (2,)):
        shape = "an apex height or [height, speed]" if level else "[height, speed] (the full map)"
        raise Refused("gait.guess", f"must be {shape}")
    values = [checked_number(f"gait.guess[{i}]", v) for i, v in enumerate(guess)]
    if not values[0] > 0.0:
        raise Refused("gait.guess", f"the apex height must be > 0, got {values[0]!r}")
    angle = checked_number("gait.angle", gait["angle"], inside=ANGLE)
    _check_start(parameter, start, kind)
    return FamilySpec(parameter, start, stop, step, angle, energy, speed, tuple(values))


def _check_start(parameter: str, start: float, kind: str) -> None:
    """Refused unless the family's parameter can take the value ``start``: a touchdown
    angle within (-90, 90) deg, an energy > 0, a model parameter within its bound."""
    try:
        if parameter == "angle":
            checked_float(start, "angle", inside=ANGLE)
        elif parameter == "energy":
            checked_float(start, "energy", above=0.0)
        elif parameter != "speed":
            model_module(kind).Params(**{parameter: start})
    except ParameterError as error:
        raise Refused("family.start", str(error)) from None


def format_gaits(table: pd.DataFrame) -> str:
    """What ``cpod gaits`` prints: one line per gait, its folds and stability changes."""
    lines = []
    for row in table.itertuples(index=False):
        mark = f"  {row.event}" if row.event else ""
        lines.append(
            f"{row.parameter} {row.value:.6g}  height {row.height:.6f} m  speed "
            f"{row.speed:+.6f} m/s  |lambda| {row.abs_eigenvalue_max:.4g}  "
            f"{'stable' if row.stable else 'unstable'}{mark}"
        )
    return "\n".join(lines)
