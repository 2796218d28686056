"""`spool run frac-shift`: the frac master's upshift (`spool.frac`) as a scenario,
with the summary of section 4.3's outcome."""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import metrics
from ..cosim import Fmu, Trace
from ..frac import CLUTCH_CLOSED_S, GEAR_COMMAND_S, GEAR_ENGAGED_S, MAX_RPM, PUMP_HOLD_PCT, run_frac
from ..units import GPM_PER_M3S, M3_PER_GALLON, nm_to_lbft, rads_to_rpm
from .base import Case, Option, Scenario, case_summary


#: The pump speed after the shift is its mean over this last part of the run, s.
AFTER_SHIFT_S = 3.0


def overspeed_after_cut_pct(t, speed, commanded) -> float:
    """The largest overspeed over the run, in %, leaving out the commanded speed's cut at the gear
    engagement: from the cut until the speed first comes down into the recovery band, the engine is
    above its new command because it was told to slow down, not because it ran away."""
    band = 1.0 + metrics.RECOVERY_BAND_PCT / 100.0
    down = np.flatnonzero((t >= GEAR_ENGAGED_S) & (speed <= band * commanded))
    end = t[down[0]] if down.size else np.inf
    keep = (t < GEAR_ENGAGED_S) | (t >= end)
    return metrics.max_overspeed_pct(speed[keep], commanded[keep])


def pump_during_shift(t, trace: Trace, before, shift, pump_before: float, dt: float) -> dict:
    """What the shift costs the pump: its lowest speed and flow from the gear command on (the flow as
    its mean over a revolution, without the valve events' ripple) and the volume not pumped, the
    deficit against the flow `before` until the rate is back up to it past its lowest point (to the
    end of the run if it never is)."""
    q = trace["pump_flow_rate"]
    flow = metrics.running_mean(t, q, 2.0 * np.pi / pump_before)
    flow_before = float(np.mean(q[before]))
    lowest = int(np.flatnonzero(shift)[0] + np.nanargmax(-flow[shift]))
    back = np.flatnonzero((np.arange(t.size) > lowest) & (flow >= flow_before))
    dip = shift & (np.arange(t.size) < (back[0] if back.size else t.size))
    return {
        "pump_flow_before_gpm": flow_before * GPM_PER_M3S,
        "min_pump_speed_during_shift_rpm": float(rads_to_rpm(np.min(trace["pump_speed"][shift]))),
        "min_pump_flow_during_shift_gpm": float(np.nanmin(flow[shift]) * GPM_PER_M3S),
        "volume_not_pumped_gal": float(np.sum((flow_before - q[dip]) * dt)) / M3_PER_GALLON,
    }


def frac_summary(eng_fmu: Fmu, trace: Trace, info: dict, pressure_psi: float, dt: float) -> dict:
    """SPEC summary fields (from the gear command on) plus the frac outcome (docs/summary.md)."""
    s = case_summary(eng_fmu, trace, GEAR_COMMAND_S)
    t = trace.time
    w = trace["engine_speed"]
    before = (t >= GEAR_COMMAND_S - 1.0) & (t < GEAR_COMMAND_S)
    after = t >= t[-1] - AFTER_SHIFT_S
    pump = trace["pump_speed"]
    pump_before = float(np.mean(pump[before]))
    pump_after = float(np.mean(pump[after]))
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
        max_overspeed_pct=overspeed_after_cut_pct(t, w, trace["speed_setpoint"]),
        stalled=stalled,
        pump_speed_before_rpm=float(rads_to_rpm(pump_before)),
        pump_speed_after_rpm=float(rads_to_rpm(pump_after)),
        pump_speed_change_pct=change,
        pump_speed_held=bool(not stalled and abs(change) <= PUMP_HOLD_PCT),
        peak_impeller_torque_lbft=float(nm_to_lbft(np.max(trace["impeller_torque"]))),
        impeller_torque_before_shift_lbft=float(nm_to_lbft(np.mean(trace["impeller_torque"][before]))),
        **pump_during_shift(t, trace, before, shift, pump_before, dt),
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
        "The engine FMU (DieselEngine, or GasEngine with engine_size 1 rated 2500 hp at 1900 rpm) drives "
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
               f"{GEAR_COMMAND_S:g} s, the clutch closes at {CLUTCH_CLOSED_S:g} s; the pump speed after the shift "
               f"is the mean of the last {AFTER_SHIFT_S:g} s)", at_least=CLUTCH_CLOSED_S + AFTER_SHIFT_S),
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
                f"{s['pump_speed_after_rpm']:.1f} rpm (min {s['min_pump_speed_during_shift_rpm']:.0f} during the shift, "
                f"{s['volume_not_pumped_gal']:.1f} gal not pumped); {out}")
