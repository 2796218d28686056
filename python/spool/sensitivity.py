"""`spool sensitivity`: how one outcome of a scenario moves with each FMU parameter, one at a time.

Each named parameter is set to its nominal value times (1 - rel) and (1 + rel)
with every other option at the nominal run's; the cases run on Dask (the
same cases as `spool sweep`). The nominal value is the one the nominal run
used: the ``--param`` given, else the FMU's start value. What a calibration
rests on shows in the table and the tornado chart: the metric at each end,
and whether the outcome flips (a stall appears or goes).
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Callable, Mapping, Sequence

from .plots import tornado_figure
from .results import write_json
from .scenarios import SCENARIOS, parse_params, run_scenario
from .sweep import run_points

#: Default relative perturbation.
DEFAULT_REL = 0.1


def nominal_values(scenario: str, options: Mapping, names: Sequence[str]) -> tuple[dict, dict]:
    """The nominal run's summary and the value each parameter in `names` had in it."""
    result = run_scenario(scenario, options)
    fmu = result.cases[0].fmu
    given = parse_params(options.get("param"))
    values = {}
    for name in names:
        if name in given:
            values[name] = float(given[name])
            continue
        if not fmu.has(name):
            raise ValueError(f"{fmu.model_identifier} has no parameter {name!r}")
        var = fmu.variables[name]
        if var.causality != "parameter" or var.type != "Real":
            raise ValueError(f"{name} is a {var.type} {var.causality} of {fmu.model_identifier}: "
                             "only Real parameters can be perturbed")
        values[name] = float(fmu.start(name))
    for name, v in values.items():
        if v == 0.0:
            raise ValueError(f"{name} is 0 in the nominal run: a relative perturbation of it is 0")
    return result.summary, values


def run_sensitivity(scenario: str, names: Sequence[str], metric: str, options: Mapping | None = None, *,
                    rel: float = DEFAULT_REL, out_dir: str | os.PathLike, scheduler: str | None = None,
                    workers: int | None = None,
                    progress: Callable[[int, int, dict], None] | None = None) -> list[dict]:
    """One row per parameter (nominal, low and high values, the metric and the stall flag at each),
    written to OUT/sensitivity.csv, sensitivity.json and tornado.png."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; known: {', '.join(SCENARIOS)}")
    if not names:
        raise ValueError("--params needs at least one parameter name")
    if len(set(names)) != len(names):
        raise ValueError(f"--params names a parameter twice: {', '.join(names)}")
    if not (0.0 < rel < 1.0):
        raise ValueError(f"--rel must lie in (0, 1), got {rel}")
    options = dict(options or {})
    nominal, values = nominal_values(scenario, options, names)
    if metric not in nominal:
        numeric = sorted(k for k, v in nominal.items() if isinstance(v, (int, float)) and not isinstance(v, bool))
        raise ValueError(f"the {scenario} summary has no {metric!r}; its numbers: {', '.join(numeric)}")
    points = [{f"param.{n}": values[n] * (1.0 + sign * rel)} for n in names for sign in (-1.0, 1.0)]
    cases = run_points(scenario, points, options, scheduler=scheduler, workers=workers, progress=progress)
    rows = []
    for i, name in enumerate(names):
        low, high = cases[2 * i], cases[2 * i + 1]
        rows.append({
            "parameter": name, "nominal": values[name], "low": values[name] * (1 - rel),
            "high": values[name] * (1 + rel), f"{metric}_low": low.get(metric), f"{metric}_nominal": nominal[metric],
            f"{metric}_high": high.get(metric), "stalled_low": low.get("stalled"),
            "stalled_nominal": nominal.get("stalled"), "stalled_high": high.get("stalled"),
            "flip_low": flip(low.get("stalled"), nominal.get("stalled")),
            "flip_high": flip(high.get("stalled"), nominal.get("stalled")),
            "error": "; ".join(e for e in (low.get("error"), high.get("error")) if e)})
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_rows(rows, out / "sensitivity.csv")
    write_json(out / "sensitivity.json", {"scenario": scenario, "metric": metric, "rel": rel, "options": options,
                                          "nominal": {k: v for k, v in nominal.items() if k != "cases"},
                                          "parameters": rows})
    tornado_figure(rows, metric, rel, out / "tornado.png", title=f"{scenario}: {metric} against each parameter")
    return rows


def write_rows(rows: list[dict], path: Path):
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        for r in rows:
            writer.writerow({k: ("" if v is None else v) for k, v in r.items()})


def flip(stalled, stalled_nominal) -> str:
    """What the outcome does at a perturbed value: "stalls" or "recovers" where it differs from the
    nominal run's, else "" (also when the run gave no outcome)."""
    if stalled is None or stalled == stalled_nominal:
        return ""
    return "stalls" if stalled else "recovers"


def flips(row: dict) -> list[str]:
    """The ends at which the outcome differs from the nominal run's ("stalls at the low value")."""
    return [f"{row[f'flip_{end}']} at the {end} value" for end in ("low", "high") if row[f"flip_{end}"]]


def summary_line(scenario: str, metric: str, rows: list[dict], out_dir) -> str:
    def spread(r):
        lo, hi = r[f"{metric}_low"], r[f"{metric}_high"]
        return abs(hi - lo) if isinstance(lo, (int, float)) and isinstance(hi, (int, float)) else math.inf
    ranked = sorted(rows, key=spread, reverse=True)
    moves = f"most sensitive {ranked[0]['parameter']}" if spread(ranked[0]) > 0 else "the same at every end"
    flipped = [f"{r['parameter']} ({', '.join(flips(r))})" for r in rows if flips(r)]
    return (f"sensitivity {scenario} ({metric}): {moves}; outcome flips: "
            f"{'; '.join(flipped) if flipped else 'none'} -> {Path(out_dir) / 'sensitivity.csv'}")
