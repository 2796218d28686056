"""spool.metrics on synthetic traces whose answers are known in closed form."""

import math

import numpy as np
import pytest

from spool import metrics
from spool.units import frequency_hz, rpm_to_rads

CMD = rpm_to_rads(1800.0)


def dip_trace(depth=0.05, tau=0.5, t0=2.0, t_end=20.0, dt=0.001):
    """Speed that drops by `depth` at t0 and recovers as exp(-(t - t0) / tau)."""
    t = np.arange(0.0, t_end + dt / 2, dt)
    speed = np.where(t < t0, CMD, CMD * (1 - depth * np.exp(-(t - t0) / tau)))
    return t, speed


def test_deviation_is_signed_underspeed_in_percent():
    assert metrics.speed_deviation_pct(0.95 * CMD, CMD) == pytest.approx(5.0)
    assert metrics.speed_deviation_pct(1.02 * CMD, CMD) == pytest.approx(-2.0)
    t, speed = dip_trace(depth=0.05)
    assert metrics.max_speed_deviation_pct(speed, CMD) == pytest.approx(5.0)
    assert metrics.max_overspeed_pct(speed, CMD) == pytest.approx(0.0, abs=1e-12)


def test_recovery_time_of_an_exponential_recovery():
    # back within 1 % when 5 exp(-x / tau) = 1: x = tau ln 5
    t, speed = dip_trace(depth=0.05, tau=0.5)
    rec = metrics.recovery_time_s(t, speed, CMD, t_event=2.0)
    assert rec == pytest.approx(0.5 * math.log(5.0), abs=1e-6)


def test_recovery_is_interpolated_between_samples():
    t, speed = dip_trace(depth=0.05, tau=0.5, dt=0.01)
    rec = metrics.recovery_time_s(t, speed, CMD, t_event=2.0)
    assert rec == pytest.approx(0.5 * math.log(5.0), abs=2e-4)  # grid is 10 ms


def test_recovery_counts_the_last_exit_from_the_band():
    t, speed = dip_trace(depth=0.05, tau=0.5)
    second = (t >= 6.0) & (t < 8.0)
    speed = np.where(second, 0.98 * CMD, speed)  # a second excursion: recovered "for good" only at 8 s
    assert metrics.recovery_time_s(t, speed, CMD, t_event=2.0) == pytest.approx(6.0, abs=1e-3)


def test_overshoot_outside_the_band_delays_recovery():
    t, speed = dip_trace(depth=0.05, tau=0.5)
    speed = np.where((t >= 4.0) & (t < 5.0), 1.015 * CMD, speed)
    assert metrics.recovery_time_s(t, speed, CMD, t_event=2.0) == pytest.approx(3.0, abs=1e-3)
    assert metrics.max_overspeed_pct(speed, CMD) == pytest.approx(1.5)


def test_no_excursion_means_zero_and_no_recovery_means_none():
    t = np.linspace(0, 10, 1001)
    assert metrics.recovery_time_s(t, np.full_like(t, 0.995 * CMD), CMD, 2.0) == 0.0
    falling = CMD * (1 - 0.01 * t)  # leaves the band at 1 s, never comes back
    assert metrics.recovery_time_s(t, falling, CMD, 2.0) is None


def test_a_speed_that_hunts_has_not_recovered():
    """A limit cycle of +-1.2 % whose run ends while the speed is inside the band is no recovery:
    it has been back for a moment, not for a quarter of the time it was out (the gas engine's
    former hunting read as 'recovery 9.99 s')."""
    t = np.linspace(0.0, 62.0, 6201)
    speed = np.where(t < 2.0, CMD, CMD * (1 - 0.012 * np.sin(2 * np.pi * (t - 2.0) / 7.0)))
    assert np.abs(metrics.speed_deviation_pct(speed[-1], CMD)) < 1.0  # inside the band at the end
    assert metrics.recovery_time_s(t, speed, CMD, 2.0) is None
    s = metrics.speed_summary(t, speed, CMD, 2.0)
    assert s["recovery_time_s"] is None and s["settled"] is False
    # the same dip decaying instead stays back and shows a recovery
    t2, settled = dip_trace(depth=0.05, tau=0.5, t_end=20.0)
    assert metrics.speed_summary(t2, settled, CMD, 2.0)["settled"] is True


def test_a_recovery_the_run_ends_on_is_not_shown():
    """Back in the band 1 s before the end: the run does not show a recovery."""
    t, speed = dip_trace(depth=0.05, tau=3.0, t_end=2.0 + 3.0 * math.log(5.0) + 1.0)
    assert metrics.recovery_time_s(t, speed, CMD, 2.0) is None


def test_excursions_before_the_event_do_not_count():
    t, speed = dip_trace(depth=0.05, tau=0.5, t0=2.0)
    speed = np.where(t < 1.0, 0.9 * CMD, speed)
    assert metrics.recovery_time_s(t, speed, CMD, t_event=2.0) == pytest.approx(0.5 * math.log(5), abs=1e-6)


def test_commanded_speed_may_vary():
    t = np.linspace(0, 10, 10001)
    cmd = np.where(t < 2.0, CMD, 1.1 * CMD)  # setpoint step up at 2 s, engine follows with tau 0.5
    speed = np.where(t < 2.0, CMD, CMD * (1.1 - 0.1 * np.exp(-(t - 2.0) / 0.5)))
    dev0 = 100 * (0.1 / 1.1)
    assert metrics.max_speed_deviation_pct(speed, cmd) == pytest.approx(dev0, rel=1e-3)
    # back within 1 % of 1.1 CMD when 0.1 exp(-x/0.5) = 0.011
    assert metrics.recovery_time_s(t, speed, cmd, 2.0) == pytest.approx(0.5 * math.log(0.1 / 0.011), abs=1e-3)


def test_speed_summary_fields_and_stall():
    t, speed = dip_trace()
    s = metrics.speed_summary(t, speed, CMD, 2.0)
    assert set(s) >= {"max_speed_deviation_pct", "recovery_time_s", "min_speed_rpm", "stalled"}
    assert s["min_speed_rpm"] == pytest.approx(1800 * 0.95)
    assert s["stalled"] is False
    stalled = metrics.speed_summary(t, speed, CMD, 2.0, stalled=True)
    assert stalled["recovery_time_s"] is None and stalled["stalled"] is True


def test_frequency_of_a_four_pole_generator():
    assert frequency_hz(1800.0) == pytest.approx(60.0)
    assert frequency_hz(1500.0) == pytest.approx(50.0)
    t, speed = dip_trace(depth=0.04)
    f = metrics.frequency_summary(t, speed, CMD, 2.0)
    assert f["rated_frequency_hz"] == pytest.approx(60.0)
    assert f["frequency_nadir_hz"] == pytest.approx(60.0 * 0.96)
    assert f["frequency_dip_pct"] == pytest.approx(4.0)
    assert f["frequency_recovery_time_s"] == pytest.approx(0.5 * math.log(4.0), abs=1e-6)


def test_the_class_reports_its_own_band_and_recovery():
    """'recovery 5.10 s, G2' is no contradiction: the class is judged on its band (G2: +-1.5 %), the
    recovery time on +-1 %; the summary gives both."""
    t, speed = dip_trace(depth=0.04)
    f = metrics.frequency_summary(t, speed, CMD, 2.0)
    cls = next(c for c in metrics.ISO8528_CLASSES if c.name == f["iso8528_class"])
    assert f["iso8528_band_pct"] == cls.band_pct
    assert f["iso8528_recovery_time_s"] == pytest.approx(
        metrics.recovery_time_s(t, frequency_hz(speed * 30 / math.pi), 60.0, 2.0, band_pct=cls.band_pct))
    assert f["iso8528_recovery_time_s"] <= cls.recovery_s
    none = metrics.frequency_summary(t, speed, CMD, 2.0, stalled=True)
    assert none["iso8528_class"] is None and none["iso8528_band_pct"] is None and none["iso8528_recovery_time_s"] is None


@pytest.mark.parametrize("depth, tau, expected", [
    (0.05, 0.3, "G3"),   # 5 % dip, back in 0.5 % after 0.3 ln 10 = 0.69 s
    (0.08, 0.5, "G2"),   # 8 % dip: beyond G3's 7 %
    (0.12, 1.0, "G1"),   # 12 %: beyond G2's 10 %; in the 2.5 % band after ln(12 / 2.5) = 1.6 s
    (0.05, 5.0, "G1"),   # small dip but slow: 1.5 % band after 5 ln(5 / 1.5) = 6.0 s > 5 s
    (0.20, 0.5, None),   # 20 %: no class
])
def test_iso8528_class(depth, tau, expected):
    t, speed = dip_trace(depth=depth, tau=tau, t_end=30.0)
    f = frequency_hz(speed * 30 / math.pi)
    assert metrics.iso8528_class(t, f, 60.0, 2.0) == expected


def test_iso8528_class_none_when_stalled_or_not_recovered():
    t, speed = dip_trace(depth=0.05, tau=0.3)
    f = frequency_hz(speed * 30 / math.pi)
    assert metrics.iso8528_class(t, f, 60.0, 2.0, stalled=True) is None
    assert metrics.iso8528_class(t, np.where(t > 2, 58.0, 60.0), 60.0, 2.0) is None


def test_bad_arrays_are_refused():
    with pytest.raises(ValueError):
        metrics.recovery_time_s([0, 1], [1, 2, 3], 1.0, 0.0)
