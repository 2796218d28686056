"""Plots an engineer reads: display units, the commanded speed, the 1 % band.

Every figure is drawn from a `Trace` (SI) and converted here: speed in rpm,
torque in lb-ft, pressures in bar, turbocharger rotors in krpm, power in kW.
Panels for the richer engines appear when the FMU has the outputs (air-fuel
ratio against the smoke limit, manifold pressures, rotor speeds, throttle), so
the same code plots SimplifiedDiesel and the state-based engines.

matplotlib runs on the Agg backend: no display is needed (CI, Dask workers).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
import numpy as np  # noqa: E402

from .metrics import (ISO8528_CLASSES, RECOVERY_BAND_PCT, class_rank, largest_step_per_class, running_mean,  # noqa: E402
                      steps_worse_than_bigger)
from .scenarios.base import Option, afr_limit, reference_text  # noqa: E402
from .spread import unit_prefix  # noqa: E402
from .units import BBL_MIN_PER_M3S, GPM_PER_M3S, PA_PER_BAR, PA_PER_PSI, frequency_hz, nm_to_lbft, rads_to_rpm  # noqa: E402

BAND_COLOR = "#d9e8f5"
METRIC_LABELS = {
    "max_speed_deviation_pct": "max speed deviation [%]",
    "recovery_time_s": "recovery time [s]",
    "min_speed_rpm": "min speed [rpm]",
    "frequency_nadir_hz": "frequency nadir [Hz]",
}
DPI = 120


def _finish(fig, path: Path):
    fig.tight_layout()
    for ax in fig.axes:
        _place_legend(ax)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


#: Where `_place_legend` may put a legend, and the gap it keeps between the legend and the data (axes fraction).
LEGEND_CORNERS = ("upper right", "upper left", "lower right", "lower left")
LEGEND_GAP = 0.02


def _data_lines(ax):
    """(axes, points in ax's axes fraction) of every line drawn against data y on ax or on its twins."""
    twins = [a for a in ax.figure.axes if a.get_position().bounds == ax.get_position().bounds]
    to_frac = ax.transAxes.inverted()
    for a in twins:
        for line in a.lines:
            if line.get_transform() not in (a.transData, a.get_yaxis_transform()) or not line.get_visible():
                continue  # vertical markers span the height whatever the limits
            xy = line.get_xydata()
            if len(xy):
                yield a, to_frac.transform(line.get_transform().transform(xy))


def _place_legend(ax):
    """A legend left at "best" goes to the corner where it covers no curve or, if none is free, to the one
    needing the least extra y range, and that range is stretched so no curve runs under it.

    "best" alone still covers a curve when a panel has no free spot (the exhaust-manifold pressure under
    the pressure legend); this runs after the final layout, when the legend's size on the axes is known."""
    leg = ax.get_legend()
    if leg is None or leg._get_loc() != 0:  # 0 is "best"; a legend placed on purpose stays
        return
    renderer = ax.figure.canvas.get_renderer()
    lines = list(_data_lines(ax))
    best = None
    for corner in LEGEND_CORNERS:
        leg.set_loc(corner)
        (x0, y0), (x1, y1) = ax.transAxes.inverted().transform(leg.get_window_extent(renderer))
        upper = corner.startswith("upper")
        edge = y0 - LEGEND_GAP if upper else y1 + LEGEND_GAP
        limits = {}
        for a, frac in lines:
            # points under the legend's width and inside the axes (a deliberately clipped range stays clipped)
            f = frac[(frac[:, 0] >= x0) & (frac[:, 0] <= x1), 1]
            f = f[(f >= 0) & (f <= 1)]
            if not len(f) or (f.max() < edge if upper else f.min() > edge):
                continue
            lo, hi = a.get_ylim()
            y = lo + (f.max() if upper else f.min()) * (hi - lo)  # ax and its twins share one box
            new = (lo, lo + (y - lo) / edge) if upper else ((y - edge * hi) / (1 - edge), hi)
            was = limits.get(a, new)
            limits[a] = (min(was[0], new[0]), max(was[1], new[1]))
        cost = max([(h - l) / (a.get_ylim()[1] - a.get_ylim()[0]) for a, (l, h) in limits.items()], default=1.0)
        if best is None or cost < best[0]:
            best = (cost, corner, limits)
    _, corner, limits = best
    leg.set_loc(corner)
    for a, lim in limits.items():
        a.set_ylim(*lim)


def _mark_event(ax, case):
    ax.axvline(case.event_time, color="0.5", lw=0.8, ls=":")
    if case.event_end > case.event_time:
        ax.axvline(case.event_end, color="0.5", lw=0.8, ls=":")


def _mark_stall(ax, trace):
    """The stall as a labelled line: a legend entry, unlike a text on the axes, never lands on a curve."""
    if "stalled" in trace and trace["stalled"].any():
        t_stall = trace.time[np.argmax(trace["stalled"] > 0.5)]
        ax.axvline(t_stall, color="red", lw=1.2, label=f"stalled at {t_stall:.2f} s")


def _speed(case):
    """The shaft speed of a case: the FMU's engine_speed, or the machine's when it owns the rotor."""
    return case.trace[getattr(case, "speed_column", "engine_speed")]


def speed_panel(ax, case, to_unit=rads_to_rpm, unit="engine speed [rpm]", label="engine speed"):
    """Actual against commanded, the +-1 % band, and the recovery time marked."""
    tr, s = case.trace, case.summary
    t = tr.time
    speed = _speed(case)
    cmd = to_unit(tr["speed_setpoint"])
    band = cmd * RECOVERY_BAND_PCT / 100.0
    ax.fill_between(t, cmd - band, cmd + band, color=BAND_COLOR, label=f"commanded +-{RECOVERY_BAND_PCT:g} %")
    ax.plot(t, cmd, color="0.3", lw=1, ls="--", label="commanded")
    ax.plot(t, to_unit(speed), color="C0", lw=1.6, label=label)
    _mark_event(ax, case)
    rec = s.get("recovery_time_s")
    if rec is not None:
        t_rec = case.event_time + rec
        ax.axvline(t_rec, color="C2", lw=1, label=f"back within +-{RECOVERY_BAND_PCT:g} % {rec:.2f} s after the "
                                                  f"{case.kind == 'ramp' and 'ramp start' or 'step'}")
    i_min = int(np.argmin(speed))
    ax.plot(t[i_min], to_unit(speed[i_min]), "v", color="C3", ls="", label="minimum")
    _mark_stall(ax, tr)
    ax.set_ylabel(unit)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def _title(case, what):
    return f"{case.fmu.model_identifier} {case.name}: {what}"


def speed_figure(case, path):
    fig, ax = plt.subplots(figsize=(9, 4.5))
    speed_panel(ax, case)
    s = case.summary
    rec = "never" if s["recovery_time_s"] is None else f"{s['recovery_time_s']:.2f} s"
    ax.set_title(_title(case, f"max deviation {s['max_speed_deviation_pct']:.2f} %, "
                              f"recovery to +-{RECOVERY_BAND_PCT:g} % {rec}"))
    ref = reference_text(s.get("reference"))
    if ref:  # in the legend, which is kept off the curves
        ax.get_legend().set_title("dissertation: " + ref, prop={"size": 8})
    ax.set_xlabel("time [s]")
    return _finish(fig, path)


def frequency_figure(case, path):
    """Generator frequency (4-pole: f = rpm / 30) with the nadir and the ISO class reached."""
    fig, ax = plt.subplots(figsize=(9, 4.5))
    speed_panel(ax, case, to_unit=lambda w: frequency_hz(rads_to_rpm(w)), unit="frequency [Hz]",
                label="generator frequency")
    s = case.summary
    band = s.get("iso8528_band_pct")
    if band is not None:  # the class is judged in its own band, not the +-1 % one the recovery line marks
        f_rated = s["rated_frequency_hz"]
        for sign in (-1, 1):
            ax.axhline(f_rated * (1 + sign * band / 100.0), color="C4", lw=0.8, ls="-.",
                       label=f"{s['iso8528_class']} band +-{band:g} %" if sign < 0 else None)
        cls = (f"{s['iso8528_class']} (back within +-{band:g} % "
               f"{s['iso8528_recovery_time_s']:.2f} s after the step)")
    else:
        cls = "no ISO 8528-5 class"
    ax.legend(fontsize=8)
    ax.set_title(_title(case, f"nadir {s['frequency_nadir_hz']:.2f} Hz (dip {s['frequency_dip_pct']:.2f} %), {cls}"))
    ax.set_xlabel("time [s]")
    return _finish(fig, path)


def torque_figure(case, path):
    """Load torque applied and brake torque produced, in lb-ft."""
    tr = case.trace
    fig, ax = plt.subplots(figsize=(9, 4))
    if "electrical_torque" in tr:  # a machine model owns the rotor: its air-gap torque is the load
        ax.plot(tr.time, nm_to_lbft(tr["electrical_torque"]), color="0.3", lw=1.2, ls="--",
                label="machine electrical torque")
    else:
        ax.plot(tr.time, nm_to_lbft(tr["load_torque"]), color="0.3", lw=1.2, ls="--", label="load torque")
    ax.plot(tr.time, nm_to_lbft(tr["brake_torque"]), color="C1", lw=1.6, label="brake torque")
    _mark_event(ax, case)
    ax.set_ylabel("torque [lb-ft]")
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(_title(case, "torque"))
    return _finish(fig, path)


#: AFR panels stop here: with the fuel cut the FMU reports 1000, which would flatten every other value.
AFR_SHOWN_MAX = 100.0


def _extra_panels(case):
    """(title, [(label, x, y)], ylabel, extra) for every group of outputs the FMU has."""
    tr, fmu = case.trace, case.fmu
    units = {n: (fmu.variables[n].unit if n in fmu.variables else None) for n in tr.names}
    t = tr.time
    panels = []
    if "air_fuel_ratio" in tr:
        panels.append(("air-fuel ratio", [(f"AFR (shown up to {AFR_SHOWN_MAX:g}; 1000 with the fuel cut)",
                                            np.minimum(tr["air_fuel_ratio"], AFR_SHOWN_MAX))], "AFR [1]",
                       {"hline": afr_limit(fmu, case.parameters), "shade": "smoke_limited"}))
    pressures = [n for n in tr.names if units.get(n) == "Pa" and fmu.variables[n].causality == "output"]
    if pressures:
        panels.append(("pressures", [(n.replace("_", " "), tr[n] / PA_PER_BAR) for n in pressures],
                       "pressure [bar]", {}))
    rotors = [n for n in tr.names if units.get(n) == "rad/s" and n not in ("engine_speed", "speed_setpoint")
              and fmu.variables[n].causality == "output" and np.any(tr[n] != 0)]
    if rotors:
        panels.append(("rotor speeds", [(n.replace("_", " "), rads_to_rpm(tr[n]) / 1000) for n in rotors],
                       "speed [krpm]", {}))
    if "throttle_position" in tr:
        panels.append(("throttle", [("throttle position", 100 * tr["throttle_position"])], "open [%]", {}))
    if "air_mass_flow" in tr:
        panels.append(("air mass flow", [("air into the cylinders", tr["air_mass_flow"])], "flow [kg/s]", {}))
    fuels = [n for n in tr.names if units.get(n) == "kg/s" and n.startswith("fuel")]
    if fuels:  # GasEngine reports its fuel flow but no limits on it
        panels.append(("fuel against its limits" if len(fuels) > 1 else "fuel", [(n.replace("_", " "), 1000 * tr[n]) for n in fuels],
                       "fuel [g/s]", {"shade": "smoke_limited"}))
    if "governor_output" in tr:
        panels.append(("governor", [("governor output (before dead time)", tr["governor_output"])],
                       "torque demand [pu]", {}))
    if "load_fraction" in tr:
        panels.append(("load fraction", [("brake / max torque", 100 * tr["load_fraction"])], "load [%]", {}))
    if "mechanical_power" in tr:
        panels.append(("power", [("mechanical power", tr["mechanical_power"] / 1000)], "power [kW]", {}))
    return t, panels


def engine_figure(case, path):
    """The engine's other outputs, one panel per group; None if it has none."""
    t, panels = _extra_panels(case)
    if not panels:
        return None
    n = len(panels)
    cols = 2 if n > 2 else 1
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(9 if cols == 1 else 12, 2.6 * rows), sharex=True, squeeze=False)
    for ax, (title, lines, ylabel, extra) in zip(axes.flat, panels):
        for i, (label, y) in enumerate(lines):
            ax.plot(t, y, lw=1.3, color=f"C{i}", label=label)
        if extra.get("hline") is not None:
            ax.axhline(extra["hline"], color="C3", ls="--", lw=1, label="smoke limit (afr_min)")
        shade = extra.get("shade")
        if shade and shade in case.trace:
            on = case.trace[shade] > 0.5
            if on.any():
                ax.fill_between(t, 0, 1, where=on, transform=ax.get_xaxis_transform(), color="C3", alpha=0.12,
                                label=shade.replace("_", " "))
        _mark_event(ax, case)
        ax.set_title(title, fontsize=9)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    for col in range(cols):  # the lowest panel shown in each column carries the time axis
        ax = axes[(n - 1 - col) // cols, col]
        ax.xaxis.set_tick_params(labelbottom=True)
        ax.set_xlabel("time [s]")
    fig.suptitle(_title(case, "engine states"), fontsize=10)
    return _finish(fig, path)


def load_acceptance_figure(case, path):
    """Figures 2-2 and 2-3 of the dissertation, extended: engine speed and load
    against time, then what decides whether the engine takes the load: the
    air-fuel ratio against the smoke limit, the fuel against its smoke limit
    and the turbocharger rotor speeds. For engines with a smoke limit."""

    tr = case.trace
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True,
                             gridspec_kw={"height_ratios": [1.4, 1, 1, 1]})
    ax = axes[0]
    ax.plot(tr.time, rads_to_rpm(tr["engine_speed"]), color="C0", lw=1.6, label="engine speed")
    ax.plot(tr.time, rads_to_rpm(tr["speed_setpoint"]), color="C0", lw=0.8, ls=":", label="commanded speed")
    ax.set_ylabel("engine speed [rpm]", color="C0")
    _mark_stall(ax, tr)
    load = ax.twinx()
    load.plot(tr.time, nm_to_lbft(tr["load_torque"]), color="0.3", lw=1.2, ls="--", label="load torque")
    load.set_ylabel("load torque [lb-ft]")
    lines = ax.get_legend_handles_labels()[0] + load.get_legend_handles_labels()[0]
    ax.legend(lines, [h.get_label() for h in lines], fontsize=8, loc="lower left")
    ax.set_title(_title(case, "load acceptance"))
    on = tr["smoke_limited"] > 0.5
    afr_min = afr_limit(case.fmu, case.parameters)
    afr = axes[1]
    afr.plot(tr.time, np.minimum(tr["air_fuel_ratio"], AFR_SHOWN_MAX), color="C2", lw=1.4, label="air-fuel ratio")
    if afr_min is not None:
        afr.axhline(afr_min, color="C3", ls="--", lw=1, label=f"smoke limit afr_min = {afr_min:g}")
    afr.set_ylabel("AFR [1]")
    fuel = axes[2]
    fuel.plot(tr.time, 1000 * tr["fuel_mass_flow"], color="C1", lw=1.4, label="fuel mass flow")
    fuel.plot(tr.time, 1000 * tr["fuel_limit_smoke"], color="C3", lw=1.0, ls="--",
              label="smoke limit (air mass flow / afr_min)")
    fuel.set_ylabel("fuel [g/s]")
    rotors = axes[3]
    for i, name in enumerate(("turbo_speed", "turbo_speed_lp")):
        if name in tr and np.any(tr[name] != 0):
            label = "high-pressure rotor" if name == "turbo_speed" else "low-pressure rotor"
            rotors.plot(tr.time, rads_to_rpm(tr[name]) / 1000, color=f"C{4 + i}", lw=1.4, label=label)
    rotors.set_ylabel("turbocharger [krpm]")
    rotors.set_xlabel("time [s]")
    for a in axes:
        if on.any():
            a.fill_between(tr.time, 0, 1, where=on, transform=a.get_xaxis_transform(), color="C3", alpha=0.12,
                           label="fuel held at the smoke limit" if a is axes[1] else None)
        _mark_event(a, case)
        a.grid(alpha=0.3)
    for a in axes[1:]:
        a.legend(fontsize=8)
    return _finish(fig, path)


def frac_figure(case, out_dir: Path):
    """Figures 4-16 to 4-18 as one PNG: speeds, gear and throttle, pump flow, impeller torque; and the
    shift in detail (Figure 4-17)."""
    tr, s = case.trace, case.summary
    shift_times = (s["gear_command_s"], s["gear_engaged_s"], s["clutch_closed_s"])
    t = tr.time
    fig, axes = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    ax = axes[0]
    ax.plot(t, rads_to_rpm(tr["speed_setpoint"]), color="0.3", ls="--", lw=1, label="commanded engine speed")
    ax.plot(t, rads_to_rpm(tr["engine_speed"]), color="C0", lw=1.4, label="engine speed")
    ax.plot(t, rads_to_rpm(tr["turbine_speed"]), color="C1", lw=1, label="turbine speed")
    ax.set_ylabel("speed [rpm]")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(f"{case.fmu.model_identifier} + FracDriveline at {s['pressure_psi']:g} psi, gear "
                 f"{s['from_gear']} -> {s['to_gear']}: min {s['min_engine_speed_rpm']:.0f} rpm"
                 + (", STALLED" if s["stalled"] else ""))
    ax = axes[1]
    ax.step(t, tr["gear_command"], where="post", color="0.3", ls="--", label="commanded gear")
    ax.step(t, tr["gear"], where="post", color="C0", label="engaged gear")
    ax.plot(t, tr["lockup_engaged"] * 0.4 + tr["gear"].min() - 0.7, color="C4", lw=1, label="lock-up (high = locked)")
    ax.set_ylabel("gear")
    if "throttle_position" in tr:
        ax3 = ax.twinx()
        ax3.plot(t, 100 * tr["throttle_position"], color="C3", lw=1.2, label="throttle (right)")
        ax3.set_ylabel("throttle open [%]", color="C3")
        ax3.set_ylim(-5, 105)
        ax3.legend(loc="lower right", fontsize=8)
    ax.legend(loc="upper left", fontsize=8)
    ax = axes[2]
    flow = tr["pump_flow_rate"] * GPM_PER_M3S
    ax.plot(t, flow, color="C2", lw=0.8, alpha=0.5, label="pump net discharge")
    revolution = 60.0 / max(float(np.median(rads_to_rpm(tr["pump_speed"]))), 1.0)
    ax.plot(t, running_mean(t, flow, revolution), color="C2", lw=1.6,
            label=f"its mean over a crank revolution ({revolution:.2f} s)")
    ax.set_ylabel("pump flow [gal/min]")
    ax.legend(loc="lower left", fontsize=8)
    ax2 = ax.twinx()
    ax2.plot(t, rads_to_rpm(tr["pump_speed"]), color="C5", lw=0.8, alpha=0.5, label="pump crank speed (right)")
    ax2.set_ylabel("pump speed [rpm]", color="C5")
    ax2.legend(loc="lower right", fontsize=8)
    ax.set_zorder(ax2.get_zorder() + 1)  # the mean flow in front of the crank speed's ripple
    ax.patch.set_visible(False)
    ax = axes[3]
    ax.plot(t, nm_to_lbft(tr["impeller_torque"]), color="C1", lw=0.8, label="impeller torque (engine load)")
    ax.plot(t, nm_to_lbft(tr["brake_torque"]), color="C0", lw=0.8, label="engine brake torque")
    ax.set_ylabel("torque [lb-ft]")
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=8)
    for ax in axes:
        for x in shift_times:
            ax.axvline(x, color="0.6", lw=0.7, ls=":")
        ax.grid(alpha=0.3)
    paths = [_finish(fig, Path(out_dir) / "frac.png")]
    # the shift in detail (Figure 4-17)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    win = (t >= shift_times[0] - 1.0) & (t <= shift_times[2] + 4.0)
    ax.plot(t[win], rads_to_rpm(tr["speed_setpoint"][win]), color="0.3", ls="--", lw=1, label="commanded")
    ax.plot(t[win], rads_to_rpm(tr["engine_speed"][win]), color="C0", lw=1.4, label="engine speed")
    for x, what, style in zip(shift_times, ("gear command", "new gear", "clutch closed"), (":", "-", "-.")):
        ax.axvline(x, color="0.4", lw=0.9, ls=style, label=f"{what} at {x:.2f} s")
    ax.set_ylabel("engine speed [rpm]")
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{case.fmu.model_identifier} at {s['pressure_psi']:g} psi: the shift (Figure 4-17)")
    paths.append(_finish(fig, Path(out_dir) / "shift.png"))
    return paths


#: What each support's panel draws: (trace column, label, factor from SI, y label); a second y label
#: puts its lines on a twin axis.
SUPPORT_SIGNALS = {
    "turbo-assist": ([("turbo_assist_power", "electrical power commanded", 1e-3),
                      ("turbo_assist_shaft_power", "shaft power into the rotor", 1e-3)], "turbo assist [kW]",
                     [("turbo_speed", "high-pressure rotor speed (right)", 30 / math.pi / 1000),
                      ("turbo_assist_speed_limit", "the assist's speed limit (right)", 30 / math.pi / 1000)],
                     "rotor [krpm]"),
    "air-assist": ([("air_tank_pressure", "tank pressure (absolute)", 1 / PA_PER_BAR)], "tank [bar]",
                   [("air_assist_mass_flow", "air into the intake manifold (right)", 1.0)], "air flow [kg/s]"),
    "relief": ([("relief_flow_rate", "relief flow back to the suction", GPM_PER_M3S),
                ("well_flow_rate", "flow to the well", GPM_PER_M3S)], "flow [gal/min]", [], ""),
}


def _support_lines(ax, tr, lines, ylabel, first_color=0):
    for i, (name, label, factor) in enumerate(lines):
        if name in tr:
            ax.plot(tr.time, tr[name] * factor, color=f"C{first_color + i}", lw=1.3, label=label)
    ax.set_ylabel(ylabel)


def support_figure(case, path: Path):
    """`frac-support`: engine speed against its command, the throttle, and the support's own signal
    (assist power, tank pressure, relief flow), around the shift with the support's on and off marked."""
    tr, s = case.trace, case.summary
    signals = SUPPORT_SIGNALS.get(s["support"])
    fig, axes = plt.subplots(2 + bool(signals), 1, figsize=(10, 8 if signals else 5.5), sharex=True)
    ax = axes[0]
    ax.plot(tr.time, rads_to_rpm(tr["speed_setpoint"]), color="0.3", ls="--", lw=1, label="commanded")
    ax.plot(tr.time, rads_to_rpm(tr["engine_speed"]), color="C0", lw=1.5, label="engine speed")
    _mark_stall(ax, tr)
    ax.set_ylabel("engine speed [rpm]")
    ax.legend(fontsize=8, loc="lower left")
    size = "" if s["support_size"] is None else f" {s['support_size']:g} {s['support_size_unit']}"
    ax.set_title(f"{case.fmu.model_identifier} at {s['pressure_psi']:g} psi, gear {s['from_gear']} -> "
                 f"{s['to_gear']}, support {s['support']}{size}: "
                 + (f"STALLED at {s['stalled_at_s']:.2f} s" if s["stalled"] else
                    "upshift completed" if s["completed"] else "pump speed NOT held"), fontsize=10)
    ax = axes[1]
    if "throttle_position" in tr:
        ax.plot(tr.time, 100 * tr["throttle_position"], color="C3", lw=1.3, label="throttle position")
    ax.plot(tr.time, 100 * tr["load_fraction"], color="C1", lw=1.0, label="load fraction")
    ax.set_ylabel("throttle, load [%]")
    ax.legend(fontsize=8, loc="lower left")
    if signals:  # one legend for both y axes, placed off the curves of both
        left, left_label, right, right_label = signals
        _support_lines(axes[2], tr, left, left_label)
        if right:
            twin = axes[2].twinx()
            _support_lines(twin, tr, right, right_label, first_color=len(left))
            axes[2].legend(handles=axes[2].lines + twin.lines, fontsize=8)
        else:
            axes[2].legend(fontsize=8)
    t0 = min(s["gear_command_s"], s["support_on_s"] or s["gear_command_s"]) - 2.0
    for ax in axes:
        for x in (s["gear_command_s"], s["gear_engaged_s"], s["clutch_closed_s"]):
            ax.axvline(x, color="0.6", lw=0.7, ls=":")
        if s["support_on_s"] is not None:
            ax.axvspan(s["support_on_s"], s["support_off_s"], color="C2", alpha=0.1)
        ax.grid(alpha=0.3)
    axes[0].set_xlim(t0, tr.time[-1])
    axes[-1].set_xlabel("time [s] (dotted: gear command, new gear, clutch closed; green: support on)")
    return _finish(fig, path)


def case_figures(case, out_dir: Path) -> list[Path]:
    """Every PNG of one case: speed (or frequency), torque, engine states; a fleet's one figure."""
    out_dir = Path(out_dir)
    if case.kind == "fleet":
        return [fleet_figure(case, out_dir / "fleet.png")]
    if case.kind == "spread":
        return [spread_figure(case, out_dir / "spread.png")]
    paths = [speed_figure(case, out_dir / "speed.png"), torque_figure(case, out_dir / "torque.png")]
    if case.kind == "ramp" and "smoke_limited" in case.trace and "fuel_limit_smoke" in case.trace:
        paths.append(load_acceptance_figure(case, out_dir / "load_acceptance.png"))
    if case.kind in ("genset", "microgrid"):
        paths.append(frequency_figure(case, out_dir / "frequency.png"))
    if case.kind == "microgrid":
        paths.append(grid_figure(case, out_dir / "grid.png"))
    if case.kind == "frac":
        paths.extend(frac_figure(case, out_dir))

    extra = engine_figure(case, out_dir / "engine.png")
    if extra:
        paths.append(extra)
    return paths


#: Speed curves closer than this everywhere are drawn on top of each other.
SAME_CURVE_RPM = 0.05


def overlay_figure(cases, path: Path, title: str):
    """Several ramps on one time axis from their ramp start (the layout of Figure 2-4)."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    drawn = []  # (name, time from the ramp start, speed [rpm]) of the curves already on the axes
    for i, c in enumerate(cases):
        t = c.trace.time - c.event_time
        rpm = rads_to_rpm(c.trace["engine_speed"])
        # a linear model's speed dip does not depend on the load level: say which curves hide each other
        same = [name for name, t0, rpm0 in drawn
                if np.allclose(np.interp(t, t0, rpm0), rpm, rtol=0, atol=SAME_CURVE_RPM)]
        drawn.append((c.name, t, rpm))
        ax1.plot(t, rpm, color=f"C{i}", lw=1.4,
                 label=f"{c.name}: {c.summary['max_speed_deviation_pct']:.2f} %, "
                       f"{'never' if c.summary['recovery_time_s'] is None else format(c.summary['recovery_time_s'], '.2f') + ' s'}"
                       + (f" (on top of {', '.join(same)}: the same curve)" if same else ""))
        ax2.plot(t, nm_to_lbft(c.trace["load_torque"]), color=f"C{i}", ls="--", lw=1)
        ax2.plot(t, nm_to_lbft(c.trace["brake_torque"]), color=f"C{i}", lw=1.4)
    cmd = rads_to_rpm(cases[0].trace["speed_setpoint"][-1])
    ax1.axhspan(cmd * (1 - RECOVERY_BAND_PCT / 100), cmd * (1 + RECOVERY_BAND_PCT / 100), color=BAND_COLOR)
    ax1.axhline(cmd, color="0.3", ls="--", lw=1)
    ax1.set_ylabel("engine speed [rpm]")
    ax1.legend(fontsize=8, loc="lower right")
    ax1.grid(alpha=0.3)
    ax1.set_title(f"{title} ({cases[0].fmu.model_identifier}): speed and torque from the ramp start")
    ax2.set_ylabel("torque [lb-ft] (dashed: load)")
    ax2.set_xlabel("time from ramp start [s]")
    ax2.grid(alpha=0.3)
    return _finish(fig, path)


def sweep_figure(rows: list[dict], keys: list[str], path: Path, metric: str = "max_speed_deviation_pct",
                 options: Sequence[Option] = ()):
    """One grid dimension: metric against it; two: a map of the metric with stalls marked.

    More dimensions: one map per value of the third and further ones would
    be unreadable; cases are plotted against their index instead. A sweep of
    load steps (rows with an ``iso8528_class``) over one dimension draws the
    class chart instead (`class_figure`).
    """
    if len(keys) == 1 and any("iso8528_class" in r for r in rows):
        label = rows[0].get("engine") or "sweep"
        return class_figure({label: rows}, path, x_field=keys[0], title=f"sweep over {keys[0]}")
    def num(x):
        try:
            return float(x)
        except (TypeError, ValueError):
            return math.nan

    vals = np.array([num(r.get(metric)) for r in rows])
    stalled = np.array([bool(r.get("stalled")) for r in rows])
    failed = np.array([bool(r.get("error")) for r in rows])
    label = METRIC_LABELS.get(metric, metric.replace("_", " "))
    if len(keys) == 1:
        fig, ax = plt.subplots(figsize=(8, 4.5))
        xs = [r[keys[0]] for r in rows]
        numeric = all(not math.isnan(num(x)) for x in xs)
        x = np.array([num(v) for v in xs]) if numeric else np.arange(len(xs))
        order = np.argsort(x)
        ax.plot(x[order], vals[order], "o-", color="C0", label=label)
        if "recovery_time_s" in rows[0] and metric != "recovery_time_s":
            ax2 = ax.twinx()
            rec = np.array([num(r.get("recovery_time_s")) for r in rows])
            ax2.plot(x[order], rec[order], "s--", color="C2", label="recovery time [s]")
            ax2.set_ylabel("recovery time [s]", color="C2")
        if stalled.any():
            ax.plot(x[stalled], vals[stalled], "x", color="red", ms=12, mew=2, label="stalled")
        if not numeric:
            ax.set_xticks(x, xs)
        ax.set_xlabel(option_label(keys[0], options))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    else:
        kx, ky = keys[0], keys[1]
        xs = sorted({r[kx] for r in rows}, key=lambda v: (math.isnan(num(v)), num(v), str(v)))
        ys = sorted({r[ky] for r in rows}, key=lambda v: (math.isnan(num(v)), num(v), str(v)))
        grid = np.full((len(ys), len(xs)), np.nan)
        mark = np.zeros_like(grid, dtype=bool)
        for r, v, s in zip(rows, vals, stalled):
            i, j = ys.index(r[ky]), xs.index(r[kx])
            if math.isnan(grid[i, j]) or v > grid[i, j]:  # several cases per cell (more dims): the worst
                grid[i, j] = v
            mark[i, j] |= s
        fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(xs), 1.6 + 0.9 * len(ys)))
        # a stall's 100 % would squeeze every other cell into one colour: stalls get their own
        grid[mark] = np.nan
        im = ax.imshow(grid, origin="lower", cmap="viridis", aspect="auto")
        for i, j in zip(*np.nonzero(mark)):
            ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, color=REGIME_COLORS["stall"], alpha=0.85))
        fig.colorbar(im, ax=ax, label=label)
        for i in range(len(ys)):
            for j in range(len(xs)):
                text = "stall" if mark[i, j] else ("" if math.isnan(grid[i, j]) else f"{grid[i, j]:.2f}")
                bright = not math.isnan(grid[i, j]) and im.norm(grid[i, j]) > 0.6
                color = "white" if mark[i, j] else ("black" if bright else "white")
                ax.text(j, i, text, ha="center", va="center", color=color, fontsize=9,
                        fontweight="bold" if mark[i, j] else None)
        ax.set_xticks(range(len(xs)), [str(v) for v in xs])
        ax.set_yticks(range(len(ys)), [str(v) for v in ys])
        ax.set_xlabel(option_label(kx, options))
        ax.set_ylabel(option_label(ky, options))
    if failed.any():
        fig.text(0.01, 0.01, f"{failed.sum()} case(s) failed: see sweep.csv", color="red", fontsize=8)
    ax.set_title(f"sweep: {label}", fontsize=10)
    return _finish(fig, path)


#: Colours of the outcome classes of `metrics.limit_summary`.
REGIME_COLORS = {"clear": "#4c9f70", "throttle-saturated": "#8e6fbf", "smoke-limited": "#e0a030",
                 "stall": "#c0392b"}


def option_label(key: str, options: Sequence[Option] = ()) -> str:
    """An axis label for a sweep key: the option's own words and unit ("ramp rate [lb-ft/s]") from the
    scenario's option table `options`; an FMU parameter says so; otherwise the key itself."""
    if key.startswith("param."):
        return f"{key[len('param.'):]} (FMU parameter)"
    for o in options:
        if o.name == key:
            text = o.help
            return text[:text.index("]") + 1] if "[" in text and "]" in text else text.split(" (")[0]
    return key


def regimes_figure(rows: list[dict], keys: list[str], path: Path, title: str = "outcome of each case",
                   options: Sequence[Option] = ()):
    """A map of outcomes over two grid dimensions: clear, limit-bound but
    recovered, or stalled, with the speed deviation written in each cell."""
    kx, ky = keys[0], keys[1]

    def order(v):
        try:
            return (0, float(v), "")
        except (TypeError, ValueError):
            return (1, 0.0, str(v))

    xs = sorted({r[kx] for r in rows}, key=order)
    ys = sorted({r[ky] for r in rows}, key=order)
    fig, ax = plt.subplots(figsize=(2.0 + 1.4 * len(xs), 1.8 + 0.8 * len(ys)))
    seen = {}
    for r in rows:
        i, j = ys.index(r[ky]), xs.index(r[kx])
        regime = r.get("regime") or ("error" if r.get("error") else "clear")
        color = REGIME_COLORS.get(regime, "#999999")
        ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, color=color, alpha=0.85))
        dev = r.get("max_speed_deviation_pct")
        text = "stall" if regime == "stall" else (f"{dev:.1f} %" if isinstance(dev, float) else "?")
        ax.text(j, i, text, ha="center", va="center", fontsize=9, color="white", fontweight="bold")
        seen[regime] = color
    ax.set_xlim(-0.5, len(xs) - 0.5)
    ax.set_ylim(-0.5, len(ys) - 0.5)
    ax.set_xticks(range(len(xs)), [str(v) for v in xs])
    ax.set_yticks(range(len(ys)), [str(v) for v in ys])
    ax.set_xlabel(option_label(kx, options))
    ax.set_ylabel(option_label(ky, options))
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in seen.values()]
    ax.legend(handles, list(seen), fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"{title} (cell text: max speed deviation)", fontsize=10)
    return _finish(fig, path)


#: Colours of the ISO 8528-5 classes (None: no class).
CLASS_COLORS = {"G3": "#2e8b57", "G2": "#9acd32", "G1": "#e0a030", None: "#c0392b"}


def _event_panel(ax, case, ylabel: str, *, xlabel: str | None = None, legend_size: float = 8, loc: str = "best"):
    """A time panel's furniture: the event's line, the labels, the legend and the grid."""
    _mark_event(ax, case)
    ax.set_ylabel(ylabel)
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.legend(fontsize=legend_size, loc=loc)
    ax.grid(alpha=0.3)


def grid_figure(case, path: Path):
    """The island as the power-system model saw it: frequency with the ISO 8528-5 limits, voltages, powers."""
    tr, s = case.trace, case.summary
    t = tr.time
    f_rated = s["rated_frequency_hz"]
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(9, 8.5), sharex=True)
    ax1.plot(t, tr["frequency_hz"], color="C0", lw=1.6, label="machine frequency (ANDES)")
    for cls in ISO8528_CLASSES:
        color = CLASS_COLORS[cls.name]
        ax1.axhline(f_rated * (1 - cls.dip_pct / 100), color=color, ls="--", lw=1,
                    label=f"{cls.name}: dip {cls.dip_pct:g} %, back in +-{cls.band_pct:g} % within {cls.recovery_s:g} s")
        ax1.fill_between([case.event_time, case.event_time + cls.recovery_s], f_rated * (1 - cls.band_pct / 100),
                         f_rated * (1 + cls.band_pct / 100), color=color, alpha=0.12)
    _mark_event(ax1, case)
    ax1.set_ylabel("frequency [Hz]")
    ax1.set_title(_title(case, f"nadir {s['frequency_nadir_hz']:.2f} Hz, "
                              f"{s['iso8528_class'] or 'no ISO 8528-5 class'} "
                              f"({s['machine_mva']:.2f} MVA, H {s['inertia_h_s']:.2f} s)"))
    ax1.legend(fontsize=7, loc="lower right")
    ax1.grid(alpha=0.3)
    ax2.plot(t, tr["terminal_voltage_pu"], color="C1", lw=1.4, label="alternator terminal")
    ax2.plot(t, tr["load_voltage_pu"], color="C4", lw=1.2, ls="--", label="load switchboard")
    _event_panel(ax2, case, "voltage [pu]")
    ax3.plot(t, tr["load_power_w"] / 1000, color="0.3", lw=1.2, ls="--", label="load (constant power)")
    ax3.plot(t, tr["electrical_power_w"] / 1000, color="C0", lw=1.2, label="alternator electrical power")
    if "mechanical_power" in tr:
        ax3.plot(t, tr["mechanical_power"] / 1000, color="C1", lw=1.4, label="engine mechanical power")
    _event_panel(ax3, case, "power [kW]", xlabel="time [s]")
    return _finish(fig, path)


def fleet_figure(case, path: Path):
    """Several gensets on one island: the frequency with the ISO 8528-5 class's band, each unit's
    mechanical power stacked against the load, and each unit's load fraction."""
    tr, s = case.trace, case.summary
    t = tr.time
    units = s["units"]
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    ax1.plot(t, tr["frequency_hz"], color="C0", lw=1.6, label="island frequency (centre of inertia)")
    band = s.get("iso8528_band_pct")
    if band is not None:
        for sign in (-1, 1):
            ax1.axhline(s["rated_frequency_hz"] * (1 + sign * band / 100.0), color="C4", lw=0.8, ls="-.",
                        label=f"{s['iso8528_class']} band +-{band:g} %" if sign < 0 else None)
    ax1.set_title(f"{len(units)} gensets, {s['sharing']} sharing: nadir {s['frequency_nadir_hz']:.2f} Hz, "
                  f"final {s['final_frequency_hz']:.3f} Hz, {s['iso8528_class'] or 'no ISO 8528-5 class'}",
                  fontsize=10)
    _event_panel(ax1, case, "frequency [Hz]")
    powers = [tr[f"u{i + 1}.mechanical_power"] / 1000 for i in range(len(units))]
    labels = [f"unit {i + 1}: {u['engine']} ({u['rated_power_kw']:.0f} kW, droop {u['droop']:g})"
              for i, u in enumerate(units)]
    ax2.stackplot(t, *powers, labels=labels, alpha=0.7)
    ax2.plot(t, tr["load_power_w"] / 1000, color="0.2", lw=1.2, ls="--", label="load (constant power)")
    _event_panel(ax2, case, "mechanical power [kW]", legend_size=7, loc="lower right")
    for i, u in enumerate(units):
        ax3.plot(t, tr[f"u{i + 1}.mechanical_power"] / (u["rated_power_kw"] * 1000), lw=1.3, label=labels[i])
    _event_panel(ax3, case, "load fraction [1]", xlabel="time [s]", legend_size=7)
    return _finish(fig, path)


def spread_figure(case, path: Path):
    """A frac spread through its stage: the well rate against its setpoint, the discharge pressure,
    each unit's engine speed and command, each unit's load fraction and gear."""
    tr, s = case.trace, case.summary
    t = tr.time
    fig, (ax1, ax2, ax3, ax4) = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    ax1.plot(t, tr["manifold.total_pump_flow"] * BBL_MIN_PER_M3S, color="C2", lw=0.7, alpha=0.5,
             label="sum of the pump flows")
    ax1.plot(t, tr["manifold.well_flow_rate"] * BBL_MIN_PER_M3S, color="C0", lw=1.5, label="well rate")
    ax1.plot(t, tr["rate_setpoint"] * BBL_MIN_PER_M3S, color="0.3", ls="--", lw=1, label="rate setpoint")
    held = "rate held" if s["rate_held"] else f"rate NOT held ({s['rate_lost_bbl_min']:.1f} bbl/min lost)"
    ax1.set_title(f"{s['units_count']} units ({'/'.join(s['engine_mix'])}) at {s['pressure_psi']:g} psi, gear "
                  f"{s['from_gear']} -> {s['to_gear']}: {held}"
                  + (f", units {s['stalled_units']} stalled" if s["stalled_units"] else ""), fontsize=10)
    _event_panel(ax1, case, "rate [bbl/min]", legend_size=7)
    ax2.plot(t, tr["manifold.discharge_pressure"] / PA_PER_PSI, color="C3", lw=1.2, label="discharge pressure")
    _event_panel(ax2, case, "pressure [psi]", legend_size=7)
    for u in s["units"]:
        p = unit_prefix(u["unit"])
        label = f"unit {u['unit']} ({u['engine']})" + (", tripped" if u["tripped"] else "") + \
            (", stalled" if u["stalled"] else "")
        line, = ax3.plot(t, rads_to_rpm(tr[p + "engine_speed"]), lw=1.2, label=label)
        ax3.plot(t, rads_to_rpm(tr[p + "speed_command"]), lw=0.8, ls="--", color=line.get_color())
        ax4.plot(t, tr[p + "load_fraction"], lw=1.1, color=line.get_color(), label=f"unit {u['unit']}")
    ax3.plot([], [], color="0.3", ls="--", lw=0.8, label="commanded (dashed)")
    _event_panel(ax3, case, "engine speed [rpm]", legend_size=7)
    ax5 = ax4.twinx()
    ax5.step(t, tr[unit_prefix(1) + "gear"], where="post", color="0.3", lw=1, label="unit 1 engaged gear (right)")
    ax5.set_ylabel("gear")
    ax5.legend(loc="lower right", fontsize=7)
    _event_panel(ax4, case, "load fraction [1]", xlabel="time [s]", legend_size=7, loc="lower left")
    return _finish(fig, path)


def _num(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def class_figure(series: dict, path: Path, x_field: str = "step_pct_of_rated", title: str = ""):
    """Load step against the ISO 8528-5 class reached, one line per engine (`series`: label -> sweep rows).

    Top: the frequency dip of each step against the classes' dip limits;
    bottom: the class reached, with the largest step that reaches each class
    (and every smaller step too) in the legend. Stalls are crosses; failed
    cases are left out.
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9.5, 7.5), sharex=True,
                                   gridspec_kw={"height_ratios": [3, 2]})
    xlabel = {"step_pct_of_rated": "load step [% of the engine's rated power]", "to-kw": "load after the step [kW]",
              "to_kw": "load after the step [kW]", "step_kw": "load step [kW]"}.get(x_field, x_field)
    # a stall drops the frequency towards zero: keep the scale on the classes' limits
    top = 2.0 * ISO8528_CLASSES[-1].dip_pct
    for i, (label, rows) in enumerate(series.items()):
        ok = [r for r in rows if not r.get("error")]
        ok.sort(key=lambda r: _num(r.get(x_field)))
        if not ok:
            continue
        x = np.array([_num(r.get(x_field)) for r in ok])
        dip = np.array([_num(r.get("frequency_dip_pct")) for r in ok])
        classes = [r.get("iso8528_class") or None for r in ok]
        stalled = np.array([bool(r.get("stalled")) for r in ok])
        largest = largest_step_per_class(x, classes)
        text = ", ".join(f"{c} <= {v:.3g}" if v is not None else f"{c}: none" for c, v in largest.items())
        worse = steps_worse_than_bigger(x, classes)
        if worse:
            text += f" (but worse at {', '.join(f'{w:.3g}' for w in worse)})"
        color = f"C{i}"
        ax1.plot(x, dip, "-", color=color, lw=1.4, label=label)
        ax1.scatter(x, dip, c=[CLASS_COLORS[c] for c in classes], edgecolors=color, s=45, zorder=3)
        if stalled.any():  # a stall's dip is far off scale: drawn at the top edge
            ax1.plot(x[stalled], np.minimum(dip[stalled], top), "x", color="red", ms=11, mew=2, clip_on=False,
                     zorder=4)
        ax2.plot(x, [class_rank(c) + 0.05 * (i - 1) for c in classes], "-o", color=color, lw=1.4,
                 label=f"{label}: {text}")
    for cls in ISO8528_CLASSES:
        ax1.axhline(cls.dip_pct, color=CLASS_COLORS[cls.name], ls="--", lw=1, label=f"{cls.name} dip limit")
    if ax1.get_ylim()[1] > top:
        ax1.set_ylim(0, top)
        ax1.text(0.99, 0.98, f"dips beyond {top:g} % off scale", transform=ax1.transAxes, ha="right", va="top",
                 fontsize=8, color="0.3")
    ax1.set_ylabel("frequency dip [%]")
    ax1.grid(alpha=0.3)
    # what the markers mean: their fill is the class reached, a red x a stall
    marks = [Line2D([], [], ls="", marker="o", markerfacecolor=CLASS_COLORS[c], markeredgecolor="0.4",
                    label=f"marker: {c or 'no class'}") for c in ("G3", "G2", "G1", None)]
    marks.append(Line2D([], [], ls="", marker="x", color="red", mew=2, label="stalled (at the top edge)"))
    handles, _ = ax1.get_legend_handles_labels()
    ax1.legend(handles=handles + marks, fontsize=7, loc="upper left", ncol=2)
    ax1.set_title(f"ISO 8528-5 class against load step{': ' + title if title else ''}", fontsize=10)
    ax2.set_yticks([0, 1, 2, 3], ["none", "G1", "G2", "G3"])
    ax2.set_ylim(-0.4, 3.4)
    ax2.set_ylabel("class reached")
    ax2.set_xlabel(xlabel)
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7, loc="lower left", title="largest step per class", title_fontsize=7)
    return _finish(fig, path)


def series_figure(engines: list[dict], path: Path):
    """Load acceptance against engine size (`spool run engine-series`): for each ISO 8528-5 class the
    largest load step from no load that stays in it, in % of the rating (top) and in kW (bottom),
    against the rated power. An engine with no step in a class is drawn at zero, hollow."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8.5, 7), sharex=True)
    sized = sorted((e for e in engines if "largest_step_pct" in e), key=lambda e: e["power_kw"])
    kw = np.array([e["power_kw"] for e in sized])
    for cls in ("G3", "G2", "G1"):
        pct = np.array([_num(e["largest_step_pct"].get(cls)) for e in sized])
        none = np.isnan(pct)
        color = CLASS_COLORS[cls]
        for ax, y in ((ax1, pct), (ax2, pct / 100.0 * kw)):
            ax.plot(kw, np.where(none, 0.0, y), "-o", color=color, lw=1.6, label=f"{cls}")
            if none.any():
                ax.plot(kw[none], np.zeros(none.sum()), "o", mfc="white", color=color, ms=9)
    for e in sized:
        ax1.annotate(f"{e['displacement_l']:g} L\n{e['bmep_bar']:.1f} bar", (e["power_kw"], 0), textcoords="offset points",
                     xytext=(0, -26), ha="center", fontsize=7, color="0.35", annotation_clip=False)
    ax1.set_ylabel("largest step [% of rated power]")
    ax1.set_title("load acceptance from no load of engines sized by the chapter 5 method "
                  "(one stage, genset H 0.9 s)", fontsize=10)
    ax2.set_ylabel("largest step [kW]")
    ax2.set_xlabel("rated power [kW]")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(title="ISO 8528-5 class", fontsize=8, title_fontsize=8)
    ax1.set_ylim(bottom=0)
    ax2.set_ylim(bottom=0)
    return _finish(fig, path)


def tornado_figure(rows: list[dict], metric: str, rel: float, path: Path, title: str = ""):
    """One bar per parameter from the metric at -rel to the metric at +rel, around the nominal run's,
    widest on top; an end where the outcome flips (a stall appears or goes: the row's ``flip_low`` and
    ``flip_high``) is marked and named."""
    label = METRIC_LABELS.get(metric, metric.replace("_", " "))
    nominal = rows[0][f"{metric}_nominal"]

    def value(r, end):
        v = r[f"{metric}_{end}"]
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan

    def width(r):
        w = abs(value(r, "high") - value(r, "low"))
        return -1.0 if math.isnan(w) else w

    order = sorted(rows, key=width)
    fig, ax = plt.subplots(figsize=(10, 2.4 + 0.5 * len(order)))
    base = float(nominal) if isinstance(nominal, (int, float)) else 0.0
    for y, r in enumerate(order):
        for end, color, sign in (("low", "#4c72b0", "-"), ("high", "#dd8452", "+")):
            v = value(r, end)
            stalled = r[f"stalled_{end}"]
            if math.isnan(v):
                ax.text(base, y, f" {sign}{100 * rel:g} %: {'stalled' if stalled else 'no value'}",
                        va="center", ha="left" if end == "high" else "right", fontsize=8, color="#c0392b")
                continue
            ax.barh(y, v - base, left=base, color=color, height=0.6,
                    label=f"parameter {sign}{100 * rel:g} %" if y == 0 else None)
            if r[f"flip_{end}"]:
                ax.text(v, y, f" {r[f'flip_{end}']}", va="center", fontsize=8, color="#c0392b")
    ax.axvline(base, color="k", lw=1, label=f"nominal run ({base:.4g})")
    ax.set_yticks(range(len(order)))
    ax.set_yticklabels([f"{r['parameter']} ({r['nominal']:.4g})" for r in order])
    ax.set_xlabel(label)
    ax.set_ylabel("parameter (nominal)")
    ax.set_title(title or f"{label} against each parameter at +-{100 * rel:g} %")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return _finish(fig, path)


def support_study_figure(panels: list[dict], path: Path, baseline_rpm: float | None = None, title: str = ""):
    """One column per transient support (`panels`: each a dict of `title`, `xlabel`, `key` (the size in
    the rows), `rows` (frac-support rows), `used` and `used_label` (the field of what it used and its axis
    label), `smallest` (the smallest size that completes, or None), `log_x`). Top: the lowest engine speed
    after the gear command against the size, completed upshifts green, the others red crosses, and the
    highest (an overspeed); middle: when the support went off and when the engine stalled, which shows why
    a size fails; bottom: what it used."""
    fig, axes = plt.subplots(3, len(panels), figsize=(4.6 * len(panels), 9.5), sharex="col", squeeze=False)
    for col, p in enumerate(panels):
        rows = sorted((r for r in p["rows"] if not r.get("error")), key=lambda r: _num(r.get(p["key"])))
        x = np.array([_num(r.get(p["key"])) for r in rows])
        rpm = np.array([_num(r.get("min_engine_speed_after_shift_rpm")) for r in rows])
        done = np.array([bool(r.get("completed")) for r in rows], dtype=bool)
        since = {f: np.array([_num(r.get(f)) - _num(r.get("gear_command_s")) for r in rows])
                 for f in ("support_off_s", "stalled_at_s")}
        top, mid, bottom = axes[:, col]
        top.plot(x, rpm, "-", color="0.5", lw=1)
        top.plot(x[done], rpm[done], "o", color=CLASS_COLORS["G3"], label="lowest: upshift completed")
        top.plot(x[~done], rpm[~done], "x", color="red", ms=9, mew=2, label="lowest: stalled or pump speed lost")
        top.plot(x, [_num(r.get("max_engine_speed_after_shift_rpm")) for r in rows], "^", color="C1", ms=5,
                 label="highest")
        top.axhline(_num(rows[0].get("commanded_rpm_after_shift")), color="0.3", ls=":", lw=1,
                    label="commanded after the cut")
        if baseline_rpm is not None:
            top.axhline(baseline_rpm, color="0.3", ls="--", lw=1, label=f"no support ({baseline_rpm:.0f} rpm)")
        top.set_ylim(-100, 2500)
        mid.plot(x, since["support_off_s"], "-", color="C2", lw=1.4, label="support goes off")
        mid.plot(x, since["stalled_at_s"], "x", color="red", ms=9, mew=2, label="engine stalls")
        mid.set_ylim(bottom=0)
        bottom.plot(x, [_num(r.get(p["used"])) for r in rows], "o-", color="C0", lw=1.2)
        for ax in (top, mid, bottom):
            if p["smallest"] is not None:
                ax.axvline(p["smallest"], color=CLASS_COLORS["G3"], lw=1.2,
                           label=f"smallest that completes: {p['smallest']:.3g}" if ax is top else None)
            ax.grid(alpha=0.3)
        if p.get("log_x"):
            bottom.set_xscale("log")
        top.set_title(p["title"] + ("" if p["smallest"] is not None else ": none completes"), fontsize=10)
        top.set_ylabel("engine speed after the gear command [rpm]", fontsize=8)
        top.legend(fontsize=7)
        mid.set_ylabel("time from the gear command [s]", fontsize=8)
        mid.legend(fontsize=7)
        bottom.set_ylabel(p["used_label"], fontsize=8)
        bottom.set_xlabel(p["xlabel"], fontsize=8)
    if title:
        fig.suptitle(title, fontsize=11)
    return _finish(fig, path)
