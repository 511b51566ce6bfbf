"""A Fig. 2-style picture of one stride: the body's path, and leg snapshots in each
phase drawn as their real circular arcs from hip to toe (SLIP's as a straight
spring), labelled I / II / III."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cpod.models import model_of  # noqa: E402
from cpod.models.cpod import Params  # noqa: E402
from cpod.models.slip import Params as SlipParams  # noqa: E402
from cpod.sim.stride import StrideResult  # noqa: E402

PHASE_NUMERALS = {"flight": "I", "rolling": "II", "toe": "III", "stance": "II"}
PHASE_COLOURS = {
    "flight": "tab:blue",
    "rolling": "tab:orange",
    "toe": "tab:green",
    "stance": "tab:orange",
}
# PNG metadata without a software version or date, so the same stride gives the same file.
PNG_METADATA = {"Software": None}


def save_figure(fig, path: Path) -> Path:
    """Write a figure atomically (a killed run leaves the old file or the new one; a
    stopped one, no temporary file either), in the format its suffix names, with no
    version or date in PNG metadata."""
    from cpod.output_folder import write_atomic
    from cpod.partial_files import removed_if_stopped

    fmt = path.suffix.lstrip(".").lower() or "png"
    metadata = PNG_METADATA if fmt == "png" else None
    with removed_if_stopped(path):  # (a stop meanwhile leaves no temporary file)
        write_atomic(path, lambda handle: fig.savefig(handle, format=fmt, metadata=metadata))
    return path


def leg_arc(x_h: float, y_h: float, phi: float, r: float, l0: float, n: int = 60):
    """Points of the leg from the hip (circle angle phi - pi) over arc length l0 to the
    toe, on the circle of radius r centred at hip + r (sin phi, -cos phi)."""
    cx, cy = x_h + r * math.sin(phi), y_h - r * math.cos(phi)
    psi = np.linspace(phi - math.pi, phi - math.pi + l0 / r, n)
    return cx + r * np.sin(psi), cy - r * np.cos(psi)


def leg_spring(x_h: float, y_h: float, x_f: float, y_f: float, coils: int = 8, n: int = 80):
    """Points of a straight telescoping leg drawn as a zigzag spring from the hip to the
    foot (a quarter of its length plain at each end)."""
    dx, dy = x_f - x_h, y_f - y_h
    length = math.hypot(dx, dy)
    s = np.linspace(0.0, 1.0, n)
    coil = (s > 0.25) & (s < 0.75)
    wiggle = np.where(coil, 0.06 * length * np.sin(2 * math.pi * coils * (s - 0.25) / 0.5), 0.0)
    nx, ny = (-dy / length, dx / length) if length > 0 else (0.0, 0.0)
    return x_h + s * dx + wiggle * nx, y_h + s * dy + wiggle * ny


def leg_points(row, params: Params | SlipParams):
    """Points of the leg of a trajectory's ``row`` (its hip, leg_angle, phase, r,
    contact_x), drawn as the model's LEG_SHAPE says: its real arc, or a straight
    spring (at rest length in flight, to the contact in stance)."""
    phi = math.radians(row["leg_angle"])
    if model_of(params).LEG_SHAPE == "arc":
        return leg_arc(row["x"], row["y"], phi, row["r"], params.l0)
    if row["phase"] == "flight":  # the leg at rest length, at the touchdown angle
        length = params.leg_length
        foot = (row["x"] + length * math.sin(phi), row["y"] - length * math.cos(phi))
    else:
        foot = (row["contact_x"], 0.0)
    return leg_spring(row["x"], row["y"], *foot)


def phase_legend(model) -> str:
    """The numerals of the model's phases: "I flight, II rolling stance, III toe
    stance" (the C-Pod's), "I flight, II stance" (SLIP's)."""
    stances = [f"{PHASE_NUMERALS[name]} {name}" + " stance" * (name != "stance")
               for name in model.PHASE_NAMES]  # fmt: skip
    return ", ".join([f"{PHASE_NUMERALS['flight']} flight", *stances])


def snapshot_rows(trajectory: pd.DataFrame) -> list[int]:
    """Row indices of the snapshots: flight at the apex, the middle of every stance
    phase (in order), flight at the next apex (or the last row)."""
    rows = [0]
    phase = trajectory["phase"].to_numpy()
    start = 0
    for i in range(1, len(phase) + 1):
        if i == len(phase) or phase[i] != phase[start]:
            if phase[start] != "flight":
                rows.append((start + i - 1) // 2)
            start = i
    if len(phase) > 1:
        rows.append(len(phase) - 1)
    return rows


def draw_stride(
    ax, result: StrideResult, params: Params | SlipParams, title: str | None = None
) -> None:
    """Draw the stride of ``result`` (which must carry its trajectory) onto ``ax``;
    ``title`` goes above the default one."""
    traj = result.trajectory
    if traj is None:
        raise ValueError("the stride has no trajectory: simulate it with trajectory=True")
    model = model_of(params)
    scale = model.length_unit_m(params)  # lengths of the picture
    ax.plot(traj["x"], traj["y"], color="black", lw=1.2, label="hip path")
    for i in snapshot_rows(traj):
        row = traj.iloc[i]
        phase = row["phase"]
        xs, ys = leg_points(row, params)
        ax.plot(xs, ys, color=PHASE_COLOURS[phase], lw=2.5)
        ax.plot([row["x"]], [row["y"]], "o", color="black", ms=7)
        if phase != "flight":
            ax.plot([row["contact_x"]], [0.0], "v", color=PHASE_COLOURS[phase], ms=6)
        ax.annotate(
            PHASE_NUMERALS[phase],
            (row["x"], row["y"]),
            xytext=(0, 10),
            textcoords="offset points",
            ha="center",
            fontsize=12,
            weight="bold",
        )
    x_lo = float(np.nanmin(traj["x"])) - 2 * scale
    x_hi = float(np.nanmax(traj["x"])) + 2 * scale
    ax.axhline(0.0, color="0.3", lw=1.0)
    ax.fill_between([x_lo, x_hi], [0, 0], [-0.05 * scale] * 2, color="0.85")
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(-0.1 * scale, float(traj["y"].max()) + 0.4 * scale)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    caption = (
        f"{result.status}, phases {result.phases or '-'}"
        + (f", PE = {result.PE:.3g} %" if result.status == "ok" else "")
        + f"   ({phase_legend(model)})"
    )
    ax.set_title(caption if title is None else f"{title}\n{caption}", fontsize=9)


def save_stride_plot(
    result: StrideResult,
    params: Params | SlipParams,
    path: Path | str,
    title: str | None = None,
) -> Path:
    """Write the Fig. 2-style picture of a stride to a PNG file."""
    path = Path(path)
    fig, ax = plt.subplots(figsize=(8, 4.4 if title else 4), dpi=120)
    try:
        draw_stride(ax, result, params, title)
        fig.tight_layout()
        save_figure(fig, path)
    finally:
        plt.close(fig)
    return path
