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
from .scenarios import reference_text, run_scenario, write_result

#: (output folder, scenario, options, FMU it needs)
DEMO_RUNS = (
    ("simplified-ramp", "simplified-ramp", {}, "SimplifiedDiesel"),
    ("genset-load-step", "genset-load-step", {"engine": "simplified"}, "SimplifiedDiesel"),
    ("diesel-ramp", "diesel-ramp", {}, "DieselEngine"),
    ("genset-load-step-diesel", "genset-load-step", {"engine": "diesel"}, "DieselEngine"),
    ("gas-ramp", "gas-ramp", {}, "GasEngine"),
    ("gas-ramp-b", "gas-ramp", {"from-pct": 40.0, "to-pct": 65.0}, "GasEngine"),
    ("genset-load-step-gas", "genset-load-step", {"engine": "gas"}, "GasEngine"),
)


#: (output folder, scenario, fixed options, grid, FMU it needs): sweeps whose
#: regimes.png maps the outcomes (clear, limit-bound and recovered, stall).
DEMO_SWEEPS = (
    ("diesel-ramp", "diesel-ramp", {"from-lbft": 700.0},
     {"to-lbft": [3700.0, 5200.0, 6000.0, 6300.0, 6650.0], "rate-lbft-s": [833.0, 3000.0, 10000.0, 60000.0]},
     "DieselEngine"),
)


def run_demo_sweeps(out: Path, dist: Path, skipped: list, failed: list) -> list[str]:
    """Each demo sweep on a local Dask cluster; its regimes.png goes beside the scenario's results."""
    from .sweep import run_sweep, summary_line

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
                     "STALL" if c["stalled"] else "no", extra])
    return rows


def table(rows: list[list[str]]) -> str:
    head = ["run", "engine", "case", "dev %", "recovery s", "min rpm", "stalled", "reference / frequency"]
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
