"""Writing a scenario's result: summary.json, trace.csv and the PNGs, in one place."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from .plots import case_figures, overlay_figure
from .cosim import Trace
from .scenarios import Result

def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serializable: {type(x)}")


def _clean(obj):
    """NaN and infinity are not JSON: write them as null."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def write_json(path: Path, data: dict):
    with open(path, "w") as f:
        json.dump(_clean(data), f, indent=2, default=_json_default)
        f.write("\n")


#: What `--trace-units` offers for trace.csv: the FMUs' SI units, or the unit each declares for display.
TRACE_UNITS = ("si", "display")


def _written(trace: Trace, units: str) -> Trace:
    if units not in TRACE_UNITS:
        raise ValueError(f"trace units must be one of {TRACE_UNITS}, got {units!r}")
    return trace.in_display_units() if units == "display" else trace


def write_result(result: Result, out_dir: str | os.PathLike, plots: bool = True, units: str = "si") -> Path:
    """Write summary.json, trace.csv and the PNGs of a result into `out_dir`.

    One case: everything in `out_dir`. Several (the default three ramps): one
    subfolder per case with its own files, plus in `out_dir` the combined
    summary, a trace.csv of all cases (first column `case`, the index into
    summary.json's `cases`) and an overlay plot. `units` "display" writes
    each trace column in the unit its FMU declares for display (rpm, lbf.ft,
    bar, kW, degC); each summary's `trace_units` names the units written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    traces = [_written(case.trace, units) for case in result.cases]
    for case, trace in zip(result.cases, traces):
        case.summary["trace_units"] = trace.units
    result.summary["trace_units"] = traces[0].units  # the units of the trace.csv beside it
    if len(result.cases) == 1:
        case = result.cases[0]
        traces[0].write_csv(out / "trace.csv")
        if plots:
            case_figures(case, out)
    else:
        for case, trace in zip(result.cases, traces):
            sub = out / case.name
            sub.mkdir(exist_ok=True)
            trace.write_csv(sub / "trace.csv")
            write_json(sub / "summary.json", {**case.summary, "scenario": result.scenario})
            if plots:
                case_figures(case, sub)
        stacked = np.vstack([np.column_stack([np.full(len(t.data), i), t.data]) for i, t in enumerate(traces)])
        Trace(["case"] + traces[0].names, stacked, traces[0].units).write_csv(out / "trace.csv")
        if plots:
            overlay_figure(result.cases, out / "ramps.png", result.scenario)
    if plots and result.figures is not None:
        result.figures(out)
    write_json(out / "summary.json", result.summary)
    return out
