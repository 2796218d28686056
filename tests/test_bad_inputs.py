"""SPEC section 4, "bad input gets a clear error, never a crash".

Each case runs in a subprocess (`probe.py`): the first assertion is always
that the process exited normally, i.e. the FMU neither crashed nor aborted
the host. Then every bad call must have returned fmi2Error (fmpy raises, the
probe records the status) with a log message that names the variable or
function.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from exercise import ALL_FMUS, DIST
from spool.scenarios import max_torque_at
from spool.units import rpm_to_rads

PROBE = Path(__file__).with_name("probe.py")
FMI2_ERROR = 3


def probe(case: str, fmu, arg=None, timeout=120) -> list[dict]:
    cmd = [sys.executable, str(PROBE), case, str(fmu.path)] + ([str(arg)] if arg is not None else [])
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    assert run.returncode == 0, (
        f"the host process died (exit code {run.returncode}) in probe {case}; last progress:\n"
        + "\n".join(run.stderr.strip().splitlines()[-15:]))
    return json.loads(run.stdout)["results"]


def refused(results, *, names_target=False, words=()):
    """Every result is an fmi2Error with a message (naming the target / containing one of `words`)."""
    problems = []
    for r in results:
        text = " ".join(r["messages"])
        if r["ok"]:
            problems.append(f"{r['target']}: accepted (fmi2OK)")
        elif r["status"] not in (FMI2_ERROR, None):
            problems.append(f"{r['target']}: status {r['status']}, expected fmi2Error (3)")
        elif not text.strip():
            problems.append(f"{r['target']}: refused by {r['function']} but the FMU logged no message")
        elif names_target and r["target"].split("=")[0] not in text:
            problems.append(f"{r['target']}: message does not name the variable: {text!r}")
        elif words and not any(w.lower() in text.lower() for w in words):
            problems.append(f"{r['target']}: message mentions none of {words}: {text!r}")
    return problems


def test_nan_and_infinite_inputs(any_fmu):
    results = probe("nonfinite-inputs", any_fmu)
    assert results, "the FMU has no Real inputs"
    problems = refused(results, names_target=True)
    assert not problems, "\n".join(problems)
    assert all(r["function"] == "fmi2SetReal" for r in results), [r["function"] for r in results]


def test_parameters_out_of_range(any_fmu):
    results = probe("parameters-out-of-range", any_fmu)
    assert results or pytest.skip("no Real parameter declares a min or max")
    problems = refused(results, names_target=True)
    assert not problems, "\n".join(problems)


def test_inputs_out_of_range(any_fmu):
    results = probe("inputs-out-of-range", any_fmu)
    if not results:
        pytest.skip("no Real input declares a min or max")
    problems = refused(results, names_target=True)
    assert not problems, "\n".join(problems)


def test_fixed_parameter_after_initialization(any_fmu):
    results = probe("fixed-after-init", any_fmu)
    assert results, "the FMU has no fixed parameter"
    problems = refused(results, names_target=True)
    assert not problems, "\n".join(problems)


def test_tunable_parameter_after_initialization_is_accepted(any_fmu):
    results = probe("tunable-after-init", any_fmu)
    bad = [f"{r['target']}: {r['messages']}" for r in results if not r["ok"]]
    assert not bad, bad


def test_illegal_call_sequence(any_fmu):
    results = probe("call-sequence", any_fmu)
    problems = refused(results, words=("illegal call sequence",))
    assert not problems, "\n".join(problems)
    for r in results:
        assert any("fmi2" in m for m in r["messages"]), f"{r['target']}: message names no function: {r['messages']}"


def test_a_tolerance_no_solver_can_keep_is_refused(any_fmu):
    results = probe("tolerance", any_fmu)
    problems = refused(results, words=("fmi2SetupExperiment: tolerance",))
    assert not problems, "\n".join(problems)


def test_step_not_at_the_last_communication_point(any_fmu):
    results = {r["target"]: r for r in probe("communication-point", any_fmu)}
    tolerated = results.pop("within-tolerance")
    assert tolerated["ok"], f"a 1e-13 relative time mismatch must be tolerated (libcosim ns): {tolerated}"
    problems = refused(results.values(), words=("fmi2DoStep", "communication"))
    assert not problems, "\n".join(problems)


def test_wrong_guid(any_fmu):
    results = probe("wrong-guid", any_fmu)
    problems = refused(results, words=("guid",))
    assert not problems, "\n".join(problems)
    assert all(r["function"] == "fmi2Instantiate" for r in results)


def test_resource_location_forms(any_fmu, tmp_path):
    """file:///, file:/, file://localhost/, percent-encoded or raw, trailing slash, NULL: all instantiate."""
    results = probe("resource-locations", any_fmu, tmp_path)
    bad = [f"{r['target']} ({r['location']}): {r['function']}: {r['messages']}" for r in results if not r["ok"]]
    assert not bad, "\n".join(bad)


def test_bad_resource_locations(any_fmu):
    """Not a file URI, not a URI: refused. A file URI of a folder that does not exist: refused when
    the FMU has maps to read there (an FMU that reads nothing from resources/ may ignore it)."""
    results = probe("bad-resource-locations", any_fmu)
    maps = [p for p in (any_fmu.unzip_dir / "resources").rglob("*.json")]
    if not maps:
        results = [r for r in results if r["target"] != "missing-dir"]
    problems = refused(results, words=("resource", "location", "uri", "path"))
    assert not problems, "\n".join(problems)


def test_damaged_maps_are_errors_that_name_the_file(any_fmu, tmp_path):
    """Every JSON map the FMU reads, missing, truncated or not JSON: fmi2Instantiate (or at the latest
    the initialization) fails with a message that names the file; the host survives."""
    results = probe("damaged-maps", any_fmu, tmp_path)
    if not results:
        pytest.skip(f"{any_fmu.model_identifier} reads no map")
    problems = [p for r in results for p in refused([r], words=(r["file"],))]
    assert not problems, "\n".join(problems)


def test_deserialize_refuses_bad_buffers(any_fmu):
    others = [DIST / f"{n}.fmu" for n in ALL_FMUS if n != any_fmu.model_identifier]
    other = next((p for p in others if p.is_file()), None)
    results = {r["target"]: r for r in probe("deserialize", any_fmu, other)}
    valid = results.pop("valid")
    assert valid["ok"], f"its own serialized state was refused: {valid['messages']}"
    problems = refused(results.values(), words=("fmi2DeSerializeFMUstate", "state", "serialized"))
    assert not problems, "\n".join(problems)
    if other is None:
        pytest.skip("only one FMU built: a foreign state buffer could not be tried (the rest passed)")


def test_overload_has_no_steady_state(engine):
    """A load above the torque limit at initialization: ExitInitializationMode says why."""
    if engine.has("torque_limit_max") and engine.has("max_torque"):
        limit = engine.start("torque_limit_max") * engine.start("max_torque")
    else:
        limit = max_torque_at(engine, rpm_to_rads(1800))
    load = 1.2 * limit
    load_max = engine.variables["load_torque"].max
    if load_max is not None:
        assert load <= load_max, "load_torque's declared max does not allow testing an overload"
    [r] = probe("overload-at-init", engine, load)
    problems = refused([r], words=("load", "torque"))
    assert not problems, "\n".join(problems)
    assert r["function"] == "fmi2ExitInitializationMode", r
