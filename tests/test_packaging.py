"""The packaged FMU as FMI tools see it: schema and semantic checkers, layout, interface, exports."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu


VENV_BIN = Path(sys.executable).parent


def test_fmpy_validation_finds_no_problem(any_fmu):
    problems = validate_fmu(str(any_fmu.path))
    assert problems == [], "\n".join(problems)


def test_fmutool_check_passes(any_fmu):
    fmutool = VENV_BIN / "fmutool"
    assert fmutool.exists(), "fmu-manipulation-toolbox is not installed in the venv (make setup)"
    run = subprocess.run([str(fmutool), "-input", str(any_fmu.path), "-check"],
                         capture_output=True, text=True, timeout=120)
    out = run.stdout + run.stderr
    assert run.returncode == 0, out
    assert "compliant with FMI-2.0" in out, out
    assert not re.search(r"^(ERROR|FATAL)\b", out, re.M), out


def test_archive_layout(any_fmu):
    ident = any_fmu.model_identifier
    with zipfile.ZipFile(any_fmu.path) as z:
        names = set(z.namelist())
    assert "modelDescription.xml" in names
    assert f"binaries/linux64/{ident}.so" in names
    assert "documentation/index.html" in names
    assert any(n.startswith("resources/") for n in names), "no resources/ folder"
    assert any_fmu.path.stem == ident


def test_capabilities(any_fmu):
    cs = any_fmu.model_description.coSimulation
    assert cs.canHandleVariableCommunicationStepSize
    assert cs.canGetAndSetFMUstate
    assert cs.canSerializeFMUstate


ENGINE_INTERFACE = {
    # name: (causality, type, unit)
    "speed_setpoint": ("input", "Real", "rad/s"),
    "load_torque": ("input", "Real", "N.m"),
    "engine_speed": ("output", "Real", "rad/s"),
    "brake_torque": ("output", "Real", "N.m"),
    "mechanical_power": ("output", "Real", "W"),
    "speed_bias": ("input", "Real", "rad/s"),
    "stalled": ("output", "Boolean", None),
}

SIMPLIFIED_PARAMETERS = {
    "shaft_inertia": ("tunable", "kg.m2"), "max_torque": (None, "N.m"), "droop": (None, "1"),
    "governor_gain": (None, None), "control_box_t1": (None, "s"), "control_box_t2": (None, "s"),
    "control_box_t3": (None, "s"), "actuator_t4": (None, "s"), "actuator_t5": (None, "s"),
    "actuator_t6": (None, "s"), "dead_time": ("fixed", "s"), "torque_limit_max": (None, "1"),
    "torque_limit_min": (None, "1"), "stall_speed": (None, "rad/s"),
}


def test_engine_interface(engine):
    """SPEC section 3's engine variables, with the causality, type and SI unit scripts rely on."""
    for name, (causality, type_, unit) in ENGINE_INTERFACE.items():
        assert engine.has(name), f"{engine.model_identifier} lacks {name}"
        v = engine.variables[name]
        assert (v.causality, v.type) == (causality, type_), name
        if unit:
            assert v.unit == unit, f"{name}: unit {v.unit}, SPEC says {unit}"
    assert engine.variables["speed_setpoint"].start == pytest.approx(1800 * 3.141592653589793 / 30)
    assert engine.variables["load_torque"].start == 0.0


def test_simplified_parameters(simplified):
    for name, (variability, unit) in SIMPLIFIED_PARAMETERS.items():
        assert simplified.has(name), f"SimplifiedDiesel lacks parameter {name}"
        v = simplified.variables[name]
        assert v.causality == "parameter", name
        if variability:
            assert v.variability == variability, f"{name} is {v.variability}"
        if unit:
            assert v.unit == unit, f"{name}: unit {v.unit}"
    assert simplified.has("governor_output") and simplified.variables["governor_output"].causality == "output"
    assert simplified.start("max_torque") == pytest.approx(9491, rel=1e-3)


def test_display_units(engine):
    """Engineers read rpm and lb-ft: the UnitDefinitions declare them (SPEC section 3)."""
    units = {u.name: {d.name: d for d in u.displayUnits} for u in engine.model_description.unitDefinitions}
    assert "rpm" in units.get("rad/s", {}), "rad/s has no rpm display unit"
    assert any(d in units.get("N.m", {}) for d in ("lbf.ft", "lb-ft", "lbf.ft")), "N.m has no lbf.ft display unit"
    rpm = units["rad/s"]["rpm"]
    assert rpm.factor == pytest.approx(30 / 3.141592653589793)


def _so(fmu) -> Path:
    return fmu.unzip_dir / "binaries" / "linux64" / f"{fmu.model_identifier}.so"


@pytest.mark.skipif(shutil.which("nm") is None, reason="binutils nm not installed")
def test_exports_only_fmi2_functions(any_fmu):
    out = subprocess.run(["nm", "-D", "--defined-only", str(_so(any_fmu))], capture_output=True, text=True,
                         check=True).stdout
    symbols = [line.split()[-1] for line in out.splitlines() if line.strip()]
    others = [s for s in symbols if not s.startswith("fmi2")]
    assert not others, f"exports beyond fmi2*: {others[:20]}"
    for required in ("fmi2Instantiate", "fmi2DoStep", "fmi2DeSerializeFMUstate", "fmi2GetRealStatus"):
        assert required in symbols


@pytest.mark.skipif(shutil.which("readelf") is None, reason="binutils readelf not installed")
def test_links_only_libc_libm_libgcc(any_fmu):
    out = subprocess.run(["readelf", "-d", str(_so(any_fmu))], capture_output=True, text=True, check=True).stdout
    needed = re.findall(r"\(NEEDED\).*\[(.+?)\]", out)
    allowed = re.compile(r"^(libc|libm|libgcc_s|libdl|libpthread|librt|ld-linux-x86-64)\.so")
    assert all(allowed.match(n) for n in needed), needed
