"""``rasmc-offboard paper-figures``: the paper's Figures 3-8 from one offline paper_helix run per controller.

Fig. 3 z tracking, Fig. 4 attitude tracking, Fig. 5 the 3-D trajectory, Fig. 6 position and
Fig. 7 attitude parameter estimates, Fig. 8 lumped-disturbance estimates, and the position and
attitude error against time (what the tables report). The disturbance (5 s) and fault (10 s) onsets
are read from the scenario and marked on every time plot; truth lines where a truth exists (the
reference, the plant's drag coefficients, the lumped disturbance the plant applied). Needs the
``plot`` extra (matplotlib).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rasmc_offboard.core.profile import Profile
from rasmc_offboard.core.scenario import Scenario
from rasmc_offboard.lab.figures import _pyplot, _save
from rasmc_offboard.lab.flight_record import FlightRecord
from rasmc_offboard.lab.metrics import attitude_error, position_error
from rasmc_offboard.lab.offline import run_offline

STYLES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1)))
AXES = ("x", "y", "z", "phi", "theta", "psi")
SCENARIO_AXES = ("x", "y", "z", "roll", "pitch", "yaw")
DISTURBANCE_ESTIMATES = ("dist_", "eso_")  # ftrasmc's observer, ADRC's ESO
RMS_WINDOW_S = 2.0 / 3.0  # the error plot's moving RMS: one period of the paper's sin(3 pi t)


def onsets(scenario: Scenario) -> list[tuple[float, str]]:
    """(time, label) of the first disturbance and the first actuator or motor fault."""
    out = []
    if scenario.disturbances:
        out.append((min(d.start_s for d in scenario.disturbances), "disturbance"))
    faults = [f.start_s for f in scenario.actuator_faults] + [f.start_s for f in scenario.motor_faults]
    if faults:
        out.append((min(faults), "fault"))
    return out


def true_lumped_disturbance(record: FlightRecord, scenario: Scenario, profile: Profile) -> np.ndarray:
    """(N, 6) the acceleration the scenario adds per axis: the d_i plus Eq. 19's faults through the thrust direction."""
    a = record.arrays()
    t, state = a["t"], a["state"]
    out = np.zeros((len(t), 6))
    for d in scenario.disturbances:
        active = (t >= d.start_s) & (t < (d.end_s if d.end_s is not None else math.inf))
        values = np.array([d.signal.at(x) for x in t]) * active
        for axis in d.axes:
            out[:, SCENARIO_AXES.index(axis)] += values
    m, inertia = profile.vehicle.mass_kg, profile.vehicle.inertia_kgm2
    commands = np.column_stack([a["thrust_n"], a["torques_nm"]])
    phi, theta, psi = state[:, 6], state[:, 7], state[:, 8]
    direction = np.column_stack([np.cos(phi) * np.sin(theta) * np.cos(psi) + np.sin(phi) * np.sin(psi),
                                 np.cos(phi) * np.sin(theta) * np.sin(psi) - np.sin(phi) * np.cos(psi),
                                 np.cos(phi) * np.cos(theta)])
    for f in scenario.actuator_faults:
        active = (t >= f.start_s) & (t < (f.end_s if f.end_s is not None else math.inf))
        bias = np.array([f.bias.at(x) for x in t])
        for name in f.inputs:
            i = ("thrust", "roll", "pitch", "yaw").index(name)
            extra = ((f.effectiveness - 1.0) * commands[:, i] + bias) * active
            if i == 0:
                out[:, :3] += direction * (extra / m)[:, None]
            else:
                out[:, 2 + i] += extra / inertia[i - 1]
    return out


def _moving_rms(values: np.ndarray, window: int) -> np.ndarray:
    """RMS over the trailing ``window`` samples: the oscillating error read as its envelope, not a thicket."""
    squares = np.concatenate([[0.0], np.cumsum(values * values)])
    n = np.minimum(np.arange(1, len(values) + 1), window)
    return np.maximum(np.sqrt((squares[1:] - squares[np.arange(1, len(values) + 1) - n]) / n), 1e-5)


def _mark(ax, marks: Sequence[tuple[float, str]], label: bool = False) -> None:
    for t, name in marks:
        ax.axvline(t, color="0.35", lw=0.9, ls=(0, (4, 3)))
        if label:
            ax.annotate(f"{name} onset", (t, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -10),
                        textcoords="offset points", fontsize=7, color="0.35")


def _time_plots(records, rows, title, path, command, marks, truth=None, log=False):
    """One subplot per row; ``rows`` are (label, f(record) -> values or None, truth values or None)."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(rows), 1, figsize=(10.5, 2.1 * len(rows)), sharex=True, squeeze=False)
    for ax, (label, values, true) in zip(axes[:, 0], rows):
        if true is not None:
            ax.plot(true[0], true[1], color="k", lw=2.2, alpha=0.35, label="truth")
        for rec, style in zip(records, STYLES):
            v = values(rec)
            if v is not None:
                ax.plot(rec.t, v, ls=style, lw=1.1, label=rec.controller)
        _mark(ax, marks, label=ax is axes[0, 0])
        ax.set_ylabel(label)
        if log:
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("t [s]")
    return _save(fig, path, command)


def _estimate(name: str):
    return lambda rec: rec.estimates.get(name)


def write_paper_figures(records: Sequence[FlightRecord], scenario: Scenario, profile: Profile, out_dir: str | Path,
                        command: str = "") -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    marks = onsets(scenario)
    first = records[0].arrays()
    t0 = first["t"]
    tag = f"{scenario.name}, profile {profile.name}"
    paths = []

    def state(col: int):
        return lambda rec: rec.arrays()["state"][:, col]

    paths.append(_time_plots(records, [("z [m]", state(2), (t0, first["reference"][:, 2])),
                                       ("z error [m]", lambda r: r.arrays()["reference"][:, 2]
                                        - r.arrays()["state"][:, 2], None)],
                             f"Fig. 3: altitude tracking ({tag})", out / "fig3_z_tracking.png", command, marks))
    attitude_rows = [(f"{n} [rad]", state(6 + i), (t0, first["attitude_cmd"][:, i]) if i < 2 else
                      (t0, first["reference"][:, 6]))
                     for i, n in enumerate(("roll", "pitch", "yaw"))]
    paths.append(_time_plots(records, attitude_rows,
                             f"Fig. 4: attitude tracking ({tag}; truth: {records[0].controller}'s command, yaw ref)",
                             out / "fig4_attitude_tracking.png", command, marks))

    plt = _pyplot()
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*first["reference"][:, :3].T, color="k", lw=2.2, alpha=0.35, label="reference")
    for rec, style in zip(records, STYLES):
        ax.plot(*rec.arrays()["state"][:, :3].T, ls=style, lw=1.0, label=rec.controller)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"Fig. 5: 3-D trajectory ({tag})")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / "fig5_trajectory_3d.png", command))

    truth = records[0].truth
    for number, names, what in ((6, ("kx", "ky", "kz", "sigma_x", "sigma_y", "sigma_z"), "position"),
                                (7, ("k1", "k2", "k3", "sigma_phi", "sigma_theta", "sigma_psi"), "attitude")):
        rows = [(n, _estimate(n), (t0, np.full(len(t0), truth[n])) if n in truth and n.startswith("k") else None)
                for n in names if any(n in r.estimates for r in records)]
        if rows:
            paths.append(_time_plots(records, rows, f"Fig. {number}: {what} parameter estimates ({tag}; "
                                     "truth: the plant's drag)", out / f"fig{number}_{what}_estimates.png",
                                     command, marks))
    lumped = true_lumped_disturbance(records[0], scenario, profile)
    rows = []
    for i, axis in enumerate(AXES):
        def values(rec, axis=axis):
            return next((rec.estimates[p + axis] for p in DISTURBANCE_ESTIMATES if p + axis in rec.estimates), None)
        unit = "m/s^2" if i < 3 else "rad/s^2"
        rows.append((f"d_{axis} [{unit}]", values, (t0, lumped[:, i])))
    paths.append(_time_plots(records, rows, f"Fig. 8: lumped disturbance estimates ({tag}; ftrasmc's observer, "
                             "ADRC's ESO)", out / "fig8_lumped_disturbance.png", command, marks))
    window = max(1, round(RMS_WINDOW_S / float(np.median(np.diff(t0)))))
    paths.append(_time_plots(
        records, [("|e_p|, RMS [m]", lambda r: _moving_rms(position_error(r), window), None),
                  ("attitude error, RMS [rad]", lambda r: _moving_rms(attitude_error(r), window), None)],
        f"Error against time ({tag}; RMS over {RMS_WINDOW_S:.2f} s, one period of the 1.5 Hz disturbance; log scale)",
        out / "error_vs_time.png", command, marks, log=True))
    return paths


def paper_figures(scenario: Scenario, profile: Profile, controllers: Sequence[str], plant: str, out_dir: str | Path,
                  command: str = "") -> list[Path]:
    """Fly ``scenario`` offline with each controller and write the figures."""
    records = [run_offline(scenario, profile, c, plant).record for c in controllers]
    return write_paper_figures(records, scenario, profile, out_dir, command)
