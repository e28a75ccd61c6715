"""PNG figures like the paper's Figures 3-8, for one run or several overlaid.

Needs the ``plot`` extra (matplotlib); the onboard install never imports this module.
Every figure is stamped with the command that produced it, so a picture in a report can
always be traced back and regenerated.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rasmc_offboard.lab.flight_record import FlightRecord

DRAG = ("kx", "ky", "kz", "k1", "k2", "k3")
BOUNDS = ("sigma_x", "sigma_y", "sigma_z", "sigma_phi", "sigma_theta", "sigma_psi")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _stamp(fig, command: str) -> None:
    if command:
        fig.text(0.01, 0.005, f"made by: {command}", fontsize=7, color="0.4")


def _save(fig, path: Path, command: str) -> Path:
    _stamp(fig, command)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def _tracking(records: Sequence[FlightRecord], columns: tuple[int, ...], ref_columns: tuple[int | None, ...],
              labels: tuple[str, ...], unit: str, title: str, path: Path, command: str) -> Path:
    plt = _pyplot()
    fig, axes = plt.subplots(len(columns), 1, figsize=(9, 2.4 * len(columns)), sharex=True)
    for ax, col, ref_col, label in zip(axes, columns, ref_columns, labels):
        first = records[0].arrays()
        reference = first["reference"] if ref_col is not None else first["attitude_cmd"]
        ax.plot(first["t"], reference[:, ref_col if ref_col is not None else col - 6], "k--", lw=1.2,
                label="reference" if ref_col is not None else f"{records[0].controller} command")
        for rec in records:
            a = rec.arrays()
            ax.plot(a["t"], a["state"][:, col], lw=1.0, label=rec.controller)
        ax.set_ylabel(f"{label} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncol=len(records) + 1)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t [s]")
    return _save(fig, path, command)


def _path3d(records: Sequence[FlightRecord], title: str, path: Path, command: str) -> Path:
    plt = _pyplot()
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ref = records[0].arrays()["reference"]
    ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], "k--", lw=1.2, label="reference")
    for rec in records:
        s = rec.arrays()["state"]
        ax.plot(s[:, 0], s[:, 1], s[:, 2], lw=1.0, label=rec.controller)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title)
    ax.legend(fontsize=8)
    return _save(fig, path, command)


def _estimates(record: FlightRecord, names: tuple[str, ...], title: str, path: Path, command: str) -> Path | None:
    present = [n for n in names if n in record.estimates]
    if not present:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(len(present), 1, figsize=(9, 1.9 * len(present)), sharex=True)
    t = np.asarray(record.t)
    for ax, name in zip(np.atleast_1d(axes), present):
        ax.plot(t, record.estimates[name], lw=1.0, label=f"{name} estimate")
        true = record.truth.get(name)
        if true is not None:
            ax.axhline(true, color="k", ls="--", lw=1.0, label="true" if name in DRAG else "largest |lumped d|")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    np.atleast_1d(axes)[0].set_title(title)
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    return _save(fig, path, command)


POSITION_AXES = ("x", "y", "z")
ATTITUDE_AXES = ("phi", "theta", "psi", "p", "q", "r")  # Euler angles and body rates


def estimate_groups(names: Sequence[str]) -> dict[str, list[str]]:
    """Every estimate RASMC's drag and bounds figures leave out, one panel per kind and loop.

    A panel holds one quantity (``eso``, ``pos_int``, ``vel_int``, ``rate_int``, ``dist``, ``eff``...)
    for one loop, so its lines share a unit: position-loop estimates are m/s^2 (or N), attitude-loop
    ones rad/s^2 (or N m).
    """
    groups: dict[str, list[str]] = {}
    for name in names:
        if name in DRAG or name in BOUNDS:
            continue
        kind, _, axis = name.rpartition("_")
        if axis in POSITION_AXES:
            key = f"{kind} (position loop)"
        elif axis in ATTITUDE_AXES:
            key = f"{kind} (attitude loop)"
        else:
            key = name.split("_")[0]
        groups.setdefault(key, []).append(name)
    return groups


def _other_estimates(record: FlightRecord, title: str, path: Path, command: str) -> Path | None:
    groups = estimate_groups(list(record.estimates))
    if not groups:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(len(groups), 1, figsize=(9, 1.9 * len(groups) + 0.6), sharex=True)
    t = np.asarray(record.t)
    for ax, (label, names) in zip(np.atleast_1d(axes), groups.items()):
        for name in names:
            ax.plot(t, record.estimates[name], lw=1.0, label=name)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=min(4, len(names)))
    np.atleast_1d(axes)[0].set_title(title)
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    return _save(fig, path, command)


def write_figures(records: Sequence[FlightRecord], out_dir: str | Path, command: str = "") -> list[Path]:
    """Position and attitude tracking, 3-D path, RASMC's drag and bound estimates, and every controller's
    other internal states (observers, integrators, fault estimates) from ``estimates()``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    head = records[0]
    tag = f"{head.scenario} over {head.plant}" if "MAVLink" in head.plant else f"{head.scenario} on {head.plant} plant"
    stem = head.controller if len(records) == 1 else "compare"
    paths = [
        _tracking(records, (0, 1, 2), (0, 1, 2), ("x", "y", "z"), "m", f"Position tracking: {tag}",
                  out / f"{stem}_position.png", command),
        _tracking(records, (6, 7, 8), (None, None, None), ("roll", "pitch", "yaw"), "rad",
                  f"Attitude tracking: {tag}", out / f"{stem}_attitude.png", command),
        _path3d(records, f"3-D path: {tag}", out / f"{stem}_path3d.png", command),
    ]
    for rec in records:
        for names, kind in ((DRAG, "drag"), (BOUNDS, "bounds")):
            made = _estimates(rec, names, f"{rec.controller} {kind} estimates: {tag}",
                              out / f"{rec.controller}_{kind}_estimates.png", command)
            if made is not None:
                paths.append(made)
        made = _other_estimates(rec, f"{rec.controller} internal states: {tag}",
                                out / f"{rec.controller}_estimates.png", command)
        if made is not None:
            paths.append(made)
    return paths
