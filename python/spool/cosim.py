"""The co-simulation master every Spool scenario runs on.

It drives a packaged FMU through fmpy's low-level FMI 2.0 API
(`read_model_description`, `extract`, `fmpy.fmi2.FMU2Slave`) the way any FMI
host does: instantiate, setupExperiment, set parameters and inputs,
enter/exitInitializationMode (where Spool's FMUs settle to their steady state),
then a fixed communication step in which the master sets the inputs, calls
fmi2DoStep and reads every output.

Pieces, so that the later masters (engine + driveline, engine + ANDES) reuse
them instead of copying a loop:

* `find_fmu` -- where `dist/<Name>.fmu` is (``--fmu``, ``SPOOL_DIST``, the
  repository's ``dist/``);
* `Fmu` -- one FMU on disk: its model description and one extracted copy per
  process;
* `Instance` -- one FMI instance, with the FMU's log captured (every
  fmi2Error comes back as an `FmuError` that carries the FMU's own message);
* `Connection`, `coupled_start` -- instances wired output to input, and a
  start that reads outputs in initialization mode and iterates the loop to a
  fixed point before leaving it;
* `TimeGrid` -- communication points counted in integer nanoseconds, exactly as
  libcosim counts them, so a trace from this master and one from libcosim hand
  the FMU the same doubles;
* `Participant`, `run_coupled`, `Recorder` -- the communication loop for N
  participants (instances, or adapters around another tool's model such as
  `spool.microgrid.MachineAdapter`) with their connections, Jacobi or
  Gauss-Seidel, with an optional stop condition, recording a `Trace` of the
  inputs it sets and every output; `simulate` -- one FMU on it, from
  initialization to the end. Inputs come
  from a callback ``inputs(t, outputs)`` evaluated before each step from the
  outputs at the step's start: a time table (a load ramp) and a feedback law
  (a constant-power generator load) are the same thing to it.
"""

from __future__ import annotations

import atexit
import csv
import ctypes
import math
import os
import shutil
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Mapping, Protocol, Sequence

import numpy as np
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2CoSimulation,
    fmi2False,
    fmi2True,
)

#: FMI 2.0 status codes, by value.
STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
FMI2_OK, FMI2_WARNING, FMI2_DISCARD, FMI2_ERROR, FMI2_FATAL = range(5)

#: The engine FMUs by the name the CLI's ``--engine`` option uses.
ENGINE_FMUS = {"diesel": "DieselEngine", "gas": "GasEngine", "simplified": "SimplifiedDiesel"}


# --------------------------------------------------------------------------
# Where the FMUs are
# --------------------------------------------------------------------------

def repo_root() -> Path | None:
    """The repository this package was installed from (editable install), if any."""
    root = Path(__file__).resolve().parents[2]
    return root if (root / "pyproject.toml").is_file() and (root / "python" / "spool").is_dir() else None


def dist_dir() -> Path:
    """The folder holding ``<Name>.fmu``: ``$SPOOL_DIST``, else the repository's ``dist/``.

    Outside a repository checkout (a non-editable install) it falls back to
    ``./dist`` in the current directory.
    """
    env = os.environ.get("SPOOL_DIST")
    if env:
        return Path(env).expanduser().resolve()
    root = repo_root()
    return (root if root is not None else Path.cwd()) / "dist"


def find_fmu(name: str, override: str | os.PathLike | None = None) -> Path:
    """Path of the FMU `name` (e.g. ``"SimplifiedDiesel"``).

    `override` is the CLI's ``--fmu``: a file is taken as is, a folder is
    searched for ``<name>.fmu``.
    """
    if override:
        path = Path(override).expanduser()
        if path.is_dir():
            path = path / f"{name}.fmu"
    else:
        path = dist_dir() / f"{name}.fmu"
    path = path.resolve()
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} does not exist: build it with `make fmus`, or point --fmu or SPOOL_DIST at it"
        )
    return path


# --------------------------------------------------------------------------
# Errors and the FMU's log
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class LogMessage:
    """One message the FMU sent through the fmi2CallbackLogger."""

    instance: str
    status: int
    category: str
    message: str

    def __str__(self) -> str:
        status = STATUS_NAMES[self.status] if 0 <= self.status < len(STATUS_NAMES) else str(self.status)
        return f"[{status}] {self.instance} ({self.category}): {self.message}"


class ParticipantError(Exception):
    """A participant of a coupled run failed: an FMU (`FmuError`) or another tool's model.

    `run_coupled` sets `trace` to what it recorded before the failure, so
    that a caller sees how the run got there whichever simulator stopped it.
    """

    trace = None


class FmuError(ParticipantError, RuntimeError):
    """An FMI call returned fmi2Error (or worse), or Instantiate returned NULL.

    `messages` are the log messages the FMU sent during that call; the
    exception text includes them, so a user sees the FMU's own explanation
    ("load_torque = nan is not finite", "illegal call sequence", ...).
    """

    def __init__(self, function: str, status: int | None, messages: Sequence[LogMessage] = (), trace=None):
        self.function = function
        self.status = status
        self.messages = list(messages)
        self.trace = trace  # what was recorded before the failure, if any
        label = f"status {STATUS_NAMES[status]}" if status is not None and 0 <= status < 5 else "failed"
        text = "; ".join(m.message for m in self.messages) or "the FMU logged no message"
        # an FMU's own message often starts with the function's name already
        text = text.removeprefix(f"{function}: ")
        super().__init__(f"{function}: {label}: {text}")


# --------------------------------------------------------------------------
# An FMU on disk
# --------------------------------------------------------------------------

def _typed(type_name: str, text: str | None):
    if text is None:
        return None
    if type_name == "Real":
        return float(text)
    if type_name in ("Integer", "Enumeration"):
        return int(text)
    if type_name == "Boolean":
        return text in ("true", "1")
    return text


@dataclass(frozen=True)
class DisplayUnit:
    """A unit engineers read a variable in: display value = factor * SI value + offset (FMI 2.0)."""

    name: str
    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Variable:
    """What a master needs to know of one ScalarVariable."""

    name: str
    vr: int
    type: str  # Real, Integer, Boolean, String, Enumeration
    causality: str
    variability: str
    initial: str | None
    start: object
    min: float | None
    max: float | None
    unit: str | None
    #: the unit the FMU declares for display, with its conversion from `unit`
    display: DisplayUnit | None
    description: str | None


class Fmu:
    """One packaged FMU: model description, variables, and an extracted copy.

    Open it with `Fmu.open(path)`: the extraction is cached per process (keyed
    by path, size and modification time), so a sweep's worker that runs many
    cases, or a test that makes many instances, unzips once. The copies are
    removed when the process exits.
    """

    _cache: dict[tuple, "Fmu"] = {}
    _lock = threading.Lock()

    def __init__(self, path: str | os.PathLike, unzip_dir: str | os.PathLike | None = None):
        self.path = Path(path).resolve()
        self.model_description = read_model_description(str(self.path))
        md = self.model_description
        if md.coSimulation is None:
            raise ValueError(f"{self.path} has no CoSimulation interface")
        self.model_identifier = md.coSimulation.modelIdentifier
        self.guid = md.guid
        if unzip_dir is None:
            unzip_dir = tempfile.mkdtemp(prefix=f"spool-{self.model_identifier}-")
            atexit.register(shutil.rmtree, unzip_dir, True)
        self.unzip_dir = Path(extract(str(self.path), unzipdir=str(unzip_dir)))
        units = {u.name: u for u in md.unitDefinitions}
        self.variables: dict[str, Variable] = {}
        for v in md.modelVariables:
            declared = v.declaredType
            unit = v.unit or (declared.unit if declared is not None else None)
            shown = units[unit].displayUnits if unit in units else []
            name = (v.displayUnit or (declared.displayUnit if declared is not None else None)
                    or (shown[0].name if shown else None))
            display = next((DisplayUnit(d.name, float(d.factor), float(d.offset)) for d in shown if d.name == name),
                           None)
            lo = v.min if v.min is not None else (declared.min if declared is not None else None)
            hi = v.max if v.max is not None else (declared.max if declared is not None else None)
            self.variables[v.name] = Variable(
                name=v.name,
                vr=v.valueReference,
                type=v.type,
                causality=v.causality,
                variability=v.variability,
                initial=v.initial,
                start=_typed(v.type, v.start),
                min=float(lo) if lo is not None and v.type == "Real" else (int(lo) if lo is not None else None),
                max=float(hi) if hi is not None and v.type == "Real" else (int(hi) if hi is not None else None),
                unit=unit,
                display=display,
                description=v.description,
            )

    @classmethod
    def open(cls, path: str | os.PathLike) -> "Fmu":
        path = Path(path).resolve()
        stat = path.stat()
        key = (str(path), stat.st_size, stat.st_mtime_ns)
        with cls._lock:
            fmu = cls._cache.get(key)
            if fmu is None:
                fmu = cls._cache[key] = cls(path)
            return fmu

    def names(self, causality: str, types: Iterable[str] | None = None) -> list[str]:
        """Variable names of one causality, in modelDescription order."""
        types = set(types) if types is not None else None
        return [v.name for v in self.variables.values()
                if v.causality == causality and (types is None or v.type in types)]

    @property
    def inputs(self) -> list[str]:
        return self.names("input")

    @property
    def outputs(self) -> list[str]:
        return self.names("output")

    @property
    def parameters(self) -> list[str]:
        return self.names("parameter")

    def has(self, name: str) -> bool:
        return name in self.variables

    def unit(self, name: str) -> str | None:
        return self.variables[name].unit if name in self.variables else None

    def start(self, name: str):
        return self.variables[name].start

    def value(self, name: str, parameters: Mapping[str, object] | None = None) -> float:
        """A parameter's value for a run: as set in `parameters`, else its start value."""
        return float((parameters or {}).get(name, self.start(name)))

    def instance(self, name: str | None = None, **kwargs) -> "Instance":
        return Instance(self, name or self.model_identifier, **kwargs)


# --------------------------------------------------------------------------
# One instance
# --------------------------------------------------------------------------

_SETTERS = {"Real": "fmi2SetReal", "Integer": "fmi2SetInteger", "Enumeration": "fmi2SetInteger",
            "Boolean": "fmi2SetBoolean", "String": "fmi2SetString"}
_GETTERS = {"Real": "fmi2GetReal", "Integer": "fmi2GetInteger", "Enumeration": "fmi2GetInteger",
            "Boolean": "fmi2GetBoolean", "String": "fmi2GetString"}
_CTYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Enumeration": ctypes.c_int,
           "Boolean": ctypes.c_int, "String": ctypes.c_char_p}

#: The types `Instance.outputs` reads (and a trace records): the numeric ones.
_NUMERIC_TYPES = ("Real", "Integer", "Enumeration", "Boolean")

#: Marker for "let fmpy build the resource location" (``file:///.../resources``).
DEFAULT_RESOURCES = object()


class Instance:
    """One FMI 2.0 co-simulation instance with its log captured.

    Every call goes through fmpy's FMU2Slave; a status of fmi2Error or worse
    (fmpy raises `FMICallException`) becomes an `FmuError` carrying the log
    messages the FMU sent during the call. fmi2Warning does not raise but is
    kept in `warnings`: Spool's FMUs promise fmi2OK in normal operation.

    The keyword arguments exist for the tests that feed the FMU bad data: a
    wrong `guid`, a `resource_location` of a given form (or None), another
    `unzip_dir` (a copy of the FMU in a folder with spaces and non-ASCII).
    """

    def __init__(self, fmu: Fmu, name: str = "spool", *, guid: str | None = None,
                 unzip_dir: str | os.PathLike | None = None, resource_location=DEFAULT_RESOURCES,
                 logging_on: bool = False, echo: Callable[[LogMessage], None] | None = None):
        self.fmu = fmu
        self.name = name
        self.log: list[LogMessage] = []
        self.warnings: list[str] = []
        self._echo = echo
        self._guid = guid if guid is not None else fmu.guid
        self._resource_location = resource_location
        self._logging_on = logging_on
        self._unzip_dir = Path(unzip_dir) if unzip_dir is not None else fmu.unzip_dir
        self.slave = FMU2Slave(guid=self._guid, unzipDirectory=str(self._unzip_dir),
                               modelIdentifier=fmu.model_identifier, instanceName=name)
        self._callbacks = self._make_callbacks()
        self.instantiated = False
        self._freed = False
        self._output_plan = None

    # -- logging ----------------------------------------------------------
    def _make_callbacks(self):
        def logger(env, instance, status, category, message):
            msg = LogMessage(
                instance=(instance or b"").decode("utf-8", "replace"),
                status=int(status),
                category=(category or b"").decode("utf-8", "replace"),
                message=(message or b"").decode("utf-8", "replace"),
            )
            self.log.append(msg)
            if self._echo is not None:
                self._echo(msg)

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:  # fmpy's native proxy formats the variadic message before Python sees it
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(callbacks))
        except Exception:  # pragma: no cover - the proxy ships with fmpy's wheels
            pass
        return callbacks

    def _call(self, function: str, *args):
        """Call the fmi2 function `function`; raise FmuError on Error/Fatal/Discard."""
        mark = len(self.log)
        try:
            status = getattr(self.slave, function)(*args)
        except FMICallException as e:
            raise FmuError(function, e.status, self.log[mark:]) from None
        if status == FMI2_WARNING:
            self.warnings.append(f"{function}: " + "; ".join(m.message for m in self.log[mark:]))
        return status

    def messages_since(self, mark: int) -> list[str]:
        return [m.message for m in self.log[mark:]]

    # -- life cycle -------------------------------------------------------
    def instantiate(self, visible: bool = False) -> "Instance":
        mark = len(self.log)
        if self._resource_location is DEFAULT_RESOURCES:
            location = (self._unzip_dir / "resources").as_uri()
        else:
            location = self._resource_location
        component = self.slave.fmi2Instantiate(
            self.name.encode("utf-8"), fmi2CoSimulation, self._guid.encode("utf-8"),
            location.encode("utf-8") if isinstance(location, str) else location,
            ctypes.byref(self._callbacks), fmi2True if visible else fmi2False,
            fmi2True if self._logging_on else fmi2False)
        if not component:
            raise FmuError("fmi2Instantiate", None, self.log[mark:])
        self.slave.component = component
        self.instantiated = True
        return self

    def setup_experiment(self, start_time: float = 0.0, stop_time: float | None = None,
                         tolerance: float | None = None):
        self._call("fmi2SetupExperiment", self.slave.component,
                   fmi2True if tolerance is not None else fmi2False, tolerance or 0.0,
                   float(start_time), fmi2True if stop_time is not None else fmi2False, stop_time or 0.0)

    def enter_initialization_mode(self):
        self._call("fmi2EnterInitializationMode", self.slave.component)

    def exit_initialization_mode(self):
        self._call("fmi2ExitInitializationMode", self.slave.component)

    def initialize(self, parameters: Mapping[str, object] | None = None,
                   inputs: Mapping[str, object] | None = None, start_time: float = 0.0,
                   stop_time: float | None = None, tolerance: float | None = None) -> "Instance":
        """setupExperiment, set parameters and inputs, enter and exit initialization mode.

        Values are set in the Instantiated state (allowed for inputs and for
        parameters with initial exact/approx) so that the FMU solves its steady
        state at fmi2ExitInitializationMode with them.
        """
        self.enter(parameters, inputs, start_time, stop_time, tolerance)
        self.exit_initialization_mode()
        return self

    def enter(self, parameters: Mapping[str, object] | None = None,
              inputs: Mapping[str, object] | None = None, start_time: float = 0.0,
              stop_time: float | None = None, tolerance: float | None = None) -> "Instance":
        """`initialize` up to initialization mode: there the FMU's outputs are
        its steady start at what is set so far (`coupled_start` reads them)."""
        if not self.instantiated:
            self.instantiate()
        self.setup_experiment(start_time, stop_time, tolerance)
        self.set({**(parameters or {}), **(inputs or {})})
        self.enter_initialization_mode()
        return self

    def do_step(self, t: float, h: float, no_set_prior: bool = True) -> int:
        return self._call("fmi2DoStep", self.slave.component, float(t), float(h),
                          fmi2True if no_set_prior else fmi2False)

    def terminate(self):
        self._call("fmi2Terminate", self.slave.component)

    def free(self):
        """fmi2FreeInstance and unload the library (idempotent)."""
        if self._freed:
            return
        self._freed = True
        if self.instantiated:
            self.slave.fmi2FreeInstance(self.slave.component)
        self.slave.freeLibrary()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()

    # -- values -----------------------------------------------------------
    def _variable(self, name: str) -> Variable:
        try:
            return self.fmu.variables[name]
        except KeyError:
            raise KeyError(f"{self.fmu.model_identifier} has no variable {name!r}") from None

    def set(self, values: Mapping[str, object]):
        """Set variables by name, one fmi2Set<Type> call per type."""
        by_type: dict[str, tuple[list[int], list]] = {}
        for name, value in values.items():
            v = self._variable(name)
            vrs, vals = by_type.setdefault(v.type, ([], []))
            vrs.append(v.vr)
            try:
                if v.type == "String":
                    value = str(value).encode("utf-8")
                elif v.type == "Boolean":
                    value = fmi2True if value else fmi2False
                elif v.type in ("Integer", "Enumeration"):
                    value = int(value)
                else:
                    value = float(value)
            except (TypeError, ValueError):
                unit = f" [{v.unit}]" if getattr(v, "unit", None) else ""
                raise ValueError(f"{name} = {value!r}: {self.fmu.model_identifier}'s {name} is "
                                 f"{'an' if v.type[0] in 'IE' else 'a'} {v.type}{unit}; give a number") from None
            vals.append(value)
        for type_name, (vrs, vals) in by_type.items():
            n = len(vrs)
            self._call(_SETTERS[type_name], self.slave.component, (ctypes.c_uint * n)(*vrs), n,
                       (_CTYPES[type_name] * n)(*vals))

    def get(self, names: Sequence[str]) -> dict[str, object]:
        """Read variables by name, one fmi2Get<Type> call per type."""
        groups: dict[str, list[Variable]] = {}
        for name in names:
            v = self._variable(name)
            groups.setdefault(v.type, []).append(v)
        out = {}
        for type_name, vs in groups.items():
            n = len(vs)
            buf = (_CTYPES[type_name] * n)()
            self._call(_GETTERS[type_name], self.slave.component, (ctypes.c_uint * n)(*[v.vr for v in vs]), n, buf)
            for v, value in zip(vs, buf):
                if type_name == "Boolean":
                    value = bool(value)
                elif type_name == "String":
                    value = value.decode("utf-8") if value is not None else None
                out[v.name] = value
        return {name: out[name] for name in names}

    @property
    def output_names(self) -> list[str]:
        """The outputs `outputs` reads, in modelDescription order: the instance's trace columns."""
        return self.fmu.names("output", _NUMERIC_TYPES)

    @property
    def units(self) -> dict[str, str | None]:
        """The declared unit of every variable, by name (a trace's units come from here)."""
        return {name: v.unit for name, v in self.fmu.variables.items()}

    @property
    def display_units(self) -> dict[str, DisplayUnit]:
        """The display unit of every variable that declares one, by name (rpm for rad/s, bar for Pa)."""
        return {name: v.display for name, v in self.fmu.variables.items() if v.display is not None}

    def outputs(self) -> dict[str, object]:
        """Every output of the FMU (Real, Integer, Boolean), read with preallocated buffers."""
        if self._output_plan is None:
            plan = []
            for type_name in _NUMERIC_TYPES:
                vs = [self.fmu.variables[n] for n in self.fmu.names("output", [type_name])]
                if vs:
                    n = len(vs)
                    plan.append((type_name, [v.name for v in vs], (ctypes.c_uint * n)(*[v.vr for v in vs]),
                                 (_CTYPES[type_name] * n)(), n))
            self._output_plan = plan
        out = {}
        for type_name, names, vrs, buf, n in self._output_plan:
            self._call(_GETTERS[type_name], self.slave.component, vrs, n, buf)
            if type_name == "Boolean":
                out.update(zip(names, (bool(x) for x in buf)))
            else:
                out.update(zip(names, buf))
        return out

    # -- FMU state --------------------------------------------------------
    def get_state(self):
        state = ctypes.c_void_p()
        self._call("fmi2GetFMUstate", self.slave.component, ctypes.byref(state))
        return state

    def set_state(self, state):
        self._call("fmi2SetFMUstate", self.slave.component, state)

    def free_state(self, state):
        self._call("fmi2FreeFMUstate", self.slave.component, ctypes.byref(state))

    def serialize_state(self, state) -> bytes:
        size = ctypes.c_size_t()
        self._call("fmi2SerializedFMUstateSize", self.slave.component, state, ctypes.byref(size))
        buf = ctypes.create_string_buffer(size.value)
        self._call("fmi2SerializeFMUstate", self.slave.component, state, buf, size)
        return buf.raw

    def deserialize_state(self, data: bytes):
        state = ctypes.c_void_p()
        buf = ctypes.create_string_buffer(bytes(data), len(data))
        self._call("fmi2DeSerializeFMUstate", self.slave.component, buf, len(data), ctypes.byref(state))
        return state


# --------------------------------------------------------------------------
# Coupled instances
# --------------------------------------------------------------------------

class Participant(Protocol):
    """What `run_coupled` needs of one simulator: an `Instance`, or an adapter
    around another tool's model (`spool.microgrid.MachineAdapter`).

    `outputs()` gives its values at the current communication point: at least
    `output_names`, its columns in the trace, in that order (more for a
    connection or a stop condition to read is fine). `set` takes inputs for
    the next step, `do_step(t, h)` advances from t to t + h. `units` names
    the unit of what it knows by name, `display_units` the unit a user reads
    it in where that differs; `warnings` and `log` go into the trace. A failure is a `ParticipantError`.
    """

    name: str
    warnings: list[str]
    log: list[LogMessage]

    @property
    def output_names(self) -> Sequence[str]: ...

    @property
    def units(self) -> Mapping[str, str | None]: ...

    @property
    def display_units(self) -> Mapping[str, DisplayUnit]: ...

    def outputs(self) -> Mapping[str, object]: ...

    def set(self, values: Mapping[str, object]) -> None: ...

    def do_step(self, t: float, h: float) -> object: ...


class Prefixed:
    """A participant whose variables are named ``prefix + name``: several units of one FMU
    in one run (their trace columns would otherwise repeat). Sets strip the prefix."""

    def __init__(self, inner: Participant, prefix: str):
        self.inner = inner
        self.prefix = prefix
        self.name = f"{prefix.rstrip('.')} ({inner.name})"

    @property
    def warnings(self) -> list[str]:
        return [f"{self.prefix.rstrip('.')}: {w}" for w in self.inner.warnings]

    @property
    def log(self) -> list[LogMessage]:
        return self.inner.log

    @property
    def output_names(self) -> list[str]:
        return [self.prefix + n for n in self.inner.output_names]

    @property
    def units(self) -> dict[str, str | None]:
        return {self.prefix + n: u for n, u in self.inner.units.items()}

    @property
    def display_units(self) -> dict[str, DisplayUnit]:
        return {self.prefix + n: d for n, d in self.inner.display_units.items()}

    def outputs(self) -> dict[str, object]:
        return {self.prefix + n: v for n, v in self.inner.outputs().items()}

    def get(self, names: Sequence[str]) -> dict[str, object]:
        return {self.prefix + n: v for n, v in self.inner.get([n.removeprefix(self.prefix) for n in names]).items()}

    def set(self, values: Mapping[str, object]) -> None:
        self.inner.set({n.removeprefix(self.prefix): v for n, v in values.items()})

    def do_step(self, t: float, h: float) -> object:
        return self.inner.do_step(t, h)


@dataclass(frozen=True)
class Connection:
    """An output of one participant that feeds an input of another."""

    source: Participant
    output: str
    target: Participant
    input: str


def coupled_start(connections: Sequence[Connection], *, max_rounds: int = 50, rtol: float = 1e-9) -> int:
    """Leave initialization mode with every connection consistent, as a host
    that solves algebraic loops does (OMSimulator); returns the rounds taken.

    Every instance must be in initialization mode (`Instance.enter`), where a
    Spool FMU's outputs are its steady start at the inputs set so far. Each
    round sets every connection's input from its source's output, in the
    order given (Gauss-Seidel), until no connected value moves by more than
    `rtol` relative; then each instance exits initialization mode, starting
    from the solution the last round read. An engine whose steady speed does
    not depend on its load (isochronous) closes the engine <-> driveline loop
    in two rounds; with droop the rounds converge geometrically.
    """
    last: list[float | None] = [None] * len(connections)
    for rounds in range(1, max_rounds + 1):
        moved = 0.0
        for j, c in enumerate(connections):
            value = float(c.source.get([c.output])[c.output])
            c.target.set({c.input: value})
            if last[j] is None:
                moved = math.inf
            else:
                moved = max(moved, abs(value - last[j]) / max(abs(value), 1e-12))
            last[j] = value
        if moved <= rtol:
            break
    else:
        worst = ", ".join(f"{c.source.name}.{c.output} = {v:.9g}" for c, v in zip(connections, last))
        raise ValueError(f"no consistent coupled start after {max_rounds} rounds (last values: {worst})")
    for inst in dict.fromkeys(i for c in connections for i in (c.source, c.target)):
        inst.exit_initialization_mode()
    return rounds


# --------------------------------------------------------------------------
# Time and the communication loop
# --------------------------------------------------------------------------

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class TimeGrid:
    """Communication points t_k = (start_ns + k * step_ns) / 1e9.

    Counting in integer nanoseconds (as libcosim does) keeps the points free of
    accumulated rounding, and makes this master and libcosim pass the FMU
    bit-identical times and step sizes.
    """

    start_ns: int
    step_ns: int
    steps: int

    @classmethod
    def from_seconds(cls, start: float, stop: float, step: float) -> "TimeGrid":
        if not (step > 0 and math.isfinite(step)):
            raise ValueError(f"communication step must be positive, got {step}")
        step_ns = round(step * NS_PER_S)
        start_ns = round(start * NS_PER_S)
        steps = max(0, math.ceil((round(stop * NS_PER_S) - start_ns) / step_ns - 1e-9))
        return cls(start_ns, step_ns, steps)

    def time(self, k: int) -> float:
        return (self.start_ns + k * self.step_ns) / NS_PER_S

    @property
    def step(self) -> float:
        return self.step_ns / NS_PER_S


#: Significant digits a trace file keeps: the FMUs' tolerances are 1e-6 to 1e-9 relative.
CSV_DIGITS = 10


@dataclass
class Trace:
    """A recorded run: column ``time`` then the inputs then the outputs, in SI.

    Row k holds the time t_k, the inputs the master set for the step that
    starts at t_k (zero-order hold), and the outputs at t_k. `units` names
    each column's unit; `display` the unit a user reads a column in where the
    FMU declares one (`in_display_units`).
    """

    names: list[str]
    data: np.ndarray
    units: dict[str, str | None] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    log: list[LogMessage] = field(default_factory=list)
    display: dict[str, DisplayUnit] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"trace has no column {name!r}") from None

    def __contains__(self, name: str) -> bool:
        return name in self.names

    @property
    def time(self) -> np.ndarray:
        return self["time"]

    def unit(self, prefix: str) -> "Trace":
        """One unit of a multi-unit run: its columns (``prefix + name``) as ``name``, beside the
        columns no unit owns (time, the island's)."""
        owned = [n for n in self.names if "." in n and not n.startswith(prefix)]
        keep = [k for k, n in enumerate(self.names) if n not in owned]
        names = [self.names[k].removeprefix(prefix) for k in keep]
        rename = dict(zip((self.names[k] for k in keep), names))
        return Trace(names, self.data[:, keep], {rename[n]: u for n, u in self.units.items() if n in rename},
                     [w for w in self.warnings if w.startswith(prefix.rstrip("."))], self.log,
                     {rename[n]: d for n, d in self.display.items() if n in rename})

    def in_display_units(self) -> "Trace":
        """The same trace with each column that has a display unit converted to it (rpm, lbf.ft, bar, kW)."""
        data = self.data.copy()
        units = dict(self.units)
        for k, name in enumerate(self.names):
            d = self.display.get(name)
            if d is not None:
                data[:, k] = d.factor * data[:, k] + d.offset
                units[name] = d.name
        return Trace(list(self.names), data, units, self.warnings, self.log)

    def header(self) -> list[str]:
        """Column headings with their units: ``engine_speed [rad/s]`` (no brackets where none is known)."""
        return [f"{n} [{self.units[n]}]" if self.units.get(n) else n for n in self.names]

    def write_csv(self, path: str | os.PathLike):
        """One header line of names with units, then the rows to `CSV_DIGITS` significant digits."""
        with open(path, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(self.header())
            for row in self.data:
                writer.writerow([f"{float(x):.{CSV_DIGITS}g}" for x in row])

    @classmethod
    def read_csv(cls, path: str | os.PathLike) -> "Trace":
        """A trace written by `write_csv` (its names and units from the header)."""
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        names, units = [], {}
        for heading in rows[0]:
            name, _, unit = heading.partition(" [")
            names.append(name)
            if unit:
                units[name] = unit.removesuffix("]")
        return cls(names, np.array(rows[1:], dtype=float).reshape(len(rows) - 1, len(names)), units)


#: ``inputs(t, outputs)`` -> values to set before the step that starts at t.
#: `outputs` is None when the master asks for the values to initialize with.
InputFunction = Callable[[float, Mapping[str, object] | None], Mapping[str, float]]


def simulate(fmu: Fmu, stop_time: float, step: float = 0.01, *, inputs: InputFunction | None = None,
             parameters: Mapping[str, object] | None = None, start_time: float = 0.0,
             instance_name: str | None = None, echo: Callable[[LogMessage], None] | None = None,
             tolerance: float | None = None) -> Trace:
    """Run one FMU from `start_time` to `stop_time` in fixed communication steps.

    `tolerance`: the relative tolerance `fmi2SetupExperiment` gives the FMU's solver (None: the
    FMU's own). `parameters` are set before initialization; `inputs(t, None)` gives the
    inputs to initialize with (the FMU settles to its steady state there), then
    `inputs(t_k, outputs_k)` the inputs for each step. The trace records every
    input the function returns and every output of the FMU, whatever the FMU
    has (the later engines add outputs; nothing here names them).

    Raises `FmuError` (with the partial trace in `.trace`) if the FMU fails.
    """
    grid = TimeGrid.from_seconds(start_time, stop_time, step)
    inputs = inputs or (lambda t, y: {})
    t0 = grid.time(0)
    u = dict(inputs(t0, None))
    recorded = [n for n in fmu.inputs if n in u] + [n for n in u if n not in fmu.inputs]
    inst = Instance(fmu, instance_name or fmu.model_identifier, echo=echo)
    try:
        inst.initialize(parameters=parameters, inputs=u, start_time=t0, stop_time=grid.time(grid.steps),
                        tolerance=tolerance)
        trace = run_coupled(grid, [inst], lambda t, ys: [inputs(t, ys[0])], recorded=recorded)
        inst.terminate()
    finally:
        inst.free()
    return trace


#: ``inputs(t, outputs)`` -> for each participant, the values to set before the
#: step that starts at t; `outputs` holds each participant's outputs at t.
CoupledInputs = Callable[[float, Sequence[Mapping[str, object]]], Sequence[Mapping[str, float]]]

#: ``until(t, outputs)`` -> True to stop the run after the row of t.
StopCondition = Callable[[float, Sequence[Mapping[str, object]]], bool]


class Recorder:
    """The rows of a run as they happen: time, the recorded inputs, then each participant's outputs.

    Apart from the loop so that a failure can still hand on the rows so far.
    """

    def __init__(self, rows: int, participants: Sequence[Participant], recorded: Sequence[str]):
        self.participants = list(participants)
        self.recorded = list(recorded)
        self.columns = [list(p.output_names) for p in self.participants]
        self.names = ["time", *self.recorded] + [n for columns in self.columns for n in columns]
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"the trace would repeat a column: {self.names}")
        self.units: dict[str, str | None] = {"time": "s"}
        self.display: dict[str, DisplayUnit] = {}
        for p in self.participants:
            known, shown = p.units, p.display_units
            self.units.update({n: known[n] for n in self.names if n in known and n not in self.units})
            self.display.update({n: shown[n] for n in self.names if n in shown and n not in self.display})
        self.data = np.full((rows, len(self.names)), np.nan)
        self.rows = 0

    def record(self, t: float, inputs: Mapping[str, float], outputs: Sequence[Mapping[str, object]]):
        """One row: t, the `recorded` inputs (NaN for one never set), every participant's columns."""
        self.data[self.rows] = [t] + [inputs.get(n, np.nan) for n in self.recorded] + \
            [float(y[n]) for y, columns in zip(outputs, self.columns) for n in columns]
        self.rows += 1

    def trace(self) -> Trace:
        ps = self.participants
        return Trace(self.names, self.data[:self.rows], self.units, [w for p in ps for w in p.warnings],
                     [m for p in ps for m in p.log], self.display)


class _Inputs:
    """What a run sets: the master's inputs and the connections' values; `held` is each input
    as last set (zero-order hold), which is what the trace records. A target's inputs are set in
    one call a step: a call per connection cost a spread of 8 or 16 units in one process about a
    tenth of its run time."""

    def __init__(self, connections: Sequence[Connection]):
        self.held: dict[str, float] = {}
        self._from: dict[int, list[Connection]] = {}  # id of a source -> its connections
        for c in connections:
            self._from.setdefault(id(c.source), []).append(c)

    def set(self, target: Participant, values: Mapping[str, float]):
        if values:
            target.set(values)
            self.held.update(values)

    def feed(self, sources: Sequence[Participant], outputs: Sequence[Mapping[str, object]], t: float):
        """Each connection from one of `sources` sets its target's input to that source's output at t."""
        batches: dict[int, tuple[Participant, dict[str, float]]] = {}
        for source, y in zip(sources, outputs):
            for c in self._from.get(id(source), ()):
                batch = batches.get(id(c.target))
                if batch is None:  # not setdefault: its default would be built for every connection
                    batch = batches[id(c.target)] = (c.target, {})
                batch[1][c.input] = float(y[c.output])
        for target, values in batches.values():
            try:
                self.set(target, values)
            except FmuError as e:
                made = [f"{c.source.name}'s {c.output} as {c.input}" for s in sources
                        for c in self._from.get(id(s), ()) if c.target is target]
                e.args = (f"at t = {t:.6g} s, {target.name}'s inputs from {', '.join(made)}: {e}",)
                raise


def run_coupled(grid: TimeGrid, participants: Sequence[Participant], inputs: CoupledInputs, *,
                connections: Sequence[Connection] = (), recorded: Sequence[str] = (),
                gauss_seidel: bool = False, until: StopCondition | None = None) -> Trace:
    """The communication loop of every master here, for N initialized participants.

    Jacobi (the default): at each t_k every connection sets its target's input
    to its source's output at t_k, and all participants step from those values.
    Gauss-Seidel: the participants step in the order given, and a connection
    sets its target's input as soon as its source has stepped; a target that
    steps later takes the source's value at the end of the step (an engine's
    new torque into the machine model that owns the rotor), one that stepped
    before holds it for the next step (that machine's new speed into the
    engine), and its outputs are read after it.

    At each point t_k: the inputs `inputs(t_k, outputs)` gives are set, one
    trace row is recorded (t_k, the `recorded` inputs as last set, every
    participant's outputs at t_k), and the run stops if this was the last
    point or `until(t_k, outputs)` holds; then the step. The caller
    initializes the participants (for a coupled start, `coupled_start`) and
    frees them. A `ParticipantError` is raised with the partial trace in `.trace`.
    """
    recorder = Recorder(grid.steps + 1, participants, recorded)
    given = _Inputs(connections)
    try:
        ys = [p.outputs() for p in participants]
        if gauss_seidel:  # before the first step every connection carries its source's start
            given.feed(participants, ys, grid.time(0))
            ys = [p.outputs() for p in participants]
        for k in range(grid.steps + 1):
            t = grid.time(k)
            if not gauss_seidel:
                given.feed(participants, ys, t)
            for p, u in zip(participants, inputs(t, ys)):
                given.set(p, u)
            recorder.record(t, given.held, ys)
            if k == grid.steps or (until is not None and until(t, ys)):
                break
            t_next = grid.time(k + 1)
            for p in participants:
                p.do_step(t, t_next - t)
                if gauss_seidel:
                    given.feed([p], [p.outputs()], t_next)
            ys = [p.outputs() for p in participants]
    except ParticipantError as e:
        e.trace = recorder.trace()
        raise
    return recorder.trace()
