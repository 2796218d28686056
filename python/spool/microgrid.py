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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Protocol

from .cosim import Connection, DisplayUnit, Fmu, Instance, LogMessage, ParticipantError, TimeGrid, Trace, run_coupled
from .units import W_PER_KW, rpm_to_rads

#: Below this machine speed (per unit) the island has collapsed and the run
#: stops: a genset's under-frequency relay would have opened the breaker long
#: before, and driving the engine towards zero speed teaches nothing. It is
#: below every engine's stall speed, so a stalling engine has latched
#: ``stalled`` (its torque collapsed) by the time the run stops.
COLLAPSE_SPEED_PU = 0.1


class Machine(Protocol):
    """What `couple` needs of a machine model that owns the rotor.

    `start` returns the machine speed (per unit) and the torque [N.m] the
    engine must deliver to hold it (the engine trims to it at
    initialization); `advance` integrates to `t_next` with the torque last
    given to `set_torque`; `observe` returns the machine's own columns for
    the trace (same keys every call); `columns` names each with its unit.
    """

    columns: Mapping[str, str]

    def start(self, t0: float) -> tuple[float, float]: ...

    def speed_pu(self) -> float: ...

    def set_torque(self, torque_nm: float) -> None: ...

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


class MachineAdapter:
    """A `Machine` as a participant of `cosim.run_coupled`, beside the engine's `Instance`.

    Outputs: the machine's ``speed`` in the engine's rad/s (for
    ``shaft_speed``), ``speed_pu`` (for the collapse check) and its own
    columns, the only ones the trace records, with the units the machine declares.
    Input: ``torque`` [N.m], the engine's brake torque.
    """

    name = "the machine model"
    #: A machine's columns have no other unit to show them in.
    display_units: Mapping[str, DisplayUnit] = {}

    def __init__(self, machine: Machine, rated_speed: float):
        self.machine = machine
        self.rated_speed = rated_speed
        self.output_names = tuple(machine.columns)
        self.units: Mapping[str, str | None] = dict(machine.columns)
        self.warnings: list[str] = []
        self.log: list[LogMessage] = []

    def outputs(self) -> dict[str, float]:
        w = self.machine.speed_pu()
        return {"speed": w * self.rated_speed, "speed_pu": w, **self.machine.observe()}

    def set(self, values: Mapping[str, float]):
        for name, value in values.items():
            if name != "torque":
                raise KeyError(f"{self.name} has no input {name!r} (only torque)")
            self.machine.set_torque(value)

    def do_step(self, t: float, h: float):
        self.machine.advance(t + h)  # t_k+1 to the bit on a grid from 0: t_k+1 - t_k is exact (Sterbenz)


def couple(fmu: Fmu, machine: Machine, grid: TimeGrid, speed_setpoint: float, *,
           parameters: Mapping[str, object] | None = None, collapse_speed_pu: float = COLLAPSE_SPEED_PU,
           instance_name: str | None = None) -> CoupledRun:
    """Run the engine FMU in ``shaft_mode`` 1 under `machine` on the communication points of `grid`.

    `speed_setpoint` [rad/s] is the engine's commanded speed and the machine's
    rated speed (1 per unit). The engine is initialized trimmed to the torque
    the machine asks for at its starting speed (the start value of
    ``load_torque`` in mode 1). The two run on `cosim.run_coupled`,
    Gauss-Seidel with the engine first (the module docstring has the
    exchange), and stop early once the machine's speed is below
    `collapse_speed_pu`. Row k of the trace holds t_k, the inputs set for the
    step starting at t_k (``shaft_speed`` is the machine's speed at t_k), the
    engine's outputs at t_k and the machine's columns at t_k.

    Raises `FmuError` (with the partial trace) when the FMU refuses a value,
    `GridError` (with the partial trace and the engine's state) when the
    machine model fails.
    """
    t0 = grid.time(0)
    speed0_pu, torque0 = machine.start(t0)
    inst = Instance(fmu, instance_name or f"{fmu.model_identifier}-grid-port")
    port = MachineAdapter(machine, speed_setpoint)
    try:
        inst.initialize(parameters={**(parameters or {}), "shaft_mode": 1},
                        inputs={"speed_setpoint": speed_setpoint, "shaft_speed": speed0_pu * speed_setpoint,
                                "load_torque": torque0},
                        start_time=t0, stop_time=grid.time(grid.steps))
        trace = run_coupled(grid, [inst, port], lambda t, ys: [{"speed_setpoint": speed_setpoint}, {}],
                            connections=[Connection(inst, "brake_torque", port, "torque"),
                                         Connection(port, "speed", inst, "shaft_speed")],
                            recorded=["speed_setpoint", "shaft_speed"], gauss_seidel=True,
                            until=lambda t, ys: ys[1]["speed_pu"] < collapse_speed_pu)
        inst.terminate()
    except GridError as e:
        raise GridError(e.what, e.grid_messages, engine_state(inst.outputs()), e.trace) from None
    finally:
        inst.free()
    collapsed = float(trace.time[-1]) if len(trace.time) <= grid.steps else None
    return CoupledRun(trace, collapsed, list(inst.warnings))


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
        return 1.0, self.torque

    def speed_pu(self):
        return self.omega / self.rated_speed

    def set_torque(self, torque_nm):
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
class IslandSpec:
    """The islanded grid around one engine: machine rating and inertia, load and its step.

    `inertia_h` [s, machine base] is the whole rotating train: alternator,
    flywheel and the engine's crankshaft (the FMU carries none in shaft_mode 1).
    """

    machine_mva: float
    inertia_h: float
    rated_rpm: float
    from_kw: float
    to_kw: float
    step_time_s: float
    load_pf: float = 1.0
    voltage_kv: float = 0.48

    @property
    def frequency_hz(self) -> float:
        """Four-pole machine: 60 Hz at 1800 rpm, 50 Hz at 1500 rpm."""
        return self.rated_rpm / 30.0

    def check(self):
        for name in ("machine_mva", "inertia_h", "rated_rpm", "voltage_kv"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name.replace('_', '-')} must be a positive number, got {v}")
        for name in ("from_kw", "to_kw"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name.replace('_', '-')} must be a non-negative number of kW, got {v}")
        if not 0 < self.load_pf <= 1:
            raise ValueError(f"load-pf must be in (0, 1], got {self.load_pf}")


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
    """One GENROU + SEXS machine, a line and a constant-power PQ load in ANDES, as a `Machine`.

    Built, power-flowed and initialized for time-domain simulation by
    `start`; a failure there raises `GridError` with ANDES's own messages.
    Each `advance` runs ANDES's trapezoidal TDS to the next communication
    point in one step of exactly that length (``tstep`` is the communication
    step plus a hair, ``tf`` the point rounded to the nanosecond, so no
    1e-17 s remainders), with ``save_every = 0`` (ANDES would otherwise
    unpack its whole stored series on every call).
    """

    columns = {"frequency_hz": "Hz", "machine_speed_pu": "pu", "terminal_voltage_pu": "pu", "load_voltage_pu": "pu",
               "electrical_power_w": "W", "electrical_torque": "N.m", "load_power_w": "W", "field_voltage_pu": "pu"}

    def __init__(self, spec: IslandSpec, step_s: float, stop_s: float):
        spec.check()
        self.spec = spec
        self.step_s = step_s
        self.stop_s = stop_s
        self.rated_speed = rpm_to_rads(spec.rated_rpm)
        #: N.m per unit of machine torque.
        self.base_torque = spec.machine_mva * 1e6 / self.rated_speed
        self.system = None
        self._log = _Capture()

    # -- conversions --------------------------------------------------------
    def torque_to_system_pu(self, torque_nm: float) -> float:
        return torque_nm / self.base_torque * self.spec.machine_mva / SYSTEM_BASE_MVA

    def torque_from_system_pu(self, tm: float) -> float:
        return tm * SYSTEM_BASE_MVA / self.spec.machine_mva * self.base_torque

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
        vn, sn, fn = s.voltage_kv, s.machine_mva, s.frequency_hz
        p0, q0 = self._load_pu(s.from_kw)
        p1, q1 = self._load_pu(s.to_kw)
        ss.add("Bus", dict(idx="gen", name="alternator", Vn=vn, v0=1.0))
        ss.add("Bus", dict(idx="load", name="switchboard", Vn=vn, v0=1.0))
        ss.add("Slack", dict(idx="gen-pf", bus="gen", Sn=sn, Vn=vn, v0=1.0, a0=0.0, p0=p0))
        ss.add("Line", dict(idx="cable", bus1="gen", bus2="load", Sn=sn, fn=fn, Vn1=vn, Vn2=vn,
                            r=LINE_R_PU, x=LINE_X_PU))
        ss.add("PQ", dict(idx="load", bus="load", Vn=vn, p0=p0, q0=q0))
        ss.add("GENROU", dict(idx="machine", bus="gen", gen="gen-pf", Sn=sn, Vn=vn, fn=fn,
                              M=2.0 * s.inertia_h, **GENROU_DATA))
        ss.add("SEXS", dict(idx="avr", syn="machine", **SEXS_DATA))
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
        tds.criteria = 0  # one machine: no angle-separation criterion to apply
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
                raise GridError(f"ANDES's power flow of the island did not converge ({self.spec.from_kw:g} kW on a "
                                f"{self.spec.machine_mva:g} MVA machine)", self._log.messages)
            ss.TDS.init()
            if ss.TDS.test_ok is False or not ss.TDS.initialized:
                raise GridError("ANDES could not initialise the island for time-domain simulation",
                                self._log.messages)
            vf = float(ss.GENROU.vf.v[0])
            if not SEXS_DATA["EMIN"] <= vf <= SEXS_DATA["EMAX"]:
                # ANDES only warns; but the exciter cannot hold this field voltage, so there is no steady start
                raise GridError(f"the machine needs a field voltage of {vf:.3g} pu at the initial load, outside the "
                                f"exciter's range [{SEXS_DATA['EMIN']:g}, {SEXS_DATA['EMAX']:g}] pu: the "
                                f"{self.spec.machine_mva:g} MVA machine is overloaded", self._log.messages)
        except GridError:
            logger.removeHandler(self._log)
            raise
        self.system = ss
        self._n_messages = len(self._log.messages)
        return float(ss.GENROU.omega.v[0]), self.torque_from_system_pu(float(ss.GENROU.tm0.v[0]))

    def close(self):
        logging.getLogger("andes").removeHandler(self._log)

    @property
    def messages(self) -> list[str]:
        """ANDES's warnings and errors so far."""
        return list(self._log.messages)

    # -- the Machine interface ------------------------------------------------
    def speed_pu(self):
        return float(self.system.GENROU.omega.v[0])

    def set_torque(self, torque_nm):
        self.system.GENROU.set("tm0", "machine", self.torque_to_system_pu(torque_nm))

    def advance(self, t_next):
        ss = self.system
        target = round(t_next, 9)
        ss.TDS.config.tf = target
        mark = len(self._log.messages)
        ok = ss.TDS.run(no_summary=True)
        if not ok or abs(float(ss.dae.t) - target) > 1e-9 or ss.TDS.busted:
            raise GridError(f"ANDES's time-domain simulation stopped at t = {float(ss.dae.t):.6g} s "
                            f"short of {target:.6g} s", self._log.messages[mark:])

    def observe(self):
        ss = self.system
        g = ss.GENROU
        w = float(g.omega.v[0])
        sb_w = SYSTEM_BASE_MVA * 1e6
        return {
            "frequency_hz": w * self.spec.frequency_hz,
            "machine_speed_pu": w,
            "terminal_voltage_pu": float(ss.Bus.v.v[0]),
            "load_voltage_pu": float(ss.Bus.v.v[1]),
            "electrical_power_w": float(g.Pe.v[0]) * sb_w,
            "electrical_torque": self.torque_from_system_pu(float(g.te.v[0])),
            "load_power_w": float(ss.PQ.Ppf.v[0]) * sb_w,
            "field_voltage_pu": float(g.vf.v[0]),
        }


def run_island(fmu: Fmu, spec: IslandSpec, stop_s: float, step_s: float, *,
               parameters: Mapping[str, object] | None = None) -> tuple[CoupledRun, AndesIsland]:
    """The engine FMU under the ANDES island from t = 0 to `stop_s` in communication steps of `step_s`."""
    grid = TimeGrid.from_seconds(0.0, stop_s, step_s)
    k_step = spec.step_time_s / grid.step
    if abs(k_step - round(k_step)) > 1e-6 or not 0 < spec.step_time_s < stop_s:
        raise ValueError(f"the load step at {spec.step_time_s} s must fall on a communication point "
                         f"(a multiple of the {grid.step} s step) inside the run")
    island = AndesIsland(spec, grid.step, grid.time(grid.steps))
    try:
        run = couple(fmu, island, grid, island.rated_speed, parameters=parameters)
        run.warnings.extend(island.messages)
        return run, island
    finally:
        island.close()
