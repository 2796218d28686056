"""`spool run microgrid`: engine FMUs in shaft_mode 1, each under the synchronous
machine of its genset on an islanded ANDES grid (the master is `spool.microgrid`,
the load sharing `spool.sharing`)."""

from __future__ import annotations

import numpy as np

from .. import metrics
from ..cosim import ENGINE_FMUS, Fmu
from ..microgrid import (RATED_POWER_FACTOR, Alternator, IslandSpec, PvPlant, andes_version, inertia_h_from_j,
                         run_island, unit_prefix)
from ..sharing import DroopStart, IsochronousSharing
from ..units import W_PER_KW, rads_to_rpm, rpm_to_rads
from .base import (GENSET_INERTIA_KGM2, TABLE_RPM, Case, Option, Scenario, case_summary, frequency_line,
                   max_torque_at, open_engine, rated_power)


def pv_plant(opts) -> PvPlant | None:
    """The PV plant the options describe, if any."""
    if opts["pv_kw"] is None:
        return None
    return PvPlant(opts["pv_kw"], opts["pv_drop_pct"], opts["pv_drop_s"])


def island_fields(spec: IslandSpec, opts, run, rated_kw: float, voltages, engine_stalled: bool,
                  grid_model: str) -> dict:
    """The island's summary fields a one-genset and a fleet run both report (docs/summary.md): the
    load step against the rating, the machines, the terminal voltages after the step, the run."""
    fields = dict(
        from_kw=spec.from_kw, to_kw=spec.to_kw, step_kw=spec.to_kw - spec.from_kw, rated_power_kw=rated_kw,
        step_pct_of_rated=100.0 * (spec.to_kw - spec.from_kw) / rated_kw, rpm=opts["rpm"],
        machine_mva=spec.machine_mva, inertia_h_s=spec.inertia_h, load_pf=spec.load_pf,
        step_time_s=spec.step_time_s, dt_s=opts["dt_s"], min_terminal_voltage_pu=float(np.min(voltages)),
        max_terminal_voltage_pu=float(np.max(voltages)), engine_stalled=engine_stalled,
        grid_collapsed_at_s=run.collapsed_at_s, grid_model=f"ANDES {andes_version()}: {grid_model}",
    )
    if run.warnings:
        fields["grid_warnings"] = run.warnings
    return fields


#: The droop of every unit with --sharing droop and no --droop: 4 %, a common genset setting.
DEFAULT_DROOP = 0.04
#: The final values are the means over this last stretch of the run [s].
FINAL_S = 1.0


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
        Option("gensets", str, None, "several gensets on one bus: the engine of each, comma-separated (e.g. "
                                     "diesel,diesel,gas; overrides --engine)"),
        Option("droop", str, None, "each unit's governor droop [fraction of rated speed per unit of load], "
                                   "comma-separated or one for all (default 0, isochronous; 0.04 for every unit "
                                   "with --sharing droop)"),
        Option("sharing", str, None, "how the units share the load: droop (their governors' droop) or isochronous "
                                     "(a load-sharing PI on each unit's speed_bias; frequency back to nominal); "
                                     "default isochronous, droop when --droop is given", ("droop", "isochronous")),
        Option("from-kw", float, 0.0, "electrical load before the step [kW]", at_least=0.0),
        Option("to-kw", float, 750.0, "electrical load after the step [kW] (as genset-load-step)", at_least=0.0),
        Option("to-pct", float, None, "load after the step in percent of the engine's rated power at the commanded "
                                      "speed (overrides --to-kw; handy to sweep engines of different sizes)", above=0.0),
        Option("machine-mva", float, None, "alternator rating [MVA] (default: the engine's maximum power at the "
                                           "commanded speed at 0.8 power factor, 2.24 MVA for a 1789 kW engine)", above=0.0),
        Option("inertia-h", float, None, "inertia constant of alternator + flywheel + engine crankshaft on the "
                                         "machine rating [s] (default: genset-load-step's 100 kg m^2 as "
                                         "H = J omega^2 / (2 S), 0.79 s at 2.24 MVA and 1800 rpm)", above=0.0),
        Option("pv-kw", float, None, "a PV plant (converter-interfaced, no inertia) carrying this much of the load "
                                     "before the event [kW]", above=0.0),
        Option("pv-drop-pct", float, 50.0, "with --pv-kw: the PV output falls by this much [% of --pv-kw] from "
                                           "--step-at-s on (a cloud)", at_least=0.0),
        Option("pv-drop-s", float, 1.0, "with --pv-kw: over this time [s]", above=0.0),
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
        return IslandSpec(alternators=(Alternator(mva, h),), rated_rpm=opts["rpm"], from_kw=opts["from_kw"],
                          to_kw=to_kw, step_time_s=opts["step_at_s"], load_pf=opts["load_pf"],
                          pv=pv_plant(opts)), rated_w

    def plan(self, opts) -> tuple[list[str], list[float], str]:
        """Each unit's engine and droop, and the sharing, from the options (ValueError naming the option)."""
        names = [x.strip() for x in opts["gensets"].split(",")] if opts["gensets"] else [opts["engine"]]
        for n in names:
            if n not in ENGINE_FMUS:
                raise ValueError(f"--gensets: {n!r} is not an engine (one of {', '.join(ENGINE_FMUS)})")
        sharing = opts["sharing"] or ("droop" if opts["droop"] else "isochronous")
        if opts["droop"]:
            try:
                droops = [float(x) for x in opts["droop"].split(",")]
            except ValueError:
                raise ValueError(f"--droop must be numbers separated by commas, got {opts['droop']!r}") from None
            if len(droops) == 1:
                droops *= len(names)
            if len(droops) != len(names):
                raise ValueError(f"--droop gives {len(droops)} values for {len(names)} units: give one or one per unit")
        else:
            droops = [DEFAULT_DROOP if sharing == "droop" else 0.0] * len(names)
        for d in droops:
            if not 0.0 <= d <= 0.1:
                raise ValueError(f"--droop must be between 0 and 0.1 (a fraction of rated speed), got {d:g}")
        if sharing == "droop" and min(droops) <= 0.0:
            raise ValueError("--sharing droop needs a droop above 0 on every unit")
        return names, droops, sharing

    @staticmethod
    def speed_bias(sharing: str, droops: list[float]):
        """The load-sharing controller's factory for `couple` (none for one isochronous unit: today's run)."""
        if sharing == "droop":
            return DroopStart
        return IsochronousSharing if len(droops) > 1 else None

    def cases(self, opts):
        names, droops, sharing = self.plan(opts)
        if len(names) > 1:
            return [self.fleet(opts, names, droops, sharing)]
        fmu = open_engine(ENGINE_FMUS[names[0]], opts["fmu"])
        params = dict(opts["param"])
        if droops[0] > 0.0:
            params["droop"] = droops[0]
        speed = rpm_to_rads(opts["rpm"])
        spec, rated_w = self.island(opts, fmu, speed)
        run, _ = run_island(fmu, spec, spec.step_time_s + opts["after_s"], opts["dt_s"], parameters=params,
                            speed_bias=self.speed_bias(sharing, droops))
        trace = run.trace
        t_step = spec.step_time_s
        fmu_stalled = bool(trace["stalled"][-1]) if "stalled" in trace else False
        stalled = fmu_stalled or run.collapsed_at_s is not None
        summary = case_summary(fmu, trace, t_step, speed="shaft_speed", stalled=stalled)
        summary.update(metrics.frequency_summary(trace.time, trace["shaft_speed"], trace["speed_setpoint"],
                                                 t_step, stalled))
        after = trace.time >= t_step
        summary.update(island_fields(spec, opts, run, rated_w / W_PER_KW, trace["terminal_voltage_pu"][after],
                                     fmu_stalled, "GENROU + SEXS, line, constant-power PQ"))
        summary["equivalent_inertia_kgm2"] = spec.inertia_h / inertia_h_from_j(1.0, spec.machine_mva, speed)
        name = f"{spec.from_kw:g}-{spec.to_kw:.0f}kW"
        summary["case"] = name
        params["shaft_mode"] = 1
        return [Case(name, fmu, trace, summary, t_step, t_step, params, "microgrid", speed_column="shaft_speed")]

    def fleet(self, opts, names, droops, sharing) -> Case:
        """Several gensets on the island: the run, the island's summary and each unit's."""
        speed = rpm_to_rads(opts["rpm"])
        fmus = [open_engine(ENGINE_FMUS[n], opts["fmu"]) for n in names]
        # a --param goes to every unit whose engine has it (engine_size sizes the gas units only)
        for name in opts["param"]:
            if not any(f.has(name) for f in fmus):
                raise ValueError(f"--param {name}: none of the gensets' engines has a parameter {name!r}")
        params = [{**{k: v for k, v in opts["param"].items() if f.has(k)}, "droop": d} for f, d in zip(fmus, droops)]
        rated = [rated_power(f, p) for f, p in zip(fmus, params)]
        mvas = [opts["machine_mva"] or r / RATED_POWER_FACTOR / 1e6 for r in rated]
        alternators = tuple(Alternator(m, opts["inertia_h"] or inertia_h_from_j(GENSET_INERTIA_KGM2, m, speed))
                            for m in mvas)
        total_kw = sum(rated) / W_PER_KW
        to_kw = opts["to_kw"] if opts["to_pct"] is None else opts["to_pct"] / 100.0 * total_kw
        spec = IslandSpec(alternators=alternators, rated_rpm=opts["rpm"], from_kw=opts["from_kw"], to_kw=to_kw,
                          step_time_s=opts["step_at_s"], load_pf=opts["load_pf"], pv=pv_plant(opts))
        run, _ = run_island(fmus, spec, spec.step_time_s + opts["after_s"], opts["dt_s"], parameters=params,
                            speed_bias=self.speed_bias(sharing, droops))
        trace, t_step = run.trace, spec.step_time_s
        t = trace.time
        final = t >= t[-1] - FINAL_S
        after = t >= t_step
        units, limits = [], []
        for i, (fmu, d, r) in enumerate(zip(fmus, droops, rated)):
            view = trace.unit(unit_prefix(i, len(names)))
            stalled = bool(view["stalled"][-1])
            power = float(np.mean(view["mechanical_power"][final]))
            limits.append(metrics.limit_summary(t, view, t_step, stalled))
            units.append(dict(engine=fmu.model_identifier, droop=d, rated_power_kw=r / W_PER_KW,
                              final_power_kw=power / W_PER_KW, final_load_fraction=power / r,
                              min_speed_rpm=float(rads_to_rpm(np.min(view["shaft_speed"][after]))),
                              stalled=stalled, **limits[-1]))
        engine_stalled = any(u["stalled"] for u in units)
        stalled = engine_stalled or run.collapsed_at_s is not None
        setpoint = np.full_like(t, speed)
        island_speed = trace["frequency_hz"] / spec.frequency_hz * speed
        summary = metrics.speed_summary(t, island_speed, setpoint, t_step, stalled)
        summary.update(metrics.frequency_summary(t, island_speed, setpoint, t_step, stalled))
        worst = next((r for r in ("stall", "smoke-limited", "throttle-saturated")
                      if any(x["regime"] == r for x in limits)), "clear")
        voltages = np.array([trace[unit_prefix(i, len(names)) + "terminal_voltage_pu"][after]
                             for i in range(len(names))])
        summary.update(
            engine=",".join(u["engine"] for u in units), sharing=sharing, units=units,
            regime="stall" if stalled else worst,
            final_frequency_hz=float(np.mean(trace["frequency_hz"][final])),
        )
        summary.update(island_fields(spec, opts, run, total_kw, voltages, engine_stalled,
                                     f"{len(names)} x (GENROU + SEXS, cable), constant-power PQ"))
        name = f"{len(names)}units-{spec.from_kw:g}-{spec.to_kw:.0f}kW"
        summary["case"] = name
        return Case(name, fmus[0], trace, summary, t_step, t_step, {"droop": droops}, "fleet",
                    speed_column="frequency_hz")

    def line(self, cases, summary):
        s = cases[0].summary
        if "units" in s:
            shares = ", ".join(f"{u['engine']} {100 * u['final_load_fraction']:.1f} %" for u in s["units"])
            return (f"{self.name} ({len(s['units'])} units, {s['sharing']} sharing, {s['from_kw']:g} -> "
                    f"{s['to_kw']:.0f} kW): nadir {s['frequency_nadir_hz']:.2f} Hz, final "
                    f"{s['final_frequency_hz']:.3f} Hz, {s['iso8528_class'] or 'no ISO 8528-5 class'}; "
                    f"load fractions {shares}; {'STALLED' if s['stalled'] else 'no stall'}")
        return frequency_line(self.name, cases[0], f"{s['machine_mva']:.2f} MVA, H {s['inertia_h_s']:.2f} s")
