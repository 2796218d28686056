"""`spool run microgrid`: the engine FMU in shaft_mode 1 under the synchronous
machine of an islanded ANDES grid (the master is `spool.microgrid`)."""

from __future__ import annotations

import numpy as np

from .. import metrics
from ..cosim import ENGINE_FMUS, Fmu
from ..microgrid import RATED_POWER_FACTOR, IslandSpec, andes_version, inertia_h_from_j, run_island
from ..units import W_PER_KW, rpm_to_rads
from .base import (GENSET_INERTIA_KGM2, TABLE_RPM, Case, Option, Scenario, case_summary, frequency_line,
                   max_torque_at, open_engine)


class Microgrid(Scenario):
    """The engine FMU in shaft_mode 1 under the synchronous machine of an islanded ANDES grid.

    The physics and the master are in `spool.microgrid` (ANDES is imported
    only when an island is built); this class turns the options into an
    `IslandSpec` sized for the engine and the trace into the summary that
    genset-load-step reports, so the two routes compare field by field.
    """

    name = "microgrid"
    help = "engine FMU (shaft_mode 1) under the synchronous machine of an islanded ANDES grid"
    description = (
        "The engine drives a GENROU alternator (no governor, SEXS exciter) feeding a constant-power PQ "
        "load over a short cable, in ANDES; the master exchanges machine speed -> shaft_speed and "
        "brake_torque -> the machine's mechanical torque every communication step (default 10 ms, chosen "
        "by a convergence test: see docs/grid-port.md). The load steps by an ANDES Alter event. Reports "
        "the frequency nadir, dip, recovery time and the ISO 8528-5 class reached."
    )
    options = (
        Option("engine", str, "diesel", "engine FMU", tuple(ENGINE_FMUS)),
        Option("from-kw", float, 0.0, "electrical load before the step [kW]", at_least=0.0),
        Option("to-kw", float, 750.0, "electrical load after the step [kW] (as genset-load-step)", at_least=0.0),
        Option("to-pct", float, None, "load after the step in percent of the engine's rated power at the commanded "
                                      "speed (overrides --to-kw; handy to sweep engines of different sizes)", above=0.0),
        Option("machine-mva", float, None, "alternator rating [MVA] (default: the engine's maximum power at the "
                                           "commanded speed at 0.8 power factor, 2.24 MVA for a 1789 kW engine)", above=0.0),
        Option("inertia-h", float, None, "inertia constant of alternator + flywheel + engine crankshaft on the "
                                         "machine rating [s] (default: genset-load-step's 100 kg m^2 as "
                                         "H = J omega^2 / (2 S), 0.79 s at 2.24 MVA and 1800 rpm)", above=0.0),
        Option("load-pf", float, 1.0, "power factor of the load, before and after the step", above=0.0),
        Option("rpm", float, TABLE_RPM, "commanded speed = the machine's synchronous speed [rpm] (four poles: "
                                        "1800 is 60 Hz, 1500 is 50 Hz)", above=0.0),
        Option("step-at-s", float, 1.0, "time of the load step [s] (on a communication point)", at_least=0.0),
        Option("after-s", float, 15.0, "time simulated after the step [s] (long enough to show a G1 recovery, 10 s, staying back)", at_least=0.0),
    )

    def island(self, opts: dict, fmu: Fmu, speed: float):
        """The `IslandSpec` the options describe, and the engine's rated power [W]."""
        rated_w = max_torque_at(fmu, speed, opts["param"]) * speed
        mva = opts["machine_mva"] or rated_w / RATED_POWER_FACTOR / 1e6
        h = opts["inertia_h"] or inertia_h_from_j(GENSET_INERTIA_KGM2, mva, speed)
        to_kw = opts["to_kw"] if opts["to_pct"] is None else opts["to_pct"] / 100.0 * rated_w / W_PER_KW
        return IslandSpec(machine_mva=mva, inertia_h=h, rated_rpm=opts["rpm"], from_kw=opts["from_kw"],
                          to_kw=to_kw, step_time_s=opts["step_at_s"], load_pf=opts["load_pf"]), rated_w

    def cases(self, opts):
        fmu = open_engine(ENGINE_FMUS[opts["engine"]], opts["fmu"])
        params = dict(opts["param"])
        speed = rpm_to_rads(opts["rpm"])
        spec, rated_w = self.island(opts, fmu, speed)
        run, _ = run_island(fmu, spec, spec.step_time_s + opts["after_s"], opts["dt_s"], parameters=params)
        trace = run.trace
        t_step = spec.step_time_s
        fmu_stalled = bool(trace["stalled"][-1]) if "stalled" in trace else False
        stalled = fmu_stalled or run.collapsed_at_s is not None
        summary = case_summary(fmu, trace, t_step, speed="shaft_speed", stalled=stalled)
        summary.update(metrics.frequency_summary(trace.time, trace["shaft_speed"], trace["speed_setpoint"],
                                                 t_step, stalled))
        after = trace.time >= t_step
        v = trace["terminal_voltage_pu"]
        summary.update(
            from_kw=spec.from_kw, to_kw=spec.to_kw, step_kw=spec.to_kw - spec.from_kw,
            rated_power_kw=rated_w / W_PER_KW, step_pct_of_rated=100.0 * (spec.to_kw - spec.from_kw) * W_PER_KW / rated_w,
            rpm=opts["rpm"], machine_mva=spec.machine_mva, inertia_h_s=spec.inertia_h,
            equivalent_inertia_kgm2=spec.inertia_h / inertia_h_from_j(1.0, spec.machine_mva, speed),
            load_pf=spec.load_pf, step_time_s=t_step, dt_s=opts["dt_s"],
            min_terminal_voltage_pu=float(np.min(v[after])), max_terminal_voltage_pu=float(np.max(v[after])),
            engine_stalled=fmu_stalled, grid_collapsed_at_s=run.collapsed_at_s,
            grid_model=f"ANDES {andes_version()}: GENROU + SEXS, line, constant-power PQ",
        )
        if run.warnings:
            summary["grid_warnings"] = run.warnings
        name = f"{spec.from_kw:g}-{spec.to_kw:.0f}kW"
        summary["case"] = name
        params["shaft_mode"] = 1
        return [Case(name, fmu, trace, summary, t_step, t_step, params, "microgrid", speed_column="shaft_speed")]

    def line(self, cases, summary):
        s = cases[0].summary
        return frequency_line(self.name, cases[0], f"{s['machine_mva']:.2f} MVA, H {s['inertia_h_s']:.2f} s")
