"""The dynamometer and genset scenarios: load ramps on the diesels and the gas
engine (Tables 2-3 and 2-6, section 2.1.1, section 3.2) and an electrical
load step on a genset shaft.

* a load ramp (`diesel-ramp`, `simplified-ramp`, `gas-ramp`): hold the
  initial load, ramp at a fixed rate, hold the final load and watch the speed
  recover;
* a constant-power electrical load on a generator shaft (`genset-load-step`):
  the master sets ``load_torque = P / engine_speed`` each communication step.
"""

from __future__ import annotations

from .. import metrics
from ..cosim import ENGINE_FMUS, Fmu, simulate
from ..units import W_PER_KW, lbft_to_nm, nm_to_lbft, rpm_to_rads
from .base import (GENSET_INERTIA_KGM2, RAMP_TIMING_OPTIONS, TABLE_RPM, Case, ConstantPowerLoad, LoadRamp, Option,
                   Scenario, case_summary, engine_inputs, frequency_line, max_torque_at, open_engine, step_profile)

#: The 20 % torque ramps of Tables 2-3 and 2-6 (lb-ft), all at 833 lb-ft/s and
#: 1800 rpm; the percentages are of about 7000 lb-ft.
TABLE_RAMPS_LBFT = ((700.0, 2200.0), (2200.0, 3700.0), (3700.0, 5200.0))
TABLE_RAMP_RATE_LBFT_S = 833.0

#: What the dissertation reports for those ramps: (max speed deviation %, recovery s).
REFERENCES = {
    "SimplifiedDiesel": ("Table 2-3, simplified model", ((3.3, 3.85), (3.1, 3.62), (3.9, 3.53))),
    "DieselEngine": ("Table 2-6, experiment", ((5.5, 6.7), (3.6, 4.6), (2.9, 4.5))),
}
#: Section 2.1.1's 43 % ramps (700 -> 3700 lb-ft at 1800 rpm), experiment
#: outcomes by ramp rate in lb-ft/s (data/dissertation-tables.json: section_2_1_1_outcomes).
SMOKE_LIMIT_RAMP_LBFT = (700.0, 3700.0)
SMOKE_LIMIT_REFERENCES = {
    294.0: {"max_speed_deviation_pct": 2.7, "smoke_limit": False, "stalled": False},
    500.0: {"max_speed_deviation_pct": 13.1, "smoke_limit": True, "stalled": False},
    833.0: {"smoke_limit": True, "stalled": True},
}
#: Section 3.2's gas-engine ramps at 1800 rpm and 833 lb-ft/s, by (from %, to %).
GAS_REFERENCES = {
    (15.0, 40.0): {"min_speed_rpm": 1711.0, "stalled": False},  # ramp A: 4.9 % deviation
    (40.0, 65.0): {"stalled": True},  # ramp B
}



class EngineRamp(Scenario):
    """A load-torque ramp on an engine held at a commanded speed (dynamometer test).

    With no load options it runs the three 20 % ramps of Tables 2-3 / 2-6;
    giving ``--from-*`` or ``--to-*`` runs one ramp (the other bound and the
    rate default to the first table ramp).
    """

    unit = "lbft"

    def __init__(self, name: str, engine: str, help: str, default_ramps=TABLE_RAMPS_LBFT):
        self.name = name
        self.engine = engine
        self.help = help
        self.default_ramps = default_ramps
        u = self.unit
        what = "lb-ft" if u == "lbft" else "percent of the maximum torque at the commanded speed"  # no %: argparse
        self.options = (
            Option(f"from-{u}", float, None, f"initial load [{what}] (default: the dissertation's ramps)"),
            Option(f"to-{u}", float, None, f"final load [{what}]"),
            Option("rate-lbft-s", float, TABLE_RAMP_RATE_LBFT_S, "ramp rate [lb-ft/s]", above=0.0),
            Option("rpm", float, TABLE_RPM, "commanded engine speed [rpm]", above=0.0),
        ) + self.extra_options() + RAMP_TIMING_OPTIONS

    def extra_options(self) -> tuple[Option, ...]:
        return ()

    def ramps(self, opts: dict, fmu: Fmu, speed: float) -> tuple[list[tuple[float, float]], float | None]:
        """(from, to) in N.m of each case, and the maximum torque they refer to (None: not needed)."""
        u = self.unit
        lo, hi = opts[f"from_{u}"], opts[f"to_{u}"]
        if lo is None and hi is None:
            pairs = list(self.default_ramps)
        else:
            first = self.default_ramps[0]
            pairs = [(first[0] if lo is None else lo, first[1] if hi is None else hi)]
        return [(lbft_to_nm(a), lbft_to_nm(b)) for a, b in pairs], None

    def case_extras(self, summary: dict, max_nm: float | None):
        """Scenario-specific summary fields of one case."""

    def case_name(self, a_nm: float, b_nm: float, max_nm: float | None) -> str:
        return f"{nm_to_lbft(a_nm):.0f}-{nm_to_lbft(b_nm):.0f}lbft"

    def cases(self, opts: dict) -> list[Case]:
        fmu = open_engine(self.engine, opts["fmu"])
        params = opts["param"]
        speed = rpm_to_rads(opts["rpm"])
        rate = lbft_to_nm(opts["rate_lbft_s"])
        ramps, max_nm = self.ramps(opts, fmu, speed)
        reference = REFERENCES.get(fmu.model_identifier)
        use_reference = reference is not None and ramps == [(lbft_to_nm(a), lbft_to_nm(b)) for a, b in TABLE_RAMPS_LBFT] \
            and opts["rpm"] == TABLE_RPM and opts["rate_lbft_s"] == TABLE_RAMP_RATE_LBFT_S
        cases = []
        for i, (a, b) in enumerate(ramps):
            ramp = LoadRamp(a, b, rate, opts["hold_s"])
            trace = simulate(fmu, ramp.t_end + opts["after_s"], opts["dt_s"],
                             inputs=engine_inputs(speed, ramp), parameters=params)
            summary = case_summary(fmu, trace, ramp.t_start)
            summary.update(from_lbft=nm_to_lbft(a), to_lbft=nm_to_lbft(b), rate_lbft_s=opts["rate_lbft_s"],
                           rpm=opts["rpm"], ramp_start_s=ramp.t_start, ramp_end_s=ramp.t_end)
            if use_reference:
                source, values = reference
                summary["reference"] = {"source": source, "max_speed_deviation_pct": values[i][0],
                                        "recovery_time_s": values[i][1]}
            elif fmu.model_identifier == "DieselEngine" and opts["rpm"] == TABLE_RPM \
                    and (round(nm_to_lbft(a), 6), round(nm_to_lbft(b), 6)) == SMOKE_LIMIT_RAMP_LBFT \
                    and opts["rate_lbft_s"] in SMOKE_LIMIT_REFERENCES:
                summary["reference"] = {"source": "section 2.1.1, experiment",
                                        **SMOKE_LIMIT_REFERENCES[opts["rate_lbft_s"]]}
            self.case_extras(summary, max_nm)
            name = self.case_name(a, b, max_nm)
            summary["case"] = name
            cases.append(Case(name, fmu, trace, summary, ramp.t_start, ramp.t_end, params, "ramp"))
        return cases


class GasRamp(EngineRamp):
    """Section 3.2's load ramps on the lean-burn gas engine, in % of the maximum torque.

    The maximum torque at the commanded speed is asked of the FMU (see
    `max_torque_at`) unless ``--max-torque-lbft`` gives it.
    """

    unit = "pct"

    def extra_options(self):
        return (Option("max-torque-lbft", float, None,
                       "maximum torque at the commanded speed [lb-ft] (default: asked of the FMU)", above=0.0),)

    def ramps(self, opts, fmu, speed):
        max_nm = lbft_to_nm(opts["max_torque_lbft"]) if opts["max_torque_lbft"] else \
            max_torque_at(fmu, speed, opts["param"])
        lo, hi = opts["from_pct"], opts["to_pct"]
        first = self.default_ramps[0]
        lo = first[0] if lo is None else lo
        hi = first[1] if hi is None else hi
        return [(lo / 100.0 * max_nm, hi / 100.0 * max_nm)], max_nm

    def case_name(self, a_nm, b_nm, max_nm):
        return f"{100 * a_nm / max_nm:.0f}-{100 * b_nm / max_nm:.0f}pct"

    def case_extras(self, summary, max_nm):
        summary["max_torque_lbft"] = nm_to_lbft(max_nm)
        summary["from_pct"] = 100 * lbft_to_nm(summary["from_lbft"]) / max_nm
        summary["to_pct"] = 100 * lbft_to_nm(summary["to_lbft"]) / max_nm
        if summary["rpm"] == TABLE_RPM and summary["rate_lbft_s"] == TABLE_RAMP_RATE_LBFT_S:
            pcts = (round(summary["from_pct"], 6), round(summary["to_pct"], 6))
            if pcts in GAS_REFERENCES:
                summary["reference"] = {"source": "section 3.2", **GAS_REFERENCES[pcts]}


class GensetLoadStep(Scenario):
    name = "genset-load-step"
    help = "electrical load step on a genset shaft: frequency dip and recovery"
    description = (
        "The engine FMU drives a 4-pole generator (60 Hz at 1800 rpm: f = rpm / 30) whose electrical "
        "load is a constant power: the master sets load_torque = P / engine_speed every communication "
        "step. shaft_inertia is set to the genset's (engine + flywheel + alternator): the default "
        f"{GENSET_INERTIA_KGM2:g} kg m^2 is J = 2 H S / omega^2 with H about 0.9 s, S = 2 MVA at "
        "1800 rpm. Reports the frequency nadir (Hz), dip (%), recovery time and the ISO 8528-5 class."
    )
    options = (
        Option("engine", str, "simplified", "engine FMU", tuple(ENGINE_FMUS)),
        Option("from-kw", float, 0.0, "electrical load before the step [kW]", at_least=0.0),
        Option("to-kw", float, 750.0, "electrical load after the step [kW] (default: about half of a "
                                      "1.5 MW QSK50-class genset, from no load)", at_least=0.0),
        Option("rpm", float, TABLE_RPM, "commanded speed [rpm] (1800: 60 Hz, 1500: 50 Hz)", above=0.0),
        Option("inertia-kgm2", float, GENSET_INERTIA_KGM2,
               "shaft inertia of engine + flywheel + alternator [kg m^2]; default from J = 2 H S / omega^2, "
               "H = 0.9 s, S = 2 MVA, 1800 rpm", above=0.0),
        Option("step-at-s", float, 2.0, "time of the load step [s]", at_least=0.0),
        Option("after-s", float, 20.0, "time simulated after the step [s]", at_least=0.0),
    )

    def cases(self, opts):
        fmu = open_engine(ENGINE_FMUS[opts["engine"]], opts["fmu"])
        params = {"shaft_inertia": opts["inertia_kgm2"], **opts["param"]}
        speed = rpm_to_rads(opts["rpm"])
        t_step = opts["step_at_s"]
        power = step_profile(t_step, opts["from_kw"] * W_PER_KW, opts["to_kw"] * W_PER_KW)
        trace = simulate(fmu, t_step + opts["after_s"], opts["dt_s"],
                         inputs=ConstantPowerLoad(speed, power), parameters=params)
        summary = case_summary(fmu, trace, t_step)
        summary.update(metrics.frequency_summary(trace.time, trace["engine_speed"], trace["speed_setpoint"],
                                                 t_step, summary["stalled"]))
        summary.update(from_kw=opts["from_kw"], to_kw=opts["to_kw"], rpm=opts["rpm"],
                       shaft_inertia_kgm2=params["shaft_inertia"], step_time_s=t_step)
        name = f"{opts['from_kw']:g}-{opts['to_kw']:g}kW"
        summary["case"] = name
        return [Case(name, fmu, trace, summary, t_step, t_step, params, "genset")]

    def line(self, cases, summary):
        s = cases[0].summary
        return frequency_line(self.name, cases[0], f"J {s['shaft_inertia_kgm2']:g} kg m^2")


