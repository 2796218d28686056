"""An engine FMU under the synchronous machine of a power-system model (the grid port, SPEC section 3).

Power-system tools keep the rotor's swing equation in their machine model, so
the engine FMU runs in ``shaft_mode`` 1: the master imposes the machine's speed
on ``shaft_speed`` and hands the engine's ``brake_torque`` back to the machine
as its mechanical torque. This module is that master, in three pieces:

* `couple` -- the engine's `Instance` and the machine (through
  `MachineAdapter`) on `cosim.run_coupled` over a `cosim.TimeGrid`, for any
  object with the small `Machine` interface below. It never invents a speed:
  whatever the machine model says goes to the FMU, and an FMU refusal (a machine speed of
  zero, negative or NaN is out of ``shaft_speed``'s range) comes back as
  `FmuError` with the FMU's own message and the time of the step;
* `AndesIsland` -- a `Machine` that is an islanded grid in ANDES (PyPI
  ``andes``, pinned in requirements.txt), built in code: one GENROU machine
  without governor, an SEXS exciter, a short line and a constant-power PQ
  load, with the load step as an ANDES ``Alter`` event on a communication
  point;
* `RigidShaft` -- a `Machine` that is just J dw/dt = T_engine - T_load: the
  simplest machine model, used by the tests to check the grid port against
  the FMU's own crankshaft (``shaft_mode`` 0), and a template for wrapping
  another tool's machine (OpenIPSL through an FMU, PowerFactory, ...).

Units across the port: ANDES works in per unit of its system base (Sb = 100
MVA) with the machine's speed in per unit of the rated (synchronous) speed; the
engine works in SI. The rated shaft speed is the engine's commanded speed, so
``shaft_speed = omega_pu * speed_setpoint``; the base torque of the machine is
Sn / omega_rated, so ``tm0 = brake_torque / (Sn / omega_rated) * Sn / Sb``
(a torque on the system base, not a power: ANDES's swing equation is
M d(omega)/dt = tm - te).

The exchange each communication step t_k -> t_k+1 (Gauss-Seidel, engine first):
read the machine speed at t_k, set it as ``shaft_speed``, step the engine over
[t_k, t_k+1] with the speed held, read its torque at t_k+1 and give it to the
machine, step the machine. That is `run_coupled`'s Gauss-Seidel order with
the engine first: a connection's target takes the source's value as soon as
the source has stepped. ANDES's trapezoidal rule then averages the old and
the new torque over the step, which is why the nadir converges quickly with the
step (docs/grid-port.md has the convergence numbers).
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Protocol, Sequence

import numpy as np

from .cosim import (Connection, DisplayUnit, Fmu, Instance, LogMessage, ParticipantError, Prefixed, TimeGrid, Trace,
                    run_coupled)
from .units import W_PER_KW, rpm_to_rads

#: Below this machine speed (per unit) the island has collapsed and the run
#: stops: a genset's under-frequency relay would have opened the breaker long
#: before, and driving the engine towards zero speed teaches nothing. It is
#: below every engine's stall speed, so a stalling engine has latched
#: ``stalled`` (its torque collapsed) by the time the run stops.
COLLAPSE_SPEED_PU = 0.1


class Machine(Protocol):
    """What `couple` needs of a machine model that owns the rotors of `units` engines.

    `start` returns, per unit, the machine speed (per unit) and the torque
    [N.m] its engine must deliver to hold it (the engine trims to it at
    initialization); `advance` integrates to `t_next` with the torques last
    given to `set_torque`; `observe` returns the machine's own columns for
    the trace (same keys every call); `columns` names each with its unit.
    """

    columns: Mapping[str, str]
    units: int

    def start(self, t0: float) -> Sequence[tuple[float, float]]: ...

    def speed_pu(self, unit: int) -> float: ...

    def set_torque(self, unit: int, torque_nm: float) -> None: ...

    def advance(self, t_next: float) -> None: ...

    def observe(self) -> Mapping[str, float]: ...


class GridError(ParticipantError, ValueError):
    """The power-system side failed: its case did not initialise, or a step did not converge.

    Carries ANDES's own messages (`grid_messages`), the engine's outputs at
    that moment (`engine_state`, empty if the engine had not started) and the
    trace recorded so far (`trace`), all in the exception text too.
    """

    def __init__(self, what: str, grid_messages=(), engine_state: Mapping | None = None, trace=None):
        self.what = what
        self.grid_messages = list(grid_messages)
        self.engine_state = dict(engine_state or {})
        self.trace = trace
        text = what
        if self.grid_messages:
            text += "; ANDES says: " + " | ".join(self.grid_messages)
        if self.engine_state:
            text += "; engine state: " + ", ".join(f"{k} = {_fmt(v)}" for k, v in self.engine_state.items())
        else:
            text += "; engine state: not started (the engine trims to the machine's torque after the grid initialises)"
        super().__init__(text)


def _fmt(v):
    return f"{v:.6g}" if isinstance(v, float) else str(v)


#: Engine outputs quoted in a GridError, when the FMU has them.
ENGINE_STATE_OUTPUTS = ("engine_speed", "brake_torque", "mechanical_power", "fuel_mass_flow", "air_fuel_ratio",
                        "intake_manifold_pressure", "throttle_position", "stalled")


def engine_state(outputs: Mapping[str, object]) -> dict:
    """The engine outputs a `GridError` quotes, of those the FMU has."""
    return {k: outputs[k] for k in ENGINE_STATE_OUTPUTS if k in outputs}


# --------------------------------------------------------------------------
# The engine and the machine on the coupled loop
# --------------------------------------------------------------------------

@dataclass
class CoupledRun:
    """What `couple` returns: the trace and how the run ended."""

    trace: Trace
    collapsed_at_s: float | None = None  # time the machine fell below COLLAPSE_SPEED_PU (run stopped)
    warnings: list[str] = field(default_factory=list)


def unit_prefix(unit: int, units: int) -> str:
    """The prefix of unit `unit`'s columns: none for one unit (the names a one-engine run always had),
    ``u1.``, ``u2.``, ... for several."""
    return "" if units == 1 else f"u{unit + 1}."


class MachineAdapter:
    """A `Machine` as a participant of `cosim.run_coupled`, beside the engines' `Instance`s.

    Outputs, per unit (prefixed by `unit_prefix`): the machine's ``speed`` in
    the engine's rad/s (for ``shaft_speed``) and ``speed_pu`` (for the
    collapse check); then its own columns, the only ones the trace records,
    with the units the machine declares. Inputs, per unit: ``torque`` [N.m],
    the engine's brake torque.
    """

    name = "the machine model"
    #: A machine's columns have no other unit to show them in.
    display_units: Mapping[str, DisplayUnit] = {}

    def __init__(self, machine: Machine, rated_speed: float):
        self.machine = machine
        self.rated_speed = rated_speed
        self.prefixes = [unit_prefix(i, machine.units) for i in range(machine.units)]
        self.torque_inputs = {p + "torque": i for i, p in enumerate(self.prefixes)}
        self.output_names = tuple(machine.columns)
        self.units: Mapping[str, str | None] = dict(machine.columns)
        self.warnings: list[str] = []
        self.log: list[LogMessage] = []

    def outputs(self) -> dict[str, float]:
        out: dict[str, float] = {}
        for i, p in enumerate(self.prefixes):
            w = self.machine.speed_pu(i)
            out[p + "speed"], out[p + "speed_pu"] = w * self.rated_speed, w
        return {**out, **self.machine.observe()}

    def set(self, values: Mapping[str, float]):
        for name, value in values.items():
            if name not in self.torque_inputs:
                raise KeyError(f"{self.name} has no input {name!r} (only {', '.join(self.torque_inputs)})")
            self.machine.set_torque(self.torque_inputs[name], value)

    def do_step(self, t: float, h: float):
        self.machine.advance(t + h)  # t_k+1 to the bit on a grid from 0: t_k+1 - t_k is exact (Sterbenz)


class SpeedBias(Protocol):
    """A load-sharing controller (`spool.sharing`): ``start``, each unit's ``speed_bias`` [rad/s] at the
    steady start, and the biases at t from each engine's outputs at t (its own names)."""

    start: Sequence[float]

    def __call__(self, t: float, outputs: Sequence[Mapping[str, object]]) -> Sequence[float]: ...


#: Builds the controller in initialization mode from the engines and each one's trim torque [N.m].
SharingFactory = Callable[[Sequence[Instance], Sequence[float]], SpeedBias]


def couple(fmus: Fmu | Sequence[Fmu], machine: Machine, grid: TimeGrid, speed_setpoint: float, *,
           parameters: Mapping[str, object] | Sequence[Mapping[str, object]] | None = None,
           speed_bias: SharingFactory | None = None,
           collapse_speed_pu: float = COLLAPSE_SPEED_PU, instance_name: str | None = None) -> CoupledRun:
    """Run engine FMUs in ``shaft_mode`` 1 under `machine`, one per unit, on the communication points of `grid`.

    `speed_setpoint` [rad/s] is every engine's commanded speed and the
    machines' rated speed (1 per unit). Each engine is initialized trimmed to
    the torque its machine asks for at its starting speed (the start value of
    ``load_torque`` in mode 1), with its unit's `parameters` (one mapping for
    all, or one per unit). `speed_bias`, given the instances in
    initialization mode and their trim torques, returns the load-sharing
    controller: its start biases are set before the instances leave
    initialization mode (a drooping unit starts steady only at the bias that
    puts its reference at the shaft's speed), and it sets each unit's
    ``speed_bias`` every step (none: the biases stay 0). The participants run on
    `cosim.run_coupled`, Gauss-Seidel with the engines first (the module
    docstring has the exchange), and stop early once a machine's speed is
    below `collapse_speed_pu`. Row k of the trace holds t_k, the inputs set
    for the step starting at t_k (``shaft_speed`` is the machine's speed at
    t_k), the engines' outputs at t_k and the machine's columns at t_k; with
    several units each engine's columns carry its `unit_prefix`.

    Raises `FmuError` (with the partial trace) when an FMU refuses a value,
    `GridError` (with the partial trace and the engines' state) when the
    machine model fails.
    """
    fmus = [fmus] if isinstance(fmus, Fmu) else list(fmus)
    n = machine.units
    if len(fmus) != n:
        raise ValueError(f"{len(fmus)} engine FMUs for a machine model of {n} units")
    params = [parameters or {}] * n if parameters is None or isinstance(parameters, Mapping) else list(parameters)
    t0 = grid.time(0)
    starts = machine.start(t0)
    prefixes = [unit_prefix(i, n) for i in range(n)]
    names = [instance_name or f"{f.model_identifier}-grid-port" for f in fmus]
    insts = [Instance(f, nm if n == 1 else f"{nm}-{i + 1}") for i, (f, nm) in enumerate(zip(fmus, names))]
    engines = [inst if n == 1 else Prefixed(inst, p) for inst, p in zip(insts, prefixes)]
    port = MachineAdapter(machine, speed_setpoint)
    try:
        for inst, p, (w0, torque0) in zip(insts, params, starts):
            inst.enter(parameters={**p, "shaft_mode": 1},
                       inputs={"speed_setpoint": speed_setpoint, "shaft_speed": w0 * speed_setpoint,
                               "load_torque": torque0},
                       start_time=t0, stop_time=grid.time(grid.steps))
        bias = speed_bias(insts, [torque0 for _, torque0 in starts]) if speed_bias else None
        for inst, b in zip(insts, bias.start if bias else []):
            inst.set({"speed_bias": b})
        for inst in insts:
            inst.exit_initialization_mode()
        sharing = ["speed_bias"] if bias else []

        def inputs(t, ys):
            own = [{k.removeprefix(pre): v for k, v in y.items()} for y, pre in zip(ys[:n], prefixes)]
            b = bias(t, own) if bias else [0.0] * n
            common = [{pre + "speed_setpoint": speed_setpoint, **({pre + "speed_bias": x} if bias else {})}
                      for pre, x in zip(prefixes, b)]
            return [*common, {}]

        connections = [c for e, pre in zip(engines, prefixes)
                       for c in (Connection(e, pre + "brake_torque", port, pre + "torque"),
                                 Connection(port, pre + "speed", e, pre + "shaft_speed"))]
        recorded = [pre + name for pre in prefixes for name in ("speed_setpoint", *sharing, "shaft_speed")]
        trace = run_coupled(grid, [*engines, port], inputs, connections=connections, recorded=recorded,
                            gauss_seidel=True,
                            until=lambda t, ys: min(ys[n][pre + "speed_pu"] for pre in prefixes) < collapse_speed_pu)
        for inst in insts:
            inst.terminate()
    except GridError as e:
        state = {pre + k: v for inst, pre in zip(insts, prefixes) for k, v in engine_state(inst.outputs()).items()}
        raise GridError(e.what, e.grid_messages, state, e.trace) from None
    finally:
        for inst in insts:
            inst.free()
    collapsed = float(trace.time[-1]) if len(trace.time) <= grid.steps else None
    return CoupledRun(trace, collapsed, [w for inst in insts for w in inst.warnings])


# --------------------------------------------------------------------------
# A rigid shaft (the test's machine, and the template for other tools)
# --------------------------------------------------------------------------

class RigidShaft:
    """J d(omega)/dt = T_engine - T_load(t): the engine's crankshaft, integrated by the master.

    Semi-implicit Euler per communication step: the engine torque at the end
    of the step (what the FMU returns after stepping with the speed held) and
    the load at its start (zero-order hold, as a shaft_mode 0 master feeds
    ``load_torque``) drive the step, so it agrees with the FMU's own
    crankshaft to first order in the step.
    """

    columns = {"load_torque": "N.m"}
    units = 1

    def __init__(self, inertia_kgm2: float, rated_speed: float, load_torque: Callable[[float], float]):
        self.inertia = float(inertia_kgm2)
        self.rated_speed = float(rated_speed)
        self.load = load_torque
        self.omega = self.rated_speed
        self.torque = 0.0
        self.t = 0.0

    def start(self, t0):
        self.t = t0
        self.torque = self.load(t0)
        return [(1.0, self.torque)]

    def speed_pu(self, unit):
        return self.omega / self.rated_speed

    def set_torque(self, unit, torque_nm):
        self.torque = torque_nm

    def advance(self, t_next):
        self.omega += (t_next - self.t) / self.inertia * (self.torque - self.load(self.t))
        self.t = t_next

    def observe(self):
        return {"load_torque": self.load(self.t)}


# --------------------------------------------------------------------------
# The ANDES island
# --------------------------------------------------------------------------

#: Alternator data (GENROU, machine base): a 480 V, four-pole brushless
#: alternator of 1.5-2.5 MVA, read off manufacturers' data sheets of that
#: class (synchronous reactance 2.5-3.5 pu, transient 0.15-0.25, subtransient
#: 0.1-0.15, open-circuit transient time constant 2-3 s). ANDES's GENROU needs
#: xd'' = xq''. No damping term: the damper windings and the engine's own
#: torque-speed behaviour are the only damping.
GENROU_DATA = dict(ra=0.005, xl=0.08, xd=2.8, xq=1.6, xd1=0.2, xq1=0.4, xd2=0.13, xq2=0.13,
                   Td10=2.5, Td20=0.02, Tq10=0.3, Tq20=0.04, D=0.0)
#: Automatic voltage regulator (SEXS): a fast static exciter of a genset AVR.
SEXS_DATA = dict(TATB=0.1, TB=1.0, K=100.0, TE=0.05, EMIN=0.0, EMAX=5.0)
#: Cable from the alternator to the load switchboard (per unit on the machine base).
LINE_R_PU, LINE_X_PU = 0.005, 0.02
#: ANDES's system base [MVA] (its default): tm0 and the PQ powers are on it.
SYSTEM_BASE_MVA = 100.0
#: A genset's kVA rating is its kW at 0.8 power factor.
RATED_POWER_FACTOR = 0.8


@dataclass(frozen=True)
class Alternator:
    """One genset's alternator: rating [MVA] and the inertia constant [s, on that rating] of its whole
    rotating train (alternator, flywheel and the engine's crankshaft: the FMU carries none in shaft_mode 1)."""

    machine_mva: float
    inertia_h: float


@dataclass(frozen=True)
class PvPlant:
    """A converter-interfaced PV plant on the island (no inertia): its output [kW] before the event,
    and the drop: by `drop_pct` % of it, linearly over `drop_s` seconds from the island's event time
    (a cloud)."""

    kw: float
    drop_pct: float = 0.0
    drop_s: float = 1.0

    def output_kw(self, t: float, t_event: float) -> float:
        """The plant's commanded output at t [kW]."""
        done = min(max((t - t_event) / self.drop_s, 0.0), 1.0)
        return self.kw * (1.0 - self.drop_pct / 100.0 * done)


#: PVD1's frequency-trip curve (Hz): IEEE 1547-2018 category III ride-through, so that the plant stays
#: on through a genset island's excursions (ANDES's defaults, 59.5-60.5 Hz, trip it at the first
#: dip). Its voltage-trip curve is ANDES's (0.88-1.2 pu).
PV_FREQUENCY_TRIP_HZ = dict(ft0=56.5, ft1=57.0, ft2=61.8, ft3=62.0)
#: The plant's converter rating over its output before the event.
PV_HEADROOM = 1.2


@dataclass(frozen=True)
class IslandSpec:
    """The islanded grid: one alternator per genset on its own bus and cable to the load's
    switchboard, the load and its step. The units start sharing the load in proportion to their
    ratings."""

    alternators: tuple[Alternator, ...]
    rated_rpm: float
    from_kw: float
    to_kw: float
    step_time_s: float
    load_pf: float = 1.0
    voltage_kv: float = 0.48
    #: A PV plant carrying part of the load, whose drop starts at `step_time_s`.
    pv: PvPlant | None = None

    @property
    def genset_kw(self) -> float:
        """What the gensets carry at the start: the load less the PV plant's output."""
        return self.from_kw - (self.pv.kw if self.pv else 0.0)

    @property
    def frequency_hz(self) -> float:
        """Four-pole machine: 60 Hz at 1800 rpm, 50 Hz at 1500 rpm."""
        return self.rated_rpm / 30.0

    @property
    def machine_mva(self) -> float:
        """The island's generating capacity [MVA]."""
        return sum(a.machine_mva for a in self.alternators)

    @property
    def inertia_h(self) -> float:
        """The island's inertia constant on its capacity [s]."""
        return sum(a.inertia_h * a.machine_mva for a in self.alternators) / self.machine_mva

    def check(self):
        if not self.alternators:
            raise ValueError("the island needs at least one genset")
        for a in self.alternators:
            for name in ("machine_mva", "inertia_h"):
                v = getattr(a, name)
                if not (math.isfinite(v) and v > 0):
                    raise ValueError(f"{name.replace('_', '-')} must be a positive number, got {v}")
        for name in ("rated_rpm", "voltage_kv"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name.replace('_', '-')} must be a positive number, got {v}")
        for name in ("from_kw", "to_kw"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name.replace('_', '-')} must be a non-negative number of kW, got {v}")
        if not 0 < self.load_pf <= 1:
            raise ValueError(f"load-pf must be in (0, 1], got {self.load_pf}")
        if self.pv is not None:
            if not (math.isfinite(self.pv.kw) and self.pv.kw > 0):
                raise ValueError(f"pv-kw must be a positive number of kW, got {self.pv.kw}")
            if not 0.0 <= self.pv.drop_pct <= 100.0:
                raise ValueError(f"pv-drop-pct must be between 0 and 100, got {self.pv.drop_pct}")
            if not (math.isfinite(self.pv.drop_s) and self.pv.drop_s > 0):
                raise ValueError(f"pv-drop-s must be a positive number of seconds, got {self.pv.drop_s}")
            if self.genset_kw < 0:
                raise ValueError(f"the PV plant's {self.pv.kw:g} kW exceed the {self.from_kw:g} kW load before "
                                 "the step: the gensets would have to absorb power")


def inertia_h_from_j(inertia_kgm2: float, machine_mva: float, rated_speed: float) -> float:
    """H = J omega^2 / (2 S): the inertia constant of a rotating train on the machine rating."""
    return inertia_kgm2 * rated_speed ** 2 / (2.0 * machine_mva * 1e6)


class _Capture(logging.Handler):
    """Keeps ANDES's warnings and errors, so a failure can quote them."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record):
        try:
            text = record.getMessage().strip()
        except Exception:  # pragma: no cover - a malformed ANDES log call
            text = str(record.msg)
        if text:
            self.messages.append(text)


def andes_version() -> str:
    """The version of ANDES the islands are built with (imported here only when asked, as in `build`)."""
    import andes

    return andes.__version__


@contextlib.contextmanager
def _quiet_andes():
    """PVD1's equations evaluate complex expressions and keep their real part, on purpose: numpy's
    warning about it would reach the user at every run with a PV plant."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=np.exceptions.ComplexWarning, module="andes")
        yield


@contextlib.contextmanager
def _andes_codegen_lock():
    """ANDES generates its model code into ~/.andes/pycode on first use (about 20 s).

    Two sweep workers doing that at once can read each other's half-written
    files, so the first System() of a process holds an advisory file lock.
    """
    home = Path(os.environ.get("ANDES_HOME") or Path.home() / ".andes")
    home.mkdir(parents=True, exist_ok=True)
    with open(home / ".spool-codegen.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


class AndesIsland:
    """One GENROU + SEXS machine per genset, each on its own bus and cable to a constant-power PQ
    load's switchboard, in ANDES, as a `Machine` of as many units.

    Built, power-flowed and initialized for time-domain simulation by
    `start` (the first unit is the power flow's slack, the others PV buses
    at their share of the load, in proportion to their ratings); a failure
    there raises `GridError` with ANDES's own messages. Each `advance` runs
    ANDES's trapezoidal TDS to the next communication point in one step of
    exactly that length (``tstep`` is the communication step plus a hair,
    ``tf`` the point rounded to the nanosecond, so no 1e-17 s remainders),
    with ``save_every = 0`` (ANDES would otherwise unpack its whole stored
    series on every call).
    """

    #: Each unit's columns (prefixed by `unit_prefix`) and their units.
    UNIT_COLUMNS = {"machine_speed_pu": "pu", "terminal_voltage_pu": "pu", "electrical_power_w": "W",
                    "electrical_torque": "N.m", "field_voltage_pu": "pu"}

    def __init__(self, spec: IslandSpec, step_s: float, stop_s: float):
        spec.check()
        self.spec = spec
        self.step_s = step_s
        self.stop_s = stop_s
        self.units = len(spec.alternators)
        self.rated_speed = rpm_to_rads(spec.rated_rpm)
        self.prefixes = [unit_prefix(i, self.units) for i in range(self.units)]

        def per_unit(*names):
            return {p + n: self.UNIT_COLUMNS[n] for p in self.prefixes for n in names}

        # one unit's in the order a one-engine island always had them
        self.columns = {"frequency_hz": "Hz", **per_unit("machine_speed_pu", "terminal_voltage_pu"),
                        "load_voltage_pu": "pu", **per_unit("electrical_power_w", "electrical_torque"),
                        "load_power_w": "W", **per_unit("field_voltage_pu")}
        if spec.pv:
            self.columns["pv_power_w"] = "W"
        self.system = None
        self._log = _Capture()

    # -- conversions --------------------------------------------------------
    def base_torque(self, unit: int) -> float:
        """N.m per unit of machine `unit`'s torque."""
        return self.spec.alternators[unit].machine_mva * 1e6 / self.rated_speed

    def torque_to_system_pu(self, unit: int, torque_nm: float) -> float:
        return torque_nm / self.base_torque(unit) * self.spec.alternators[unit].machine_mva / SYSTEM_BASE_MVA

    def torque_from_system_pu(self, unit: int, tm: float) -> float:
        return tm * SYSTEM_BASE_MVA / self.spec.alternators[unit].machine_mva * self.base_torque(unit)

    def _load_pu(self, kw: float) -> tuple[float, float]:
        p = kw * W_PER_KW / 1e6 / SYSTEM_BASE_MVA
        q = p * math.tan(math.acos(self.spec.load_pf))
        return p, q

    # -- building ---------------------------------------------------------
    def build(self):
        """The ANDES System of the island, set up (not yet solved)."""
        import andes  # seconds to import: only when an island is built, not for every `spool` command

        s = self.spec
        with _andes_codegen_lock():
            ss = andes.System(default_config=True, no_output=True)
        ss.config.freq = s.frequency_hz
        ss.config.mva = SYSTEM_BASE_MVA
        vn, fn = s.voltage_kv, s.frequency_hz
        p0, q0 = self._load_pu(s.from_kw)
        p1, q1 = self._load_pu(s.to_kw)
        pg = self._load_pu(s.genset_kw)[0]
        ss.add("Bus", dict(idx="load", name="switchboard", Vn=vn, v0=1.0))
        for i, alt in enumerate(s.alternators):
            sn, bus, share = alt.machine_mva, f"gen{i + 1}", alt.machine_mva / s.machine_mva
            ss.add("Bus", dict(idx=bus, name=f"alternator {i + 1}", Vn=vn, v0=1.0))
            static = dict(idx=f"{bus}-pf", bus=bus, Sn=sn, Vn=vn, v0=1.0, p0=pg * share)
            ss.add("Slack", {**static, "a0": 0.0}) if i == 0 else ss.add("PV", static)
            ss.add("Line", dict(idx=f"cable{i + 1}", bus1=bus, bus2="load", Sn=sn, fn=fn, Vn1=vn, Vn2=vn,
                                r=LINE_R_PU, x=LINE_X_PU))
            ss.add("GENROU", dict(idx=f"machine{i + 1}", bus=bus, gen=f"{bus}-pf", Sn=sn, Vn=vn, fn=fn,
                                  M=2.0 * alt.inertia_h, **GENROU_DATA))
            ss.add("SEXS", dict(idx=f"avr{i + 1}", syn=f"machine{i + 1}", **SEXS_DATA))
        if s.pv:
            sn = s.pv.kw * W_PER_KW / 1e6 * PV_HEADROOM
            ss.add("Bus", dict(idx="pv", name="PV plant", Vn=vn, v0=1.0))
            ss.add("PV", dict(idx="pv-pf", bus="pv", Sn=sn, Vn=vn, v0=1.0, p0=self._load_pu(s.pv.kw)[0]))
            ss.add("Line", dict(idx="pv-cable", bus1="pv", bus2="load", Sn=sn, fn=fn, Vn1=vn, Vn2=vn,
                                r=LINE_R_PU, x=LINE_X_PU))
            # active power first (pqflag 1): the plant keeps its output within its current limit
            ss.add("PVD1", dict(idx="pv", bus="pv", gen="pv-pf", Sn=sn, fn=fn, pqflag=1, frflag=1,
                                **PV_FREQUENCY_TRIP_HZ))
        ss.add("PQ", dict(idx="load", bus="load", Vn=vn, p0=p0, q0=q0))
        ss.add("Alter", dict(idx="step-p", model="PQ", dev="load", src="Ppf", attr="v", method="=",
                             amount=p1, t=s.step_time_s))
        if q0 or q1:
            ss.add("Alter", dict(idx="step-q", model="PQ", dev="load", src="Qpf", attr="v", method="=",
                                 amount=q1, t=s.step_time_s))
        # at no load the field voltage is exactly 1 pu, GENROU's default "typical lower limit":
        # a spurious initialisation warning
        ss.GENROU.config.vf_lower = 0.5
        # constant power in the power flow too: ANDES would otherwise turn a load it cannot serve
        # into an impedance and "converge" at a collapsed voltage
        # (ANDES reads pq2z when the model is built, so its limiter is switched off directly)
        ss.PQ.config.pq2z = 0
        ss.PQ.vcmp.enable = False
        # constant power in the time domain, whatever the voltage does
        ss.PQ.config.p2p, ss.PQ.config.p2i, ss.PQ.config.p2z = 1.0, 0.0, 0.0
        ss.PQ.config.q2q, ss.PQ.config.q2i, ss.PQ.config.q2z = 1.0, 0.0, 0.0
        tds = ss.TDS.config
        tds.save_every = 0
        tds.no_tqdm = 1
        tds.criteria = 0  # machines on one switchboard: no angle-separation criterion to apply
        tds.tstep = self.step_s * (1 + 1e-6)
        tds.tf = self.stop_s
        return ss

    def start(self, t0: float):
        if t0 != 0.0:
            raise ValueError("the ANDES island starts at t = 0")
        logger = logging.getLogger("andes")
        logger.addHandler(self._log)
        try:
            ss = self.build()
            if not ss.setup():
                raise GridError("ANDES rejected the island's data at setup()", self._log.messages)
            if not ss.PFlow.run():
                raise GridError(f"ANDES's power flow of the island did not converge ({self.spec.from_kw:g} kW on "
                                f"{self.spec.machine_mva:g} MVA of machines)", self._log.messages)
            with _quiet_andes():
                ss.TDS.init()
            if ss.TDS.test_ok is False or not ss.TDS.initialized:
                raise GridError("ANDES could not initialise the island for time-domain simulation",
                                self._log.messages)
            for i, alt in enumerate(self.spec.alternators):
                vf = float(ss.GENROU.vf.v[i])
                if not SEXS_DATA["EMIN"] <= vf <= SEXS_DATA["EMAX"]:
                    # ANDES only warns; but the exciter cannot hold this field voltage, so there is no steady start
                    raise GridError(f"machine {i + 1} needs a field voltage of {vf:.3g} pu at the initial load, "
                                    f"outside the exciter's range [{SEXS_DATA['EMIN']:g}, {SEXS_DATA['EMAX']:g}] "
                                    f"pu: the {alt.machine_mva:g} MVA machine is overloaded", self._log.messages)
        except GridError:
            logger.removeHandler(self._log)
            raise
        self.system = ss
        return [(float(ss.GENROU.omega.v[i]), self.torque_from_system_pu(i, float(ss.GENROU.tm0.v[i])))
                for i in range(self.units)]

    def close(self):
        logging.getLogger("andes").removeHandler(self._log)

    @property
    def messages(self) -> list[str]:
        """ANDES's warnings and errors so far."""
        return list(self._log.messages)

    # -- the Machine interface ------------------------------------------------
    def speed_pu(self, unit):
        return float(self.system.GENROU.omega.v[unit])

    def set_torque(self, unit, torque_nm):
        self.system.GENROU.set("tm0", f"machine{unit + 1}", self.torque_to_system_pu(unit, torque_nm))

    def advance(self, t_next):
        ss = self.system
        target = round(t_next, 9)
        if self.spec.pv:  # the cloud: the plant's reference at the end of the step, as a load step is
            ss.PVD1.set("pref0", "pv", self._load_pu(self.spec.pv.output_kw(target, self.spec.step_time_s))[0],
                        attr="v")
        ss.TDS.config.tf = target
        mark = len(self._log.messages)
        with _quiet_andes():
            ok = ss.TDS.run(no_summary=True)
        if not ok or abs(float(ss.dae.t) - target) > 1e-9 or ss.TDS.busted:
            raise GridError(f"ANDES's time-domain simulation stopped at t = {float(ss.dae.t):.6g} s "
                            f"short of {target:.6g} s", self._log.messages[mark:])

    def observe(self):
        ss = self.system
        g = ss.GENROU
        sb_w = SYSTEM_BASE_MVA * 1e6
        weights = [a.inertia_h * a.machine_mva for a in self.spec.alternators]
        speeds = [float(g.omega.v[i]) for i in range(self.units)]
        out = {
            # the island's frequency: the machines' centre of inertia (one machine: its own)
            "frequency_hz": sum(w * x for w, x in zip(weights, speeds)) / sum(weights) * self.spec.frequency_hz,
            "load_voltage_pu": float(ss.Bus.v.v[ss.Bus.idx2uid("load")]),
            "load_power_w": float(ss.PQ.Ppf.v[0]) * sb_w,
        }
        if self.spec.pv:  # active current times the voltage at the plant's bus
            out["pv_power_w"] = float(ss.PVD1.Ipout_y.v[0]) * float(ss.Bus.v.v[ss.Bus.idx2uid("pv")]) * sb_w
        for i, p in enumerate(self.prefixes):
            out.update({
                p + "machine_speed_pu": speeds[i],
                p + "terminal_voltage_pu": float(ss.Bus.v.v[ss.Bus.idx2uid(f"gen{i + 1}")]),
                p + "electrical_power_w": float(g.Pe.v[i]) * sb_w,
                p + "electrical_torque": self.torque_from_system_pu(i, float(g.te.v[i])),
                p + "field_voltage_pu": float(g.vf.v[i]),
            })
        return {k: out[k] for k in self.columns}


def run_island(fmus: Fmu | Sequence[Fmu], spec: IslandSpec, stop_s: float, step_s: float, *,
               parameters: Mapping[str, object] | Sequence[Mapping[str, object]] | None = None,
               speed_bias: SharingFactory | None = None
               ) -> tuple[CoupledRun, AndesIsland]:
    """The engine FMUs (one per alternator of `spec`) under the ANDES island from t = 0 to `stop_s`
    in communication steps of `step_s`; `parameters` and `speed_bias` as for `couple`."""
    grid = TimeGrid.from_seconds(0.0, stop_s, step_s)
    k_step = spec.step_time_s / grid.step
    if abs(k_step - round(k_step)) > 1e-6 or not 0 < spec.step_time_s < stop_s:
        raise ValueError(f"the load step at {spec.step_time_s} s must fall on a communication point "
                         f"(a multiple of the {grid.step} s step) inside the run")
    island = AndesIsland(spec, grid.step, grid.time(grid.steps))
    try:
        run = couple(fmus, island, grid, island.rated_speed, parameters=parameters, speed_bias=speed_bias)
        run.warnings.extend(island.messages)
        return run, island
    finally:
        island.close()
