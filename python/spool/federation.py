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
"""

from __future__ import annotations

import importlib
import json
import os
import re
import socket
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Mapping, Protocol, Sequence

import helics as h

from .cosim import Connection, Participant, ParticipantError, Recorder, TimeGrid, Trace, _Inputs, run_coupled

#: The name of the federate that records a HELICS run (no spec may take it).
RECORDER = "spool-recorder"
#: The HELICS core types a federation runs on: networked, so that federates may be on other machines.
CORES = ("zmq", "zmq_ss", "tcp", "tcp_ss")
DEFAULT_TIMEOUT_S = 600.0
#: What HELICS prints: errors in a federate process (to its log), nothing in the launcher, whose
#: exceptions carry HELICS's messages.
_FEDERATE_LOG, _LAUNCHER_LOG = "error", "no_print"
_LOG_LEVELS = {"error": h.HELICS_LOG_LEVEL_ERROR, "no_print": h.HELICS_LOG_LEVEL_NO_PRINT}
#: Each step reads and publishes through HELICS's C functions: pyhelics' checked wrappers cost
#: 2.5 us (get) and 5.5 us (publish) a call, against 0.3 and 1.2. An error there (the federation
#: has failed) is reported by the time request that follows.
_PUBLISH, _GET, _NO_ERROR = h.capi.lib.helicsPublicationPublishDouble, h.capi.lib.helicsInputGetDouble, h.capi.ffi.NULL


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
        if not spec.name or re.search(r"[/,\s]", spec.name) or spec.name == RECORDER:
            raise ValueError(f"federate name {spec.name!r}: give a non-empty name without '/', ',' or spaces "
                             f"(and not {RECORDER!r})")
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
    """What every federate process reads from ``federation.json``: the grid, the core, the specs."""

    grid: TimeGrid
    specs: list[FederateSpec]
    core: str = "zmq"

    def write(self, path: Path) -> None:
        path.write_text(json.dumps({"grid": asdict(self.grid), "core": self.core,
                                    "federates": [asdict(s) for s in self.specs]}, indent=1))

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
            federation = cls(grid, specs, data["core"])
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

class _Subscribed:
    """Values that come over HELICS as a participant that only has outputs: the source of a
    federate's inputs, and the columns the recorder records."""

    name = "the federation"

    def __init__(self, fed, keys: Sequence[str], names: Sequence[str] | None = None):
        self.warnings: list = []
        self.log: list = []
        self.display_units: dict = {}
        self.output_names = list(names if names is not None else keys)
        self._subs = [h.helicsFederateRegisterSubscription(fed, k, "") for k in keys]
        self._read = list(zip(self.output_names, [s.handle for s in self._subs]))

    @property
    def units(self) -> dict[str, str | None]:
        """The publishers' units (known once the federation is initializing)."""
        return {n: h.helicsInputGetInjectionUnits(s) or None for n, s in zip(self.output_names, self._subs)}

    def outputs(self) -> dict[str, float]:
        return {n: _GET(s, _NO_ERROR) for n, s in self._read}


def _value_federate(name: str, federation: Federation, broker: str, log: str = _FEDERATE_LOG):
    grid = federation.grid
    info = h.helicsCreateFederateInfo()
    h.helicsFederateInfoSetCoreTypeFromString(info, federation.core)
    h.helicsFederateInfoSetCoreInitString(info, f"--broker={broker} --loglevel={log}")
    h.helicsFederateInfoSetIntegerProperty(info, h.HELICS_PROPERTY_INT_LOG_LEVEL, _LOG_LEVELS[log])
    h.helicsFederateInfoSetTimeProperty(info, h.HELICS_PROPERTY_TIME_PERIOD, grid.step)
    h.helicsFederateInfoSetTimeProperty(info, h.HELICS_PROPERTY_TIME_OFFSET, (grid.start_ns % grid.step_ns) / 1e9)
    h.helicsFederateInfoSetFlagOption(info, h.HELICS_FLAG_UNINTERRUPTIBLE, True)
    try:
        return h.helicsCreateValueFederate(name, info)
    finally:
        h.helicsFederateInfoFree(info)


class _Federate:
    """One spec's group as a HELICS value federate: build, start, step, publish."""

    def __init__(self, spec: FederateSpec, federation: Federation, broker: str):
        self.spec = spec
        self.grid = federation.grid
        self.fed = _value_federate(spec.name, federation, broker)
        self.received = _Subscribed(self.fed, list(dict.fromkeys(spec.inputs.values())))
        self.group: Group | None = None

    def fail(self, what: str, e: Exception) -> FederationError:
        """End the whole federation (a HELICS global error) with what failed here."""
        error = _failed(self.spec.name, what, e)
        _end_federation(self.fed, str(error))
        return error

    def build(self) -> None:
        try:
            self.group = _build(self.spec)
        except Exception as e:
            raise self.fail("failed to build", e) from e
        parts = self.group.participants
        self.pubs = [h.helicsFederateRegisterGlobalPublication(
            self.fed, f"{self.spec.name}/{o}", h.HELICS_DATA_TYPE_DOUBLE,
            next((p.units[o] for p in parts if o in p.units), None) or "") for o in self.spec.published]

    def start(self) -> None:
        """Start the group (from the received start values if it starts late) and publish its start."""
        spec, group = self.spec, self.group
        try:
            received = self.received.outputs()
            group.start({i: received[s] for i, s in spec.inputs.items()} if spec.start_after_others else {})
            wired = _Wired(spec, group)
        except Exception as e:
            raise self.fail("failed to start", e) from e
        self.participants = list(group.participants)
        self.sources = [*self.participants, self.received]
        self.feed = _Inputs([*group.connections, *(Connection(self.received, s, wired.targets[i], i)
                                                   for i, s in spec.inputs.items())])
        index = {id(p): k for k, p in enumerate(self.participants)}
        self.plan = [(index[id(wired.sources[o])], o, pub.handle) for o, pub in zip(spec.published, self.pubs)]
        self.ys = [p.outputs() for p in self.participants]
        self.publish()

    def step(self, k: int) -> None:
        """Granted t_{k+1}: inputs from the outputs at t_k, every participant t_k -> t_{k+1}, publish."""
        t = self.grid.time(k)
        dt = self.grid.time(k + 1) - t
        try:
            self.feed.feed(self.sources, [*self.ys, self.received.outputs()], t)
            for p in self.participants:
                p.do_step(t, dt)
            self.ys = [p.outputs() for p in self.participants]
        except Exception as e:
            raise self.fail(f"failed at t = {t:.6g} s", e) from e
        self.publish()

    def publish(self) -> None:
        ys = self.ys
        for k, name, pub in self.plan:
            _PUBLISH(pub, float(ys[k][name]), _NO_ERROR)

    def close(self, ok: bool) -> None:
        if self.group is not None:
            self.group.free()
        _leave(self.fed, ok)


def _together(feds, start, complete) -> None:
    """One blocking HELICS step for every federate of this process: all asked, then all completed."""
    for f in feds:
        start(f.fed)
    for f in feds:
        complete(f.fed)


def _helics_message(e: h.HelicsException) -> str:
    """A HELICS error's text without its ``[code]`` (a global error's text is the failed federate's)."""
    return re.sub(r"^\[-?\d+\]\s*", "", str(e))


def run_federates(federation: Federation, names: Sequence[str], broker: str) -> None:
    """Run the federates `names` of `federation` in this process, connected to `broker`.

    No threads: each HELICS call that waits is made for all of them, then completed for all.
    Raises FederationError (after ending the federation) when one of them, or another, fails.
    """
    known = {s.name: s for s in federation.specs}
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise ValueError(f"--names {','.join(names)}: the federation has {', '.join(known)}"
                         + (f" (not {', '.join(unknown)})" if unknown else ""))
    feds: list[_Federate] = []
    ok = False
    try:
        for name in names:
            feds.append(_Federate(known[name], federation, broker))
        for f in feds:
            f.build()
        _together(feds, h.helicsFederateEnterInitializingModeAsync, h.helicsFederateEnterInitializingModeComplete)
        for f in feds:
            if not f.spec.start_after_others:
                f.start()
        _together(feds, h.helicsFederateEnterExecutingModeAsync, h.helicsFederateEnterExecutingModeComplete)
        for f in feds:
            if f.spec.start_after_others:
                f.start()
        grid, request, complete = federation.grid, h.helicsFederateRequestTimeAsync, h.helicsFederateRequestTimeComplete
        for k in range(grid.steps):
            t_next = grid.time(k + 1)
            for f in feds:
                request(f.fed, t_next)
            for f in feds:
                complete(f.fed)
                f.step(k)
        ok = True
    except h.HelicsException as e:
        raise FederationError(_helics_message(e)) from None
    except BaseException as e:
        if feds and not isinstance(e, FederationError):  # Ctrl-C here: end the others too
            _end_federation(feds[0].fed, f"federates {','.join(names)} stopped: {e!r}")
        raise
    finally:
        for f in feds:
            f.close(ok)


def _end_federation(fed, message: str) -> None:
    """A global error, so that every federate stops; HELICS refuses it once the federation has failed.
    Sent through the federate's core: the federate itself may be inside a call that waits."""
    try:
        h.helicsCoreGlobalError(h.helicsFederateGetCore(fed), 2, message.encode())  # pyhelics wants bytes here
    except h.HelicsException:
        pass  # already ended: the federates have been told


def _leave(fed, ok: bool) -> None:
    """Disconnect and free; after a failure only free: HELICS's disconnect then waits on, or
    refuses, a federation that has ended."""
    if ok:
        h.helicsFederateDisconnect(fed)
    h.helicsFederateFree(fed)


def federate_command(spec: Path, broker: str, names: str) -> int:
    """`spool federate`: some federates of a federation, in this process."""
    run_federates(Federation.read(spec), [n.strip() for n in names.split(",") if n.strip()], broker)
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
            thread.join(0.05)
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


def _start_broker(core: str, federates: int, cores: int, remote: bool):
    """A broker in this process for `federates`; returns it, the address for this machine's
    federates and the address for other machines'."""
    span = 1 if core.endswith("_ss") else 2 + 2 * cores
    port = _free_port(span)
    init = f"-f {federates} --port={port} --portstart={port + 2} --loglevel={_LAUNCHER_LOG}"
    broker = h.helicsCreateBroker(core, "", init + (" --ipv4" if remote else ""))  # --ipv4: on every interface
    local = h.helicsBrokerGetAddress(broker)
    return broker, local, f"tcp://{_host_address()}:{port}" if remote else local


def run_helics(grid: TimeGrid, specs: Sequence[FederateSpec], *, broker: str | None = None,
               federates_per_process: int = 1, external: Sequence[str] = (), workdir: Path, core: str = "zmq",
               timeout_s: float = DEFAULT_TIMEOUT_S) -> Trace:
    """The federation as HELICS federates; the trace equals `run_in_process`'s on its columns.

    `broker`: a running broker's address (it must expect len(specs) + 1 federates), else one is
    started here. The specs go to ``workdir/federation.json``; the federates not in `external`
    run in processes started here, `federates_per_process` to a process; the command for the
    external ones (run on other machines with a copy of that file) is printed. A recorder
    federate here records "time" and every published output at each t_k. A failure anywhere,
    a dead process or `timeout_s` ends the federation: FederationError, with the rows recorded
    so far in `.trace`.
    """
    check_specs(specs)
    names = [s.name for s in specs]
    if core not in CORES:
        raise ValueError(f"core {core!r}: give one of {', '.join(CORES)}")
    if set(external) - set(names):
        raise ValueError(f"external {', '.join(sorted(set(external) - set(names)))}: not federates of the specs")
    if federates_per_process < 1:
        raise ValueError(f"federates_per_process must be at least 1, got {federates_per_process}")
    if grid.start_ns < 0:
        raise ValueError("HELICS time starts at 0: the grid must start at t >= 0")
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    federation = Federation(grid, list(specs), core)
    spec_file = (workdir / "federation.json").resolve()
    federation.write(spec_file)
    local = [n for n in names if n not in external]
    batches = [local[i:i + federates_per_process] for i in range(0, len(local), federates_per_process)]

    own_broker = recording = processes = None
    try:
        if broker is None:
            own_broker, broker, remote = _start_broker(core, len(specs) + 1, len(batches) + len(external) + 1,
                                                       bool(external))
        else:
            remote = broker
        if external:
            print(f"spool: start the external federates, each machine with a copy of {spec_file}:\n"
                  f"  python -m spool federate --spec {spec_file.name} --broker {remote} --names {','.join(external)}",
                  file=sys.stderr, flush=True)
        recording = _Recording(federation, broker)
        command = [sys.executable, "-m", "spool", "federate", "--spec", str(spec_file), "--broker", broker, "--names"]
        processes = _Processes([command + [",".join(b)] for b in batches], workdir, timeout_s,
                               f" (are the external federates {', '.join(external)} running?)" if external else "")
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
                e.trace = recording.trace()
        raise
    finally:
        if processes is not None:
            processes.stop()
        if recording is not None:
            recording.close()
        if own_broker is not None:
            h.helicsBrokerDisconnect(own_broker)
            h.helicsBrokerFree(own_broker)
        h.helicsCleanupLibrary()


class _Recording(threading.Thread):
    """The recorder federate, blocking in HELICS in a thread of its own while the launcher's
    thread watches the processes and the clock. Row k is read at the grant of t_{k+1}, when
    the newest values stamped before it are those of t_k."""

    def __init__(self, federation: Federation, broker: str):
        super().__init__(name=RECORDER, daemon=True)
        self.grid = federation.grid
        self.fed = _value_federate(RECORDER, federation, broker, _LAUNCHER_LOG)
        specs = federation.specs
        self.columns = _Subscribed(self.fed, [f"{s.name}/{o}" for s in specs for o in s.published],
                                   [o for s in specs for o in s.published])
        self.rows: Recorder | None = None
        self.error: FederationError | None = None
        self.done = False
        self.start()

    def run(self) -> None:
        grid = self.grid
        try:
            h.helicsFederateEnterInitializingMode(self.fed)
            h.helicsFederateEnterExecutingMode(self.fed)
            self.rows = Recorder(grid.steps + 1, [self.columns], [])
            for k in range(grid.steps + 1):
                h.helicsFederateRequestTime(self.fed, grid.time(k + 1))
                self.rows.record(grid.time(k), {}, [self.columns.outputs()])
            self.done = True
        except h.HelicsException as e:
            self.error = FederationError(_helics_message(e))

    def trace(self) -> Trace | None:
        return self.rows.trace() if self.rows is not None else None

    def close(self) -> None:
        """Leave the federation once the thread has ended (a global error ends its wait)."""
        self.join(10)
        if not self.is_alive():
            _leave(self.fed, self.done)
