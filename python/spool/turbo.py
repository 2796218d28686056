"""`spool turbo normalize|size|points|plot`: the chapter 5 turbocharger map toolkit (SPEC section 6).

`normalize`, `size` and `points` are a thin front over the Rust binary `spool-turbo`
(crate `turbo-tool`, the map logic of `fmu-engine`'s components); it is found at
`target/release/spool-turbo` under the repository root and built there with
`cargo build --release -p spool-turbo` when missing. `plot` draws the maps in matplotlib
as a person reads them:

- both formats of Figures 8-1 to 8-4: the rectilinear simulation tables (flow coefficient
  and efficiency against P_idx and c0, or expansion ratio and c0) and the manufacturer-like
  map (pressure ratio against flow coefficient along lines of constant c0);
- the classical dimensional map for a wheel diameter (pressure ratio against corrected mass
  flow referred to 298 K and 100 kPa, speed lines in krpm, efficiency islands), eqs. 49-55;
- an engine's steady operating points overlaid (Figures 5-9 to 5-11), from
  `spool turbo points --json` files or, with `--table-5-1`, the section 5.3 study of the four
  gensets of Table 5-1.

Exit status: 0 on success, 1 when the binary, a file or an option was refused (the message
names it).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .units import RADS_PER_RPM as RPM  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
# cargo's own CARGO_TARGET_DIR, when set, is where the binary is (and is built)
BINARY = (ROOT / os.environ.get("CARGO_TARGET_DIR", "target")) / "release" / "spool-turbo"
# the CSV columns and units `normalize` reads: the Rust tool's own help text
CSV_COLUMNS = ROOT / "turbo-tool" / "src" / "csv_columns.txt"
# the synthetic example data set (turbo-tool/examples/README.md)
EXAMPLES = ROOT / "turbo-tool" / "examples"
# referred ("standard") conditions of the classical maps
T_REF = 298.0
P_REF = 100e3

#: Table 8-4's last tip Mach number: the shipped turbine map continues its fit beyond it.
TABLE_8_4_C0_MAX = 1.7794

SIZE_OPTIONS = [
    ("speed-rpm", "engine speed at the design point, rpm (default 1800)"),
    ("afr", "air-fuel ratio at the design point (default 23)"),
    ("thermal-efficiency", "brake thermal efficiency, eq. 56 (default: DieselEngine's maps at full load less its friction)"),
    ("volumetric-efficiency", "volumetric efficiency, eq. 57 (default: DieselEngine's map at full load)"),
    ("lhv-mj-kg", "fuel lower heating value, MJ/kg (default 42.8)"),
    ("manifold-temperature-k", "intake manifold temperature, K (default 325)"),
    ("ambient-pressure-kpa", "atmospheric pressure, kPa (default 100)"),
    ("ambient-temperature-k", "ambient temperature, K (default 298)"),
    ("filter-loss-kpa", "air-filter pressure loss, eq. 58 (default 0)"),
    ("aftercooler-loss-kpa", "aftercooler pressure loss, eq. 58 (default 0)"),
    ("surge-margin", "design point keeps P_idx <= 1 - margin (default 0.12)"),
    ("parallel", "turbochargers in parallel (default 1)"),
    ("exhaust-temperature-k", "turbine inlet temperature, K (default: DieselEngine's exhaust map at full load)"),
    ("turbine-outlet-loss-kpa", "turbine outlet pressure above ambient, kPa (default 0)"),
    ("mechanical-efficiency", "rotor mechanical efficiency (default 1)"),
    ("compressor-map", "compressor map JSON (default: the shipped generic map)"),
    ("turbine-map", "turbine map JSON (default: the shipped generic map)"),
]


class TurboError(RuntimeError):
    """The binary or a file refused the request; the message says why."""


def binary() -> Path:
    """The `spool-turbo` binary, built with cargo when missing."""
    if not BINARY.exists():
        print(f"building {BINARY} (cargo build --release -p spool-turbo)", file=sys.stderr)
        r = subprocess.run(["cargo", "build", "--release", "-q", "-p", "spool-turbo"], cwd=ROOT)
        if r.returncode != 0 or not BINARY.exists():
            raise TurboError("could not build spool-turbo: cargo build --release -p spool-turbo failed")
    return BINARY


def call(args: list[str]) -> str:
    """Run `spool-turbo ARGS`; return its stdout, raise TurboError with its message on failure."""
    r = subprocess.run([str(binary()), *args], capture_output=True, text=True)
    if r.stderr and r.returncode == 0:
        print(r.stderr.rstrip(), file=sys.stderr)
    if r.returncode != 0:
        raise TurboError(r.stderr.strip().removeprefix("spool-turbo: error: ") or f"spool-turbo exited {r.returncode}")
    return r.stdout


def size(power_kw: float, displacement_l: float, **options) -> dict:
    """Wheel diameters for an engine (eqs. 56-65); options as in `spool turbo size --help`
    with underscores (`afr=24`, `speed_rpm=1500`)."""
    args = ["size", "--power-kw", str(power_kw), "--displacement-l", str(displacement_l), "--json"]
    for k, v in options.items():
        args += [f"--{k.replace('_', '-')}", str(v)]
    return json.loads(call(args))


def table_5_1_points(loads: str = "20,40,60,80,100") -> dict:
    """The section 5.3 study: the four gensets of Table 5-1, sized and simulated."""
    return json.loads(call(["points", "--table-5-1", "--loads", loads, "--json"]))


# ---------------------------------------------------------------------- maps

def load_map(path: Path) -> dict:
    try:
        m = json.loads(Path(path).read_text())
    except (OSError, ValueError) as e:
        raise TurboError(f"cannot read map {path}: {e}") from e
    if m.get("kind") not in ("compressor_map", "turbine_map"):
        raise TurboError(f"{path}: `kind` is {m.get('kind')!r}, expected compressor_map or turbine_map")
    return m


def _arrays(m: dict):
    rows = np.array(m["p_idx" if m["kind"] == "compressor_map" else "expansion_ratio"]["values"])
    c0 = np.array(m["c0"]["values"])
    phi = np.array(m["flow_coefficient"]["values"])
    eta = np.array(m["efficiency"]["values"])
    return rows, c0, phi, eta


def _gas(m: dict, kind: str):
    g = m.get("gas", {})
    if kind == "compressor_map":
        return g.get("gamma", 1.396), g.get("R_J_per_kgK", 287.0)
    return g.get("gamma", 1.273), g.get("R_J_per_kgK", 286.0)


def _line_indices(n: int, count: int = 12) -> list[int]:
    return sorted(set(np.linspace(1, n - 1, count).round().astype(int).tolist()))


def _diameter(m: dict, given: float | None) -> float:
    if given:
        return given
    d = m.get("fit", {}).get("diameter_m")
    if d:
        return float(d)
    return 0.189 if m["kind"] == "compressor_map" else 0.177  # the wheels of Figures 5-1 and 5-2


def _pressure_ratio(m: dict, x, c0):
    """The pressure ratio at each (P_idx, c0) node of a compressor map (eq. 67)."""
    prs = np.array(m["surge_line"]["pr_surge"]["values"])
    return 1.0 + x[:, None] * (np.interp(c0, np.array(m["surge_line"]["c0"]["values"]), prs)[None, :] - 1.0)


def plot_compressor(m: dict, out: Path, diameter: float | None, points: list[dict]) -> list[Path]:
    x, c0, phi, eta = _arrays(m)
    PR = _pressure_ratio(m, x, c0)
    files = []
    cmap_c0 = plt.get_cmap("viridis")
    norm_c0 = matplotlib.colors.Normalize(c0.min(), c0.max())
    for name, z, label in (("flow", phi, "flow coefficient $\\phi_C$"), ("efficiency", eta, "efficiency $\\eta_C$")):
        fig, (top, bot) = plt.subplots(2, 1, figsize=(7.5, 9))
        cs = top.contourf(c0, x, z, levels=20, cmap="viridis")
        top.contour(c0, x, z, levels=10, colors="k", linewidths=0.4)
        fig.colorbar(cs, ax=top, label=label)
        top.set(xlabel="rotor tip Mach number $c_0$", ylabel="surge-normalized index $P_{idx}$ (eq. 67)",
                title=f"compressor {name}: simulation table (Figure 8-{1 if name == 'flow' else 2}, top)")
        if name == "flow":
            for j in _line_indices(len(c0)):
                bot.plot(phi[:-1, j], PR[:-1, j], color=cmap_c0(norm_c0(c0[j])), lw=1.2)
            bot.plot(phi[-2, :], PR[-2, :], "k--", lw=1, label="last stable point (surge)")
            fig.colorbar(matplotlib.cm.ScalarMappable(norm_c0, cmap_c0), ax=bot, label="$c_0$")
        else:
            cs = bot.contourf(phi[:-1], PR[:-1], eta[:-1], levels=np.linspace(0.2, eta.max(), 15), cmap="viridis")
            fig.colorbar(cs, ax=bot, label=label)
            for j in _line_indices(len(c0), 8):
                bot.plot(phi[:-1, j], PR[:-1, j], color="w", lw=0.6)
        bot.set(xlabel="flow coefficient $\\phi_C$ (eq. 66)", ylabel="pressure ratio $p_{out}/p_{in}$",
                title="manufacturer-style: pressure ratio against flow along lines of constant $c_0$")
        bot.grid(alpha=0.3)
        fig.tight_layout()
        f = out / f"compressor_{name}.png"
        fig.savefig(f, dpi=110)
        plt.close(fig)
        files.append(f)
    # classical map at a diameter
    d = _diameter(m, diameter)
    gamma, r = _gas(m, "compressor_map")
    mref = phi * d * d / math.sqrt(r) * P_REF / math.sqrt(T_REF)  # eqs. 49, 51 referred to 298 K, 100 kPa
    nref = c0 * math.sqrt(gamma * r) / (RPM * d) * math.sqrt(T_REF)  # eqs. 50, 52
    fig, ax = plt.subplots(figsize=(8, 6))
    levels = np.arange(0.5, math.ceil(eta.max() * 100) / 100 + 0.001, 0.02)
    cs = ax.contourf(mref[:-1], PR[:-1], eta[:-1], levels=levels, cmap="YlGn", extend="min")
    ax.contour(mref[:-1], PR[:-1], eta[:-1], levels=levels, colors="g", linewidths=0.5)
    fig.colorbar(cs, ax=ax, label="isentropic efficiency")
    for j in _line_indices(len(c0), 10):
        ax.plot(mref[:-1, j], PR[:-1, j], "k", lw=0.8)
        ax.annotate(f"{nref[j] / 1e3:.0f}", (mref[0, j], PR[0, j]), fontsize=7, ha="left", va="bottom")
    ax.plot(mref[-2], PR[-2], "r", lw=1.5, label="surge line")
    ax.set(xlabel=f"mass flow referred to {T_REF:.0f} K, {P_REF / 1e3:.0f} kPa [kg/s]", ylabel="pressure ratio",
           title=f"compressor map for D = {d * 1e3:.0f} mm (speed lines in krpm, referred)")
    ax.legend(loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    f = out / "compressor_classical.png"
    fig.savefig(f, dpi=110)
    plt.close(fig)
    files.append(f)
    if points:
        files.append(_overlay_compressor(m, x, c0, phi, eta, PR, points, out))
    return files


def plot_turbine(m: dict, out: Path, diameter: float | None, points: list[dict]) -> list[Path]:
    er, c0, phi, eta = _arrays(m)
    files = []
    cmap_c0 = plt.get_cmap("viridis")
    norm_c0 = matplotlib.colors.Normalize(c0.min(), c0.max())
    for name, z, label in (("flow", phi, "flow coefficient $\\phi_T$"), ("efficiency", eta, "efficiency $\\eta_T$")):
        fig, (top, bot) = plt.subplots(2, 1, figsize=(7.5, 9))
        cs = top.contourf(er, c0, z.T, levels=20, cmap="viridis")
        top.contour(er, c0, z.T, levels=10, colors="k", linewidths=0.4)
        fig.colorbar(cs, ax=top, label=label)
        top.set(xlabel="expansion ratio $p_{in}/p_{out}$", ylabel="rotor tip Mach number $c_0$",
                title=f"turbine {name}: simulation table (Figure 8-{3 if name == 'flow' else 4}, top)")
        if name == "flow":
            for j in _line_indices(len(c0)):
                bot.plot(er, phi[:, j], color=cmap_c0(norm_c0(c0[j])), lw=1.2)
            fig.colorbar(matplotlib.cm.ScalarMappable(norm_c0, cmap_c0), ax=bot, label="$c_0$")
        else:
            E = np.broadcast_to(er[:, None], phi.shape)
            cs = bot.contourf(E, phi, eta, levels=np.linspace(0.1, eta.max(), 15), cmap="viridis")
            fig.colorbar(cs, ax=bot, label=label)
            for j in _line_indices(len(c0), 8):
                bot.plot(er, phi[:, j], color="w", lw=0.6)
        bot.set(xlabel="expansion ratio $p_{in}/p_{out}$", ylabel="flow coefficient $\\phi_T$ (eq. 70)",
                title="manufacturer-style: flow against expansion ratio along lines of constant $c_0$")
        bot.grid(alpha=0.3)
        fig.tight_layout()
        f = out / f"turbine_{name}.png"
        fig.savefig(f, dpi=110)
        plt.close(fig)
        files.append(f)
    d = _diameter(m, diameter)
    gamma, r = _gas(m, "turbine_map")
    mcorr = phi * d * d / math.sqrt(r) * 1e3  # eq. 54: kg sqrt(K) / (s kPa)
    ncorr = c0 * math.sqrt(gamma * r) / (RPM * d)  # eq. 55: rpm / sqrt(K)
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 5))
    for j in _line_indices(len(c0), 10):
        col = cmap_c0(norm_c0(c0[j]))
        a.plot(er, mcorr[:, j], color=col, lw=1, label=f"{ncorr[j]:.0f}")
        b.plot(er, eta[:, j], color=col, lw=1)
    a.set(xlabel="expansion ratio", ylabel="corrected mass flow $\\dot m \\sqrt{T}/p$ [kg K$^{1/2}$/(s kPa)]",
          title=f"turbine map for D = {d * 1e3:.0f} mm (Figure 5-2 style)")
    a.legend(title="rpm/$\\sqrt{K}$", fontsize=7)
    b.set(xlabel="expansion ratio", ylabel="isentropic efficiency", ylim=(0, 1))
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    f = out / "turbine_classical.png"
    fig.savefig(f, dpi=110)
    plt.close(fig)
    files.append(f)
    if points:
        files.append(_overlay_turbine(er, c0, phi, eta, points, out))
    return files


MARKERS = "osD^vP*X"


def _engines(points: list[dict]) -> list[dict]:
    engines = []
    for p in points:
        engines += p["engines"] if p.get("kind") == "operating_points_set" else [p]
    return engines


def _overlay_compressor(m, x, c0, phi, eta, PR, points, out: Path) -> Path:
    fig, (a, b) = plt.subplots(1, 2, figsize=(13, 5.5))
    cs = a.contourf(phi[:-1], PR[:-1], eta[:-1], levels=np.linspace(0.2, eta.max(), 15), cmap="Greys", alpha=0.6)
    for j in _line_indices(len(c0), 10):
        a.plot(phi[:-1, j], PR[:-1, j], color="0.5", lw=0.6)
    b.contourf(c0, x, eta, levels=np.linspace(0.2, eta.max(), 15), cmap="Greys", alpha=0.6)
    fig.colorbar(cs, ax=b, label="compressor efficiency [1]")
    for k, e in enumerate(_engines(points)):
        pts = e["points"]
        mk = MARKERS[k % len(MARKERS)]
        a.plot([p["compressor"]["flow_coefficient"] for p in pts], [p["compressor"]["pressure_ratio"] for p in pts],
               mk, ms=7, mfc="none", label=e.get("label", f"engine {k + 1}"))
        b.plot([p["compressor"]["c0"] for p in pts], [p["compressor"]["p_idx"] for p in pts], mk, ms=7, mfc="none")
    a.set(xlabel="flow coefficient $\\phi_C$ [1]", ylabel="pressure ratio [1]",
          title="Figure 5-9: operation on the non-dimensional compressor map")
    b.set(xlabel="tip Mach number $c_0$ [1]", ylabel="$P_{idx}$ [1]", title="Figure 5-10: on the surge-normalized map")
    a.legend(fontsize=8)
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.text(0.5, 0.005, "clusters from left to right: increasing load", ha="center", fontsize=8)
    from .plots import _finish  # plots imports the scenarios, which import this module

    return _finish(fig, out / "operating_points_compressor.png")


def _overlay_turbine(er, c0, phi, eta, points, out: Path) -> Path:
    fig, (a, b) = plt.subplots(1, 2, figsize=(13, 5.5))
    cs = a.contourf(er, c0, eta.T, levels=np.linspace(0.1, eta.max(), 15), cmap="Greys", alpha=0.6)
    fig.colorbar(cs, ax=a, label="turbine efficiency [1]")
    for j in _line_indices(len(c0), 10):
        b.plot(er, phi[:, j], color="0.5", lw=0.6)
    for k, e in enumerate(_engines(points)):
        pts = e["points"]
        mk = MARKERS[k % len(MARKERS)]
        a.plot([p["turbine"]["expansion_ratio"] for p in pts], [p["turbine"]["c0"] for p in pts], mk, ms=7,
               mfc="none", label=e.get("label", f"engine {k + 1}"))
        b.plot([p["turbine"]["expansion_ratio"] for p in pts], [p["turbine"]["flow_coefficient"] for p in pts], mk,
               ms=7, mfc="none")
    a.axhline(c0.max(), color="r", lw=0.8, ls="--", label="map edge (read at the edge beyond)")
    a.axhline(TABLE_8_4_C0_MAX, color="0.4", lw=0.8, ls=":", label="Table 8-4's last column (the fit beyond)")
    a.set(xlabel="expansion ratio [1]", ylabel="tip Mach number $c_0$ [1]",
          title="Figure 5-11: operation on the normalized turbine map")
    b.set(xlabel="expansion ratio [1]", ylabel="flow coefficient $\\phi_T$ [1]", title="flow coefficient")
    a.legend(fontsize=8)
    for ax in (a, b):
        ax.grid(alpha=0.3)
    from .plots import _finish  # plots imports the scenarios, which import this module

    return _finish(fig, out / "operating_points_turbine.png")


def plot_operating_points(points: list[dict], out: Path) -> list[Path]:
    """Figures 5-9 to 5-11 alone: operating points (`spool turbo points --json` results) on the shipped maps."""
    out.mkdir(parents=True, exist_ok=True)
    cm = load_map(ROOT / "fmu-engine" / "resources" / "compressor_map.json")
    tm = load_map(ROOT / "fmu-engine" / "resources" / "turbine_map.json")
    x, c0, phi, eta = _arrays(cm)
    er, c0t, phit, etat = _arrays(tm)
    return [_overlay_compressor(cm, x, c0, phi, eta, _pressure_ratio(cm, x, c0), points, out),
            _overlay_turbine(er, c0t, phit, etat, points, out)]


def plot(maps: list[Path], out: Path, diameter: float | None = None, points: list[Path] | None = None,
         table_5_1: bool = False) -> list[Path]:
    """Draw every map in `maps` (compressor and/or turbine JSON) into `out`; overlay points."""
    out.mkdir(parents=True, exist_ok=True)
    pts = []
    for p in points or []:
        try:
            pts.append(json.loads(Path(p).read_text()))
        except (OSError, ValueError) as e:
            raise TurboError(f"cannot read points {p}: {e}") from e
    if table_5_1:
        study = table_5_1_points()
        (out / "table_5_1_points.json").write_text(json.dumps(study, indent=1))
        pts.append(study)
    if not maps:
        maps = [ROOT / "fmu-engine" / "resources" / "compressor_map.json",
                ROOT / "fmu-engine" / "resources" / "turbine_map.json"]
    files = []
    for mp in maps:
        m = load_map(mp)
        if m["kind"] == "compressor_map":
            files += plot_compressor(m, out, diameter, pts)
        else:
            files += plot_turbine(m, out, diameter, pts)
    return files


# ---------------------------------------------------------------------- CLI

def _normalize_epilog() -> str:
    """The CSV columns and units (the Rust tool's text) and the example data set with its commands."""
    try:
        columns = CSV_COLUMNS.read_text()
    except OSError:
        columns = f"(the column list, {CSV_COLUMNS}, is missing from this installation)\n"
    c, t = EXAMPLES / "compressor_example.csv", EXAMPLES / "turbine_example.csv"
    return (f"{columns}\n"
            "Example (synthetic data made from the generic maps' fitted forms, not a measurement;\n"
            f"{EXAMPLES / 'README.md'}):\n"
            f"  spool turbo normalize --compressor {c} --diameter 0.189 --t-ref 298 --p-ref 100\n"
            f"  spool turbo normalize --turbine {t} --diameter 0.177\n"
            "Without --out the map goes to stdout and the fit report (residuals, the row of the\n"
            "largest) to stderr; with --out the report goes to stdout.")


def add_turbo_parser(subparsers) -> argparse.ArgumentParser:
    """Add `turbo` with its subcommands to an argparse subparsers object."""
    turbo = subparsers.add_parser("turbo", help="turbocharger maps of chapter 5: normalize, size, points, plot",
                                  description="Turbocharger map toolkit (dissertation chapter 5, SPEC section 6).")
    sub = turbo.add_subparsers(dest="turbo_command", required=True, metavar="{normalize,size,points,plot}")

    n = sub.add_parser("normalize", help="manufacturer data (CSV) -> non-dimensional JSON map",
                       description="Fit, extrapolate and tabulate manufacturer-style data (corrected speed,\n"
                                   "pressure ratio, corrected mass flow, efficiency) into the map the engine FMUs read.",
                       epilog=_normalize_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter)
    which = n.add_mutually_exclusive_group(required=True)
    which.add_argument("--compressor", metavar="DATA.csv", help="compressor speed lines (columns below)")
    which.add_argument("--turbine", metavar="DATA.csv", help="turbine speed lines (columns below)")
    n.add_argument("--diameter", required=True, metavar="D", help="wheel diameter, m (eqs. 51-55)")
    n.add_argument("--out", metavar="MAP.json", help="write the map here (default: print it)")
    for o, h in (("t-ref", "reference temperature, K, of referred data (a [rpm] or [kg/s] column)"),
                 ("p-ref", "reference pressure, kPa, of referred data (a [kg/s] column)"),
                 ("surge-index", "P_idx of each speed line's last point (default 58/59)"),
                 ("efficiency-floor", "efficiency floor (default 0.2 compressor, 0.1 turbine)"),
                 ("tolerance", "interpolation tolerance as a fraction of the fit (default 0.01)")):
        n.add_argument(f"--{o}", help=h, metavar={"t-ref": "K", "p-ref": "KPA"}.get(o))

    for name, help_ in (("size", "compressor and turbine wheel diameters for an engine (eqs. 56-65)"),
                        ("points", "steady operating points of a DieselEngine on the maps (section 5.3)")):
        s = sub.add_parser(name, help=help_, description=help_)
        s.add_argument("--power-kw", required=(name == "size"), metavar="W",
                       help="engine brake power at the design point, kW")
        s.add_argument("--displacement-l", required=(name == "size"), metavar="V",
                       help="engine displacement (all cylinders), litres")
        for o, h in SIZE_OPTIONS:
            s.add_argument(f"--{o}", help=h)
        s.add_argument("--json", action="store_true", help="print JSON")
        if name == "size":
            s.add_argument("--fmu-params", metavar="FILE",
                           help="write the DieselEngine start values that build this engine (turbo_sizing 1) "
                                "as JSON: for `spool run ... --params FILE` or fmpy's start_values")
        if name == "points":
            s.add_argument("--compressor-diameter", help="compressor wheel diameter, m (default: sized)")
            s.add_argument("--turbine-diameter", help="turbine wheel diameter, m (default: sized)")
            s.add_argument("--loads", help="loads, percent of --power-kw, comma-separated (default 20,40,60,80,100)")
            s.add_argument("--label", help="name of the engine in the output")
            s.add_argument("--table-5-1", action="store_true",
                           help="the four gensets of Table 5-1, sized with the plant's own assumptions")

    p = sub.add_parser("plot", help="draw maps (Figures 8-1 to 8-4) and operating points (Figures 5-9 to 5-11)",
                       description="Draw compressor and/or turbine maps in both formats of Figures 8-1 to 8-4 and "
                                   "the classical map for a diameter; overlay operating points.")
    p.add_argument("maps", nargs="*", type=Path, metavar="MAP.json", help="map files (default: the shipped maps)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR")
    p.add_argument("--diameter", type=float, help="wheel diameter of the classical map, m "
                                                  "(default: the map's fit diameter, else 189 / 177 mm)")
    p.add_argument("--points", type=Path, action="append", metavar="POINTS.json",
                   help="output of `spool turbo points --json` (repeatable)")
    p.add_argument("--table-5-1", action="store_true", help="overlay the section 5.3 study (Figures 5-9 to 5-11)")
    return turbo


def _passthrough(args, names: list[str]) -> list[str]:
    out = []
    for name in names:
        v = getattr(args, name.replace("-", "_"), None)
        if v is True:
            out.append(f"--{name}")
        elif v not in (None, False):
            out += [f"--{name}", str(v)]
    return out


def run_turbo(args) -> int:
    """Run a parsed `spool turbo ...` command; returns the exit status."""
    try:
        cmd = args.turbo_command
        if cmd == "normalize":
            a = ["normalize"] + _passthrough(args, ["compressor", "turbine", "diameter", "out", "t-ref", "p-ref",
                                                    "surge-index", "efficiency-floor", "tolerance"])
            sys.stdout.write(call(a))
        elif cmd in ("size", "points"):
            names = ["power-kw", "displacement-l"] + [o for o, _ in SIZE_OPTIONS] + ["json"]
            if cmd == "points":
                names += ["compressor-diameter", "turbine-diameter", "loads", "label", "table-5-1"]
            else:
                names += ["fmu-params"]
            sys.stdout.write(call([cmd] + _passthrough(args, names)))
        elif cmd == "plot":
            files = plot(args.maps, args.out, args.diameter, args.points, args.table_5_1)
            for f in files:
                print(f)
        return 0
    except TurboError as e:
        print(f"spool turbo: error: {e}", file=sys.stderr)
        return 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="spool")
    add_turbo_parser(parser.add_subparsers(dest="command", required=True))
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] != ["turbo"]:
        argv.insert(0, "turbo")  # `python -m spool.turbo size ...` as well as `... turbo size ...`
    args = parser.parse_args(argv)
    return run_turbo(args)


if __name__ == "__main__":
    sys.exit(main())
