"""`spool demo`: every scenario whose FMU is built, into out/<run>/, and a summary table.

This is what `make demo` runs (SPEC section 2). Runs whose FMU is not in
dist/ yet are listed as skipped rather than failing, so the demo grows with
the FMUs; a run that the FMU refuses is reported and makes the exit status 1.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from .cosim import FmuError, dist_dir
from .frac import GAS_2500HP
from .metrics import largest_step_per_class, steps_worse_than_bigger
from .plots import class_figure
from .results import write_json, write_result
from .scenarios import reference_text, run_scenario
from .sensitivity import run_sensitivity
from .sensitivity import summary_line as sensitivity_line
from .sweep import run_sweep, summary_line
from .support_study import run_support_study

#: (output folder, scenario, options, FMU it needs)
DEMO_RUNS = (
    ("simplified-ramp", "simplified-ramp", {}, "SimplifiedDiesel"),
    ("genset-load-step", "genset-load-step", {"engine": "simplified"}, "SimplifiedDiesel"),
    ("diesel-ramp", "diesel-ramp", {}, "DieselEngine"),
    # section 2.1.1: 700 -> 3700 lb-ft at 4.2, 7.1 and 12 %/s (clear; smoke-limited, recovers; stalls)
    ("diesel-ramp-294", "diesel-ramp", {"from-lbft": 700.0, "to-lbft": 3700.0, "rate-lbft-s": 294.0}, "DieselEngine"),
    ("diesel-ramp-500", "diesel-ramp", {"from-lbft": 700.0, "to-lbft": 3700.0, "rate-lbft-s": 500.0}, "DieselEngine"),
    ("diesel-ramp-833", "diesel-ramp", {"from-lbft": 700.0, "to-lbft": 3700.0, "rate-lbft-s": 833.0}, "DieselEngine"),
    ("genset-load-step-diesel", "genset-load-step", {"engine": "diesel"}, "DieselEngine"),
    ("gas-ramp", "gas-ramp", {}, "GasEngine"),
    ("gas-ramp-b", "gas-ramp", {"from-pct": 40.0, "to-pct": 65.0}, "GasEngine"),
    ("genset-load-step-gas", "genset-load-step", {"engine": "gas"}, "GasEngine"),
    ("microgrid-simplified", "microgrid", {"engine": "simplified"}, "SimplifiedDiesel"),
    ("microgrid-diesel", "microgrid", {"engine": "diesel"}, "DieselEngine"),
    ("microgrid-gas", "microgrid", {"engine": "gas"}, "GasEngine"),
    # three 2500 hp gensets, isochronous load sharing, 27 % -> 45 %; and a cloud over a PV plant
    ("microgrid-fleet", "microgrid", {"gensets": "diesel,diesel,gas", "param": [GAS_2500HP], "from-kw": 1500.0,
                                      "to-kw": 2500.0, "after-s": 30.0}, "GasEngine"),
    ("microgrid-pv-drop", "microgrid", {"gensets": "diesel,diesel", "from-kw": 1500.0, "to-kw": 1500.0,
                                        "pv-kw": 450.0, "pv-drop-pct": 50.0, "pv-drop-s": 1.0, "after-s": 15.0},
     "DieselEngine"),
    ("frac-shift-diesel-3000psi", "frac-shift", {"engine": "diesel", "pressure-psi": 3000.0}, "FracDriveline"),
    ("frac-shift-diesel-12000psi", "frac-shift", {"engine": "diesel", "pressure-psi": 12000.0}, "FracDriveline"),
    ("frac-shift-gas-3000psi", "frac-shift", {"engine": "gas", "pressure-psi": 3000.0}, "FracDriveline"),
    ("frac-shift-gas-12000psi", "frac-shift", {"engine": "gas", "pressure-psi": 12000.0}, "FracDriveline"),
    # a spread of 8 units on one manifold: diesel through a stage-rate step (an upshift of every unit) and a
    # trip at 3000 psi; gas at 12000 psi, which stalls as one unit does (issue 19)
    ("frac-spread-diesel-3000psi", "frac-spread", {"units": 8, "engine": "diesel", "pressure-psi": 3000.0,
                                                   "trip-unit": 3, "trip-s": 20.0, "stop-s": 32.0}, "FracManifold"),
    ("frac-spread-gas-12000psi", "frac-spread", {"units": 8, "engine": "gas", "pressure-psi": 12000.0},
     "FracManifold"),
    ("frac-spread-mixed-12000psi", "frac-spread", {"units": 8, "engine": "mixed", "pressure-psi": 12000.0},
     "FracManifold"),
    # chapter 5: Table 5-1's four gensets sized from power and displacement, and their load acceptance
    ("engine-series", "engine-series", {}, "DieselEngine"),
)

#: The ISO 8528-5 class chart: load steps from no load, in % of each engine's
#: rated power (engines of different sizes compare), on the ANDES island.
CLASS_SWEEP_FOLDER = "microgrid-classes"
CLASS_SWEEP_STEPS_PCT = (10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 85.0, 100.0)
CLASS_SWEEP_ENGINES = (("simplified", "SimplifiedDiesel"), ("diesel", "DieselEngine"), ("gas", "GasEngine"))


#: (output folder, scenario, fixed options, grid, FMU it needs): sweeps whose
#: regimes.png maps the outcomes (clear, limit-bound and recovered, stall).
DEMO_SWEEPS = (
    # ramps from 10 % of 7000 lb-ft by 21-54 % of it, at 2.1-15 %/s: the rates of the section 2.1.1 experiment
    ("diesel-ramp", "diesel-ramp", {"from-lbft": 700.0},
     {"to-lbft": [2200.0, 3000.0, 3700.0, 4500.0], "rate-lbft-s": [150.0, 294.0, 500.0, 833.0, 1050.0]},
     "DieselEngine"),
)


#: GasEngine's parameters that were calibrated or estimated (issue 14): how its outcomes rest on them.
GAS_CALIBRATED = ("governor_kp", "governor_ki", "governor_kd", "governor_derivative_filter", "throttle_pressure_reserve",
                  "boost_kp", "boost_ki",
                  "throttle_diameter_factor", "rotor_inertia_factor", "manifold_volume_factor",
                  "wastegate_diameter_factor")

#: (output folder, scenario, options, parameters, metric, relative perturbation, FMUs it needs)
DEMO_SENSITIVITIES = (
    ("gas-ramp-b", "gas-ramp", {"from-pct": 40.0, "to-pct": 65.0}, GAS_CALIBRATED, "min_speed_rpm", 0.05,
     ("GasEngine",)),
    ("frac-shift-gas-3000psi", "frac-shift", {"engine": "gas", "pressure-psi": 3000.0}, GAS_CALIBRATED,
     "min_speed_rpm", 0.1, ("GasEngine", "FracDriveline")),
)


def run_demo_sensitivities(out: Path, dist: Path, skipped: list, failed: list) -> list[str]:
    """Each demo sensitivity into OUT/<run>/sensitivity/ (table and tornado chart)."""
    lines = []
    for folder, scenario, options, params, metric, rel, needs in DEMO_SENSITIVITIES:
        missing = [n for n in needs if not (dist / f"{n}.fmu").is_file()]
        if missing:
            skipped.append(f"{folder} sensitivity ({', '.join(missing)}.fmu not built)")
            continue
        sens_dir = out / folder / "sensitivity"
        rows = run_sensitivity(scenario, params, metric, {**options, "fmu": str(dist)}, rel=rel, out_dir=sens_dir)
        failed.extend(f"{folder} sensitivity: {r['parameter']}: {r['error']}" for r in rows if r.get("error"))
        lines.append(sensitivity_line(scenario, metric, rows, sens_dir) + f" (+-{100 * rel:g} %)")
    return lines


def run_demo_sweeps(out: Path, dist: Path, skipped: list, failed: list) -> list[str]:
    """Each demo sweep on a local Dask cluster; its regimes.png goes beside the scenario's results."""
    lines = []
    for folder, scenario, options, grid, needs in DEMO_SWEEPS:
        if not (dist / f"{needs}.fmu").is_file():
            skipped.append(f"{folder} regimes ({needs}.fmu not built)")
            continue
        sweep_dir = out / folder / "regimes"
        rows = run_sweep(scenario, grid, {**options, "fmu": str(dist)}, out_dir=sweep_dir)
        failed.extend(f"{folder} regimes: {r['error']}" for r in rows if r.get("error"))
        shutil.copy(sweep_dir / "regimes.png", out / folder / "regimes.png")
        lines.append(summary_line(scenario, rows, sweep_dir) + f"; map {out / folder / 'regimes.png'}")
    return lines


def run_class_sweep(out: Path, dist: Path, skipped: list, failed: list) -> list[str]:
    """The largest load step each engine takes in each ISO 8528-5 class, on the ANDES island.

    One Dask sweep over engines x step sizes (one cluster start), then one
    chart of step size against class for all engines (classes.png) and the
    largest step per class and engine (classes.json).
    """
    engines = [(e, name) for e, name in CLASS_SWEEP_ENGINES if (dist / f"{name}.fmu").is_file()]
    skipped.extend(f"{CLASS_SWEEP_FOLDER} {e} ({name}.fmu not built)" for e, name in CLASS_SWEEP_ENGINES
                   if (e, name) not in engines)
    if not engines:
        return []
    sweep_dir = out / CLASS_SWEEP_FOLDER
    rows = run_sweep("microgrid", {"engine": [e for e, _ in engines], "to-pct": list(CLASS_SWEEP_STEPS_PCT)},
                     {"fmu": str(dist)}, out_dir=sweep_dir)
    failed.extend(f"{CLASS_SWEEP_FOLDER}: {r['engine']} {r['to-pct']} %: {r['error']}" for r in rows if r.get("error"))
    series, table = {}, {}
    for e, name in engines:
        mine = [r for r in rows if r["engine"] == e and not r.get("error")]
        rated = mine[0]["rated_power_kw"] if mine else None
        label = f"{name} ({rated:.0f} kW)" if rated else name
        series[label] = mine
        pcts, classes = [r["step_pct_of_rated"] for r in mine], [r.get("iso8528_class") for r in mine]
        table[name] = {cls: None if v is None else {"step_pct_of_rated": v, "step_kw": v / 100.0 * rated}
                       for cls, v in largest_step_per_class(pcts, classes).items()}
        table[name]["worse_than_a_bigger_step_pct"] = steps_worse_than_bigger(pcts, classes)
    class_figure(series, sweep_dir / "classes.png", x_field="step_pct_of_rated",
                 title="engine FMUs under an ANDES GENROU machine")
    write_json(sweep_dir / "classes.json", {"largest_step_per_class": table,
                                            "steps_pct_of_rated": list(CLASS_SWEEP_STEPS_PCT)})
    lines = []
    for name, classes in table.items():
        text = ", ".join(f"{c} {v['step_kw']:.0f} kW ({v['step_pct_of_rated']:.0f} %)" if v else f"{c} none"
                         for c, v in classes.items() if c.startswith("G"))
        worse = classes["worse_than_a_bigger_step_pct"]
        if worse:
            text += f"; worse class than a bigger step at {', '.join(f'{w:.0f}' for w in worse)} %"
        lines.append(f"largest load step from no load, {name}: {text}")
    lines.append(f"class chart {sweep_dir / 'classes.png'}")
    return lines


def _fmt(x, spec):
    return "-" if x is None else format(x, spec)


def _rows(folder: str, summary: dict) -> list[list[str]]:
    cases = summary.get("cases") or [summary]
    rows = []
    for c in cases:
        ref_text = reference_text(c.get("reference"))
        extra = f"nadir {c['frequency_nadir_hz']:.2f} Hz, {c.get('iso8528_class') or 'no class'}" \
            if "frequency_nadir_hz" in c else ref_text
        rows.append([folder, c.get("engine", ""), c.get("case", ""), _fmt(c["max_speed_deviation_pct"], ".2f"),
                     _fmt(c["recovery_time_s"], ".2f"), _fmt(c["min_speed_rpm"], ".0f"),
                     "STALL" if c["stalled"] else "no", c.get("regime", ""), extra])
    return rows


def table(rows: list[list[str]]) -> str:
    head = ["run", "engine", "case", "dev %", "recovery s", "min rpm", "stalled", "regime", "reference / frequency"]
    widths = [max(len(str(r[i])) for r in [head] + rows) for i in range(len(head))]
    lines = ["  ".join(str(x).ljust(w) for x, w in zip(r, widths)).rstrip() for r in [head] + rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def run_demo(out_dir: str | Path = "out", fmu_dir: str | None = None) -> int:
    out = Path(out_dir)
    dist = Path(fmu_dir) if fmu_dir else dist_dir()
    rows, skipped, failed = [], [], []
    for folder, scenario, options, needs in DEMO_RUNS:
        if not (dist / f"{needs}.fmu").is_file():
            skipped.append(f"{folder} ({needs}.fmu not built)")
            continue
        try:
            result = run_scenario(scenario, {**options, "fmu": str(dist)})
        except (FmuError, ValueError) as e:
            failed.append(f"{folder}: {e}")
            continue
        write_result(result, out / folder)
        rows.extend(_rows(folder, result.summary))
    sweep_lines = run_demo_sweeps(out, dist, skipped, failed)
    sweep_lines += run_class_sweep(out, dist, skipped, failed)
    sweep_lines += run_demo_sensitivities(out, dist, skipped, failed)
    sweep_lines += run_support_study(out, dist, skipped, failed)
    print(table(rows) if rows else "no scenario ran")
    for line in sweep_lines:
        print(line)
    if skipped:
        print("skipped: " + "; ".join(skipped))
    for f in failed:
        print(f"FAILED {f}")
    (out).mkdir(parents=True, exist_ok=True)
    with open(out / "demo.json", "w") as f:
        json.dump({"rows": rows, "skipped": skipped, "failed": failed}, f, indent=2)
    return 1 if failed or not rows else 0
