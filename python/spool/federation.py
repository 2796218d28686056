"""A coupled co-simulation as a federation of groups: in one process (`run_in_process`) or as
HELICS federates across processes and machines (`run_helics`), with the same trace.

A federate is a `FederateSpec`: a build function that makes its `Group` (participants stepped
together, connections among them), its inputs (each fed by another federate's output) and the
outputs it publishes. Both runs are Jacobi on the integer-ns `TimeGrid`: at t_k every input is
set from its source's output at t_k, then every participant steps to t_{k+1}.

Why HELICS gives the same numbers (HELICS 3.6.1 source, ``src/helics/core``). Every federate
is uninterruptible with period = grid step, so it is granted exactly the t_{k+1} it requests.
A value is stamped with the publisher's granted time (``TimeCoordinator::allowedSendTime``:
granted + output delay, 0 here); on a grant of T a subscription takes the newest value stamped
strictly before T (``FederateState::updateDataForTimeReturn`` -> ``fillEventVectorUpTo`` ->
``InputInfo::updateTimeUpTo``; "inclusive" only with wait_for_current_time_update or an early
grant). So what a federate publishes after stepping to t_k is never seen at another's grant
of t_k, whether or not it has arrived, and is always seen at the grant of t_{k+1}: that grant
waits for the publisher's request of t_{k+1}, which it sends after its values. Start values
published in initializing mode are stamped -1e6 s (``FederateState`` ``initialTime``) and seen
on entering executing mode (granted 0); a start_after_others group publishes its start there,
at 0, seen at t_1 (the grid starts at 0 or later). Values travel as doubles; a target's `set`
converts them to its variable's type, as in process.

A federate process is one HELICS federate (`_Process`): between its groups values go directly,
as in `run_in_process`, and it publishes the outputs of all of them as one vector of doubles (in
the order of `Federation.processes`, each spec's `published`). A step is then one time request
and one message to each subscriber per process: HELICS's per-federate and per-message costs (a
thread for each asynchronous time request, messages through the broker for each grant and each
value) were three to four times the FMUs' own work. For the same reason no federate records the
run step by step: each process keeps its rows and hands them on once (`_Recording`).
"""

from __future__ import annotations

import importlib
import json
import math
import os
import re
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Protocol, Sequence

import helics as h
import numpy as np

from .cosim import Connection, Participant, ParticipantError, TimeGrid, Trace, _Inputs, run_coupled

#: The name of the federate that records a HELICS run (no spec may take it).
RECORDER = "spool-recorder"
#: The HELICS core types a federation runs on: networked, so that federates may be on other machines.
CORES = ("tcp_ss", "tcp", "zmq", "zmq_ss")
#: tcp_ss by default: one socket to the broker, and the fastest of them here (`make bench`: only on
#: it did two processes of 8 units each beat one process of 16, three runs in three).
DEFAULT_CORE = "tcp_ss"
#: The tcp cores refuse a message above their ``--maxsize`` ("lost comms"; 4096 bytes by default):
#: their cores and brokers get this.
TCP_MAXSIZE = 65536
#: The largest message each core carries here (HELICS 3.6.1, measured): tcp_ss about 8 kB whatever
#: its --maxsize, zmq any. A process's vector must fit; blocks of rows to the recorder are cut to fit.
_MESSAGE_BYTES = {"zmq": 1 << 20, "zmq_ss": 1 << 20, "tcp": TCP_MAXSIZE - 4096, "tcp_ss": 6000}
#: At most this many rows of the trace to a block an external process sends the recorder (a failed
#: run keeps its rows up to its last block).
RECORD_EVERY = 200
DEFAULT_TIMEOUT_S = 600.0
#: What HELICS prints: errors in a federate process (to its log), nothing in the launcher, whose
#: exceptions carry HELICS's messages.
_FEDERATE_LOG, _LAUNCHER_LOG = "error", "no_print"
_LOG_LEVELS = {"error": h.HELICS_LOG_LEVEL_ERROR, "no_print": h.HELICS_LOG_LEVEL_NO_PRINT}
#: Each step reads and publishes through HELICS's C functions into buffers made once: pyhelics'
#: wrappers check every call and make a list of every vector. An error there (the federation has
#: failed) is reported by the time request that follows.
_PUBLISH, _GET, _NO_ERROR = h.capi.lib.helicsPublicationPublishVector, h.capi.lib.helicsInputGetVector, h.capi.ffi.NULL
_ffi = h.capi.ffi


class FederationError(ParticipantError, RuntimeError):
    """A federate failed or the federation could not run; the message names the federate and why."""


@dataclass
class FederateSpec:
    """One federate, JSON-able: the federate processes (here or on other machines) read it from a file."""

    name: str
    #: "package.module:function", called as function(**kwargs) in the federate's process; returns a Group
    build: str
    kwargs: dict = field(default_factory=dict)
    #: an input of the group (as its participants' `set` names it) -> "otherfederate/output"
    inputs: dict[str, str] = field(default_factory=dict)
    #: the outputs others subscribe to or the trace records
    published: list[str] = field(default_factory=list)
    #: start once the others have: `Group.start` gets its inputs' start values
    start_after_others: bool = False

    def sources(self) -> dict[str, tuple[str, str]]:
        """Each input's (federate, output)."""
        return {i: tuple(s.split("/", 1)) for i, s in self.inputs.items()}


class Group(Protocol):
    """The participants one federate steps together (names unique across the federation: `Prefixed`).

    An input of the spec belongs to the participant whose `units` name it (`Instance` and
    `Prefixed` name every variable); a published output to the one whose `outputs()` has it.
    """

    participants: list[Participant]
    connections: list[Connection]

    def start(self, inputs: Mapping[str, float]) -> None:
        """Initialize every participant (FMUs: enter, `coupled_start`, exit); `inputs` are the start
        values of the spec's inputs when it starts after the others, else empty."""

    def free(self) -> None: ...


# --------------------------------------------------------------------------
# Specs: checking, the federation file, building
# --------------------------------------------------------------------------

def check_specs(specs: Sequence[FederateSpec]) -> None:
    """Refuse a federation that cannot run, before anything is built, with what to change."""
    if not specs:
        raise ValueError("a federation needs at least one federate")
    by_name: dict[str, FederateSpec] = {}
    owner: dict[str, str] = {}
    for spec in specs:
        _check_types(spec)
        if not spec.name or re.search(r"[/,+\s]", spec.name) or spec.name == RECORDER:
            raise ValueError(f"federate name {spec.name!r}: give a non-empty name without '/', ',', '+' or "
                             f"spaces (and not {RECORDER!r})")
        if spec.name in by_name:
            raise ValueError(f"two federates are named {spec.name!r}: names must be unique")
        by_name[spec.name] = spec
        module, _, function = spec.build.partition(":")
        if not module or not function:
            raise ValueError(f"federate {spec.name}: build {spec.build!r} is not 'package.module:function'")
        try:
            json.dumps(spec.kwargs)
        except (TypeError, ValueError) as e:
            raise ValueError(f"federate {spec.name}: kwargs must be JSON-able ({e})") from None
        for out in spec.published:
            if out in owner:
                raise ValueError(f"output {out!r} is published by {owner[out]} and {spec.name}: names must be unique")
            owner[out] = spec.name
    for spec in specs:
        for inp, source in spec.inputs.items():
            fed, _, out = source.partition("/")
            if fed not in by_name or fed == spec.name:
                raise ValueError(f"federate {spec.name}: input {inp} comes from {source!r}: give 'federate/output' "
                                 f"of another federate ({', '.join(n for n in by_name if n != spec.name)})")
            if owner.get(out) != fed:
                raise ValueError(f"federate {spec.name}: input {inp} comes from {source!r}, which {fed} does not "
                                 f"publish: add {out!r} to its published outputs")
            if spec.start_after_others and by_name[fed].start_after_others:
                raise ValueError(f"federate {spec.name} starts after the others from {source!r}, but {fed} "
                                 "starts after the others too: a late start reads only early ones")


def _check_types(spec: FederateSpec) -> None:
    def strings(x):
        return all(isinstance(s, str) for s in x)
    wrong = [what for what, ok in (
        ("name (a string)", isinstance(spec.name, str)),
        ("build (a string)", isinstance(spec.build, str)),
        ("kwargs (an object)", isinstance(spec.kwargs, dict)),
        ("inputs (an object of strings)", isinstance(spec.inputs, dict) and strings(spec.inputs)
         and strings(spec.inputs.values())),
        ("published (a list of strings)", isinstance(spec.published, list) and strings(spec.published)),
        ("start_after_others (true or false)", isinstance(spec.start_after_others, bool))) if not ok]
    if wrong:
        raise ValueError(f"federate {spec.name!r}: wrong {', '.join(wrong)}")


@dataclass(frozen=True)
class Federation:
    """What every federate process reads from ``federation.json``: the grid, the core, the specs,
    and the federates each process runs (by default each its own)."""

    grid: TimeGrid
    specs: list[FederateSpec]
    core: str = DEFAULT_CORE
    processes: list[list[str]] = field(default_factory=list)
    #: rows of the trace to a message to the recorder (default: as many as fit the core's messages)
    record_every: int = 0

    def __post_init__(self):
        if not self.processes:
            object.__setattr__(self, "processes", [[s.name] for s in self.specs])
        names = [n for p in self.processes for n in p]
        if sorted(names) != sorted(s.name for s in self.specs) or not all(self.processes):
            raise ValueError(f"processes {self.processes}: give every federate to exactly one process")
        if self.core not in CORES:
            raise ValueError(f"core {self.core!r}: give one of {', '.join(CORES)}")
        widest = max(len(p) for p in self.process_outputs())
        fits = _MESSAGE_BYTES[self.core] // 8  # doubles to a message
        if widest > fits:
            raise ValueError(f"a process publishes {widest} outputs, more than a message of the {self.core} core "
                             "carries: give fewer federates to a process, or the zmq core")
        if self.record_every < 1:
            object.__setattr__(self, "record_every", max(1, min(RECORD_EVERY, fits // max(widest, 1))))

    def write(self, path: Path) -> None:
        path.write_text(json.dumps({"grid": asdict(self.grid), "core": self.core, "processes": self.processes,
                                    "record_every": self.record_every,
                                    "federates": [asdict(s) for s in self.specs]}, indent=1))

    def process_outputs(self) -> list[list[str]]:
        """Each process's published outputs, in the order of its vector."""
        published = {s.name: s.published for s in self.specs}
        return [[o for n in p for o in published[n]] for p in self.processes]

    def boundaries(self) -> list[int]:
        """The steps after which every process sends the recorder its rows since the last."""
        return sorted({*range(self.record_every, self.grid.steps + 1, self.record_every), self.grid.steps})

    def core_options(self) -> str:
        """What every core and the broker need: the tcp cores their message size."""
        return f" --maxsize={TCP_MAXSIZE}" if self.core.startswith("tcp") else ""

    def layout(self) -> dict[str, tuple[str, int]]:
        """Each published output's place: the process vector it is in (named by the process's first
        federate) and its index there."""
        return {o: (p[0], i) for p, outputs in zip(self.processes, self.process_outputs())
                for i, o in enumerate(outputs)}

    def process(self, names: Sequence[str]) -> list[str]:
        """The process that runs the federates `names` (its order); a ValueError if none does."""
        found = [p for p in self.processes if sorted(p) == sorted(names)]
        if not found:
            raise ValueError(f"--names {','.join(names)}: the processes of this federation run "
                             f"{' | '.join(','.join(p) for p in self.processes)}: give one of those")
        return found[0]

    @classmethod
    def read(cls, path: Path) -> "Federation":
        """The file `run_helics` wrote; a file that is not one is a ValueError that says what is wrong."""
        try:
            data = json.loads(Path(path).read_text())
        except FileNotFoundError:
            raise FileNotFoundError(f"--spec {path} does not exist: give the federation.json that run_helics "
                                    "wrote (copy it here from the launching machine)") from None
        except (OSError, UnicodeDecodeError, ValueError) as e:
            raise ValueError(f"--spec {path}: not a readable JSON file ({e})") from None
        try:
            grid = TimeGrid(**data["grid"])
            specs = [FederateSpec(**s) for s in data["federates"]]
            federation = cls(grid, specs, data["core"], data["processes"], data["record_every"])
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"--spec {path}: not a federation file written by spool.federation.run_helics "
                             f"({type(e).__name__}: {e})") from None
        check_specs(federation.specs)
        return federation


def _build(spec: FederateSpec) -> Group:
    """The spec's group, built from its kwargs as JSON gives them (in process as in a federate process)."""
    module, _, function = spec.build.partition(":")
    try:
        build = getattr(importlib.import_module(module), function)
    except (ImportError, AttributeError) as e:
        raise FederationError(f"federate {spec.name} cannot find its build {spec.build!r} ({e})") from None
    try:
        return build(**json.loads(json.dumps(spec.kwargs)))
    except Exception as e:  # whatever the user's build raises: name the federate
        raise _failed(spec.name, "failed to build", e) from e


def _failed(name: str, what: str, e: BaseException) -> FederationError:
    reason = str(e) if isinstance(e, FederationError) else f"{type(e).__name__}: {e}"
    return FederationError(reason if reason.startswith(f"federate {name} ") else f"federate {name} {what}: {reason}")


class _Wired:
    """A started group with its spec's names resolved: the participant behind each published output
    and each input."""

    def __init__(self, spec: FederateSpec, group: Group):
        parts = list(group.participants)
        outputs = [p.outputs() for p in parts]
        self.sources = {o: self._one(spec, f"publishes {o!r}", [p for p, y in zip(parts, outputs) if o in y])
                        for o in spec.published}
        self.targets = {i: self._one(spec, f"has input {i!r}", [p for p in parts if i in p.units])
                        for i in spec.inputs}

    @staticmethod
    def _one(spec, what, found):
        if len(found) != 1:
            raise FederationError(f"federate {spec.name} {what} but {len(found) or 'none'} of its participants "
                                  f"{'have' if found else 'has'} it: {'prefix them' if found else 'check the name'}")
        return found[0]

    def value(self, output: str) -> float:
        return float(self.sources[output].outputs()[output])


def _no_inputs(n: int):
    empty = [{} for _ in range(n)]
    return lambda t, ys: empty


# --------------------------------------------------------------------------
# In one process
# --------------------------------------------------------------------------

def run_in_process(grid: TimeGrid, specs: Sequence[FederateSpec], recorded: Sequence[str] = ()) -> Trace:
    """Every group here, on `cosim.run_coupled` (Jacobi): the reference a HELICS run equals.

    The groups start in spec order, those that start after the others last, from their sources'
    start outputs. The trace is run_coupled's: every participant's outputs, and the `recorded` inputs.
    """
    check_specs(specs)
    groups: dict[str, Group] = {}
    wired: dict[str, _Wired] = {}
    try:
        for spec in specs:
            groups[spec.name] = _build(spec)
        for spec in sorted(specs, key=lambda s: s.start_after_others):
            starts = {i: wired[f].value(o) for i, (f, o) in spec.sources().items()} if spec.start_after_others else {}
            try:
                groups[spec.name].start(starts)
            except Exception as e:
                raise _failed(spec.name, "failed to start", e) from e
            wired[spec.name] = _Wired(spec, groups[spec.name])
        participants = [p for s in specs for p in groups[s.name].participants]
        connections = [c for s in specs for c in groups[s.name].connections]
        connections += [Connection(wired[f].sources[o], o, wired[s.name].targets[i], i)
                        for s in specs for i, (f, o) in s.sources().items()]
        return run_coupled(grid, participants, _no_inputs(len(participants)), connections=connections,
                           recorded=recorded)
    finally:
        for group in groups.values():
            group.free()


# --------------------------------------------------------------------------
# HELICS: the federates
# --------------------------------------------------------------------------

def _outputs_key(process: str) -> str:
    return f"{process}/outputs"


def _units_key(process: str) -> str:
    return f"{process}/units"


def _rows_key(process: str) -> str:
    return f"{process}/rows"


class _Subscribed:
    """Outputs of other processes that come over HELICS, as a participant that only has outputs:
    the source of a process's inputs. Each process they come from is one subscription to its vector."""

    name = "the federation"

    def __init__(self, fed, federation: Federation, outputs: Sequence[str]):
        self.warnings: list = []
        self.log: list = []
        self.display_units: dict = {}
        self.output_names = list(outputs)
        layout = federation.layout()
        sizes = Counter(process for process, _ in layout.values())
        self.processes = list(dict.fromkeys(layout[o][0] for o in outputs))
        self._vectors = [(h.helicsFederateRegisterSubscription(fed, _outputs_key(p), "").handle,
                          _ffi.new("double[]", sizes[p])) for p in self.processes]
        self._size = _ffi.new("int *")
        self._picks = [(self.processes.index(layout[o][0]), layout[o][1]) for o in outputs]

    def outputs(self) -> dict[str, float]:
        vectors = [self._read(sub, values) for sub, values in self._vectors]
        return {n: vectors[v][i] for n, (v, i) in zip(self.output_names, self._picks)}

    def _read(self, sub, values) -> list[float]:
        _GET(sub, values, len(values), self._size, _NO_ERROR)
        return _ffi.unpack(values, len(values))


class _Columns:
    """The trace of a HELICS run, put together from each process's rows: those of the processes
    run_helics started from the file each writes as it ends (`_write_rows`), those of the others
    (`remote`, on other machines) from the blocks they send the recorder (`Federation.boundaries`),
    with the units they published."""

    def __init__(self, fed, federation: Federation, remote: Sequence[int]):
        layout = federation.layout()
        self.keys = [p[0] for p in federation.processes]
        self.grid = federation.grid
        self.output_names = [o for s in federation.specs for o in s.published]
        self.widths = [len(p) for p in federation.process_outputs()]
        offsets = np.cumsum([0, *self.widths])
        self._order = [offsets[self.keys.index(layout[o][0])] + layout[o][1] for o in self.output_names]
        self._remote = {i: (h.helicsFederateRegisterSubscription(fed, _rows_key(self.keys[i]), ""),
                            h.helicsFederateRegisterSubscription(fed, _units_key(self.keys[i]), "")) for i in remote}
        self._blocks: dict[int, list[np.ndarray]] = {i: [] for i in remote}

    def receive(self, rows: int) -> None:
        """The blocks of `rows` rows the remote processes sent last."""
        for i, (sub, _) in self._remote.items():
            self._blocks[i].append(np.asarray(h.helicsInputGetVector(sub), dtype=float).reshape(rows, self.widths[i]))

    def trace(self, workdir: Path) -> Trace | None:
        """The rows every process has, in the columns' order; None if one has none (it failed first)."""
        parts = []
        for i, key in enumerate(self.keys):
            if i in self._remote:
                blocks = self._blocks[i]
                rows = np.vstack(blocks) if blocks else np.empty((0, self.widths[i]))
                units = json.loads(h.helicsInputGetString(self._remote[i][1])) if blocks else None
            else:
                found = _read_rows(_rows_file(workdir, key))
                if found is None:
                    return None
                rows, units = found
            if not len(rows):
                return None
            parts.append((rows, units))
        n = min(len(rows) for rows, _ in parts)
        units = [u for _, us in parts for u in us]
        data = np.hstack([rows[:n] for rows, _ in parts])[:, self._order]
        return Trace(["time", *self.output_names], np.column_stack([[self.grid.time(k) for k in range(n)], data]),
                     {"time": "s", **{o: units[i] for o, i in zip(self.output_names, self._order)}})


def _rows_file(workdir: Path, process: str) -> Path:
    return workdir / f"rows-{process}.npz"


def _value_federate(name: str, federation: Federation, broker: str, log: str = _FEDERATE_LOG):
    grid = federation.grid
    info = h.helicsCreateFederateInfo()
    h.helicsFederateInfoSetCoreTypeFromString(info, federation.core)
    h.helicsFederateInfoSetCoreInitString(info, f"--broker={broker} --loglevel={log}" + federation.core_options())
    h.helicsFederateInfoSetIntegerProperty(info, h.HELICS_PROPERTY_INT_LOG_LEVEL, _LOG_LEVELS[log])
    h.helicsFederateInfoSetTimeProperty(info, h.HELICS_PROPERTY_TIME_PERIOD, grid.step)
    h.helicsFederateInfoSetTimeProperty(info, h.HELICS_PROPERTY_TIME_OFFSET, (grid.start_ns % grid.step_ns) / 1e9)
    h.helicsFederateInfoSetFlagOption(info, h.HELICS_FLAG_UNINTERRUPTIBLE, True)
    try:
        return h.helicsCreateValueFederate(name, info)
    finally:
        _free(info, h.helicsFederateInfoFree)


class _Federate:
    """One spec's group in a federate process: build, start, step."""

    def __init__(self, spec: FederateSpec, grid: TimeGrid, fed):
        self.spec, self.grid, self.fed = spec, grid, fed
        self.group: Group | None = None
        self.plan: list[tuple[int, str]] | None = None  # its outputs: (participant, name); set once started

    def fail(self, what: str, e: Exception) -> FederationError:
        """End the whole federation (a HELICS global error, through the process's `fed`) with what failed here."""
        error = _failed(self.spec.name, what, e)
        _end_federation(self.fed, str(error))
        return error

    def build(self) -> None:
        try:
            self.group = _build(self.spec)
        except Exception as e:
            raise self.fail("failed to build", e) from e
        parts = self.group.participants
        self.units = [next((p.units[o] for p in parts if o in p.units), None) for o in self.spec.published]

    def start(self, inputs: Mapping[str, float]) -> None:
        """Start the group; `inputs` are its inputs' start values if it starts late."""
        try:
            self.group.start(inputs)
            self.wired = _Wired(self.spec, self.group)
        except Exception as e:
            raise self.fail("failed to start", e) from e
        self.participants = list(self.group.participants)
        index = {id(p): k for k, p in enumerate(self.participants)}
        self.plan = [(index[id(self.wired.sources[o])], o) for o in self.spec.published]
        self.ys = [p.outputs() for p in self.participants]

    def connect(self, source: Callable[[str, str], Participant]) -> None:
        """Its inputs from `source(federate, output)`, the participant that has that output here."""
        self.inputs = _Inputs([*self.group.connections, *(Connection(source(f, o), o, self.wired.targets[i], i)
                                                          for i, (f, o) in self.spec.sources().items())])

    def feed(self, sources: Sequence[Participant], outputs: Sequence[Mapping], k: int) -> None:
        """Set its inputs from the `outputs` of `sources` at t_k."""
        try:
            self.inputs.feed(sources, outputs, self.grid.time(k))
        except Exception as e:
            raise self.fail(f"failed at t = {self.grid.time(k):.6g} s", e) from e

    def step(self, k: int) -> None:
        """Every participant t_k -> t_{k+1}."""
        t = self.grid.time(k)
        try:
            for p in self.participants:
                p.do_step(t, self.grid.time(k + 1) - t)
            self.ys = [p.outputs() for p in self.participants]
        except Exception as e:
            raise self.fail(f"failed at t = {t:.6g} s", e) from e

    def values(self) -> list[float]:
        """Its published outputs now; NaN before it has started (no one reads them: a late start
        reads early ones only, and row 0 of the trace is written again once it has started)."""
        if self.plan is None:
            return [math.nan] * len(self.spec.published)
        return [float(self.ys[k][name]) for k, name in self.plan]

    def free(self) -> None:
        if self.group is not None:
            self.group.free()


class _Process:
    """The federates of one process as one HELICS federate. Each federate joins HELICS under its
    name (a broker expects one per spec, however they are spread over processes), but the first
    carries the interfaces and the time of all, and the others leave on entering executing mode."""

    def __init__(self, federation: Federation, names: Sequence[str], rows_file: Path | None = None):
        self.federation, self.grid = federation, federation.grid
        known = {s.name: s for s in federation.specs}
        self.specs = [known[n] for n in names]
        self.joined: list = []  # the HELICS federates, until they leave
        self.members: list[_Federate] = []
        #: where its rows go as it ends (a process run_helics started); without one it sends them
        #: to the recorder in blocks, over HELICS
        self.rows_file = rows_file
        self.recorded = 0  # rows 0 .. recorded - 1 are complete

    def join(self, broker: str) -> None:
        """Join the federation and build the groups."""
        for spec in self.specs:
            self.joined.append(_value_federate(spec.name, self.federation, broker))
        self.fed = self.joined[0]
        key = self.specs[0].name
        self.here = {s.name for s in self.specs}
        remote = [o for s in self.specs for f, o in s.sources().values() if f not in self.here]
        self.received = _Subscribed(self.fed, self.federation, list(dict.fromkeys(remote)))
        self.pub = h.helicsFederateRegisterGlobalPublication(self.fed, _outputs_key(key), h.HELICS_DATA_TYPE_VECTOR)
        width = sum(len(s.published) for s in self.specs)
        self.buffer = _ffi.new("double[]", width)
        self.rows = np.full((self.grid.steps + 1, width), np.nan)  # row k: the published outputs at t_k
        self.blocks: dict[int, int] = {}  # last row -> first row of each block it sends the recorder
        if self.rows_file is None:
            self.units_pub = h.helicsFederateRegisterGlobalPublication(self.fed, _units_key(key),
                                                                       h.HELICS_DATA_TYPE_STRING)
            self.rows_pub = h.helicsFederateRegisterGlobalPublication(self.fed, _rows_key(key),
                                                                      h.HELICS_DATA_TYPE_VECTOR)
            ends = self.federation.boundaries()
            self.blocks = dict(zip(ends, [0, *(b + 1 for b in ends[:-1])]))
        for spec in self.specs:
            self.members.append(_Federate(spec, self.grid, self.fed))
            self.members[-1].build()
        self.by_name = {m.spec.name: m for m in self.members}

    def start(self) -> None:
        """In initializing mode the groups that start first, and the units; on entering executing
        mode the others, from their sources' start outputs; then every group's inputs connected."""
        _together(self.joined, h.helicsFederateEnterInitializingModeAsync, h.helicsFederateEnterInitializingModeComplete)
        if self.rows_file is None:
            h.helicsPublicationPublishString(self.units_pub, json.dumps(self.units()))
        late = [m for m in self.members if m.spec.start_after_others]
        for m in self.members:
            if m not in late:
                m.start({})
        self.publish(0)
        _together(self.joined, h.helicsFederateEnterExecutingModeAsync, h.helicsFederateEnterExecutingModeComplete)
        for fed in self.joined[1:]:
            _leave(fed, True)
        del self.joined[1:]
        if late:
            received = self.received.outputs()
            for m in late:
                m.start({i: self.by_name[f].wired.value(o) if f in self.here else received[o]
                         for i, (f, o) in m.spec.sources().items()})
            self.publish(0)
        for m in self.members:
            m.connect(self._source)
        self.sources = [*(p for m in self.members for p in m.participants), self.received]

    def _source(self, federate: str, output: str) -> Participant:
        return self.by_name[federate].wired.sources[output] if federate in self.here else self.received

    def run(self) -> None:
        """Granted t_{k+1}: every group fed from the outputs at t_k, then stepped to t_{k+1}."""
        for k in range(self.grid.steps):
            h.helicsFederateRequestTime(self.fed, self.grid.time(k + 1))
            outputs = [*(y for m in self.members for y in m.ys), self.received.outputs()]
            for m in self.members:
                m.feed(self.sources, outputs, k)
            for m in self.members:
                m.step(k)
            self.publish(k + 1)

    def units(self) -> list[str | None]:
        return [u for m in self.members for u in m.units]

    def publish(self, k: int) -> None:
        """The outputs at t_k to the other processes, into row k, and at a boundary the rows since
        the last to the recorder (a row's outputs, row after row)."""
        values = [v for m in self.members for v in m.values()]
        self.buffer[0:len(values)] = values
        _PUBLISH(self.pub.handle, self.buffer, len(values), _NO_ERROR)
        self.rows[k] = values
        self.recorded = k + 1
        if k in self.blocks:
            block = np.ascontiguousarray(self.rows[self.blocks[k]:k + 1]).ravel()
            _PUBLISH(self.rows_pub.handle, _ffi.from_buffer("double[]", block), len(block), _NO_ERROR)

    def close(self, ok: bool) -> None:
        """Free the groups, write the rows (those recorded if the run failed), leave HELICS."""
        for m in self.members:
            m.free()
        if self.rows_file is not None and self.recorded:
            _write_rows(self.rows_file, self.rows[:self.recorded], self.units())
        for fed in self.joined:
            _leave(fed, ok)


def _write_rows(path: Path, rows: np.ndarray, units: Sequence[str | None]) -> None:
    """A process's rows and units, whole or not at all (the launcher reads the file once the process has ended)."""
    part = path.with_suffix(".part")
    with open(part, "wb") as f:
        np.savez(f, rows=rows, units=np.array(json.dumps(list(units))))
    part.replace(path)


def _read_rows(path: Path) -> tuple[np.ndarray, list[str | None]] | None:
    if not path.is_file():
        return None
    with np.load(path) as z:
        return z["rows"], json.loads(str(z["units"]))


def _together(feds, start, complete) -> None:
    """One blocking HELICS step for every federate of this process: all asked, then all completed."""
    for fed in feds:
        start(fed)
    for fed in feds:
        complete(fed)


def _helics_message(e: h.HelicsException) -> str:
    """A HELICS error's text without its ``[code]`` (a global error's text is the failed federate's)."""
    return re.sub(r"^\[-?\d+\]\s*", "", str(e))


def run_federates(federation: Federation, names: Sequence[str], broker: str, rows_file: Path | None = None) -> None:
    """Run the federates `names` of `federation` in this process (`_Process`), connected to `broker`;
    its rows of the trace go to `rows_file`, or without one to the recorder over HELICS.

    Raises FederationError (after ending the federation) when one of them, or another, fails.
    """
    known = [s.name for s in federation.specs]
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise ValueError(f"--names {','.join(names)}: the federation has {', '.join(known)}"
                         + (f" (not {', '.join(unknown)})" if unknown else ""))
    process = _Process(federation, federation.process(names), rows_file)
    ok = False
    try:
        process.join(broker)
        process.start()
        process.run()
        ok = True
    except h.HelicsException as e:
        raise FederationError(_helics_message(e)) from None
    except BaseException as e:
        if process.joined and not isinstance(e, FederationError):  # Ctrl-C here: end the others too
            _end_federation(process.joined[0], f"federates {','.join(names)} stopped: {e!r}")
        raise
    finally:
        process.close(ok)


def _end_federation(fed, message: str) -> None:
    """A global error, so that every federate stops; HELICS refuses it once the federation has failed.
    Sent through the federate's core: the federate itself may be inside a call that waits."""
    try:
        core = h.helicsFederateGetCore(fed)
    except h.HelicsException:
        return  # already ended: the federates have been told
    try:
        h.helicsCoreGlobalError(core, 2, message.encode())  # pyhelics wants bytes here
    except h.HelicsException:
        pass  # already ended
    finally:
        _free(core, h.helicsCoreFree)


def _leave(fed, ok: bool) -> None:
    """Disconnect and free; after a failure only free: HELICS's disconnect then waits on, or
    refuses, a federation that has ended."""
    if ok:
        h.helicsFederateDisconnect(fed)
    _free(fed, h.helicsFederateFree)


def _free(obj, free: Callable) -> None:
    """Free a pyhelics object now and only now. pyhelics (3.6) also frees each object's handle when
    the object is garbage-collected; a second free of a handle whose memory HELICS has given to a
    newer broker or federate frees that one. So a broker of an earlier run, collected late, took
    down the next run's broker in the same process (its federates: "Connection refused"). The
    object's own finalizer is detached first; if it has already run, there is nothing to free."""
    if obj._finalizer.detach() is not None:
        free(obj)


def federate_command(spec: Path, broker: str, names: str, rows: Path | None = None) -> int:
    """`spool federate`: some federates of a federation, in this process."""
    run_federates(Federation.read(spec), [n.strip() for n in names.split(",") if n.strip()], broker, rows)
    return 0


# --------------------------------------------------------------------------
# HELICS: the launcher (broker, federate processes, recorder)
# --------------------------------------------------------------------------

class _Processes:
    """The federate processes a run started, their logs, and the deadline of the run."""

    def __init__(self, commands: Sequence[list[str]], workdir: Path, timeout_s: float, late_hint: str = ""):
        self.timeout_s, self.late_hint = timeout_s, late_hint
        self.deadline = time.monotonic() + timeout_s
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p or os.getcwd() for p in sys.path)}
        self.running = []
        for n, command in enumerate(commands):
            log = workdir / f"federates-{n}.log"
            with open(log, "wb") as out:  # the child keeps its own descriptor
                proc = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                        env=env, start_new_session=True)
            self.running.append((proc, command[-1], log))

    def check(self) -> None:
        """Raise if a process failed or the run is late."""
        if any(proc.poll() for proc, _, _ in self.running):
            raise FederationError(self._failure())
        if time.monotonic() > self.deadline:
            raise FederationError(f"the federation did not finish within timeout_s = {self.timeout_s:g} s"
                                  + self.late_hint)

    def _failure(self, grace_s: float = 2.0) -> str:
        """What failed: told of a failure, the other processes end within `grace_s`, and the one whose
        federate failed says why (a process told of it may die first, of HELICS's own complaint that
        its federate was interrupted, e.g. "Core has already moved to operating state")."""
        end = time.monotonic() + grace_s
        for proc, _, _ in self.running:
            try:
                proc.wait(max(0.0, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        failed = [(names, proc.returncode, _last_line(log), log) for proc, names, log in self.running
                  if proc.returncode]
        names, code, line, log = next((f for f in failed if _FAILED_FEDERATE.match(f[2])), failed[0])
        return f"the process of federates {names} exited with status {code}: {line} (log: {log})"

    def watch(self, thread: threading.Thread) -> None:
        """Until `thread` and the processes end, checking the processes (and taking Ctrl-C)."""
        while thread.is_alive() or any(proc.poll() is None for proc, _, _ in self.running):
            thread.join(0.05) if thread.is_alive() else time.sleep(0.05)
            self.check()
        self.check()

    def stop(self, grace_s: float = 2.0) -> None:
        """Kill the processes still running `grace_s` from now (told of a failure, they end sooner)."""
        end = time.monotonic() + grace_s
        for proc, _, _ in self.running:
            try:
                proc.wait(max(0.0, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


#: A federate process's last line when its own federate failed (`_failed`'s message).
_FAILED_FEDERATE = re.compile(r"federate \S+ (failed|cannot)")


def _last_line(log: Path) -> str:
    lines = [ln.strip() for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    return lines[-1].removeprefix("spool: error: ") if lines else "it printed nothing"


def _free_port(span: int) -> int:
    """A port P with P .. P + span - 1 free now: the broker listens on the first, a zmq or tcp
    broker gives the next ones to the cores that connect (``--portstart``)."""
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("", 0))
            port = s.getsockname()[1]
        if port + span <= 65535 and all(_can_bind(port + i) for i in range(1, span)):
            return port
    raise FederationError(f"found no {span} free consecutive ports for the HELICS broker")


def _can_bind(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("", port))
        except OSError:
            return False
    return True


def _host_address() -> str:
    """This machine's address as another machine reaches it (the interface of the default route)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("10.255.255.255", 1))  # no packet is sent: this only picks the route
            return s.getsockname()[0]
        except OSError:
            return socket.gethostname()


def _start_broker(federation: Federation, remote: bool):
    """A broker in this process for the federation and its recorder; returns it, the address for
    this machine's federates and the address for other machines'."""
    core = federation.core
    span = 1 if core.endswith("_ss") else 2 + 2 * (len(federation.processes) + 1)
    port = _free_port(span)
    init = (f"-f {len(federation.specs) + 1} --port={port} --portstart={port + 2} --loglevel={_LAUNCHER_LOG}"
            + federation.core_options())
    broker = h.helicsCreateBroker(core, "", init + (" --ipv4" if remote else ""))  # --ipv4: on every interface
    local = h.helicsBrokerGetAddress(broker)
    return broker, local, f"tcp://{_host_address()}:{port}" if remote else local


def _stop_broker(broker) -> None:
    """Disconnect and free a broker this process started (`_free`: once)."""
    h.helicsBrokerDisconnect(broker)
    _free(broker, h.helicsBrokerFree)


def run_helics(grid: TimeGrid, specs: Sequence[FederateSpec], *, broker: str | None = None,
               federates_per_process: int = 1, external: Sequence[Sequence[str]] = (), workdir: Path,
               core: str = DEFAULT_CORE, timeout_s: float = DEFAULT_TIMEOUT_S) -> Trace:
    """The federation as HELICS federates; the trace equals `run_in_process`'s on its columns.

    `broker`: a running broker's address (it must expect len(specs) + 1 federates), else one is
    started here. The specs go to ``workdir/federation.json``; the federates not in `external`
    run in processes started here, at most `federates_per_process` to a process and dealt to them
    in turn (so that the units spread evenly and the processes take equal work); `external` are
    the groups left to other machines, each one process, and the command for each (run where
    there is a copy of that file) is printed. The trace has "time" and every published output at
    each t_k: each process keeps its rows, those started here write them to ``workdir`` as they
    end, the external ones send them to a recorder federate here in blocks (`_Recording`; a tcp
    broker started elsewhere needs the ``--maxsize`` that ``Federation.core_options`` gives). A
    failure anywhere, a dead process or `timeout_s` ends the federation: FederationError, with
    the rows every process has in `.trace`.
    """
    check_specs(specs)
    names = [s.name for s in specs]
    outside = [n for group in external for n in group]
    if set(outside) - set(names):
        raise ValueError(f"external {', '.join(sorted(set(outside) - set(names)))}: not federates of the specs")
    if len(set(outside)) < len(outside) or not all(external):
        raise ValueError(f"external {' + '.join(','.join(g) for g in external)}: give each federate to one "
                         "non-empty group")
    if federates_per_process < 1:
        raise ValueError(f"federates_per_process must be at least 1, got {federates_per_process}")
    if grid.start_ns < 0:
        raise ValueError("HELICS time starts at 0: the grid must start at t >= 0")
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    local = [n for n in names if n not in outside]
    count = -(-len(local) // federates_per_process)
    batches = [local[i::count] for i in range(count)]
    federation = Federation(grid, list(specs), core, batches + [list(g) for g in external])
    spec_file = (workdir / "federation.json").resolve()
    federation.write(spec_file)

    own_broker = recording = processes = None
    try:
        if broker is None:
            own_broker, broker, remote = _start_broker(federation, bool(external))
        else:
            remote = broker
        if external:
            print(f"spool: start the external federates, each line one process, on machines with a copy of "
                  f"{spec_file}:\n" + "".join(f"  python -m spool federate --spec {spec_file.name} --broker {remote} "
                                              f"--names {','.join(g)}\n" for g in external),
                  end="", file=sys.stderr, flush=True)
        recording = _Recording(federation, broker, range(len(batches), len(federation.processes)), workdir)
        command = [sys.executable, "-m", "spool", "federate", "--spec", str(spec_file), "--broker", broker]
        files = [_rows_file(workdir, b[0]) for b in batches]
        for f in files:
            f.unlink(missing_ok=True)
        processes = _Processes([command + ["--rows", str(f), "--names", ",".join(b)] for f, b in zip(files, batches)],
                               workdir, timeout_s,
                               f" (are the external federates {', '.join(outside)} running?)" if external else "")
        processes.watch(recording)
        if recording.error is not None:
            raise recording.error
        return recording.trace()
    except BaseException as e:  # a failed federate, a dead process, the timeout, Ctrl-C: end them all
        if isinstance(e, h.HelicsException):
            raise FederationError(_helics_message(e)) from None
        if recording is not None:
            _end_federation(recording.fed, f"{RECORDER}: {str(e) or type(e).__name__}")
            if isinstance(e, FederationError):
                recording.join(5)  # the global error ends its wait
                if processes is not None:
                    processes.stop()  # told of the failure, they write their rows as they end
                e.trace = recording.trace()
        raise
    finally:
        if processes is not None:
            processes.stop()
        if recording is not None:
            recording.close()
        if own_broker is not None:
            _stop_broker(own_broker)
        h.helicsCleanupLibrary()


class _Recording(threading.Thread):
    """The recorder federate, blocking in HELICS in a thread of its own while the launcher's
    thread watches the processes and the clock. It subscribes only the rows of the processes on
    other machines (`remote`): the rows up to a boundary b are read at the grant of t_{b+1}, when
    the newest block stamped before it is the one each sent at t_b. The processes started here
    write theirs to files, so that in a run on one machine it waits on no process (a grant each
    step, or only HELICS forwarding it every process's time requests, cost 0.3-0.4 ms of CPU a
    5 ms step of 16 units in two processes, a fifth of the FMUs' work)."""

    def __init__(self, federation: Federation, broker: str, remote: Sequence[int], workdir: Path):
        super().__init__(name=RECORDER, daemon=True)
        self.grid, self.workdir = federation.grid, workdir
        self.boundaries = federation.boundaries()
        self.fed = _value_federate(RECORDER, federation, broker, _LAUNCHER_LOG)
        self.columns = _Columns(self.fed, federation, remote)
        self.error: FederationError | None = None
        self.done = False
        self.start()

    def run(self) -> None:
        try:
            h.helicsFederateEnterInitializingMode(self.fed)
            h.helicsFederateEnterExecutingMode(self.fed)
            last = -1
            for b in self.boundaries:
                h.helicsFederateRequestTime(self.fed, self.grid.time(b + 1))
                self.columns.receive(b - last)
                last = b
            self.done = True
        except h.HelicsException as e:
            self.error = FederationError(_helics_message(e))

    def trace(self) -> Trace | None:
        """The trace, once the processes have ended."""
        return self.columns.trace(self.workdir)

    def close(self) -> None:
        """Leave the federation once the thread has ended (a global error ends its wait)."""
        self.join(10)
        if not self.is_alive():
            _leave(self.fed, self.done)
