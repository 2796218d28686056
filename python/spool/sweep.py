"""`spool sweep`: one scenario over a Cartesian grid of its options, on Dask distributed.

Each case is an independent `spool run` (its own FMU instance in a worker
process), so the sweep is embarrassingly parallel: a LocalCluster of worker
*processes* by default (FMU instances are cheap, but the Python master loop
holds the GIL), or any running Dask cluster with ``--scheduler``. A case that
fails (the FMU refuses the load, a bad option) becomes a row with an `error`
column instead of aborting the sweep.

Grid keys are the scenario's option names (``to-lbft``, ``rpm``,
``inertia-kgm2``) or ``param.NAME`` for any FMU parameter
(``param.shaft_inertia``).
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import logging
import os
import re
import tempfile
from pathlib import Path
from typing import Callable, Mapping, Sequence

from .cosim import dist_dir
from .plots import regimes_figure, sweep_figure
from .results import write_json, write_result
from .scenarios import SCENARIOS, parse_value, run_scenario

#: Summary fields listed first in sweep.csv, in this order.
LEADING_FIELDS = ("max_speed_deviation_pct", "recovery_time_s", "min_speed_rpm", "stalled")


def parse_grid(items: Sequence[str]) -> dict[str, list]:
    """``["to-lbft=2200,3700", "rpm=1800"]`` -> {"to-lbft": [2200, 3700], "rpm": [1800]}."""
    grid: dict[str, list] = {}
    for item in items:
        key, sep, values = item.partition("=")
        key = key.strip()
        if not sep or not key or not values.strip():
            raise ValueError(f"--grid wants option=v1,v2,..., got {item!r}")
        if key in grid:
            raise ValueError(f"--grid {key} given twice")
        grid[key] = [parse_value(v.strip()) for v in values.split(",") if v.strip()]
    if not grid:
        raise ValueError("a sweep needs at least one --grid option=v1,v2,...")
    return grid


def expand(grid: Mapping[str, Sequence]) -> list[dict]:
    """Every combination of the grid values, first key varying slowest."""
    keys = list(grid)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(grid[k] for k in keys))]


def _case_dir_name(index: int, point: Mapping) -> str:
    text = "_".join(f"{k}={v}" for k, v in point.items())
    return f"{index:03d}_" + re.sub(r"[^A-Za-z0-9_.=+-]", "-", text)


def _scalar_fields(summary: Mapping) -> dict:
    return {k: v for k, v in summary.items()
            if k not in ("line", "options", "scenario") and (v is None or isinstance(v, (int, float, str, bool)))}


def fmu_bundle(fmu_option: str | os.PathLike | None) -> dict[str, bytes]:
    """The FMUs a sweep ships to its workers, ``{file name: bytes}``: the ``--fmu`` file, every
    ``*.fmu`` of the ``--fmu`` folder, else of ``dist/`` (or ``$SPOOL_DIST``)."""
    path = Path(fmu_option).expanduser() if fmu_option else dist_dir()
    files = [path] if path.is_file() else sorted(path.glob("*.fmu"))
    if not files:
        raise FileNotFoundError(f"no FMU in {path}: build them with `make fmus`, or point --fmu at them")
    return {f.name: f.read_bytes() for f in files}


def _bundle_folder(bundle: Mapping[str, bytes]) -> Path:
    """The worker's copy of `bundle`: a folder under its temporary directory named by the bundle's
    content hash, written once per worker (atomically: a file appears whole or not at all)."""
    digest = hashlib.sha256()
    for name in sorted(bundle):
        digest.update(name.encode() + b"\0" + hashlib.sha256(bundle[name]).digest())
    folder = Path(tempfile.gettempdir()) / "spool-fmus" / digest.hexdigest()[:16]
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in bundle.items():
        target = folder / name
        if not target.is_file() or target.stat().st_size != len(data):
            part = folder / f".{name}.{os.getpid()}.part"
            part.write_bytes(data)
            part.replace(target)
    return folder


def _read_tree(folder: Path) -> dict[str, bytes]:
    return {str(f.relative_to(folder)): f.read_bytes() for f in sorted(folder.rglob("*")) if f.is_file()}


def run_case(scenario: str, options: Mapping, point: Mapping, keep: bool = False,
             bundle: Mapping[str, bytes] | None = None) -> dict:
    """One sweep case (runs in a Dask worker, which need not see the client's files): the grid
    point plus its summary fields, or an error. With `bundle` (`fmu_bundle`) the worker runs the
    FMUs shipped with the case, not its own; with `keep` the row carries the case's output files
    (summary.json, trace.csv, PNGs) under ``"files"`` for the client to write."""
    row = dict(point)
    try:
        opts = {**options, **point}
        if bundle:
            folder, given = _bundle_folder(bundle), options.get("fmu")
            opts["fmu"] = str(folder / Path(given).name) if given and str(given).endswith(".fmu") else str(folder)
        result = run_scenario(scenario, opts)
        row = {**_scalar_fields(result.summary), **point, "error": ""}  # grid values as the user gave them
        if keep:
            with tempfile.TemporaryDirectory(prefix="spool-case-") as tmp:
                write_result(result, tmp)
                row["files"] = _read_tree(Path(tmp))
    except Exception as e:  # a failed case is a result of the sweep, not its end
        row["error"] = f"{type(e).__name__}: {e}"
    return row


def run_points(scenario: str, points: Sequence[Mapping], options: Mapping | None = None, *,
               case_dirs: Sequence[str | None] | None = None, scheduler: str | None = None,
               workers: int | None = None,
               progress: Callable[[int, int, dict], None] | None = None) -> list[dict]:
    """Run `scenario` at each of `points` (options on top of `options`) on Dask; the rows in order.

    The options are checked before anything starts. `progress(done, total,
    row)` is called as each case finishes (in the order they finish).
    """
    from dask.distributed import Client, LocalCluster, as_completed

    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; known: {', '.join(SCENARIOS)}")
    options = dict(options or {})
    for point in points:  # reject unknown options and out-of-range values before starting
        SCENARIOS[scenario].normalize({**options, **point})
    bundle = fmu_bundle(options.get("fmu"))
    case_dirs = list(case_dirs or [None] * len(points))
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        n = workers or min(len(points), os.cpu_count() or 1)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
        client = Client(cluster)
    try:
        # the FMUs travel once to each worker (the scheduler keeps one copy per worker), not with each case
        shipped, = client.scatter([bundle], broadcast=True)
        futures = client.map(run_case, [scenario] * len(points), [options] * len(points), list(points),
                             [d is not None for d in case_dirs], bundle=shipped, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        rows: list[dict] = [{} for _ in points]
        for done, future in enumerate(as_completed(futures), start=1):
            i = index[future.key]
            rows[i] = future.result()
            _write_tree(rows[i].pop("files", None), case_dirs[i])
            if progress:
                progress(done, len(points), rows[i])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return rows


def _write_tree(files: Mapping[str, bytes] | None, folder: str | None):
    """A case's output files, brought back from its worker, into `folder` on the client."""
    if not files or not folder:
        return
    for rel, data in files.items():
        target = Path(folder) / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)


def run_sweep(scenario: str, grid: Mapping[str, Sequence], options: Mapping | None = None, *,
              out_dir: str | os.PathLike, scheduler: str | None = None, workers: int | None = None,
              keep_cases: bool = False, progress: Callable[[int, int, dict], None] | None = None) -> list[dict]:
    """Run every grid point on Dask, write sweep.csv and sweep.png into `out_dir`, return the rows
    (in grid order; see `run_points`)."""
    points = expand(grid)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    case_dirs = [str(out / "cases" / _case_dir_name(i, p)) if keep_cases else None for i, p in enumerate(points)]
    rows = run_points(scenario, points, options, case_dirs=case_dirs, scheduler=scheduler, workers=workers,
                      progress=progress)
    options = dict(options or {})
    write_table(rows, list(grid), out / "sweep.csv")
    write_json(out / "sweep.json", {"scenario": scenario, "grid": dict(grid), "options": options, "cases": rows})
    options_table = SCENARIOS[scenario].all_options()
    sweep_figure(rows, list(grid), out / "sweep.png", options=options_table)
    if len(grid) >= 2 and any(r.get("regime") for r in rows):
        regimes_figure(rows, list(grid), out / "regimes.png", title=f"{scenario}: outcome of each case",
                       options=options_table)
    return rows


def write_table(rows: list[dict], keys: list[str], path: Path):
    fields = list(keys) + [f for f in LEADING_FIELDS if any(f in r for r in rows)]
    for r in rows:
        fields += [k for k in r if k not in fields and k != "error"]
    fields.append("error")
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, restval="")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in fields})


def summary_line(scenario: str, rows: list[dict], out_dir) -> str:
    failed = sum(1 for r in rows if r.get("error"))
    stalled = sum(1 for r in rows if r.get("stalled") is True)
    devs = [r["max_speed_deviation_pct"] for r in rows if isinstance(r.get("max_speed_deviation_pct"), float)]
    span = f"deviation {min(devs):.2f} .. {max(devs):.2f} %" if devs else "no deviation computed"
    return (f"sweep {scenario}: {len(rows)} cases, {span}, {stalled} stalled, {failed} failed "
            f"-> {Path(out_dir) / 'sweep.csv'}")
