"""The scenarios of `spool run` (SPEC section 2), each defaulting to the dissertation's case.

A scenario turns its options into one or more runs ("cases") of an FMU
through `spool.cosim.simulate`, and each case's trace into the summary fields
of `spool.metrics`. What differs between scenarios is only what drives the
FMU's inputs:

* a load ramp (`diesel-ramp`, `simplified-ramp`, `gas-ramp`): the
  dynamometer tests of Tables 2-3 and 2-6 and section 3.2 -- hold the initial
  load, ramp at a fixed rate, hold the final load and watch the speed recover;
* a constant-power electrical load on a generator shaft (`genset-load-step`):
  the master sets ``load_torque = P / engine_speed`` each communication step.

Both are input functions ``inputs(t, outputs)`` for `simulate`; everything
after the run (summary, files, plots) is shared. A new scenario is a subclass
of `Scenario` with its options and a `cases` method, added to `SCENARIOS`.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from . import metrics
from .cosim import ENGINE_FMUS, Fmu, Instance, Trace, find_fmu, simulate
from .units import W_PER_KW, lbft_to_nm, nm_to_lbft, rpm_to_rads

#: The 20 % torque ramps of Tables 2-3 and 2-6 (lb-ft), all at 833 lb-ft/s and
#: 1800 rpm; the percentages are of about 7000 lb-ft.
TABLE_RAMPS_LBFT = ((700.0, 2200.0), (2200.0, 3700.0), (3700.0, 5200.0))
TABLE_RAMP_RATE_LBFT_S = 833.0
TABLE_RPM = 1800.0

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


# --------------------------------------------------------------------------
# Options
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class Option:
    """One ``--name value`` option of a scenario."""

    name: str
    type: type
    default: object
    help: str
    choices: tuple | None = None
    #: the value must be greater than this (a rate, a speed, a step)
    above: float | None = None
    #: the value must be at least this (a time, a load)
    at_least: float | None = None

    def check(self, value) -> None:
        """ValueError naming the option when a number is out of its range (NaN never passes)."""
        if value is None or not isinstance(value, (int, float)) or isinstance(value, bool):
            return
        if self.above is not None and not value > self.above:
            raise ValueError(f"--{self.name} must be above {self.above:g}, got {value:g}")
        if self.at_least is not None and not value >= self.at_least:
            raise ValueError(f"--{self.name} must be at least {self.at_least:g}, got {value:g}")

    @property
    def dest(self) -> str:
        return self.name.replace("-", "_")


#: Options every scenario has.
COMMON_OPTIONS = (
    Option("dt-s", float, 0.01, "communication step of the master [s]", above=0.0),
    Option("fmu", str, None, "FMU file (or folder holding <Name>.fmu) to use instead of dist/ (env SPOOL_DIST)"),
)

RAMP_TIMING_OPTIONS = (
    Option("hold-s", float, 2.0, "time at the initial load before the ramp starts [s]", at_least=0.0),
    Option("after-s", float, 20.0, "time simulated after the ramp ends, for the recovery [s]", at_least=0.0),
)


def parse_params(items) -> dict[str, object]:
    """``["shaft_inertia=12.5", "turbo_stages=1"]`` -> {"shaft_inertia": 12.5, "turbo_stages": 1}."""
    out: dict[str, object] = {}
    for item in items or ():
        if isinstance(item, Mapping):
            out.update(item)
            continue
        name, sep, value = str(item).partition("=")
        if not sep or not name:
            raise ValueError(f"--param wants NAME=VALUE, got {item!r}")
        out[name.strip()] = parse_value(value.strip())
    return out


def parse_value(text: str):
    """A CLI value: int, float, true/false, else the string."""
    if isinstance(text, (int, float, bool)):
        return text
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


# --------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------

@dataclass
class Case:
    """One run of one FMU: its trace, summary, and what the plots need to know."""

    name: str
    fmu: Fmu
    trace: Trace
    summary: dict
    event_time: float
    event_end: float
    parameters: dict = field(default_factory=dict)
    kind: str = "ramp"  # "ramp", "genset" or "microgrid"; picks the plots
    #: The trace column that is the shaft's speed: the FMU's ``engine_speed``, or
    #: ``shaft_speed`` when a machine model owns the rotor (shaft_mode 1).
    speed_column: str = "engine_speed"


@dataclass
class Result:
    """The outcome of `spool run SCENARIO`: a combined summary and its cases."""

    scenario: str
    summary: dict
    cases: list[Case]

    def line(self) -> str:
        """The one-line summary `spool run` prints."""
        return self.summary.get("line", "")


def _fmt_pct(x):
    return "n/a" if x is None else f"{x:.2f} %"


def _fmt_s(x):
    return "never" if x is None else f"{x:.2f} s"


def _limits_text(summary: dict) -> str:
    """", regime smoke-limited, min AFR 25.8, smoke limit 5.35 s" for an engine with a smoke limit."""
    if "smoke_limited_s" not in summary:
        return ""
    return (f", regime {summary['regime']}, min AFR {summary['min_air_fuel_ratio']:.1f}, "
            f"smoke limit {summary['smoke_limited_s']:.2f} s")


def reference_text(ref: dict | None) -> str:
    """What the dissertation reports for this case, e.g. "3.3 % / 3.85 s (Table 2-3, simplified model)"."""
    if not ref:
        return ""
    parts = []
    if "max_speed_deviation_pct" in ref:
        parts.append(f"{ref['max_speed_deviation_pct']} %")
    if "recovery_time_s" in ref:
        parts.append(f"{ref['recovery_time_s']} s")
    if "min_speed_rpm" in ref:
        parts.append(f"min {ref['min_speed_rpm']:.0f} rpm")
    if "smoke_limit" in ref:
        parts.append("smoke limit met" if ref["smoke_limit"] else "smoke limit not met")
    if "stalled" in ref:
        parts.append("stalls" if ref["stalled"] else "recovers")
    return " / ".join(parts) + f" ({ref['source']})"


def combine(cases: list[Case]) -> dict:
    """Worst case over several cases (largest deviation, slowest recovery, ...), plus each case."""
    summaries = [c.summary for c in cases]
    recoveries = [s["recovery_time_s"] for s in summaries]
    return {
        "max_speed_deviation_pct": max(s["max_speed_deviation_pct"] for s in summaries),
        "recovery_time_s": None if any(r is None for r in recoveries) else max(recoveries),
        "min_speed_rpm": min(s["min_speed_rpm"] for s in summaries),
        "stalled": any(s["stalled"] for s in summaries),
        "max_overspeed_pct": max(s["max_overspeed_pct"] for s in summaries),
        "cases": summaries,
    }


# --------------------------------------------------------------------------
# Input functions
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class LoadRamp:
    """Load torque held at `start_nm`, ramped at `rate_nm_s` from `t_start` to `end_nm`, held there.

    Sampled at the start of each communication step (zero-order hold), as a
    dynamometer controller would command it.
    """

    start_nm: float
    end_nm: float
    rate_nm_s: float
    t_start: float

    @property
    def duration(self) -> float:
        return abs(self.end_nm - self.start_nm) / self.rate_nm_s if self.rate_nm_s > 0 else 0.0

    @property
    def t_end(self) -> float:
        return self.t_start + self.duration

    def __call__(self, t: float) -> float:
        if t <= self.t_start:
            return self.start_nm
        if self.duration == 0.0 or t >= self.t_end:
            return self.end_nm
        return self.start_nm + math.copysign(self.rate_nm_s, self.end_nm - self.start_nm) * (t - self.t_start)


def engine_inputs(speed_setpoint: float, load: Callable[[float], float]):
    """Input function of an engine on a dynamometer: commanded speed and a scheduled load torque."""
    def inputs(t, outputs):
        return {"speed_setpoint": speed_setpoint, "load_torque": load(t)}
    return inputs


@dataclass(frozen=True)
class ConstantPowerLoad:
    """A generator feeding a constant-power electrical load: load torque = P / omega.

    Before the first step (outputs is None) omega is the commanded speed, so the
    FMU starts in steady state at the initial power. Below `floor` (a fraction
    of the commanded speed) the torque is held at P / (floor * omega_cmd): a real
    genset's under-frequency protection would have shed the load long before,
    and the division must not blow up as a stalled shaft stops.
    """

    speed_setpoint: float
    power_w: Callable[[float], float]
    floor: float = 0.1

    def __call__(self, t, outputs):
        omega = self.speed_setpoint if outputs is None else float(outputs["engine_speed"])
        omega = max(omega, self.floor * self.speed_setpoint)
        return {"speed_setpoint": self.speed_setpoint, "load_torque": self.power_w(t) / omega}


def step_profile(t_step: float, before: float, after: float) -> Callable[[float], float]:
    """`before` until `t_step`, then `after` (the step lands on the communication point at t_step)."""
    return lambda t: before if t < t_step - 1e-12 else after


# --------------------------------------------------------------------------
# Engine helpers
# --------------------------------------------------------------------------

def open_engine(name: str, fmu_option: str | None) -> Fmu:
    return Fmu.open(find_fmu(name, fmu_option))


def max_torque_at(fmu: Fmu, speed: float, parameters: Mapping[str, object] | None = None) -> float:
    """Maximum brake torque of the engine at `speed` [N.m], asked of the FMU itself.

    Engines with a `load_fraction` output (brake torque over maximum torque at
    the current speed) are initialized in steady state at `speed` under a small
    load and the maximum read back as brake_torque / load_fraction; otherwise
    the `max_torque` parameter (SimplifiedDiesel's 1 pu of torque, speed
    independent) is used.
    """
    parameters = dict(parameters or {})
    if fmu.has("load_fraction"):
        probe = lbft_to_nm(500.0)
        with Instance(fmu, "spool-probe") as inst:
            inst.initialize(parameters=parameters, inputs={"speed_setpoint": speed, "load_torque": probe})
            y = inst.get(["brake_torque", "load_fraction"])
        if not y["load_fraction"] > 0:
            raise ValueError(f"{fmu.model_identifier} reports load_fraction {y['load_fraction']} under "
                             f"{probe:.0f} N.m: cannot infer its maximum torque; give --max-torque-lbft")
        return float(y["brake_torque"]) / float(y["load_fraction"])
    if fmu.has("max_torque"):
        return float(parameters.get("max_torque", fmu.start("max_torque")))
    raise ValueError(f"{fmu.model_identifier} has neither a load_fraction output nor a max_torque "
                     "parameter: give the maximum torque with --max-torque-lbft")


def afr_limit(fmu: Fmu, parameters: Mapping[str, object]) -> float | None:
    """The smoke-limit air-fuel ratio (DieselEngine's ``afr_min``), if the FMU has one (used by the plots)."""
    v = fmu.variables.get("afr_min")
    if v is None or v.causality != "parameter":
        return None
    return float(parameters.get("afr_min", v.start))


# --------------------------------------------------------------------------
# Scenarios
# --------------------------------------------------------------------------

class Scenario:
    """Base class: a name, options, and the cases a set of options expands to."""

    name: str = ""
    help: str = ""
    description: str = ""
    options: tuple[Option, ...] = ()

    def all_options(self) -> tuple[Option, ...]:
        return self.options + COMMON_OPTIONS

    def defaults(self) -> dict:
        return {o.dest: o.default for o in self.all_options()}

    def normalize(self, options: Mapping[str, object]) -> dict:
        """Options with defaults filled in; keys may use dashes or underscores."""
        opts = self.defaults()
        opts["param"] = {}
        known = set(opts)
        for key, value in options.items():
            key = key.replace("-", "_")
            if key.startswith("param."):
                opts["param"][key[len("param."):]] = parse_value(value) if isinstance(value, str) else value
            elif key == "param":
                opts["param"].update(parse_params(value))
            elif key in known:
                opts[key] = value
            else:
                raise ValueError(f"scenario {self.name} has no option --{key.replace('_', '-')}")
        for o in self.all_options():
            if opts[o.dest] is not None and o.type in (int, float) and not isinstance(opts[o.dest], bool):
                opts[o.dest] = o.type(opts[o.dest])
            if o.choices and opts[o.dest] not in o.choices:
                raise ValueError(f"--{o.name} must be one of {', '.join(map(str, o.choices))}")
            o.check(opts[o.dest])
        return opts

    def run(self, options: Mapping[str, object] | None = None) -> Result:
        opts = self.normalize(options or {})
        cases = self.cases(opts)
        if len(cases) == 1:
            summary = dict(cases[0].summary)
        else:
            summary = combine(cases)
        summary["scenario"] = self.name
        summary["options"] = {k: v for k, v in opts.items() if k != "fmu" or v is not None}
        summary["line"] = self.line(cases, summary)
        return Result(self.name, summary, cases)

    def cases(self, opts: dict) -> list[Case]:  # pragma: no cover - abstract
        raise NotImplementedError

    def line(self, cases: list[Case], summary: dict) -> str:
        parts = [f"{c.name}: dev {_fmt_pct(c.summary['max_speed_deviation_pct'])}, "
                 f"recovery {_fmt_s(c.summary['recovery_time_s'])}" + _limits_text(c.summary) for c in cases]
        stall = "STALLED" if summary["stalled"] else "no stall"
        return f"{self.name} ({cases[0].fmu.model_identifier}): " + "; ".join(parts) + \
            f"; min {summary['min_speed_rpm']:.0f} rpm; {stall}"


def _case_summary(fmu: Fmu, trace: Trace, event_time: float, speed: str = "engine_speed",
                  stalled: bool | None = None) -> dict:
    """The SPEC summary fields of one run from its `speed` column; `stalled` defaults to the FMU's flag."""
    if stalled is None:
        stalled = bool(trace["stalled"][-1]) if "stalled" in trace else False
    summary = metrics.speed_summary(trace.time, trace[speed], trace["speed_setpoint"],
                                    event_time, stalled)
    summary.update(metrics.limit_summary(trace.time, trace, event_time, stalled))
    summary["engine"] = fmu.model_identifier
    summary["fmu"] = str(fmu.path)
    summary["trace_units"] = trace.units
    if trace.warnings:
        summary["fmu_warnings"] = trace.warnings
    return summary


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
            summary = _case_summary(fmu, trace, ramp.t_start)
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


#: Genset shaft inertia default: J = 2 H S / omega^2 with H = 0.9 s, S = 2 MVA, 1800 rpm.
GENSET_INERTIA_KGM2 = 100.0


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
        summary = _case_summary(fmu, trace, t_step)
        summary.update(metrics.frequency_summary(trace.time, trace["engine_speed"], trace["speed_setpoint"],
                                                 t_step, summary["stalled"]))
        summary.update(from_kw=opts["from_kw"], to_kw=opts["to_kw"], rpm=opts["rpm"],
                       shaft_inertia_kgm2=params["shaft_inertia"], step_time_s=t_step)
        name = f"{opts['from_kw']:g}-{opts['to_kw']:g}kW"
        summary["case"] = name
        return [Case(name, fmu, trace, summary, t_step, t_step, params, "genset")]

    def line(self, cases, summary):
        s = cases[0].summary
        return _frequency_line(self.name, cases[0], f"J {s['shaft_inertia_kgm2']:g} kg m^2")


def _frequency_line(scenario: str, case: Case, machine: str) -> str:
    """The one-line result of a load step on a generator: nadir, dip, recovery, ISO class."""
    s = case.summary
    cls = "no ISO 8528-5 class" if not s["iso8528_class"] else \
        f"{s['iso8528_class']} (back within +-{s['iso8528_band_pct']:g} % in {_fmt_s(s['iso8528_recovery_time_s'])})"
    stall = "STALLED" if s["stalled"] else "no stall"
    return (f"{scenario} ({case.fmu.model_identifier}, {s['from_kw']:g} -> {s['to_kw']:g} kW at "
            f"{s['rpm']:g} rpm, {machine}): nadir {s['frequency_nadir_hz']:.2f} Hz "
            f"(dip {_fmt_pct(s['frequency_dip_pct'])}), recovery to +-{metrics.RECOVERY_BAND_PCT:g} % "
            f"{_fmt_s(s['recovery_time_s'])}, {cls}; {stall}")


class Microgrid(Scenario):
    """The engine FMU in shaft_mode 1 under the synchronous machine of an islanded ANDES grid.

    The physics and the master are in `spool.microgrid` (ANDES is imported
    only when this scenario runs); this class turns the options into an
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
        Option("after-s", float, 12.0, "time simulated after the step [s]", at_least=0.0),
    )

    def island(self, opts: dict, fmu: Fmu, speed: float):
        """The `IslandSpec` the options describe, and the engine's rated power [W]."""
        from .microgrid import RATED_POWER_FACTOR, IslandSpec, inertia_h_from_j

        rated_w = max_torque_at(fmu, speed, opts["param"]) * speed
        mva = opts["machine_mva"] or rated_w / RATED_POWER_FACTOR / 1e6
        h = opts["inertia_h"] or inertia_h_from_j(GENSET_INERTIA_KGM2, mva, speed)
        to_kw = opts["to_kw"] if opts["to_pct"] is None else opts["to_pct"] / 100.0 * rated_w / W_PER_KW
        return IslandSpec(machine_mva=mva, inertia_h=h, rated_rpm=opts["rpm"], from_kw=opts["from_kw"],
                          to_kw=to_kw, step_time_s=opts["step_at_s"], load_pf=opts["load_pf"]), rated_w

    def cases(self, opts):
        import andes

        from .microgrid import inertia_h_from_j, run_island

        fmu = open_engine(ENGINE_FMUS[opts["engine"]], opts["fmu"])
        params = dict(opts["param"])
        speed = rpm_to_rads(opts["rpm"])
        spec, rated_w = self.island(opts, fmu, speed)
        run, _ = run_island(fmu, spec, spec.step_time_s + opts["after_s"], opts["dt_s"], parameters=params)
        trace = run.trace
        t_step = spec.step_time_s
        fmu_stalled = bool(trace["stalled"][-1]) if "stalled" in trace else False
        stalled = fmu_stalled or run.collapsed_at_s is not None
        summary = _case_summary(fmu, trace, t_step, speed="shaft_speed", stalled=stalled)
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
            grid_model=f"ANDES {andes.__version__}: GENROU + SEXS, line, constant-power PQ",
        )
        if run.warnings:
            summary["grid_warnings"] = run.warnings
        name = f"{spec.from_kw:g}-{spec.to_kw:.0f}kW"
        summary["case"] = name
        params["shaft_mode"] = 1
        return [Case(name, fmu, trace, summary, t_step, t_step, params, "microgrid", speed_column="shaft_speed")]

    def line(self, cases, summary):
        s = cases[0].summary
        return _frequency_line(self.name, cases[0], f"{s['machine_mva']:.2f} MVA, H {s['inertia_h_s']:.2f} s")


SCENARIOS: dict[str, Scenario] = {
    s.name: s for s in (
        EngineRamp("diesel-ramp", "DieselEngine",
                   "load ramps on the state-based diesel (default: the Table 2-6 ramps)"),
        EngineRamp("simplified-ramp", "SimplifiedDiesel",
                   "load ramps on the transfer-function diesel (default: the Table 2-3 ramps)"),
        GasRamp("gas-ramp", "GasEngine",
                "load ramps on the lean-burn gas engine (default: section 3.2's ramp A, 15 -> 40 %)",
                default_ramps=((15.0, 40.0),)),
        GensetLoadStep(),
        Microgrid(),
    )
}

#: Figures a scenario module adds for its kind of case (beside plots.case_figures).
CASE_FIGURES: dict[str, Callable] = {}

# Scenarios in their own modules register themselves into SCENARIOS and
# CASE_FIGURES (they import this module, so they come last).
from . import frac  # noqa: E402,F401  (frac-shift)


def run_scenario(name: str, options: Mapping[str, object] | None = None) -> Result:
    """Run the scenario `name` with `options` (dashes or underscores, missing ones defaulted)."""
    try:
        scenario = SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}") from None
    return scenario.run(options)


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serializable: {type(x)}")


def _clean(obj):
    """NaN and infinity are not JSON: write them as null."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def write_json(path: Path, data: dict):
    with open(path, "w") as f:
        json.dump(_clean(data), f, indent=2, default=_json_default)
        f.write("\n")


def write_result(result: Result, out_dir: str | os.PathLike, plots: bool = True) -> Path:
    """Write summary.json, trace.csv and the PNGs of a result into `out_dir`.

    One case: everything in `out_dir`. Several (the default three ramps): one
    subfolder per case with its own files, plus in `out_dir` the combined
    summary, a trace.csv of all cases (first column `case`, the index into
    summary.json's `cases`) and an overlay plot.
    """
    from . import plots as plotting  # matplotlib only when writing

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if len(result.cases) == 1:
        case = result.cases[0]
        case.trace.write_csv(out / "trace.csv")
        if plots:
            plotting.case_figures(case, out)
            if case.kind in CASE_FIGURES:
                CASE_FIGURES[case.kind](case, out)
    else:
        for case in result.cases:
            sub = out / case.name
            sub.mkdir(exist_ok=True)
            case.trace.write_csv(sub / "trace.csv")
            write_json(sub / "summary.json", {**case.summary, "scenario": result.scenario})
            if plots:
                plotting.case_figures(case, sub)
                if case.kind in CASE_FIGURES:
                    CASE_FIGURES[case.kind](case, sub)
        stacked = np.vstack([np.column_stack([np.full(len(c.trace.data), i), c.trace.data])
                             for i, c in enumerate(result.cases)])
        Trace(["case"] + result.cases[0].trace.names, stacked).write_csv(out / "trace.csv")
        if plots:
            plotting.overlay_figure(result.cases, out / "ramps.png", result.scenario)
    write_json(out / "summary.json", result.summary)
    return out
