"""`spool run frac-shift`: an engine FMU driving FracDriveline through an upshift (dissertation section 4.3).

The master couples two FMUs with the pieces of `spool.cosim` (`Fmu`,
`Instance`, `TimeGrid`): every communication step it hands the engine's
``engine_speed`` to the driveline's ``engine_speed`` and the driveline's
``impeller_torque`` to the engine's ``load_torque`` (Jacobi: both FMUs step
from the outputs of the step before), and sets the engine's commanded speed
and the driveline's gear command from the shift schedule.

Schedule (Figures 4-16 to 4-18; times from ``frac_section_4_3`` of the
dissertation's data): the commanded speed is held, then ramped to 1950 rpm to
raise the pump rate; at 31.0 s the next gear is commanded (the converter
unlocks), at 31.5 s the new gear engages and the commanded speed is cut by the
ratio of the two gears, so that the pump speed before and after the shift is
the same; at 32.0 s the lock-up clutch closes.

Coupled steady start: the engine's steady state depends on its load torque and
the driveline's on the engine speed (an algebraic loop through the initial
unknowns). The master starts them as a loop-solving host does
(`spool.cosim.coupled_start`): both in initialization mode, where their
outputs are their steady starts, it passes the engine speed to the driveline
and the impeller torque to the engine until neither moves, then both exit
(two rounds: an isochronous engine's steady speed does not depend on its load,
as its InitialUnknowns declare).

Gears: the pump load on the engine with the clutch locked is
(discharge - suction) V_rev / (2 pi n_red G). The upshift is the highest one
whose new gear keeps that load within 85 % of the 2500 hp diesel's rated
torque (9370 N.m at 1900 rpm) and within 2500 hp at the cut speed: with the
default 4 in quintuplex this is 7th -> 8th at 3000 psi (3150 lb-ft after the
shift: the pump runs at its top rate, 16 bbl/min) and 3rd -> 4th at 12000 psi
(5720 lb-ft, about 2100 hp: only the low gears carry 12000 psi).
``--from-gear`` overrides it.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from .cosim import ENGINE_FMUS, Connection, FmuError, Instance, TimeGrid, Trace, coupled_start, exchange
from .scenarios import CASE_FIGURES, SCENARIOS, Case, Option, Scenario, _case_summary, open_engine
from .units import PA_PER_PSI, nm_to_lbft, rads_to_rpm, rpm_to_rads

#: Section 4.3 (``frac_section_4_3`` in the dissertation's data tables).
MAX_RPM = 1950.0
GEAR_COMMAND_S = 31.0
GEAR_ENGAGED_S = 31.5
CLUTCH_CLOSED_S = 32.0

#: The 2500 hp diesel's rated torque (2500 hp at 1900 rpm), N.m: the yardstick of the gear choice.
RATED_TORQUE_NM = 2500 * 745.6998715822702 / rpm_to_rads(1900.0)
RATED_POWER_W = 2500 * 745.6998715822702
LOAD_LIMIT = 0.85
#: Pump speed held: the mean after the shift within this much of the mean before it.
PUMP_HOLD_PCT = 3.0
GPM_PER_M3S = 60.0 / 3.785411784e-3


def _param(fmu, name, parameters):
    return float(parameters.get(name, fmu.variables[name].start))


def pump_load_nm(drv, gear: int, dp_pa: float, parameters=None) -> float:
    """Mean pump load at the engine with the clutch locked, N.m (no compressibility loss)."""
    parameters = parameters or {}
    d, stroke = _param(drv, "plunger_diameter", parameters), _param(drv, "stroke", parameters)
    v_rev = 5 * math.pi / 4 * d * d * stroke
    ratio = _param(drv, f"gear_ratio[{gear}]", parameters)
    return dp_pa * v_rev / (2 * math.pi * _param(drv, "reduction_ratio", parameters) * ratio)


def choose_gears(drv, dp_pa: float, parameters=None) -> int:
    """The gear to shift up from: the highest whose next gear carries the pump within the limits."""
    parameters = parameters or {}
    for g in range(7, 0, -1):
        ratio = _param(drv, f"gear_ratio[{g}]", parameters) / _param(drv, f"gear_ratio[{g + 1}]", parameters)
        after = pump_load_nm(drv, g + 1, dp_pa, parameters)
        cut_speed = rpm_to_rads(MAX_RPM / ratio)
        if after <= LOAD_LIMIT * RATED_TORQUE_NM and after * cut_speed <= RATED_POWER_W:
            return g
    raise ValueError(f"no gear carries {dp_pa / PA_PER_PSI:.0f} psi within {LOAD_LIMIT:.0%} of the rated torque")


class ShiftSchedule:
    """Commanded engine speed and gear against time."""

    def __init__(self, start_rpm, ramp_start_s, ramp_rate_rpm_s, from_gear, speed_cut):
        self.start_rpm = start_rpm
        self.ramp_start_s = ramp_start_s
        self.rate = ramp_rate_rpm_s
        self.from_gear = from_gear
        self.cut = speed_cut

    @property
    def ramp_end_s(self) -> float:
        return self.ramp_start_s + (MAX_RPM - self.start_rpm) / self.rate

    def rpm(self, t: float) -> float:
        if t >= GEAR_ENGAGED_S - 1e-9:
            return MAX_RPM * self.cut
        return min(MAX_RPM, self.start_rpm + self.rate * max(0.0, t - self.ramp_start_s))

    def gear(self, t: float) -> int:
        return self.from_gear + 1 if t >= GEAR_COMMAND_S - 1e-9 else self.from_gear


def start_coupled(eng_fmu, drv_fmu, eng_params, drv_params, speed_setpoint, drv_inputs, t0=0.0):
    """Engine and driveline started together as a loop-solving host starts them.

    Both enter initialization mode, where their outputs are their steady
    starts; `cosim.coupled_start` then iterates engine_speed -> driveline ->
    impeller_torque -> load_torque to a fixed point before both exit, so the
    engine carries exactly the torque the driveline takes at the start (the
    instantaneous one of the pump's periodic state). Returns (engine,
    driveline, connections, rounds).
    """
    eng = drv = None
    try:
        eng = Instance(eng_fmu, eng_fmu.model_identifier).enter(eng_params, {"speed_setpoint": speed_setpoint}, t0)
        drv = Instance(drv_fmu, "FracDriveline").enter(drv_params, drv_inputs, t0)
        links = [Connection(eng, "engine_speed", drv, "engine_speed"),
                 Connection(drv, "impeller_torque", eng, "load_torque")]
        rounds = coupled_start(links)
    except BaseException:
        for inst in (eng, drv):
            if inst is not None:
                inst.free()
        raise
    return eng, drv, links, rounds


def run_frac(engine: str, pressure_psi: float, dt: float = 0.005, fmu_option=None, from_gear=None,
             start_rpm=1600.0, ramp_start_s=5.0, ramp_rate_rpm_s=15.0, stop_s=45.0, suction_psi=60.0,
             eng_params=None, drv_params=None):
    """One coupled upshift; returns (trace, info dict, engine Fmu, driveline Fmu)."""
    eng_fmu = open_engine(ENGINE_FMUS[engine], fmu_option)
    drv_fmu = open_engine("FracDriveline", fmu_option)
    eng_params = dict(eng_params or {})
    if engine == "gas":
        eng_params.setdefault("engine_size", 1)  # the 2500 hp gas engine of the frac study
    drv_params = dict(drv_params or {})
    p_d, p_s = pressure_psi * PA_PER_PSI, suction_psi * PA_PER_PSI
    g0 = from_gear or choose_gears(drv_fmu, p_d - p_s, drv_params)
    if not 1 <= g0 <= 7:
        raise ValueError(f"--from-gear must be 1..7 (the next gear must exist), got {g0}")
    ratio_old = _param(drv_fmu, f"gear_ratio[{g0}]", drv_params)
    ratio_new = _param(drv_fmu, f"gear_ratio[{g0 + 1}]", drv_params)
    sched = ShiftSchedule(start_rpm, ramp_start_s, ramp_rate_rpm_s, g0, ratio_new / ratio_old)
    grid = TimeGrid.from_seconds(0.0, stop_s, dt)
    t0 = grid.time(0)
    drv_in = {"gear_command": g0, "discharge_pressure": p_d, "suction_pressure": p_s}
    eng, drv, links, rounds = start_coupled(eng_fmu, drv_fmu, eng_params, drv_params,
                                            rpm_to_rads(sched.rpm(t0)), drv_in, t0)
    eng_out = eng_fmu.names("output", ["Real", "Integer", "Boolean"])
    drv_out = drv_fmu.names("output", ["Real", "Integer", "Boolean"])
    inputs = ["speed_setpoint", "load_torque", "gear_command", "discharge_pressure", "suction_pressure"]
    names = ["time"] + inputs + eng_out + drv_out
    data = np.full((grid.steps + 1, len(names)), np.nan)
    units = {"time": "s", **{n: eng_fmu.variables[n].unit for n in eng_out + ["speed_setpoint", "load_torque"]},
             **{n: drv_fmu.variables[n].unit for n in drv_out + ["discharge_pressure", "suction_pressure"]}}
    k = 0
    try:
        ye, yd = eng.outputs(), drv.outputs()
        for k in range(grid.steps + 1):
            t = grid.time(k)
            u = {"speed_setpoint": rpm_to_rads(sched.rpm(t)), "load_torque": float(yd["impeller_torque"]),
                 "gear_command": sched.gear(t), "discharge_pressure": p_d, "suction_pressure": p_s}
            data[k] = [t] + [u[n] for n in inputs] + [float(ye[n]) for n in eng_out] + \
                [float(yd[n]) for n in drv_out]
            if k == grid.steps:
                break
            h = grid.time(k + 1) - t
            eng.set({"speed_setpoint": u["speed_setpoint"]})
            drv.set({"gear_command": u["gear_command"]})
            exchange(links)
            eng.do_step(t, h)
            drv.do_step(t, h)
            ye, yd = eng.outputs(), drv.outputs()
        warnings = eng.warnings + drv.warnings
        log = eng.log + drv.log
    except FmuError as e:
        e.trace = Trace(names, data[:k], units)
        raise
    finally:
        eng.free()
        drv.free()
    trace = Trace(names, data, units, warnings, log)
    info = {"from_gear": g0, "to_gear": g0 + 1, "gear_ratio_from": ratio_old, "gear_ratio_to": ratio_new,
            "speed_cut_rpm": MAX_RPM * sched.cut, "start_rounds": rounds, "schedule": sched,
            "engine_parameters": eng_params, "driveline_parameters": drv_params}
    return trace, info, eng_fmu, drv_fmu


def frac_summary(eng_fmu, trace: Trace, info: dict, pressure_psi: float, dt: float) -> dict:
    """SPEC summary fields (from the gear command on) plus the frac outcome."""
    s = _case_summary(eng_fmu, trace, GEAR_COMMAND_S)
    t = trace.time
    w = trace["engine_speed"]
    before = (t >= GEAR_COMMAND_S - 1.0) & (t < GEAR_COMMAND_S)
    after = t >= t[-1] - 3.0
    pump_before = float(np.mean(trace["pump_speed"][before]))
    pump_after = float(np.mean(trace["pump_speed"][after]))
    change = 100.0 * (pump_after - pump_before) / pump_before
    shift = t >= GEAR_COMMAND_S
    stalled = bool(s["stalled"])
    throttle = trace["throttle_position"] if "throttle_position" in trace else None
    s.update(
        pressure_psi=pressure_psi, dt_s=dt,
        from_gear=info["from_gear"], to_gear=info["to_gear"],
        gear_ratio_from=info["gear_ratio_from"], gear_ratio_to=info["gear_ratio_to"],
        commanded_rpm_before_shift=MAX_RPM, commanded_rpm_after_shift=info["speed_cut_rpm"],
        gear_command_s=GEAR_COMMAND_S, gear_engaged_s=GEAR_ENGAGED_S, clutch_closed_s=CLUTCH_CLOSED_S,
        min_engine_speed_rpm=float(rads_to_rpm(np.min(w))),
        min_engine_speed_after_shift_rpm=float(rads_to_rpm(np.min(w[shift]))),
        stalled=stalled,
        pump_speed_before_rpm=float(rads_to_rpm(pump_before)),
        pump_speed_after_rpm=float(rads_to_rpm(pump_after)),
        pump_speed_change_pct=change,
        pump_speed_held=bool(not stalled and abs(change) <= PUMP_HOLD_PCT),
        peak_impeller_torque_lbft=float(nm_to_lbft(np.max(trace["impeller_torque"]))),
        impeller_torque_before_shift_lbft=float(nm_to_lbft(np.mean(trace["impeller_torque"][before]))),
        pump_flow_before_gpm=float(np.mean(trace["pump_flow_rate"][before]) * GPM_PER_M3S),
        max_throttle_after_shift=None if throttle is None else float(np.max(throttle[shift])),
        wide_open_throttle_s=None if throttle is None else
        float(np.sum(throttle[shift] >= 0.999) * dt),
        coupled_start_rounds=info["start_rounds"],
        engine_parameters=info["engine_parameters"],
    )
    return s


class FracShift(Scenario):
    name = "frac-shift"
    help = "engine FMU + FracDriveline: an upshift while pumping (section 4.3)"
    description = (
        "The engine FMU (DieselEngine, or GasEngine with engine_size 1: the 2500 hp gas engine) drives "
        "FracDriveline: engine_speed -> driveline engine_speed, impeller_torque -> engine load_torque. Both start "
        "at a consistent steady point; the commanded speed ramps to 1950 rpm; the next gear is commanded at 31.0 s "
        "(converter unlocked), engages at 31.5 s with the commanded speed cut by the gear step so the pump speed "
        "holds, and the clutch relocks at 32.0 s. Gears: the highest upshift whose new gear carries the pump "
        "within 85 % of the diesel's rated torque (7->8 at 3000 psi, 3->4 at 12000 psi). Reports min engine "
        "speed, stall, whether the pump speed holds, and the peak impeller torque."
    )
    options = (
        Option("engine", str, "diesel", "engine FMU", ("diesel", "gas")),
        Option("pressure-psi", float, 3000.0, "pump discharge pressure [psi]", above=0.0),
        Option("from-gear", int, None, "gear to shift up from (default: chosen from the pressure)"),
        Option("start-rpm", float, 1600.0, "commanded engine speed at the start [rpm]", above=0.0),
        Option("ramp-rate-rpm-s", float, 15.0, "rate of the commanded speed ramp to 1950 rpm [rpm/s]", above=0.0),
        Option("stop-s", float, 60.0, "end of the run [s] (the gear command is at "
               f"{GEAR_COMMAND_S:g} s; the pump speed after the shift is the mean of the last 3 s)", above=0.0),
        Option("suction-psi", float, 60.0, "pump suction pressure [psi]", at_least=0.0),
    )

    def all_options(self):
        # the coupling step: 5 ms (halving it moves the minimum engine speed by < 0.5 %, tests/test_frac.py)
        return self.options + tuple(dataclasses.replace(o, default=0.005) if o.name == "dt-s" else o
                                    for o in super().all_options() if o not in self.options)

    def cases(self, opts):
        trace, info, eng_fmu, drv_fmu = run_frac(
            opts["engine"], opts["pressure_psi"], opts["dt_s"], opts["fmu"], opts["from_gear"],
            start_rpm=opts["start_rpm"], ramp_rate_rpm_s=opts["ramp_rate_rpm_s"], stop_s=opts["stop_s"],
            suction_psi=opts["suction_psi"], eng_params=opts["param"])
        summary = frac_summary(eng_fmu, trace, info, opts["pressure_psi"], opts["dt_s"])
        summary["driveline_fmu"] = str(drv_fmu.path)
        name = f"{opts['engine']}-{opts['pressure_psi']:g}psi"
        summary["case"] = name
        return [Case(name, eng_fmu, trace, summary, GEAR_COMMAND_S, CLUTCH_CLOSED_S, info["engine_parameters"],
                     "frac")]

    def line(self, cases, summary):
        s = cases[0].summary
        out = "STALLED" if s["stalled"] else ("pump speed held" if s["pump_speed_held"] else "pump speed NOT held")
        return (f"{self.name} ({s['engine']}, {s['pressure_psi']:g} psi, gear {s['from_gear']} -> {s['to_gear']}): "
                f"min {s['min_engine_speed_rpm']:.0f} rpm, peak impeller torque "
                f"{s['peak_impeller_torque_lbft']:.0f} lb-ft, pump {s['pump_speed_before_rpm']:.1f} -> "
                f"{s['pump_speed_after_rpm']:.1f} rpm; {out}")


def frac_figure(case, out_dir: Path):
    """Figures 4-16 to 4-18 as one PNG: speeds, gear and throttle, pump flow, impeller torque."""
    from .plots import _finish, plt

    tr, s = case.trace, case.summary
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
    ax.plot(t, tr["pump_flow_rate"] * GPM_PER_M3S, color="C2", lw=0.8, label="pump net discharge")
    ax.set_ylabel("pump flow [gal/min]")
    ax.legend(loc="lower left", fontsize=8)
    ax2 = ax.twinx()
    ax2.plot(t, rads_to_rpm(tr["pump_speed"]), color="C5", lw=1, label="pump crank speed (right)")
    ax2.set_ylabel("pump speed [rpm]", color="C5")
    ax2.legend(loc="lower right", fontsize=8)
    ax = axes[3]
    ax.plot(t, nm_to_lbft(tr["impeller_torque"]), color="C1", lw=0.8, label="impeller torque (engine load)")
    ax.plot(t, nm_to_lbft(tr["brake_torque"]), color="C0", lw=0.8, label="engine brake torque")
    ax.set_ylabel("torque [lb-ft]")
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=8)
    for ax in axes:
        for x in (GEAR_COMMAND_S, GEAR_ENGAGED_S, CLUTCH_CLOSED_S):
            ax.axvline(x, color="0.6", lw=0.7, ls=":")
        ax.grid(alpha=0.3)
    paths = [_finish(fig, Path(out_dir) / "frac.png")]
    # the shift in detail (Figure 4-17)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    win = (t >= GEAR_COMMAND_S - 1.0) & (t <= CLUTCH_CLOSED_S + 4.0)
    ax.plot(t[win], rads_to_rpm(tr["speed_setpoint"][win]), color="0.3", ls="--", lw=1, label="commanded")
    ax.plot(t[win], rads_to_rpm(tr["engine_speed"][win]), color="C0", lw=1.4, label="engine speed")
    for x, what in ((GEAR_COMMAND_S, "gear command"), (GEAR_ENGAGED_S, "new gear"), (CLUTCH_CLOSED_S, "clutch closed")):
        ax.axvline(x, color="0.6", lw=0.7, ls=":")
        ax.text(x, ax.get_ylim()[1], " " + what, fontsize=7, va="top", rotation=90)
    ax.set_ylabel("engine speed [rpm]")
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{case.fmu.model_identifier} at {s['pressure_psi']:g} psi: the shift (Figure 4-17)")
    paths.append(_finish(fig, Path(out_dir) / "shift.png"))
    return paths


SCENARIOS[FracShift.name] = FracShift()
CASE_FIGURES["frac"] = frac_figure
