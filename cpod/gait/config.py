"""``cpod gaits CONFIG.yaml``: a gait family's config, and the run that writes
gaits.csv and gaits.png.

    name: slip-seyfarth-angle          # results go to results/<name>/
    model: {kind: slip}                # model, params and solver as in a sweep config
    params: {mass: 80, leg_length: 1.0, stiffness: 20000}
    gait: {angle: 22.0, energy: 1784.8, guess: 0.94}
    family: {parameter: angle, start: 22.0, stop: 26.0, step: 0.25}

``gait`` holds the fixed touchdown ``angle`` [deg] and either an ``energy`` [J] or a
``speed`` [m/s] for a conservative model (the height map on that level), or neither
(the full map); ``guess`` is an apex height, or ``[height, speed]`` for the full map.
``family.parameter`` is ``angle``, ``energy``, ``speed`` or a parameter of the model.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd

from cpod.config_file import ConfigError, Refused, checked_mapping, checked_number, read_sections
from cpod.gait.families import FAMILY_COLUMNS, FAMILY_PARAMETERS, FamilySpec, follow_family
from cpod.params import MODEL_PARAMS, ParameterError
from cpod.sweep.config import PARAM_DEFAULTS, parse_config, stride_options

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
        rest = {k: v for k, v in data.items() if k not in ("gait", "family")}
        gait = checked_mapping("gait", data["gait"], GAIT_KEYS, ("angle", "guess"))
        family = checked_mapping("family", data["family"], FAMILY_KEYS, FAMILY_KEYS)
    except Refused as error:
        raise ConfigError(str(path), error.key, error.problem) from None
    guess = gait["guess"] if isinstance(gait["guess"], list) else [gait["guess"]]
    # model, params and solver as a sweep validates them (its point a placeholder: the
    # gait's own values are checked below, under their own keys)
    placeholder = {"height": 1.0, "speed": 0.0, "angle": 0.0}
    sweep = parse_config({**rest, "points": [placeholder]}, str(path), default_name=path.stem)
    try:
        spec = _spec(gait, family, guess, sweep.kind)
    except Refused as error:
        raise ConfigError(str(path), error.key, error.problem) from None
    options = dataclasses.asdict(stride_options(sweep))
    for key in ("model", "max_switches"):
        options.pop(key)
    params = MODEL_PARAMS[sweep.kind](**sweep.params)
    return GaitsConfig(str(path), sweep.name, params, options, spec)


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
    wanted = 1 if level else 2
    if len(guess) != wanted:
        shape = "an apex height" if level else "[height, speed] (the full map)"
        raise Refused("gait.guess", f"must be {shape}")
    values = [checked_number(f"gait.guess[{i}]", v) for i, v in enumerate(guess)]
    if not values[0] > 0.0:
        raise Refused("gait.guess", f"the apex height must be > 0, got {values[0]!r}")
    angle = checked_number("gait.angle", gait["angle"])
    if not -90.0 < angle < 90.0:
        raise Refused("gait.angle", f"must be within (-90, 90) degrees, got {angle!r}")
    return FamilySpec(parameter, start, stop, step, angle, energy, speed, tuple(values))


GAITS_FILES = ("gaits.csv", "gaits.png")


def run_gaits(config: GaitsConfig, out_dir: Path) -> tuple[pd.DataFrame, list[Path]]:
    """Follow the config's family and write gaits.csv and gaits.png into ``out_dir``.

    It replaces only files of those names that an earlier run of cpod gaits wrote
    (the folder's report.json records them, as made by cpod gaits), writes into no
    other command's folder (a sweep's, a report's: cpod.output_folder.check_owner),
    and holds the folder's lock: FolderRefused otherwise."""
    from cpod.output_folder import GAITS, FolderLock, check_recorded, make_folder, write_record

    names = list(GAITS_FILES)
    if out_dir.exists() or out_dir.is_symlink():  # (refused before the family is followed too)
        make_folder(out_dir, "the gait family")
        check_recorded(out_dir, GAITS, names)
    try:
        points = follow_family(config.spec, config.params, **config.options)
    except ParameterError as error:
        raise ConfigError(config.source, "gait", str(error)) from None
    table = pd.DataFrame(points, columns=list(FAMILY_COLUMNS))
    make_folder(out_dir, "the gait family")
    lock = FolderLock(out_dir, GAITS)
    try:
        check_recorded(out_dir, GAITS, names)  # (before writing anything, the lock included)
        lock.acquire()
        check_recorded(out_dir, GAITS, names)
        write_record(out_dir, GAITS, names)
        return table, _write_gaits(config, table, out_dir)
    finally:
        lock.release()


def _write_gaits(config: GaitsConfig, table: pd.DataFrame, out_dir: Path) -> list[Path]:
    from cpod.output_folder import write_atomic
    from cpod.report.gaits_plot import save_gaits_plot

    csv = out_dir / "gaits.csv"
    text = table.to_csv(index=False, lineterminator="\n", float_format="%.10g")
    write_atomic(csv, lambda handle: handle.write(text.encode()))
    title = f"{config.name}: periodic gaits along {config.spec.parameter}"
    return [csv, save_gaits_plot(table, out_dir / "gaits.png", title)]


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
