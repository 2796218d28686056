"""SPEC section 5 item 3: the Table 2-3 ramps on SimplifiedDiesel, through `spool run simplified-ramp`.

Three 20 % torque ramps at 833 lb-ft/s and 1800 rpm (700 -> 2200, 2200 -> 3700,
3700 -> 5200 lb-ft); each must land within 0.5 percentage points of the
simplified-model speed deviation and within 0.5 s of its recovery time.
"""

from __future__ import annotations

import pytest

from exercise import DIST
from spool.scenarios import run_scenario

#: Table 2-3, simplified-model columns: (from lb-ft, to lb-ft, deviation %, recovery s).
TABLE_2_3 = ((700, 2200, 3.3, 3.85), (2200, 3700, 3.1, 3.62), (3700, 5200, 3.9, 3.53))


@pytest.fixture(scope="module")
def default_run(request):
    path = DIST / "SimplifiedDiesel.fmu"
    if not path.is_file():
        pytest.fail(f"{path} is missing: `make fmus` must build it")
    return run_scenario("simplified-ramp", {"fmu": str(path)})


def test_default_is_the_three_table_ramps(default_run):
    cases = default_run.summary["cases"]
    assert [(c["from_lbft"], c["to_lbft"]) for c in cases] == [(a, b) for a, b, _, _ in TABLE_2_3]
    assert all(c["rpm"] == 1800 and c["rate_lbft_s"] == 833 for c in cases)


@pytest.mark.parametrize("i", range(3), ids=[f"{a}-{b}lbft" for a, b, _, _ in TABLE_2_3])
def test_table_2_3_ramp(default_run, i):
    a, b, dev_ref, rec_ref = TABLE_2_3[i]
    s = default_run.summary["cases"][i]
    assert not s["stalled"]
    got = f"deviation {s['max_speed_deviation_pct']:.2f} % (Table 2-3: {dev_ref} %), " \
          f"recovery {s['recovery_time_s']} s (Table 2-3: {rec_ref} s)"
    assert s["recovery_time_s"] is not None, got
    assert abs(s["max_speed_deviation_pct"] - dev_ref) <= 0.5, got
    assert abs(s["recovery_time_s"] - rec_ref) <= 0.5, got
