"""What every scenario of `spool run` is made of (SPEC section 2): options,
cases and results, the input functions of the dynamometer and the genset,
the engine helpers, the `Scenario` base class and the summary of one case.

A scenario turns its options into one or more runs ("cases") of FMUs and
each case's trace into the summary fields of `spool.metrics`. A new scenario
is a subclass of `Scenario` with its options and a `cases` method, in its own
module of this package, listed in the registry (`spool.scenarios`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from dataclasses import dataclass, field
from typing import Callable, Mapping

from .. import metrics
from ..cosim import Fmu, Instance, Trace, find_fmu
from ..units import lbft_to_nm

#: The commanded speed of the dissertation's tests [rpm].
TABLE_RPM = 1800.0
#: Genset shaft inertia default: J = 2 H S / omega^2 with H = 0.9 s, S = 2 MVA, 1800 rpm.
GENSET_INERTIA_KGM2 = 100.0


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


def read_start_values(path) -> dict[str, object]:
    """A JSON file of FMU parameter start values, ``{"name": value, ...}`` (the form fmpy's
    ``start_values`` takes)."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"--params {path}: no such file") from None
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"--params {path}: not a JSON file of start values ({e})") from None
    if not isinstance(data, dict) or not all(isinstance(v, (int, float, bool, str)) for v in data.values()):
        raise ValueError(f"--params {path}: expected a JSON object of parameter names and values")
    return data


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
    #: a study's own figures beyond its cases' (``figures(out_dir)`` -> the PNGs written), or None
    figures: Callable[[Path], list] | None = None

    def line(self) -> str:
        """The one-line summary `spool run` prints."""
        return self.summary.get("line", "")


def fmt_pct(x):
    return "n/a" if x is None else f"{x:.2f} %"


def fmt_s(x):
    return "never" if x is None else f"{x:.2f} s"


def limits_text(summary: dict) -> str:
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


def unsettled_text(summary: dict) -> str:
    """Why a running engine shows no recovery: it has not stayed back in the band by the end."""
    if summary["stalled"] or summary["settled"]:
        return ""
    return " (not settled: the speed has not stayed in the band by the end of the run)"


def combine(cases: list[Case]) -> dict:
    """Worst case over several cases (largest deviation, slowest recovery, ...), plus each case."""
    summaries = [c.summary for c in cases]
    recoveries = [s["recovery_time_s"] for s in summaries]
    return {
        "max_speed_deviation_pct": max(s["max_speed_deviation_pct"] for s in summaries),
        "recovery_time_s": None if any(r is None for r in recoveries) else max(recoveries),
        "settled": all(s["settled"] for s in summaries),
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
        return fmu.value("max_torque", parameters)
    raise ValueError(f"{fmu.model_identifier} has neither a load_fraction output nor a max_torque "
                     "parameter: give the maximum torque with --max-torque-lbft")


def rated_power(fmu: Fmu, parameters: Mapping[str, object] | None = None) -> float:
    """The engine's ``rated_power`` [W]: the parameter as set, else its start value."""
    return fmu.value("rated_power", parameters)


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
            if o.choices and opts[o.dest] is not None and opts[o.dest] not in o.choices:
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
        parts = [f"{c.name}: dev {fmt_pct(c.summary['max_speed_deviation_pct'])}, "
                 f"recovery {fmt_s(c.summary['recovery_time_s'])}{unsettled_text(c.summary)}" + limits_text(c.summary)
                 for c in cases]
        stall = "STALLED" if summary["stalled"] else "no stall"
        return f"{self.name} ({cases[0].fmu.model_identifier}): " + "; ".join(parts) + \
            f"; min {summary['min_speed_rpm']:.0f} rpm; {stall}"


def case_summary(fmu: Fmu, trace: Trace, event_time: float, speed: str = "engine_speed",
                  stalled: bool | None = None) -> dict:
    """The SPEC summary fields of one run from its `speed` column; `stalled` defaults to the FMU's flag."""
    if stalled is None:
        stalled = bool(trace["stalled"][-1]) if "stalled" in trace else False
    summary = metrics.speed_summary(trace.time, trace[speed], trace["speed_setpoint"],
                                    event_time, stalled)
    summary.update(metrics.limit_summary(trace.time, trace, event_time, stalled))
    summary["engine"] = fmu.model_identifier
    summary["fmu"] = str(fmu.path)
    if trace.warnings:
        summary["fmu_warnings"] = trace.warnings
    return summary


def frequency_line(scenario: str, case: Case, machine: str) -> str:
    """The one-line result of a load step on a generator: nadir, dip, recovery, ISO class."""
    s = case.summary
    cls = "no ISO 8528-5 class" if not s["iso8528_class"] else \
        f"{s['iso8528_class']} (back within +-{s['iso8528_band_pct']:g} % in {fmt_s(s['iso8528_recovery_time_s'])})"
    stall = "STALLED" if s["stalled"] else "no stall"
    return (f"{scenario} ({case.fmu.model_identifier}, {s['from_kw']:g} -> {s['to_kw']:g} kW at "
            f"{s['rpm']:g} rpm, {machine}): nadir {s['frequency_nadir_hz']:.2f} Hz "
            f"(dip {fmt_pct(s['frequency_dip_pct'])}), recovery to +-{metrics.RECOVERY_BAND_PCT:g} % "
            f"{fmt_s(s['recovery_time_s'])}{unsettled_text(s)}, {cls}; {stall}")


