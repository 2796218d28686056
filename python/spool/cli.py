"""The `spool` command: `spool run SCENARIO ...`, `spool sweep SCENARIO ...`,
`spool sensitivity SCENARIO ...`, `spool demo`, `spool turbo ...` (SPEC sections 2 and 6),
`spool federate ...` (some federates of a HELICS federation, `spool.federation`).

Each scenario's options come from its `Option` table in `spool.scenarios`, so
the command line, the sweep grid keys and the Python API accept the same
names. Exit status: 0 when the run completed (a stalled engine is a result,
not an error), 1 when an FMU, a file or an option was refused (the message
names it) or a sweep case failed (each reason is printed), 2 for usage errors.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .cosim import FmuError
from .demo import run_demo
from .federation import FederationError, federate_command
from .results import TRACE_UNITS, write_result
from .scenarios import SCENARIOS, Scenario, read_start_values, run_scenario
from .sensitivity import DEFAULT_REL, run_sensitivity
from .sensitivity import summary_line as sensitivity_line
from .sweep import parse_grid, run_sweep, summary_line
from .turbo import add_turbo_parser, run_turbo


def _help(text: str) -> str:
    """A help text as argparse wants it: it %-formats help strings, so a literal % is %%."""
    return text.replace("%", "%%")


def _add_scenario_options(parser: argparse.ArgumentParser, scenario: Scenario):
    group = parser.add_argument_group(f"{scenario.name} options")
    for o in scenario.all_options():
        if o.type is bool:  # a flag: present is true
            group.add_argument(f"--{o.name}", dest=o.dest, action="store_true", default=argparse.SUPPRESS,
                               help=_help(o.help))
            continue
        default = "" if o.default is None else f" (default: {o.default})"
        group.add_argument(f"--{o.name}", dest=o.dest, type=o.type, choices=o.choices, default=argparse.SUPPRESS,
                           metavar=o.dest.upper() if not o.choices else None, help=_help(o.help + default))
    group.add_argument("--param", action="append", default=argparse.SUPPRESS, metavar="NAME=VALUE",
                       help="set any FMU parameter before initialization (repeatable), e.g. shaft_inertia=12")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="spool",
        description="Run Spool's engine FMUs through fmpy: dissertation scenarios, metrics, plots, sweeps.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="{run,sweep,sensitivity,demo,turbo,federate}")
    parser.scenario_parsers = {}  # (command, scenario) -> its parser, for errors in the scenario's own usage

    run = commands.add_parser("run", help="run one scenario; writes summary.json, trace.csv and PNGs",
                              description="Run one scenario and write DIR/summary.json, DIR/trace.csv, DIR/*.png.")
    run_scenarios = run.add_subparsers(dest="scenario", required=True, metavar="SCENARIO")
    sweep = commands.add_parser("sweep", help="run a scenario over a grid of options on Dask",
                                description="Run a scenario over the Cartesian grid of --grid options in parallel "
                                            "on Dask distributed; writes DIR/sweep.csv and DIR/sweep.png.")
    sweep_scenarios = sweep.add_subparsers(dest="scenario", required=True, metavar="SCENARIO")
    sensitivity = commands.add_parser(
        "sensitivity", help="perturb FMU parameters one at a time on Dask: table and tornado chart",
        description="Set each of --params to its nominal value times (1 -+ rel), one at a time, run the "
                    "scenario on Dask and write DIR/sensitivity.csv and DIR/tornado.png of --metric (and "
                    "where the outcome flips, such as a stall).")
    sensitivity_scenarios = sensitivity.add_subparsers(dest="scenario", required=True, metavar="SCENARIO")

    for scenario in SCENARIOS.values():
        desc = (scenario.help[:1].upper() + scenario.help[1:] + ". " + scenario.description).strip()
        p = run_scenarios.add_parser(scenario.name, help=_help(scenario.help), description=desc, allow_abbrev=False)
        parser.scenario_parsers[("run", scenario.name)] = p
        _add_scenario_options(p, scenario)
        p.add_argument("--params", type=Path, default=None, metavar="FILE",
                       help="a JSON object of FMU parameter start values (what `spool turbo size --fmu-params` "
                            "writes); --param values given too take precedence")
        p.add_argument("--out", type=Path, default=None, help="output folder (default: out/SCENARIO)")
        p.add_argument("--no-plots", action="store_true", help="skip the PNGs")
        trace_units = ["--trace-units"] + ([] if any(o.name == "units" for o in scenario.options) else ["--units"])
        p.add_argument(*trace_units, dest="trace_units", choices=TRACE_UNITS, default="si",
                       help="units of trace.csv: the FMUs' SI units (default) or their display units "
                            "(rpm, lbf.ft, bar, kW, degC); the header names each column's unit"
                            + ("" if len(trace_units) == 1 else " (--units: the same, kept for scripts "
                               "written before --trace-units)"))

        s = sweep_scenarios.add_parser(scenario.name, help=_help(scenario.help), allow_abbrev=False, description=desc +
                                       " Options given outside --grid apply to every case.")
        parser.scenario_parsers[("sweep", scenario.name)] = s
        s.add_argument("--grid", action="append", required=True, metavar="OPTION=V1,V2,...",
                       help="an option (or param.NAME) and its values; repeat for more dimensions")
        s.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="address of a running Dask scheduler (default: a LocalCluster of worker processes)")
        s.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default: CPUs)")
        s.add_argument("--keep-cases", action="store_true",
                       help="also write each case's summary, trace and plots under DIR/cases/")
        _add_scenario_options(s, scenario)
        s.add_argument("--out", type=Path, default=None, help="output folder (default: out/sweep-SCENARIO)")

        t = sensitivity_scenarios.add_parser(scenario.name, help=_help(scenario.help), allow_abbrev=False, description=desc +
                                             " Options given apply to every case.")
        parser.scenario_parsers[("sensitivity", scenario.name)] = t
        t.add_argument("--params", required=True, metavar="NAME1,NAME2,...",
                       help="FMU Real parameters to perturb, comma-separated (see the FMU's documentation)")
        t.add_argument("--metric", required=True, metavar="KEY",
                       help="summary.json field to report, e.g. min_speed_rpm or max_speed_deviation_pct")
        t.add_argument("--rel", type=float, default=DEFAULT_REL,
                       help=_help(f"relative perturbation, in (0, 1) (default: {DEFAULT_REL}, i.e. +-10 %)"))
        t.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="address of a running Dask scheduler (default: a LocalCluster of worker processes)")
        t.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default: CPUs)")
        _add_scenario_options(t, scenario)
        t.add_argument("--out", type=Path, default=None, help="output folder (default: out/sensitivity-SCENARIO)")
    demo = commands.add_parser("demo", help="every scenario whose FMU is built, into out/, with a summary table",
                               description="What `make demo` runs: each scenario's default case on every FMU "
                                           "in dist/, written to OUT/<run>/, and a summary table.")
    demo.add_argument("--out", type=Path, default=Path("out"), help="output folder (default: out)")
    demo.add_argument("--fmu", default=None, help="folder holding the FMUs (default: dist/ or SPOOL_DIST)")
    add_turbo_parser(commands)
    fed = commands.add_parser(
        "federate", help="run some federates of a HELICS federation (a frac spread's units, ...) on this machine",
        description="Run the federates --names of a federation in this one process, connected to its HELICS "
                    "broker elsewhere: how a frac spread, or any federation spool.federation.run_helics runs, "
                    "spreads over several machines. run_helics starts these processes itself on its own "
                    "machine, and prints this command for the federates it leaves to others.")
    fed.add_argument("--spec", type=Path, required=True, metavar="FILE",
                     help="the federation.json run_helics wrote (copied to this machine)")
    fed.add_argument("--broker", required=True, metavar="ADDRESS", help="the broker's address, e.g. tcp://10.0.0.5:23500")
    fed.add_argument("--names", required=True, metavar="NAME,...",
                     help="the federates to run here, comma-separated: one of the processes federation.json lists "
                          "(its federates share one HELICS federate and publish one vector)")
    fed.add_argument("--rows", type=Path, default=None, metavar="FILE",
                     help="write this process's rows of the trace to FILE as it ends (run_helics gives it to the "
                          "processes it starts); without it they go to the recorder over HELICS")
    return parser


_META = {"command", "scenario", "out", "no_plots", "trace_units", "grid", "scheduler", "workers", "keep_cases", "params", "metric",
         "rel"}


def _check_out(out: Path):
    """Refuse an output folder that cannot be written before anything runs."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a folder: give a folder (it is created if missing)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"--out {out}: cannot create the folder ({e.strerror}): choose a writable place") from None
    if not os.access(out, os.W_OK):
        raise ValueError(f"--out {out}: the folder is not writable: choose a writable place")


def _point(row: dict, keys: set) -> str:
    return ", ".join(f"{k}={v}" for k, v in row.items() if k in keys)


def _progress_printer(keys: set, command: str):
    """One line per finished case on stderr: a sweep is never silent."""
    def progress(done: int, total: int, row: dict):
        what = "failed" if row.get("error") else "done"
        print(f"{command}: {done}/{total} cases ({what}: {_point(row, keys)})", file=sys.stderr, flush=True)
    return progress


def main(argv=None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        # a misspelled option: say so in the usage of the command it was given to
        own = parser.scenario_parsers.get((args.command, getattr(args, "scenario", None)), parser)
        own.error(f"unrecognized arguments: {' '.join(unknown)}")
    options = {k: v for k, v in vars(args).items() if k not in _META}
    try:
        if args.command == "federate":
            return federate_command(args.spec, args.broker, args.names, args.rows)
        if args.command == "turbo":
            return run_turbo(args)
        if args.command == "demo":
            return run_demo(args.out, args.fmu)
        if args.command == "run":
            if args.params is not None:
                options["param"] = [read_start_values(args.params), *options.get("param", [])]
            out = args.out or Path("out") / args.scenario
            SCENARIOS[args.scenario].normalize(options)  # the options' own errors first
            _check_out(out)
            result = run_scenario(args.scenario, options)
            write_result(result, out, plots=not args.no_plots, units=args.trace_units)
            print(f"{result.line()} -> {out}")
        elif args.command == "sensitivity":
            out = args.out or Path("out") / f"sensitivity-{args.scenario}"
            SCENARIOS[args.scenario].normalize(options)
            _check_out(out)
            names = [n.strip() for n in args.params.split(",") if n.strip()]
            rows = run_sensitivity(args.scenario, names, args.metric, options, rel=args.rel, out_dir=out,
                                   scheduler=args.scheduler, workers=args.workers,
                                   progress=_progress_printer({f"param.{n}" for n in names}, "sensitivity"))
            print(sensitivity_line(args.scenario, args.metric, rows, out))
            failed = [r for r in rows if r.get("error")]
            for r in failed:
                print(f"spool: {r['parameter']}: {r['error']}", file=sys.stderr)
            if failed:
                return 1
        else:
            out = args.out or Path("out") / f"sweep-{args.scenario}"
            _check_out(out)
            grid = parse_grid(args.grid)
            keys = set(grid)
            rows = run_sweep(args.scenario, grid, options, out_dir=out,
                             scheduler=args.scheduler, workers=args.workers, keep_cases=args.keep_cases,
                             progress=_progress_printer(keys, "sweep"))
            print(summary_line(args.scenario, rows, out))
            failed = [r for r in rows if r.get("error")]
            for r in failed:
                print(f"spool: case {_point(r, keys)} failed: {r['error']}", file=sys.stderr)
            if failed:
                return 1
    except (FmuError, FederationError, FileNotFoundError, ValueError, KeyError) as e:
        print(f"spool: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
