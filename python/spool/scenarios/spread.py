"""`spool run frac-spread`: N pump units on one manifold (`spool.spread`), in this process or as
HELICS federates, with the summary of the stage: did the spread hold its rate."""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .. import metrics
from ..cosim import Fmu, TimeGrid, find_fmu, ENGINE_FMUS
from ..federation import CORES, DEFAULT_CORE, run_helics, run_in_process
from ..spread import DEFAULT_START_PCT, DEFAULT_STEP_S, FRICTION_PCT, Spread, plan_spread, unit_prefix
from ..units import BBL_MIN_PER_M3S, PA_PER_PSI, rads_to_rpm
from .base import Case, Option, Scenario

#: The final rate is the well rate's mean over this last part of the run [s].
FINAL_WINDOW_S = 2.0
#: The rate is held when the final rate is within this of the setpoint [%].
RATE_HOLD_PCT = 2.0


def spread_summary(trace, spread: Spread, wall_s: float, mode: dict) -> dict:
    """The stage's outcome from the columns every run records (docs/summary.md)."""
    plan = spread.plan
    t = trace.time
    gears = trace[unit_prefix(1) + "gear_command"]
    rate = trace["manifold.well_flow_rate"]
    last = t >= t[-1] - FINAL_WINDOW_S
    final = float(np.mean(rate[last]))
    t_event = event_time(plan)
    units, per_unit = [], []
    for i, engine in enumerate(spread.engines, start=1):
        p = unit_prefix(i)
        tripped = plan.trip_unit == i
        stalled = bool(trace[p + "stalled"][-1])
        speed = trace[p + "engine_speed"]
        units.append({
            "unit": i, "engine": engine, "tripped": tripped, "stalled": stalled and not tripped,
            "gear": int(trace[p + "gear"][-1]),
            "final_engine_speed_rpm": float(rads_to_rpm(speed[-1])),
            "min_engine_speed_rpm": float(rads_to_rpm(np.min(speed))),
            "max_load_fraction": float(np.max(trace[p + "load_fraction"])),
            "at_limit": bool(trace[p + "at_limit"][-1]),
        })
        if not tripped:
            cmd = trace[p + "speed_command"]
            per_unit.append(metrics.speed_summary(t, speed, cmd, t_event, stalled))
    stalled_units = [u["unit"] for u in units if u["stalled"]]
    recoveries = [s["recovery_time_s"] for s in per_unit]
    lost = max(0.0, plan.rate - final)
    return {
        # the SPEC fields, over the units that were not tripped
        "max_speed_deviation_pct": max(s["max_speed_deviation_pct"] for s in per_unit),
        "recovery_time_s": None if any(r is None for r in recoveries) else max(recoveries),
        "settled": all(s["settled"] for s in per_unit),
        "min_speed_rpm": min(u["min_engine_speed_rpm"] for u in units if not u["tripped"]),
        "max_overspeed_pct": max(s["max_overspeed_pct"] for s in per_unit),
        "stalled": bool(stalled_units),
        # the stage
        "units_count": plan.units, "engine_mix": sorted(set(spread.engines)),
        "pressure_psi": plan.discharge_pressure / PA_PER_PSI,
        "well_pressure_psi": spread.manifold_params["well_pressure"] / PA_PER_PSI,
        "friction_coefficient": spread.manifold_params["friction_coefficient"],
        "rate_setpoint_bbl_min": plan.rate * BBL_MIN_PER_M3S,
        "final_rate_bbl_min": final * BBL_MIN_PER_M3S,
        "min_rate_bbl_min": float(np.min(rate)) * BBL_MIN_PER_M3S,
        "rate_lost_bbl_min": lost * BBL_MIN_PER_M3S,
        "rate_held": bool(abs(final - plan.rate) <= RATE_HOLD_PCT / 100.0 * plan.rate),
        "max_discharge_pressure_psi": float(np.max(trace["manifold.discharge_pressure"])) / PA_PER_PSI,
        "start_rate_bbl_min": plan.start_rate * BBL_MIN_PER_M3S, "step_s": plan.step_s,
        "from_gear": int(gears[0]), "to_gear": int(gears[-1]), "max_gear": plan.max_gear,
        "gear_commands": [{"time_s": float(t[k]), "gear": int(gears[k])} for k in np.flatnonzero(np.diff(gears)) + 1],
        "trip_unit": plan.trip_unit, "trip_s": plan.trip_s,
        "stalled_units": stalled_units,
        "units_at_limit": [u["unit"] for u in units if u["at_limit"]],
        "units": units,
        "wall_s": wall_s,
        **mode,
    }


def event_time(plan) -> float:
    """The first event of the stage: the rate step or the trip (the start without either)."""
    events = [x for x in (plan.step_s, plan.trip_s) if x is not None]
    return min(events) if events else 0.0


class FracSpread(Scenario):
    name = "frac-spread"
    help = "N pump units (engine + FracDriveline) on one FracManifold, in-process or on HELICS"
    description = (
        "N pump units, each an engine FMU (DieselEngine, or GasEngine rated 2500 hp) driving FracDriveline, pump "
        "into one FracManifold FMU whose pressure they pump against. The operator (a Python controller) holds a "
        "total rate: every unit in the same gear (the frac master's choice at the pressure), each unit's engine "
        "speed set from its share of the rate and trimmed by a PI on the well rate, within 1500-1950 rpm, and "
        "the gear the highest (that carries the pressure) in which the engine runs at 1500 rpm or faster. At "
        "--step-s the rate steps from --start-rate-pct of the stage rate to it (by default an upshift of every "
        "unit); at --trip-s unit --trip-unit's engine is commanded to stop and the others take its share within "
        "their limits. The well takes the stage rate at --pressure-psi, "
        "--friction-pct of it friction (k Q^2) and the rest its formation pressure. With --helics every unit, the "
        "manifold and the controller are HELICS federates (a broker is started unless --broker is given).")
    options = (
        Option("units", int, 4, "pump units on the manifold (1..32)", above=0),
        Option("engine", str, "diesel", "every unit's engine; mixed: odd units diesel, even units gas",
               ("diesel", "gas", "mixed")),
        Option("pressure-psi", float, 3000.0, "discharge pressure at the stage rate [psi]", above=0.0),
        Option("rate-bbl-min", float, None, "stage rate [bbl/min] (default: what the units pump at 2000 rpm in "
               "the gear below the highest that carries the pressure, so that reaching it shifts them up)", above=0.0),
        Option("start-rate-pct", float, DEFAULT_START_PCT, "rate before the step, % of the stage rate", above=0.0),
        Option("step-s", float, DEFAULT_STEP_S, "time the rate steps to the stage rate [s]; 0: the stage starts at it",
               at_least=0.0),
        Option("trip-unit", int, None, "unit whose engine trips (1..N)"),
        Option("trip-s", float, None, "time of the trip [s]", above=0.0),
        Option("stop-s", float, 25.0, "end of the run [s]", above=0.0),
        Option("suction-psi", float, 60.0, "pump suction pressure [psi]", at_least=0.0),
        Option("friction-pct", float, FRICTION_PCT, "the well's friction at the stage rate, % of --pressure-psi "
               "(the rest is its formation pressure)", above=0.0),
        Option("helics", bool, False, "run every unit, the manifold and the controller as HELICS federates"),
        Option("broker", str, None, "HELICS broker address to join (default: start one here); with --helics"),
        Option("federates-per-process", int, 1, "HELICS federates per process started here, at most (dealt to the "
               "processes in turn, so that they take equal work)", above=0),
        Option("external", str, None, "federates this command leaves to `spool federate` on other machines: a "
               "process's federates comma-separated, '+' between processes (e.g. unit5,unit6+unit7,unit8); it "
               "prints the command of each; with --helics"),
        Option("core", str, DEFAULT_CORE, "HELICS core type (a --broker must be of the same type); with --helics",
               CORES),
        Option("helics-dir", str, None, "folder the federation's file (federation.json) is written to (default: a "
               "temporary one); with --external, the other machines run from a copy of it"),
    )

    def all_options(self):
        # the coupling step of frac-shift: 5 ms
        return self.options + tuple(dataclasses.replace(o, default=0.005) if o.name == "dt-s" else o
                                    for o in super().all_options() if o not in self.options)

    def cases(self, opts):
        helics_only = ("broker", "external", "helics_dir")
        if (any(opts[k] is not None for k in helics_only) or opts["federates_per_process"] != 1
                or opts["core"] != DEFAULT_CORE) and not opts["helics"]:
            raise ValueError("--broker, --federates-per-process, --external, --core and --helics-dir are options "
                             "of a --helics run")
        step = opts["step_s"] if opts["step_s"] > 0 else None
        spread = plan_spread(opts["units"], opts["engine"], opts["pressure_psi"], opts["rate_bbl_min"],
                             start_rate_pct=opts["start_rate_pct"], step_s=step, trip_unit=opts["trip_unit"],
                             trip_s=opts["trip_s"], suction_psi=opts["suction_psi"],
                             friction_pct=opts["friction_pct"], fmu=opts["fmu"],
                             eng_params=opts["param"])
        grid = TimeGrid.from_seconds(0.0, opts["stop_s"], opts["dt_s"])
        print(f"frac-spread: {opts['units']} units ({opts['engine']}), {opts['pressure_psi']:g} psi, "
              f"{spread.plan.rate * BBL_MIN_PER_M3S:.1f} bbl/min, {grid.steps} steps"
              f"{' on HELICS' if opts['helics'] else ''}", file=sys.stderr, flush=True)
        start = time.perf_counter()
        if opts["helics"]:
            external = [[n.strip() for n in group.split(",") if n.strip()]
                        for group in (opts["external"] or "").split("+") if group.strip()]
            with tempfile.TemporaryDirectory(prefix="spool-helics-") as work:
                trace = run_helics(grid, spread.specs, broker=opts["broker"],
                                   federates_per_process=opts["federates_per_process"], external=external,
                                   core=opts["core"],
                                   workdir=Path(opts["helics_dir"] or work))
            mode = {"mode": "helics", "federates": len(spread.specs),
                    "federates_per_process": opts["federates_per_process"], "core": opts["core"]}
        else:
            trace = run_in_process(grid, spread.specs)
            mode = {"mode": "in-process", "federates": len(spread.specs)}
        wall = time.perf_counter() - start
        summary = spread_summary(trace, spread, wall, mode)
        summary["dt_s"] = opts["dt_s"]
        name = f"{opts['units']}x{opts['engine']}-{opts['pressure_psi']:g}psi"
        summary["case"] = name
        fmu = Fmu.open(find_fmu(ENGINE_FMUS[spread.engines[0]], opts["fmu"]))
        t_event = event_time(spread.plan)
        return [Case(name, fmu, trace, summary, t_event, t_event, opts["param"], "spread",
                     speed_column=unit_prefix(1) + "engine_speed")]

    def line(self, cases, summary):
        s = cases[0].summary
        held = "rate held" if s["rate_held"] else f"rate NOT held ({s['rate_lost_bbl_min']:.1f} bbl/min lost)"
        stalls = f"units {s['stalled_units']} stalled" if s["stalled_units"] else "no stall"
        limits = f", units {s['units_at_limit']} at their limits" if s["units_at_limit"] else ""
        return (f"{self.name} ({s['units_count']} x {'/'.join(s['engine_mix'])}, {s['pressure_psi']:g} psi, "
                f"gear {s['from_gear']} -> {s['to_gear']}, {s['mode']}): rate {s['rate_setpoint_bbl_min']:.1f} "
                f"bbl/min set, min {s['min_rate_bbl_min']:.1f}, final {s['final_rate_bbl_min']:.1f}; max "
                f"{s['max_discharge_pressure_psi']:.0f} psi; {held}; {stalls}{limits}; {s['wall_s']:.1f} s wall")
