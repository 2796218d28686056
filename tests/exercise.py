"""What the FMU tests do to each FMU: an operating point, a perturbation, a ramp.

The generic tests (hosts agree, state, threads, any step size, bad inputs) run
on every FMU in dist/; this module is the one place that knows what "a load
change" means for an engine (load_torque), for the driveline (its input
speed) and for the manifold (its pump flow), so a test does not branch on
the model.

Kept free of pytest so that the subprocess probe (`probe.py`) can import it.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from spool.cosim import Fmu
from spool.units import M3_PER_BBL, lbft_to_nm, rpm_to_rads

ROOT = Path(__file__).resolve().parents[1]
DIST = Path(os.environ.get("SPOOL_DIST") or ROOT / "dist")

ENGINES = ("SimplifiedDiesel", "DieselEngine", "GasEngine")
ALL_FMUS = ENGINES + ("FracDriveline", "FracManifold")
#: FMUs whose absence is a failure (the others are skipped until they are built).
REQUIRED = ("SimplifiedDiesel",)

RPM = 1800.0
#: Table 2-3's second ramp: 2200 -> 3700 lb-ft, well inside every engine's range.
LOAD_A_NM = lbft_to_nm(2200.0)
LOAD_B_NM = lbft_to_nm(3700.0)
RAMP_RATE_NM_S = lbft_to_nm(833.0)
#: The manifold's operating point: 40 bbl/min on its first port (the one in use at the default
#: pump_units 1; a parameter could not be set again with the inputs in step mode).
PUMP_FLOW_M3_S = 40.0 * M3_PER_BBL / 60.0


def rated_torque(fmu: Fmu) -> float:
    """An engine's rated torque [N.m]: its rated_power over its rated_speed, as the FMU declares them."""
    return float(fmu.variables["rated_power"].start) / float(fmu.variables["rated_speed"].start)


def is_engine(fmu: Fmu) -> bool:
    return fmu.has("load_torque") and fmu.has("engine_speed") and fmu.variables["load_torque"].causality == "input"


def speed_output(fmu: Fmu) -> str:
    """The output that tells whether the model is at rest (steady-start and step-size tests)."""
    for name in ("engine_speed", "pump_speed", "turbine_speed"):
        if fmu.has(name) and fmu.variables[name].causality == "output":
            return name
    return next(n for n in fmu.names("output", ["Real"]))


def operating_point(fmu: Fmu) -> dict:
    """Inputs to initialize with: engines at 1800 rpm and 2200 lb-ft; the manifold at 40 bbl/min;
    others at their start values."""
    if is_engine(fmu):
        return {"speed_setpoint": rpm_to_rads(RPM), "load_torque": LOAD_A_NM}
    point = {}
    for name in fmu.inputs:
        v = fmu.variables[name]
        if v.start is not None:
            point[name] = v.start
    if fmu.has("engine_speed") and not point.get("engine_speed"):
        point["engine_speed"] = rpm_to_rads(RPM)
    if fmu.has("pump_flow[1]") and not point.get("pump_flow[1]"):
        point["pump_flow[1]"] = PUMP_FLOW_M3_S
    return point


def perturbed(fmu: Fmu) -> dict:
    """The inputs after a change at t = 0+: engines take 3700 lb-ft; the driveline 5 % more input speed;
    the manifold 5 % more flow."""
    point = operating_point(fmu)
    if is_engine(fmu):
        point["load_torque"] = LOAD_B_NM
    elif "engine_speed" in point:
        point["engine_speed"] = 1.05 * point["engine_speed"]
    elif "pump_flow[1]" in point:
        point["pump_flow[1]"] = 1.05 * point["pump_flow[1]"]
    return point


def accumulating(fmu: Fmu) -> list[str]:
    """Outputs that count a flow since the start (the manifold's pumped and well volumes): with held
    inputs their rate holds, not their value."""
    return [n for n in ("pumped_volume", "well_volume") if fmu.has(n)]


def ramp_inputs(fmu: Fmu, t_start: float = 0.5):
    """Input function for `spool.cosim.simulate`: from the operating point to the perturbed one,
    ramped at 833 lb-ft/s (engines) or over 1.8 s (others), starting at `t_start`."""
    a, b = operating_point(fmu), perturbed(fmu)
    durations = {}
    for name in a:
        if a[name] != b[name]:
            durations[name] = abs(b[name] - a[name]) / RAMP_RATE_NM_S if name == "load_torque" else 1.8

    def inputs(t, outputs):
        out = dict(a)
        for name, d in durations.items():
            x = min(max((t - t_start) / d, 0.0), 1.0)
            out[name] = a[name] + x * (b[name] - a[name])
        return out

    return inputs


def finite(values) -> bool:
    return all(math.isfinite(float(v)) for v in values)
