"""The sections of a config that say how every stride is simulated, sweep and gaits
configs alike: ``model`` (kind and options), ``params`` (the model's parameters) and
``solver``; each canonical, defaults filled in.  A problem is a Refused naming the key
(cpod.config_file); the caller names the file."""

from __future__ import annotations

import dataclasses
from typing import Any

from cpod.config_file import (
    Refused,
    checked_choice,
    checked_mapping,
    checked_number,
    join_key,
    shown_value,
)
from cpod.models import MODEL_NAMES, model_module
from cpod.params import bound_of
from cpod.sim.options import INTEGRATORS, TOUCHDOWN_ANGLES, StrideOptions

_OPTION_DEFAULTS = {f.name: f.default for f in dataclasses.fields(StrideOptions)}
# The sections' keys and their defaults: StrideOptions' (the model section's kind is
# its model); max_switches is no config's.
MODEL_DEFAULTS = {
    "kind": _OPTION_DEFAULTS["model"],
    **{
        k: _OPTION_DEFAULTS[k]
        for k in ("toe_to_rolling", "touchdown_angle", "fall_height", "t_max")
    },
}
SOLVER_DEFAULTS = {k: _OPTION_DEFAULTS[k] for k in ("integrator", "rtol", "atol")}
PARAM_DEFAULTS = {kind: model_module(kind).Params().as_dict() for kind in MODEL_NAMES}
MODEL_LABELS = {kind: model_module(kind).LABEL for kind in MODEL_NAMES}
CHOICES = {"integrator": INTEGRATORS, "kind": MODEL_NAMES, "touchdown_angle": TOUCHDOWN_ANGLES}


def checked_names(
    key: str, value: Any, kind: str, missing: str = "", ics: tuple[str, ...] = ()
) -> dict:
    """A mapping of the names ``ics`` (all required) and of model ``kind``'s params.

    Parameters
    ----------
    key : str
        The mapping's dotted key in the config.
    value : Any
        The mapping as the YAML gave it.
    kind : str
        The model, a key of PARAM_DEFAULTS.
    missing : str
        The problem shown when a name of ``ics`` is missing ('' for the default).
    ics : tuple of str
        Names the mapping must hold besides the params (initial conditions).

    Returns
    -------
    dict
        ``value``, checked.

    Raises
    ------
    Refused
        For another key, a parameter of another model named as such among them.
    """
    for k in value if isinstance(value, dict) else ():
        other = next((o for o in PARAM_DEFAULTS if o != kind and k in PARAM_DEFAULTS[o]), None)
        if other is not None and k not in PARAM_DEFAULTS[kind]:
            problem = f"is a parameter of {MODEL_LABELS[other]}, not of model.kind {kind}"
            raise Refused(join_key(key, k), f"{problem} ({', '.join(PARAM_DEFAULTS[kind])})")
    return checked_mapping(key, value, ics + tuple(PARAM_DEFAULTS[kind]), ics, missing)


def _section(data: dict, section: str, defaults: dict) -> dict:
    """model, solver or the params of model ``section``, defaults filled in (or null)."""
    name = "params" if section in PARAM_DEFAULTS else section
    given = {} if data.get(name) is None else data[name]
    resolved = dict(defaults)
    if name == "params":  # (section: the model)
        checked_names(name, given, section)
    for k, v in checked_mapping(name, given, tuple(defaults)).items():
        key = join_key(name, k)
        if k == "toe_to_rolling":
            if not isinstance(v, bool):
                raise Refused(key, f"must be true or false, got {shown_value(v)}")
            resolved[k] = v
        elif k in CHOICES:
            resolved[k] = checked_choice(key, v, CHOICES[k])
        else:  # a number within its bound (cpod.params.bound_of), as the records check it
            resolved[k] = checked_number(key, v, **bound_of(k))
    return resolved


def resolve_stride_sections(data: dict) -> dict[str, dict[str, Any]]:
    """A config's params, model and solver sections, canonical, defaults filled in.

    Parameters
    ----------
    data : dict
        The config's sections as the YAML gave them (other sections are ignored);
        a section that is missing or null takes its defaults.

    Returns
    -------
    dict
        ``{"params": ..., "model": ..., "solver": ...}``, in that order.

    Raises
    ------
    Refused
        Naming the first key that cannot be used (the model's first).
    """
    model = _section(data, "model", MODEL_DEFAULTS)
    kind = model["kind"]
    for k, default in model_module(kind).FIXED_OPTIONS.items():  # options it does not take
        if model[k] != default:
            raise Refused(join_key("model", k), "is a C-Pod option: SLIP has one stance phase")
    return {
        "params": _section(data, kind, PARAM_DEFAULTS[kind]),
        "model": model,
        "solver": _section(data, "solver", SOLVER_DEFAULTS),
    }


def options_from(model: dict[str, Any], solver: dict[str, Any]) -> StrideOptions:
    """The stride options of resolved ``model`` and ``solver`` sections."""
    options = {k: v for k, v in model.items() if k != "kind"}
    return StrideOptions(**options, **solver, model=model["kind"])
