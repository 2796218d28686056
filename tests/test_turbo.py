"""`spool turbo ...` (SPEC section 6, issue 6): the chapter 5 toolkit as a user runs it.

Runs the command as `spool turbo ...` when the `spool` command has the `turbo`
subcommand, else as `python -m spool.turbo ...` (the same parser and code).
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
RES = ROOT / "fmu-engine" / "resources"
VENV_SPOOL = ROOT / ".venv" / "bin" / "spool"
RPM = math.pi / 30.0
AIR = (1011.0 / (1011.0 - 287.0), 287.0)  # gamma, R (modeling notes)
EXH = (1332.0 / (1332.0 - 286.0), 286.0)


def _spool_cmd() -> list[str]:
    exe = str(VENV_SPOOL) if VENV_SPOOL.exists() else shutil.which("spool")
    if exe:
        r = subprocess.run([exe, "turbo", "--help"], capture_output=True, text=True)
        if r.returncode == 0:
            return [exe, "turbo"]
    return [sys.executable, "-m", "spool.turbo"]


CMD = _spool_cmd()


def turbo(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CMD, *map(str, args)], capture_output=True, text=True, cwd=ROOT, timeout=900)


def _map(name: str) -> dict:
    return json.loads((RES / name).read_text())


def compressor_csv(d: float) -> str:
    """Data generated from the generic map at diameter d (eqs. 49-52), as in the Rust test."""
    m = _map("compressor_map.json")
    x = np.array(m["p_idx"]["values"])
    c0 = np.array(m["c0"]["values"])
    phi = np.array(m["flow_coefficient"]["values"])
    eta = np.array(m["efficiency"]["values"])
    prs = np.array(m["surge_line"]["pr_surge"]["values"])
    g, r = AIR
    rows = ["corrected_speed,pressure_ratio,corrected_mass_flow,efficiency"]
    n = len(c0)
    for j in list(range(6, n, 6)) + [n - 1]:
        for i in list(range(4, 58, 4)) + [58]:
            rows.append(f"{c0[j] * math.sqrt(g * r) / (RPM * d):.6f},{1 + x[i] * (prs[j] - 1):.8f},"
                        f"{phi[i, j] * d * d / math.sqrt(r):.8e},{eta[i, j]:.6f}")
    return "\n".join(rows) + "\n"


def bilinear(xs, ys, z, x, y):
    i = int(np.clip(np.searchsorted(xs, x, side="right") - 1, 0, len(xs) - 2))
    j = int(np.clip(np.searchsorted(ys, y, side="right") - 1, 0, len(ys) - 2))
    u = np.clip((x - xs[i]) / (xs[i + 1] - xs[i]), 0, 1)
    v = np.clip((y - ys[j]) / (ys[j + 1] - ys[j]), 0, 1)
    a = z[i, j] + v * (z[i, j + 1] - z[i, j])
    b = z[i + 1, j] + v * (z[i + 1, j + 1] - z[i + 1, j])
    return a + u * (b - a)


def test_size_prints_the_two_diameters():
    r = turbo("size", "--power-kw", 1470, "--displacement-l", 50.3, "--json")
    assert r.returncode == 0, r.stderr
    v = json.loads(r.stdout)
    assert set(v) >= {"compressor_diameter_m", "turbine_diameter_m"}
    assert 0.1 < v["compressor_diameter_m"] < 0.3 and 0.1 < v["turbine_diameter_m"] < 0.4
    # text form names the equations; a bad option is named
    r = turbo("size", "--power-kw", 1470, "--displacement-l", 50.3, "--afr", 22)
    assert r.returncode == 0 and "eq. 59" in r.stdout
    r = turbo("size", "--power-kw", 1470, "--displacement-l", 50.3, "--afr", "nan")
    assert r.returncode != 0 and "--afr" in r.stderr
    r = turbo("size", "--power-kw", 1470, "--displacement-l", 5)
    assert r.returncode != 0 and "pressure ratio" in r.stderr


def test_normalize_round_trip_within_1_percent(tmp_path):
    csv = tmp_path / "compressor_189mm.csv"
    csv.write_text(compressor_csv(0.189))
    out = tmp_path / "map.json"
    r = turbo("normalize", "--compressor", csv, "--diameter", 0.189, "--out", out)
    assert r.returncode == 0, r.stderr
    assert "flow coeff." in r.stdout and "interpolation within" in r.stdout
    new = json.loads(out.read_text())
    ref = _map("compressor_map.json")
    assert new["fit"]["residuals"]["flow_coefficient"]["max_abs"] < 1e-3
    xs, cs = np.array(new["p_idx"]["values"]), np.array(new["c0"]["values"])
    zn = {k: np.array(new[k]["values"]) for k in ("flow_coefficient", "efficiency")}
    for k in zn:
        zr = np.array(ref[k]["values"])
        scale = np.abs(zr).max()
        worst = 0.0
        for i, x in enumerate(ref["p_idx"]["values"][:-1]):
            for j, c in enumerate(ref["c0"]["values"]):
                e = abs(bilinear(xs, cs, zn[k], x, c) - zr[i, j]) / max(abs(zr[i, j]), 0.1 * scale)
                worst = max(worst, e)
        assert worst < 0.01, (k, worst)
    # the scaling laws: the same map from data at twice the diameter
    csv2 = tmp_path / "compressor_378mm.csv"
    csv2.write_text(compressor_csv(0.378))
    a = np.loadtxt(csv, delimiter=",", skiprows=1)
    b = np.loadtxt(csv2, delimiter=",", skiprows=1)
    assert np.allclose(b[:, 2] / a[:, 2], 4.0, rtol=1e-6)  # mass flow with D^2
    assert np.allclose(b[:, 0] / a[:, 0], 0.5, rtol=1e-6)  # speed with 1/D
    out2 = tmp_path / "map2.json"
    assert turbo("normalize", "--compressor", csv2, "--diameter", 0.378, "--out", out2).returncode == 0
    z2 = np.array(json.loads(out2.read_text())["flow_coefficient"]["values"])
    assert np.allclose(z2, zn["flow_coefficient"], atol=2e-6)


@pytest.mark.parametrize("case,needle", [
    ("missing", "missing column for the efficiency"),
    ("nan", "row 5 (line 6)"),
    ("monotonic", "row 7 (line 8)"),
])
def test_malformed_csv_errors_name_the_row(tmp_path, case, needle):
    lines = compressor_csv(0.189).splitlines()
    if case == "missing":
        lines[0] = lines[0].replace("efficiency", "eff")
    elif case == "nan":
        f = lines[5].split(",")
        f[1] = "NaN"
        lines[5] = ",".join(f)
    else:
        f6, f7 = lines[6].split(","), lines[7].split(",")
        f7[2] = f"{float(f6[2]) * 1.05:.8e}"
        lines[7] = ",".join(f7)
    p = tmp_path / f"{case}.csv"
    p.write_text("\n".join(lines) + "\n")
    r = turbo("normalize", "--compressor", p, "--diameter", 0.189)
    assert r.returncode != 0
    assert needle in r.stderr, r.stderr
    assert str(p) in r.stderr


def test_plot_maps_in_both_formats(tmp_path):
    r = turbo("plot", RES / "compressor_map.json", RES / "turbine_map.json", "--out", tmp_path)
    assert r.returncode == 0, r.stderr
    for f in ("compressor_flow", "compressor_efficiency", "compressor_classical",
              "turbine_flow", "turbine_efficiency", "turbine_classical"):
        assert (tmp_path / f"{f}.png").stat().st_size > 10_000, f


def test_section_5_3_four_gensets_on_the_same_points(tmp_path):
    """Size the Table 5-1 gensets, simulate 20-100 % load, plot Figures 5-9 to 5-11, and check
    that at each load the engines sit at nearly the same point of the normalized maps."""
    r = turbo("plot", "--table-5-1", "--out", tmp_path)
    assert r.returncode == 0, r.stderr
    for f in ("operating_points_compressor", "operating_points_turbine"):
        assert (tmp_path / f"{f}.png").stat().st_size > 10_000
    study = json.loads((tmp_path / "table_5_1_points.json").read_text())
    eng = study["engines"]
    assert len(eng) == 4
    q = {
        "p_idx": lambda p: p["compressor"]["p_idx"],
        "c0_C": lambda p: p["compressor"]["c0"],
        "phi_C": lambda p: p["compressor"]["flow_coefficient"],
        "ER": lambda p: p["turbine"]["expansion_ratio"],
        "c0_T": lambda p: p["turbine"]["c0"],
    }
    for name, get in q.items():
        v = np.array([[get(p) for p in e["points"]] for e in eng])  # engine x load
        spread = (v.max(axis=0) - v.min(axis=0)).max()
        dense = (v[[0, 2, 3]].max(axis=0) - v[[0, 2, 3]].min(axis=0)).max()
        travel = v[:, -1].mean() - v[:, 0].mean()
        if name == "p_idx":
            # 5 % of the index range (engine 2, at 19.5 bar BMEP, sets the spread: 0.051 with the
            # turbine map whose throttling fades over the rotor's centrifugal head)
            assert spread < 0.055 and dense < 0.03, (name, spread, dense)
        else:
            assert travel > 0 and spread < 0.6 * travel and dense < 0.2 * travel, (name, spread, dense, travel)


EXAMPLES = ROOT / "turbo-tool" / "examples"
EXAMPLE_ARGS = {
    "compressor": ["--compressor", EXAMPLES / "compressor_example.csv", "--diameter", 0.189, "--t-ref", 298,
                   "--p-ref", 100],
    "turbine": ["--turbine", EXAMPLES / "turbine_example.csv", "--diameter", 0.177],
}


def _span_error(new: dict, ref: dict, rows: str, row_span, c_span) -> dict:
    """Largest difference of map `new` from `ref` at ref's nodes inside the data's span (there ref
    holds the fitted forms' values): flow relative to max(|ref|, 10 % of its largest value),
    efficiency absolute."""
    xs, cs = np.array(ref[rows]["values"]), np.array(ref["c0"]["values"])
    inside = [(i, j) for i, x in enumerate(xs) if row_span[0] <= x <= row_span[1]
              for j, c in enumerate(cs) if c_span[0] <= c <= c_span[1]]
    out = {}
    for k in ("flow_coefficient", "efficiency"):
        zr, zn = np.array(ref[k]["values"]), np.array(new[k]["values"])
        scale = np.abs(zr).max() if k == "flow_coefficient" else 0.0
        out[k] = max(abs(bilinear(np.array(new[rows]["values"]), np.array(new["c0"]["values"]), zn, xs[i], cs[j])
                         - zr[i, j]) / max(abs(zr[i, j]) if scale else 1.0, 0.1 * scale) for i, j in inside)
    return out


@pytest.mark.parametrize("device", ["compressor", "turbine"])
def test_example_data_normalize_back_to_the_generic_map(tmp_path, device):
    """The shipped synthetic examples were made from the generic maps' fitted forms: normalized, they
    give back the shipped map over the data's span (both tables interpolate within 1 %)."""
    out = tmp_path / "map.json"
    r = turbo("normalize", *EXAMPLE_ARGS[device], "--out", out)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and "interpolation within" in r.stdout
    new = json.loads(out.read_text())
    assert new["fit"]["speed_lines"] == 5
    # the span: the lowest speed line (4 comment lines and the header above it) to the top one,
    # the map's last c0
    speed = np.genfromtxt(EXAMPLE_ARGS[device][1], delimiter=",", skip_header=5)[:, 0].min()
    n_corr = speed / math.sqrt(298.0) if device == "compressor" else speed  # referred rpm, or rpm/sqrt(K)
    g, rgas = AIR if device == "compressor" else EXH
    c_lo = RPM * n_corr * new["fit"]["diameter_m"] / math.sqrt(g * rgas)  # eqs. 52, 55
    c0 = new["c0"]["values"]
    if device == "compressor":
        err = _span_error(new, _map("compressor_map.json"), "p_idx", (0.1, 58 / 59), (c_lo, c0[-1]))
    else:
        err = _span_error(new, _map("turbine_map.json"), "expansion_ratio", (1.2, 4.0), (c_lo, c0[-1]))
    # the tool's own interpolation tolerance is 1 %; the data's efficiency is rounded to 0.001
    assert err["flow_coefficient"] < 0.01 and err["efficiency"] < 0.005, err


def _damage(rows: list[str], case: str) -> None:
    """One damage of the compressor example (rows[0] the header, rows[k] data row k)."""
    if case == "negative flow":
        f = rows[3].split(",")
        rows[3] = ",".join([f[0], f[1], "-" + f[2], f[3]])
    elif case == "one-point line":
        rows[10] = rows[10].replace("24000", "24500", 1)
    else:
        rows[0] = rows[0].replace("efficiency [%]", "eff [%]")


@pytest.mark.parametrize("case,needles", [
    ("negative flow", ["row 3 (line 8)", "corrected mass flow (column 3, `corrected_mass_flow`)", "expected above 0"]),
    ("one-point line", ["row 10 (line 15)", "has 1 point(s)", "at least 3"]),
    ("missing column", ["header (line 5)", "missing column for the efficiency", "--help"]),
])
def test_damaged_example_names_the_row_and_the_range(tmp_path, case, needles):
    text = (EXAMPLES / "compressor_example.csv").read_text().splitlines()
    comments = [line for line in text if line.startswith("#")]
    rows = [line for line in text if not line.startswith("#")]
    _damage(rows, case)
    p = tmp_path / "damaged.csv"
    p.write_text("\n".join(comments + rows) + "\n")
    r = turbo("normalize", "--compressor", p, *EXAMPLE_ARGS["compressor"][2:])
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.startswith("spool turbo: error: ") and str(p) in r.stderr, r.stderr
    for n in needles:
        assert n in r.stderr, (n, r.stderr)


def test_help_lists_the_columns_units_and_example():
    r = turbo("normalize", "--help")
    assert r.returncode == 0
    for s in ("corrected_speed", "[rpm/sqrt(K)]", "pressure_ratio", "expansion_ratio", "corrected_mass_flow",
              "[kg*sqrt(K)/(s*Pa)]", "[kg/s]", "efficiency", "[%]", "--t-ref (K)", "--p-ref (kPa)",
              "compressor_example.csv", "turbine_example.csv", "synthetic"):
        assert s in r.stdout, s
    r = turbo("size", "--help")
    assert r.returncode == 0 and "brake power at the design point, kW" in r.stdout and "litres" in r.stdout
