"""`spool sensitivity` (issue 14): the table it writes is what direct runs at the perturbed values give,
and it refuses what cannot be perturbed before it starts."""

import csv

import pytest

from conftest import DIST
from spool.cli import main
from spool.scenarios import run_scenario

PARAMS = ("governor_kp", "boost_kp")
METRIC = "min_speed_rpm"


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    if not (DIST / "GasEngine.fmu").is_file():
        pytest.skip("GasEngine.fmu not built yet")
    out = tmp_path_factory.mktemp("sensitivity")
    rc = main(["sensitivity", "gas-ramp", "--params", ",".join(PARAMS), "--metric", METRIC, "--rel", "0.1",
               "--workers", "2", "--fmu", str(DIST), "--out", str(out)])
    assert rc == 0
    with open(out / "sensitivity.csv", newline="") as f:
        return out, {r["parameter"]: r for r in csv.DictReader(f)}


def test_each_row_is_the_direct_run_at_the_perturbed_value(table):
    out, rows = table
    assert set(rows) == set(PARAMS) and (out / "tornado.png").stat().st_size > 10_000
    nominal = run_scenario("gas-ramp", {"fmu": str(DIST)}).summary[METRIC]
    for name, row in rows.items():
        assert float(row[f"{METRIC}_nominal"]) == nominal
        for end, factor in (("low", 0.9), ("high", 1.1)):
            value = float(row["nominal"]) * factor
            assert float(row[end]) == pytest.approx(value, rel=1e-12)
            direct = run_scenario("gas-ramp", {"fmu": str(DIST), "param": [f"{name}={value!r}"]}).summary
            assert float(row[f"{METRIC}_{end}"]) == direct[METRIC], (name, end)
            assert row[f"stalled_{end}"] == str(direct["stalled"])
    # the wastegate controller's gain moves ramp A's dip more than the governor's does
    spread = {n: abs(float(r[f"{METRIC}_high"]) - float(r[f"{METRIC}_low"])) for n, r in rows.items()}
    assert spread["boost_kp"] > spread["governor_kp"] > 0.0


@pytest.mark.parametrize("args, says", [
    (["--params", "turbo_stages"], "only Real parameters"),
    (["--params", "no_such_parameter"], "has no parameter 'no_such_parameter'"),
    (["--params", "governor_kp", "--metric", "no_such_metric"], "has no 'no_such_metric'"),
    (["--params", "governor_kp", "--rel", "1.5"], "--rel must lie in (0, 1)"),
])
def test_what_cannot_be_perturbed_is_refused_with_its_reason(args, says, capsys, tmp_path):
    if not (DIST / "GasEngine.fmu").is_file():
        pytest.skip("GasEngine.fmu not built yet")
    argv = ["sensitivity", "gas-ramp", "--metric", METRIC, "--fmu", str(DIST), "--out", str(tmp_path)]
    rc = main(argv + args)
    assert rc == 1
    assert says in capsys.readouterr().err
