"""A frac spread (issue 19): N pump units into one FracManifold, and the operator's rate controller.

Each pump unit is an engine FMU (DieselEngine, or GasEngine rated 2500 hp) driving a
FracDriveline, coupled inside the unit as `spool.frac` couples them (`PumpUnit`). The units'
pump flows go into the `FracManifold` FMU, whose discharge pressure every driveline pumps
against. `SpreadController` is the operator: a total-rate setpoint, every unit in the same gear,
each unit's engine speed set from the rate it must pump (the pump's displacement and
volumetric efficiency) and trimmed by a PI on the measured well rate; an upshift of all units at
once; a unit trip (its engine commanded to stop, the others take its share within their speed
limit).

The spread is a federation (`spool.federation`): one federate per unit, one for the manifold,
one for the controller, stepped Jacobi on one time grid. `federation.run_in_process` runs it
in this process; `federation.run_helics` runs the same specs as HELICS federates, across
processes or machines, with the same results.

The controller sees the units' and the manifold's outputs at t_k and its commands act from
t_{k+1} (one communication step later, as a federate of its own on HELICS sees them).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Callable, Mapping

from .cosim import ENGINE_FMUS, Fmu, Prefixed, find_fmu
from .federation import FederateSpec
from .frac import LOAD_LIMIT, MAX_RPM, PumpData, engine_parameters, start_coupled
from .units import BBL_MIN_PER_M3S, PA_PER_PSI, rpm_to_rads

#: Engine speed the controller keeps each unit within [rpm]. Below 1500 rpm the diesel lugs: its
#: steady torque within the smoke limit falls from 9526 N.m at 1450 rpm to 3683 N.m at 1400 rpm
#: (DieselEngine's steady start, bisected on load_torque), as its turbochargers' boost falls away.
#: Above: the section 4.3 ceiling (1950 rpm, the frac master's top commanded speed).
MIN_RPM = 1500.0
MAX_SPREAD_RPM = MAX_RPM
#: The default stage: the rate that needs this speed in the gear below the highest that carries the
#: pressure [rpm] (beyond its ceiling: the step to it shifts every unit up), started from this
#: share of it [%] (1800 rpm in that gear).
DEFAULT_STAGE_RPM = 2000.0
DEFAULT_START_PCT = 90.0
#: When the default stage steps to its rate [s].
DEFAULT_STEP_S = 10.0
#: A tripped unit's speed command: the engines' lowest admissible setpoint (1 rad/s), fuel off.
TRIP_SPEED = 1.0
#: The rate PI: proportional gain on the relative rate error, integral gain [1/s], and the time
#: constant of the filter on the measured well rate [s] (it smooths the plungers' ripple).
RATE_KP = 0.3
RATE_KI = 0.6
RATE_FILTER_S = 0.2
#: After a gear command or a unit lost, the PI is held this long [s]: the converter unlocks and
#: relocks within 1 s of the command (FracDriveline's shift), and the rate dip it makes is not one
#: more engine speed would fix.
HOLD_AFTER_EVENT_S = 2.0
#: Friction's share of the stage's pressure at its rate, % [E: pipe and perforation friction of a
#: slickwater stage; FracManifold's default well, 5000 of 12000 psi at 100 bbl/min, is 42 %].
FRICTION_PCT = 40.0
#: A unit at its torque limit: load fraction at least this.
TORQUE_LIMIT_FRACTION = 0.98

#: The unit outputs every run records (and a HELICS run publishes): what the summary and plots read.
UNIT_COLUMNS = ("engine_speed", "brake_torque", "load_fraction", "stalled", "turbo_speed",
                "intake_manifold_pressure", "gear", "lockup_engaged", "impeller_torque", "pump_speed",
                "pump_flow_rate")
#: Engine-specific columns recorded where the engine has them.
ENGINE_EXTRA_COLUMNS = ("throttle_position", "smoke_limited")
MANIFOLD_COLUMNS = ("discharge_pressure", "well_flow_rate", "total_pump_flow", "friction_pressure",
                    "pumped_volume", "well_volume", "stored_volume")


def recorded_columns(eng_fmu: Fmu, drv_fmu: Fmu) -> list[str]:
    """A unit's outputs every run records: UNIT_COLUMNS, and ENGINE_EXTRA_COLUMNS its engine has."""
    return [n for n in UNIT_COLUMNS + ENGINE_EXTRA_COLUMNS if n in eng_fmu.outputs or n in drv_fmu.outputs]


def unit_prefix(i: int) -> str:
    """Trace prefix of unit i (1-based), as the genset fleet names its units."""
    return f"u{i}."


def unit_engines(engine: str, n: int) -> list[str]:
    """Each unit's engine: all diesel, all gas, or mixed (odd units diesel, even units gas)."""
    if engine == "mixed":
        return ["diesel" if i % 2 == 0 else "gas" for i in range(n)]
    if engine not in ENGINE_FMUS or engine == "simplified":
        raise ValueError(f"--engine must be diesel, gas or mixed, got {engine!r}")
    return [engine] * n


class PumpUnit:
    """One pump unit as one participant: its engine and driveline coupled inside (Jacobi at each
    communication step, engine_speed -> driveline, impeller_torque -> load_torque), as
    `spool.frac` couples the pair. Inputs go to whichever FMU has them (speed_setpoint to the
    engine; gear_command, discharge_pressure, suction_pressure to the driveline)."""

    def __init__(self, eng_fmu: Fmu, drv_fmu: Fmu, eng_params: Mapping, drv_params: Mapping):
        self.eng_fmu, self.drv_fmu = eng_fmu, drv_fmu
        self.eng_params, self.drv_params = dict(eng_params), dict(drv_params)
        self.eng = self.drv = None
        self.name = f"{eng_fmu.model_identifier} + FracDriveline"
        both = set(eng_fmu.outputs) & set(drv_fmu.outputs)
        if both:
            raise ValueError(f"{eng_fmu.model_identifier} and FracDriveline both output {sorted(both)}")
        self.output_names = recorded_columns(eng_fmu, drv_fmu)
        self._y: dict[str, object] = {}

    def start(self, speed_setpoint: float, gear: int, discharge: float, suction: float, t0: float = 0.0):
        drv_in = {"gear_command": gear, "discharge_pressure": discharge, "suction_pressure": suction}
        self.eng, self.drv, _, _ = start_coupled(self.eng_fmu, self.drv_fmu, self.eng_params, self.drv_params,
                                                 speed_setpoint, drv_in, t0)
        self._read()

    def _read(self):
        self._y = {**self.eng.outputs(), **self.drv.outputs()}

    @property
    def warnings(self) -> list[str]:
        return [w for inst in (self.eng, self.drv) if inst is not None for w in inst.warnings]

    @property
    def log(self):
        return [m for inst in (self.eng, self.drv) if inst is not None for m in inst.log]

    @property
    def units(self) -> dict:
        """Every variable of both FMUs by name (known before the start)."""
        fmus = (self.drv_fmu, self.eng_fmu)
        return {name: v.unit for f in fmus for name, v in f.variables.items()}

    @property
    def display_units(self) -> dict:
        fmus = (self.drv_fmu, self.eng_fmu)
        return {name: v.display for f in fmus for name, v in f.variables.items() if v.display is not None}

    def outputs(self) -> dict:
        return self._y

    def set(self, values: Mapping[str, object]) -> None:
        eng = {n: v for n, v in values.items() if n in self.eng_fmu.inputs}
        drv = {n: v for n, v in values.items() if n not in eng}
        if eng:
            self.eng.set(eng)
        if drv:
            self.drv.set(drv)

    def do_step(self, t: float, h: float) -> None:
        self.drv.set({"engine_speed": self._y["engine_speed"]})
        self.eng.set({"load_torque": self._y["impeller_torque"]})
        self.eng.do_step(t, h)
        self.drv.do_step(t, h)
        self._read()

    def free(self):
        for inst in (self.eng, self.drv):
            if inst is not None:
                inst.free()
        self.eng = self.drv = None


@dataclass(frozen=True)
class StagePlan:
    """What the operator runs: JSON-able, so a controller federate on another machine gets it whole."""

    units: int
    rate: float                    # m3/s, the stage's total rate
    start_rate: float              # m3/s, the rate before the step to `rate`
    step_s: float | None           # when the rate steps to `rate` (None: it starts there)
    max_gear: int                  # the highest gear that carries the pressure within the torque limit
    trip_unit: int | None          # 1-based
    trip_s: float | None
    discharge_pressure: float      # Pa, the stage's pressure at its rate (the speeds' feed-forward)
    suction_pressure: float        # Pa
    pump: dict                     # PumpData as a dict

    @property
    def pump_data(self) -> PumpData:
        p = dict(self.pump)
        p["gear_ratios"] = tuple(p["gear_ratios"])
        return PumpData(**p)

    @property
    def dp(self) -> float:
        return self.discharge_pressure - self.suction_pressure

    def rate_at(self, t: float) -> float:
        return self.rate if self.step_s is None or t >= self.step_s - 1e-9 else self.start_rate

    def gear_for(self, share: float) -> int:
        """The operator's gear for one unit's share of the rate [m3/s]: the highest gear, up to
        `max_gear`, in which the engine runs at MIN_RPM or faster (the fewest engine revolutions per
        barrel, with the engine where it carries its load); gear 1 if none. With the gears' steps
        (at most 1.27) below MAX_SPREAD_RPM / MIN_RPM (1.3) that speed is within the ceiling
        whenever a lower gear exceeds it."""
        pump = self.pump_data
        for g in range(self.max_gear, 0, -1):
            if pump.engine_speed(share, g, self.dp) >= rpm_to_rads(MIN_RPM):
                return g
        return 1

    def start_gear(self) -> int:
        return self.gear_for(self.rate_at(0.0) / self.units)

    def start_speed(self) -> float:
        """Every unit's engine speed at the start [rad/s]: its share of the rate in the start gear."""
        share = self.rate_at(0.0) / self.units
        return self.pump_data.engine_speed(share, self.gear_for(share), self.dp)


class SpreadController:
    """The operator of the spread, as a participant: inputs are each unit's engine speed, engaged
    gear, load fraction and stall flag and the manifold's well rate; outputs are each unit's speed
    and gear commands, the rate setpoint, the PI's trim and the units running.

    Each unit running pumps an equal share of the setpoint. Its gear: `StagePlan.gear_for` the
    share, chosen again (for every unit at once) when the setpoint steps or a unit is lost; while
    a unit shifts (its engaged gear not yet the commanded one) its speed command is held. Its
    speed command: the speed that pumps the share in the gear (`frac.PumpData.engine_speed`)
    times (1 + kp e + trim), e the relative error of the filtered well rate, within [MIN_RPM,
    MAX_SPREAD_RPM]. The trim integrates ki e, held for HOLD_AFTER_EVENT_S after a gear command
    or a unit lost, and not wound beyond where every running unit sits at a speed limit. A stalled
    unit (its latched flag) or the tripped one leaves the share.
    """

    name = "SpreadController"
    #: What the controller reads of each unit, and what it commands each, with their units.
    UNIT_INPUTS = {"engine_speed": "rad/s", "gear": None, "load_fraction": "1", "stalled": None}
    UNIT_OUTPUTS = {"speed_command": "rad/s", "gear_command": None, "at_limit": None}
    #: Its outputs for the whole spread.
    SPREAD_OUTPUTS = {"rate_setpoint": "m3/s", "rate_measured": "m3/s", "rate_trim": "1", "units_running": "1"}

    def __init__(self, plan: StagePlan):
        self.plan = plan
        self.pump = plan.pump_data
        n = plan.units
        self.warnings: list[str] = []
        self.log: list = []
        outputs = {**self.SPREAD_OUTPUTS,
                   **{unit_prefix(i) + c: u for i in range(1, n + 1) for c, u in self.UNIT_OUTPUTS.items()}}
        self.output_names = list(outputs)
        self.units = {**outputs, **{name: unit for name, (_, unit) in self.sources(n).items()}}
        self.display_units = {}
        self.inputs: dict[str, float] = {}
        self.rate_filtered = plan.rate_at(0.0)
        self.trim = 0.0
        self.hold_until = -math.inf
        self.lost: set[int] = set()
        self.gear = plan.start_gear()
        self.setpoint = plan.rate_at(0.0)
        start = plan.start_speed()
        self._y = {"rate_setpoint": self.setpoint, "rate_measured": self.setpoint, "rate_trim": 0.0,
                   "units_running": n}
        for i in range(1, n + 1):
            p = unit_prefix(i)
            self._y.update({f"{p}speed_command": start, f"{p}gear_command": self.gear, f"{p}at_limit": 0})

    @classmethod
    def sources(cls, n: int) -> dict[str, tuple[str, str | None]]:
        """Each input by name: the federate it comes from, and its unit."""
        out = {"manifold.well_flow_rate": ("manifold", "m3/s")}
        for i in range(1, n + 1):
            out.update({unit_prefix(i) + c: (f"unit{i}", u) for c, u in cls.UNIT_INPUTS.items()})
        return out

    def start(self, inputs: Mapping[str, float]) -> None:
        """Nothing to initialize: the commands at the start are the plan's."""

    def outputs(self) -> dict:
        return self._y

    def set(self, values: Mapping[str, object]) -> None:
        self.inputs.update(values)

    def _running(self, t_next: float) -> list[int]:
        """The units still pumping; a unit newly lost (tripped or stalled) is remembered."""
        plan, running = self.plan, []
        for i in range(1, plan.units + 1):
            tripped = plan.trip_unit == i and t_next >= plan.trip_s - 1e-9
            if tripped or self.inputs.get(f"{unit_prefix(i)}stalled", 0.0) >= 0.5:
                self.lost.add(i)
            else:
                running.append(i)
        return running

    def do_step(self, t: float, h: float) -> None:
        """The commands that act from t + h, from the outputs at t."""
        plan, n = self.plan, self.plan.units
        t_next = t + h
        lost_before = len(self.lost)
        running = self._running(t_next)
        setpoint = plan.rate_at(t_next)
        share = setpoint / max(len(running), 1)
        if len(self.lost) != lost_before or setpoint != self.setpoint:
            self.setpoint = setpoint
            self.hold_until = t_next + HOLD_AFTER_EVENT_S
            self.gear = plan.gear_for(share)
        measured = float(self.inputs.get("manifold.well_flow_rate", setpoint))
        self.rate_filtered += (measured - self.rate_filtered) * min(1.0, h / RATE_FILTER_S)
        error = (setpoint - self.rate_filtered) / setpoint
        held = t_next < self.hold_until
        lo, hi = rpm_to_rads(MIN_RPM), rpm_to_rads(MAX_SPREAD_RPM)
        commands, at_hi, at_lo = {}, [], []
        for i in running:
            p = unit_prefix(i)
            if int(round(self.inputs.get(f"{p}gear", self.gear))) != self.gear:
                # shifting (the converter open): hold the speed until the new gear engages, as the frac master does
                commands[i] = self._y[f"{p}speed_command"]
                continue
            ff = self.pump.engine_speed(share, self.gear, plan.dp)
            raw = ff * (1.0 + (0.0 if held else RATE_KP * error) + self.trim)
            commands[i] = min(max(raw, lo), hi)
            at_hi.append(raw >= hi)
            at_lo.append(raw <= lo)
        if not held and running and not (error > 0 and all(at_hi)) and not (error < 0 and all(at_lo)):
            self.trim += RATE_KI * error * h
        y = {"rate_setpoint": setpoint, "rate_measured": self.rate_filtered, "rate_trim": self.trim,
             "units_running": len(running)}
        for i in range(1, n + 1):
            p = unit_prefix(i)
            torque_bound = self.inputs.get(f"{p}load_fraction", 0.0) >= TORQUE_LIMIT_FRACTION
            y[f"{p}speed_command"] = commands.get(i, TRIP_SPEED)
            y[f"{p}gear_command"] = self.gear
            y[f"{p}at_limit"] = int(i in commands and (commands[i] >= hi or torque_bound))
        self._y = y

    def free(self):
        pass


# --------------------------------------------------------------------------
# Groups (one per federate) and their specs
# --------------------------------------------------------------------------

@dataclass
class _Group:
    """One federate's one participant (see `spool.federation.Group`): `starter(inputs)` initializes
    it, `owner` frees what it holds (the FMU instances)."""

    participant: object
    starter: Callable[[Mapping[str, float]], None]
    owner: object
    connections: tuple = ()

    @property
    def participants(self) -> list:
        return [self.participant]

    def start(self, inputs: Mapping[str, float]) -> None:
        self.starter(inputs)

    def free(self) -> None:
        self.owner.free()


def build_unit(index: int, engine: str, fmu: str | None, eng_params: dict, drv_params: dict,
               plan: dict) -> _Group:
    """Unit `index`'s federate: its engine and driveline, started at the plan's speed, gear and pressure."""
    plan = StagePlan(**plan)
    unit = PumpUnit(Fmu.open(find_fmu(ENGINE_FMUS[engine], fmu)), Fmu.open(find_fmu("FracDriveline", fmu)),
                    engine_parameters(engine, eng_params), drv_params)
    def starter(inputs):
        unit.start(plan.start_speed(), plan.start_gear(), plan.discharge_pressure, plan.suction_pressure)
    return _Group(Prefixed(unit, unit_prefix(index)), starter, unit)


def build_manifold(units: int, fmu: str | None, params: dict) -> _Group:
    """The manifold's federate: FracManifold, started at steady state from the units' start flows."""
    inst = Fmu.open(find_fmu("FracManifold", fmu)).instance("manifold")
    part = Prefixed(inst, "manifold.")

    def starter(inputs):
        flows = {f"pump_flow[{i}]": inputs[f"manifold.pump_flow[{i}]"] for i in range(1, units + 1)}
        inst.enter({"pump_units": units, **params}, flows)
        inst.exit_initialization_mode()
    return _Group(part, starter, inst)


def build_controller(plan: dict) -> _Group:
    """The controller's federate."""
    ctl = SpreadController(StagePlan(**plan))
    return _Group(ctl, ctl.start, ctl)


@dataclass(frozen=True)
class Spread:
    """A spread ready to run: its federates' specs and what the summary needs to know."""

    specs: list[FederateSpec]
    plan: StagePlan
    engines: list[str]
    manifold_params: dict


def plan_spread(units: int, engine: str, pressure_psi: float, rate_bbl_min: float | None = None, *,
                start_rate_pct: float = DEFAULT_START_PCT, step_s: float | None = DEFAULT_STEP_S,
                trip_unit: int | None = None, trip_s: float | None = None, suction_psi: float = 60.0,
                friction_pct: float = FRICTION_PCT, fmu: str | None = None,
                eng_params: Mapping | None = None, drv_params: Mapping | None = None) -> Spread:
    """The federation of a stage: its rate, the rate before the step to it, and the well that gives
    `pressure_psi` at the stage rate (FracManifold's `well_pressure` and `friction_coefficient`,
    `friction_pct` of the pressure friction).

    Gears go up to the highest that carries the pressure within 85 % of the 2500 hp rated torque
    (the frac master's limit, `spool.frac.LOAD_LIMIT`). The default stage rate is what the units
    pump at DEFAULT_STAGE_RPM in the gear below that one: beyond that gear's ceiling, so the step
    to it is an upshift of every unit, the frac-shift upshift at that pressure.
    """
    if not 1 <= units <= 32:
        raise ValueError(f"--units must be 1..32 (FracManifold's pump ports), got {units}")
    engines = unit_engines(engine, units)
    drv_fmu = Fmu.open(find_fmu("FracDriveline", fmu))
    drv_params = dict(drv_params or {})
    p_d, p_s = pressure_psi * PA_PER_PSI, suction_psi * PA_PER_PSI
    pump = PumpData.of(drv_fmu, drv_params)
    carried = [g for g in range(1, len(pump.gear_ratios) + 1) if pump.carries(g, p_d - p_s)]
    if not carried:
        raise ValueError(f"no gear carries {pressure_psi:g} psi within {LOAD_LIMIT:.0%} of the rated torque")
    max_gear = max(carried)
    if rate_bbl_min is None:
        rate = units * rpm_to_rads(DEFAULT_STAGE_RPM) / pump.engine_speed(1.0, max(max_gear - 1, 1), p_d - p_s)
    else:
        rate = rate_bbl_min / BBL_MIN_PER_M3S
    if not 0.0 < start_rate_pct <= 100.0:
        raise ValueError(f"--start-rate-pct must be in (0, 100], got {start_rate_pct:g}")
    if trip_unit is not None and not 1 <= trip_unit <= units:
        raise ValueError(f"--trip-unit must be 1..{units}, got {trip_unit}")
    if (trip_unit is None) != (trip_s is None):
        raise ValueError("--trip-unit and --trip-s go together")
    if not 0.0 < friction_pct < 100.0:
        raise ValueError(f"--friction-pct must be in (0, 100), got {friction_pct:g}")
    friction = friction_pct / 100.0 * p_d
    plan = StagePlan(units, rate, rate * start_rate_pct / 100.0 if step_s is not None else rate, step_s, max_gear,
                     trip_unit, trip_s, p_d, p_s, asdict(pump))
    start_rpm = plan.start_speed() / rpm_to_rads(1.0)
    if not MIN_RPM - 1e-9 <= start_rpm <= MAX_SPREAD_RPM + 1e-9:
        raise ValueError(f"{plan.start_rate * BBL_MIN_PER_M3S:.1f} bbl/min from {units} units needs {start_rpm:.0f} rpm "
                         f"in gear {plan.start_gear()}, outside {MIN_RPM:.0f}-{MAX_SPREAD_RPM:.0f} rpm (gears 1-"
                         f"{max_gear} carry {pressure_psi:g} psi): change --rate-bbl-min, --start-rate-pct or --units")
    manifold_params = {"well_pressure": p_d - friction, "friction_coefficient": friction / (rate * rate)}
    plan_d = asdict(plan)
    specs = []
    for i, eng in enumerate(engines, start=1):
        p = unit_prefix(i)
        specs.append(FederateSpec(
            f"unit{i}", "spool.spread:build_unit",
            {"index": i, "engine": eng, "fmu": fmu, "eng_params": dict(eng_params or {}),
             "drv_params": drv_params, "plan": plan_d},
            inputs={f"{p}speed_setpoint": f"controller/{p}speed_command",
                    f"{p}gear_command": f"controller/{p}gear_command",
                    f"{p}discharge_pressure": "manifold/manifold.discharge_pressure"},
            published=[p + c for c in recorded_columns(Fmu.open(find_fmu(ENGINE_FMUS[eng], fmu)), drv_fmu)]))
    specs.append(FederateSpec(
        "manifold", "spool.spread:build_manifold", {"units": units, "fmu": fmu, "params": manifold_params},
        inputs={f"manifold.pump_flow[{i}]": f"unit{i}/{unit_prefix(i)}pump_flow_rate" for i in range(1, units + 1)},
        published=["manifold." + c for c in MANIFOLD_COLUMNS], start_after_others=True))
    controller_inputs = {name: f"{federate}/{name}" for name, (federate, _) in SpreadController.sources(units).items()}
    ctl = SpreadController(plan)
    specs.append(FederateSpec("controller", "spool.spread:build_controller", {"plan": plan_d},
                              inputs=controller_inputs, published=list(ctl.output_names)))
    return Spread(specs, plan, engines, manifold_params)


