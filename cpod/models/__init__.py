"""The models: one module each, found by name in MODELS.

A model module (cpod.models.cpod, cpod.models.slip) provides, as docs/model.md's
section 9 lists: its parameter class (``Params``), its record for the kernel
(``Record``) and its compiled face (``KERNEL``, a cpod.models.protocol.ModelKernel),
its phases' names (``PHASE_NAMES``), its length unit and the rest of its Python face.
The stride kernel (cpod.sim) is generic over them.
"""

from __future__ import annotations

import dataclasses
import importlib
import sys
from types import ModuleType

from cpod.params import ParameterError

MODELS = {"cpod": "cpod.models.cpod", "slip": "cpod.models.slip"}
"""Each model's name and the module that is it."""
MODEL_NAMES = tuple(MODELS)


def model_module(name: str) -> ModuleType:
    """The module of model ``name`` (a key of MODELS).

    Raises
    ------
    ParameterError
        For a name that is not a model's.
    """
    if name not in MODELS:
        raise ParameterError(f"model must be one of {', '.join(MODELS)}, got {name!r}")
    return sys.modules.get(MODELS[name]) or importlib.import_module(MODELS[name])


def model_of(params: object) -> ModuleType:
    """The module of the model whose parameter class ``params`` is an instance of.

    Raises
    ------
    ParameterError
        If ``params`` is no model's parameters.
    """
    for name in MODELS:
        module = model_module(name)
        if isinstance(params, module.Params):
            return module
    classes = " or ".join(model_module(name).Params.__qualname__ for name in MODELS)
    raise ParameterError(f"params must be {classes}, got {type(params).__name__}")


def model_params(kind: str, **values: float | None) -> object:
    """The parameters of model ``kind`` from keyword values (None or left out: the
    default).

    Raises
    ------
    ParameterError
        For an unknown kind, a parameter of another model (named) or a bad value.
    """
    params_class = model_module(kind).Params
    own = [f.name for f in dataclasses.fields(params_class)]
    for name, value in values.items():
        if value is not None and name not in own:
            takes = ", ".join(own)
            raise ParameterError(f"{name} is not a parameter of model {kind} (it takes {takes})")
    return params_class(**{k: v for k, v in values.items() if v is not None})
