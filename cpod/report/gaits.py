"""``cpod gaits``: a gait family followed (cpod.gait.families) from its config
(cpod.gait.config) into gaits.csv and gaits.png."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from cpod.config_file import ConfigError
from cpod.gait.config import GaitsConfig
from cpod.gait.families import FAMILY_COLUMNS, FamilyRefused, follow_family
from cpod.params import ParameterError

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
    except FamilyRefused as error:
        raise ConfigError(config.source, error.key, str(error)) from None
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


CSV_FLOAT_FORMAT = "%.7g"  # gaits.csv's numbers: the digits a gait has


def _write_gaits(config: GaitsConfig, table: pd.DataFrame, out_dir: Path) -> list[Path]:
    from cpod.output_folder import write_atomic
    from cpod.report.gaits_plot import save_gaits_plot

    csv = out_dir / "gaits.csv"
    # Seven digits, and residuals to 1e-12: a gait is converged to 1e-10 m and its
    # eigenvalues come from finite differences, so the 8th digit on is the CPU's (its
    # libm's and BLAS's last bits, amplified): two VMs differed in the 10th.
    shown = table.assign(residual=table["residual"].round(12))
    text = shown.to_csv(index=False, lineterminator="\n", float_format=CSV_FLOAT_FORMAT)
    write_atomic(csv, lambda handle: handle.write(text.encode()))
    title = f"{config.name}: periodic gaits along {config.spec.parameter}"
    return [csv, save_gaits_plot(table, out_dir / "gaits.png", title)]
