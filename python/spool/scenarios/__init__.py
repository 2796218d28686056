"""The scenarios of `spool run` (SPEC section 2), each defaulting to the
dissertation's case, in one registry.

`base` holds what every scenario is made of; each kind of scenario is a module
(`engine`: dynamometer ramps and the genset load step; `microgrid`: the
engine under an ANDES machine; `frac`: the engine driving the frac
driveline; `support`: its upshift with a transient support; `spread`: many
pump units on one manifold). Results are written by `spool.results`.
"""

from __future__ import annotations

from typing import Mapping

from .base import (Case, ConstantPowerLoad, LoadRamp, Option, Result, Scenario, max_torque_at, parse_params,
                   parse_value, read_start_values, reference_text, step_profile)
from .engine import EngineRamp, GasRamp, GensetLoadStep
from .frac import FracShift
from .microgrid import Microgrid
from .series import EngineSeries
from .spread import FracSpread
from .support import FracSupport

__all__ = ["SCENARIOS", "Case", "ConstantPowerLoad", "LoadRamp", "Option", "Result", "Scenario", "max_torque_at",
           "parse_params", "parse_value", "read_start_values", "reference_text", "run_scenario", "step_profile"]

SCENARIOS: dict[str, Scenario] = {
    s.name: s for s in (
        EngineRamp("diesel-ramp", "DieselEngine",
                   "load ramps on the state-based diesel (default: the Table 2-6 ramps)"),
        EngineRamp("simplified-ramp", "SimplifiedDiesel",
                   "load ramps on the transfer-function diesel (default: the Table 2-3 ramps)"),
        GasRamp("gas-ramp", "GasEngine",
                "load ramps on the lean-burn gas engine (default: section 3.2's ramp A, 15 -> 40 %)",
                default_ramps=((15.0, 40.0),)),
        GensetLoadStep(),
        Microgrid(),
        FracShift(),
        FracSupport(),
        EngineSeries(),
        FracSpread(),
    )
}


def run_scenario(name: str, options: Mapping[str, object] | None = None) -> Result:
    """Run the scenario `name` with `options` (dashes or underscores, missing ones defaulted)."""
    try:
        scenario = SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}") from None
    return scenario.run(options)
