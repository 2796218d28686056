"""spool.federation: a federation run as HELICS federates in separate processes gives the trace
`run_in_process` gives, bit for bit; a failure anywhere ends it promptly with the federate's name."""

from __future__ import annotations

import gc
import json
import math
import socket
import subprocess
import sys
import time
from pathlib import Path

import helics as h
import numpy as np
import pytest

from conftest import fmu_path
from spool.cosim import Fmu, TimeGrid
from spool.federation import FederateSpec, FederationError, _free_port, _stop_broker, run_helics, run_in_process
from spool.frac import choose_gears
from spool.units import PA_PER_PSI, rpm_to_rads

GRID = TimeGrid.from_seconds(0.0, 1.0, 0.01)


def toy_specs(fail_at: float | None = None) -> list[FederateSpec]:
    """A feedback loop over three federates: a (two lags, one feeding the other inside the group)
    <-> b, and c, which starts at the steady state of its inputs, from a and b's step count."""
    return [
        FederateSpec("a", "federation_toys:lag_pair",
                     {"first": {"name": "a1", "tau": 0.3, "gain": -1.0, "bias": 1.0},
                      "second": {"name": "a2", "tau": 0.1}},
                     inputs={"a1.u": "b/b.y"}, published=["a1.y", "a2.y", "a1.steps"]),
        FederateSpec("b", "federation_toys:lag", {"name": "b", "tau": 0.2, "offset": 0.01, "fail_at": fail_at},
                     inputs={"b.u": "a/a1.y", "b.k": "c/c.steps"}, published=["b.y", "b.rising"]),
        FederateSpec("c", "federation_toys:lag", {"name": "c", "tau": 0.05, "offset": 0.001, "y0": 5.0},
                     inputs={"c.u": "a/a2.y", "c.k": "a/a1.steps"}, published=["c.y", "c.steps"],
                     start_after_others=True),
    ]


def published(specs):
    return [o for s in specs for o in s.published]


def assert_same(helics, reference, specs):
    assert helics.names == ["time", *published(specs)]
    for name in helics.names:
        np.testing.assert_array_equal(helics[name], reference[name], err_msg=name)


@pytest.mark.parametrize("per_process, core", [(1, "tcp_ss"), (2, "zmq")])
def test_toys_on_helics_equal_in_process_bit_for_bit(tmp_path, per_process, core):
    specs = toy_specs()
    reference = run_in_process(GRID, specs)
    trace = run_helics(GRID, specs, workdir=tmp_path, federates_per_process=per_process, core=core)
    assert_same(trace, reference, specs)
    assert trace.units["a1.y"] == "m" and trace.units["a1.steps"] is None
    assert len(list(tmp_path.glob("federates-*.log"))) == math.ceil(3 / per_process)
    # dealt in turn: a and c together, b alone (two to a process at most)
    processes = json.loads((tmp_path / "federation.json").read_text())["processes"]
    assert processes == ([["a"], ["b"], ["c"]] if per_process == 1 else [["a", "c"], ["b"]])

    # Jacobi: b steps from a1.y and c.steps at the start of each step (c.steps is an integer)
    b, a1, k = trace["b.y"], trace["a1.y"], trace["c.steps"]
    target = a1[:-1] + 0.01 * k[:-1]
    np.testing.assert_allclose(b[1:], target + (b[:-1] - target) * math.exp(-0.01 / 0.2), rtol=0, atol=1e-15)
    # the late start: c at the steady state of a2's and a1's start outputs (not its y0 = 5)
    assert trace["c.y"][0] == trace["a2.y"][0] + 0.001 * trace["a1.steps"][0]
    assert trace["a1.steps"][-1] == GRID.steps and set(trace["b.rising"]) == {0.0, 1.0}


def test_a_broker_started_elsewhere_on_another_core_type(tmp_path):
    """`broker`: an address of a broker someone started (`helics_broker`), for the federates and the recorder."""
    with socket.socket() as s:
        s.bind(("", 0))
        port = s.getsockname()[1]
    broker = subprocess.Popen([str(Path(sys.executable).with_name("helics_broker")), "-f", "4", "-t", "zmq_ss",
                               "--port", str(port), "--loglevel=no_print"])
    try:
        specs = toy_specs()
        trace = run_helics(GRID, specs, broker=f"tcp://127.0.0.1:{port}", core="zmq_ss", workdir=tmp_path,
                           federates_per_process=3)
        assert_same(trace, run_in_process(GRID, specs), specs)
        assert broker.wait(10) == 0  # the federation over, the broker ends
    finally:
        broker.kill()
        broker.wait()


def test_two_fmus_on_helics_equal_in_process_bit_for_bit(tmp_path):
    """DieselEngine <-> FracDriveline as spool.frac couples them, each FMU its own federate: the
    driveline starts at the engine's speed setpoint, the (isochronous) engine after it, from its torque."""
    fmu_path("DieselEngine"), fmu_path("FracDriveline")
    drv = Fmu.open(fmu_path("FracDriveline"))
    p_d, p_s = 3000 * PA_PER_PSI, 60 * PA_PER_PSI
    speed = rpm_to_rads(1600.0)
    drv_inputs = {"gear_command": choose_gears(drv, p_d - p_s), "discharge_pressure": p_d,
                  "suction_pressure": p_s, "engine_speed": speed}
    eng_out = [f"eng.{n}" for n in Fmu.open(fmu_path("DieselEngine")).outputs]
    drv_out = [f"drv.{n}" for n in drv.outputs]
    specs = [
        FederateSpec("driveline", "federation_toys:fmu",
                     {"name": "FracDriveline", "prefix": "drv.", "inputs": drv_inputs},
                     inputs={"drv.engine_speed": "engine/eng.engine_speed"}, published=drv_out),
        FederateSpec("engine", "federation_toys:fmu",
                     {"name": "DieselEngine", "prefix": "eng.", "inputs": {"speed_setpoint": speed}},
                     inputs={"eng.load_torque": "driveline/drv.impeller_torque"}, published=eng_out,
                     start_after_others=True),
    ]
    grid = TimeGrid.from_seconds(0.0, 1.0, 0.005)
    reference = run_in_process(grid, specs)
    trace = run_helics(grid, specs, workdir=tmp_path)
    assert_same(trace, reference, specs)
    assert trace.units["eng.engine_speed"] == "rad/s"
    # a coupled run: the engine carries the pump's pulsating load around its setpoint
    torque, rpm = trace["drv.impeller_torque"], trace["eng.engine_speed"] / rpm_to_rads(1.0)
    assert np.ptp(torque) > 0.01 * np.mean(torque) > 0
    assert 1500 < rpm.min() < rpm.max() < 1700 and np.ptp(rpm) > 0


def test_a_failing_federate_ends_the_run_promptly_naming_it(tmp_path):
    specs = toy_specs(fail_at=0.5)
    with pytest.raises(Exception) as in_process:
        run_in_process(GRID, specs)
    assert "b gave up at t = 0.5 s" in str(in_process.value)
    start = time.monotonic()
    with pytest.raises(FederationError, match=r"federate b failed at t = 0\.5 s: .*b gave up") as e:
        run_helics(GRID, specs, workdir=tmp_path, federates_per_process=2, timeout_s=60)
    assert time.monotonic() - start < 15  # startup, then at once: no hang until the timeout
    # the rows before it, as in process (each process writes those it has as it ends)
    partial, reference = e.value.trace, in_process.value.trace
    assert partial.time[-1] == reference.time[-1] == 0.5
    for name in partial.names:
        np.testing.assert_array_equal(partial[name], reference[name], err_msg=name)
    assert "federate b failed at t = 0.5 s" in (tmp_path / "federates-0.log").read_text()


def test_a_stopped_broker_collected_later_leaves_a_newer_broker_alone():
    """pyhelics frees an object's handle again when the object is garbage-collected, and by then
    HELICS may have given that memory to a newer broker. A run's broker can outlive the run (in a
    failed run's traceback) until a later collection, which must not free the broker started after
    it (in a long test session it did: the next run's federates met "Connection refused")."""
    def start():
        return h.helicsCreateBroker("tcp_ss", "", f"-f 1 --port={_free_port(1)} --loglevel=no_print")

    old = start()
    _stop_broker(old)
    newer = start()
    try:
        del old
        gc.collect()
        assert h.helicsBrokerIsConnected(newer), "the newer broker was freed with the old one"
    finally:
        _stop_broker(newer)


def test_a_build_error_names_the_federate_in_process_and_on_helics(tmp_path):
    specs = toy_specs()
    specs[2].kwargs["tau_s"] = 1.0
    pattern = r"federate c failed to build: TypeError: .*'tau_s'"
    with pytest.raises(FederationError, match=pattern):
        run_in_process(GRID, specs)
    with pytest.raises(FederationError, match=pattern):
        run_helics(GRID, specs, workdir=tmp_path, timeout_s=60)
    specs[2].build = "federation_toys:no_such_group"
    with pytest.raises(FederationError, match="federate c cannot find its build 'federation_toys:no_such_group'"):
        run_in_process(GRID, specs)


def test_an_external_federate_that_never_comes_times_out_with_the_command_printed(tmp_path, capsys):
    start = time.monotonic()
    with pytest.raises(FederationError, match="did not finish within timeout_s = 3 s"):
        run_helics(GRID, toy_specs(), workdir=tmp_path, external=[["c"]], timeout_s=3)
    assert time.monotonic() - start < 10
    err = capsys.readouterr().err
    assert "python -m spool federate --spec federation.json --broker tcp://" in err and "--names c" in err
    assert json.loads((tmp_path / "federation.json").read_text())["federates"][2]["name"] == "c"


@pytest.mark.parametrize("change, message", [
    (lambda s: s[1].inputs.update({"b.u": "z/z.y"}), "input b.u comes from 'z/z.y'"),
    (lambda s: s[1].inputs.update({"b.u": "a/a9.y"}), "which a does not publish: add 'a9.y'"),
    (lambda s: setattr(s[2], "name", "a"), "two federates are named 'a'"),
    (lambda s: s[0].inputs.update({"a1.u": "c/c.y"}) or setattr(s[0], "start_after_others", True),
     "c starts after the others too"),
    (lambda s: setattr(s[0], "build", "federation_toys.lag"), "is not 'package.module:function'"),
    (lambda s: s[0].kwargs.update({"x": object()}), "kwargs must be JSON-able"),
    (lambda s: setattr(s[0], "published", "a1.y"), "wrong published"),
])
def test_a_federation_that_cannot_run_is_refused_before_anything_runs(change, message):
    specs = toy_specs()
    change(specs)
    with pytest.raises(ValueError, match=message.replace(".", r"\.").replace("(", r"\(")):
        run_in_process(GRID, specs)


def test_an_input_no_participant_has_is_named():
    specs = toy_specs()
    specs[1].inputs["b.v"] = "a/a2.y"
    with pytest.raises(FederationError, match="federate b has input 'b.v' but none of its participants has it"):
        run_in_process(GRID, specs)


def spool(*args):
    return subprocess.run([sys.executable, "-m", "spool", *map(str, args)], capture_output=True, text=True,
                          timeout=60)


def test_federate_command_help_says_what_it_is_for():
    run = spool("federate", "--help")
    assert run.returncode == 0
    assert "broker" in run.stdout and "frac spread" in run.stdout and "--names" in run.stdout


@pytest.mark.parametrize("content, message", [
    (None, "does not exist"),
    ("{not json", "not a readable JSON file"),
    ('{"grid": {"start_ns": 0}}', "not a federation file written by spool.federation.run_helics"),
])
def test_federate_command_refuses_a_bad_spec_file(tmp_path, content, message):
    spec = tmp_path / "federation.json"
    if content is not None:
        spec.write_text(content)
    run = spool("federate", "--spec", spec, "--broker", "tcp://127.0.0.1:1", "--names", "a")
    assert run.returncode == 1
    assert message in run.stderr and "Traceback" not in run.stderr


def test_federate_command_refuses_a_name_not_in_the_federation(tmp_path):
    from spool.federation import Federation
    spec = tmp_path / "federation.json"
    Federation(GRID, toy_specs()).write(spec)
    run = spool("federate", "--spec", spec, "--broker", "tcp://127.0.0.1:1", "--names", "a,x")
    assert run.returncode == 1 and "the federation has a, b, c (not x)" in run.stderr


def test_federate_command_runs_one_process_of_the_federation_file(tmp_path):
    """A process publishes its federates' outputs as one vector, so the file fixes which run together."""
    from spool.federation import Federation
    spec = tmp_path / "federation.json"
    Federation(GRID, toy_specs(), processes=[["a", "b"], ["c"]]).write(spec)
    run = spool("federate", "--spec", spec, "--broker", "tcp://127.0.0.1:1", "--names", "a")
    assert run.returncode == 1 and "the processes of this federation run a,b | c: give one of those" in run.stderr
    with pytest.raises(ValueError, match="give every federate to exactly one process"):
        Federation(GRID, toy_specs(), processes=[["a", "b"]])


def test_a_process_vector_must_fit_a_message_of_its_core():
    """tcp_ss carries about 8 kB a message here: a process publishing more is refused before it runs."""
    from spool.federation import Federation
    wide = [FederateSpec("a", "federation_toys:lag", published=[f"y{i}" for i in range(800)])]
    with pytest.raises(ValueError, match="a process publishes 800 outputs, more than a message of the tcp_ss core"):
        Federation(GRID, wide, "tcp_ss")
    assert Federation(GRID, wide, "zmq").record_every == 163  # 1 MiB to a block: 131072 doubles, 163 rows of 800
    # the blocks an external process sends the recorder are cut to fit: 750 doubles, 7 rows of 100
    narrow = [FederateSpec("a", "federation_toys:lag", published=[f"y{i}" for i in range(100)])]
    assert Federation(GRID, narrow, "tcp_ss").record_every == 7
