"""Figures of merit computed from a recorded trace.

These are the numbers the dissertation's tables and the genset standards
report, computed the same way for every engine and scenario so that runs can be
compared (SPEC section 2):

* speed deviation: (commanded - actual) / commanded, in percent, maximised over
  the run (positive = underspeed, the dip after a load increase);
* recovery time: time from the start of the load event until the speed is back
  within 1 % of the commanded speed *for good* (Table 2-3's definition); 0 when
  it never left the band, ``None`` when it has not come back by the end of the
  run (or the engine stalled), and ``None`` too when the run does not show it
  staying back: the speed must then stay in the band to the end for at least
  `DWELL_FRACTION` of the time it took to get there and at least
  `MIN_DWELL_S` (a speed that hunts in and out of the band, or a run that
  ends just after it came back, has not recovered; the summary's ``settled``
  says so);
* frequency nadir and dip of a generator driven by the engine, and the ISO
  8528-5 performance class the response reaches.

Everything here is pure numpy on arrays, so it is unit-tested on synthetic
traces without an FMU.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .units import frequency_hz, rads_to_rpm

#: Half-width of the band the speed must settle in for the recovery time, in %.
RECOVERY_BAND_PCT = 1.0

#: How long the speed must stay in the band after it came back for the run to
#: show a recovery: at least this many seconds, and at least this fraction of
#: the time it was out (a limit cycle of +-1.2 % and 7 s, the gas engine's
#: former hunting, spends about 2 s at a time inside +-1 %).
MIN_DWELL_S = 2.0
DWELL_FRACTION = 0.25


def _as_arrays(t, speed, commanded):
    t = np.asarray(t, dtype=float)
    speed = np.asarray(speed, dtype=float)
    commanded = np.broadcast_to(np.asarray(commanded, dtype=float), speed.shape)
    if t.shape != speed.shape or t.ndim != 1 or t.size == 0:
        raise ValueError("t and speed must be 1-D arrays of the same, non-zero length")
    return t, speed, commanded


def speed_deviation_pct(speed, commanded):
    """Signed speed deviation (commanded - actual) / commanded in % (underspeed > 0)."""
    speed = np.asarray(speed, dtype=float)
    commanded = np.asarray(commanded, dtype=float)
    return 100.0 * (commanded - speed) / commanded


def max_speed_deviation_pct(speed, commanded) -> float:
    """The SPEC's `max_speed_deviation_pct`: the largest underspeed over the run, in %."""
    return float(np.max(speed_deviation_pct(speed, commanded)))


def max_overspeed_pct(speed, commanded) -> float:
    """The largest overspeed (actual - commanded) / commanded over the run, in % (load rejection)."""
    return float(np.max(-speed_deviation_pct(speed, commanded)))


def recovery_time_s(t, speed, commanded, t_event: float, band_pct: float = RECOVERY_BAND_PCT):
    """Time from `t_event` until |speed - commanded| <= band for good, or None.

    The crossing into the band is interpolated linearly between the last sample
    outside the band and the next one, so the result does not snap to the
    communication grid. Returns 0.0 if the speed never left the band after
    `t_event`, and None if the last sample is still outside it, or if the
    speed has not stayed in the band since for `DWELL_FRACTION` of the time it
    took to get there and at least `MIN_DWELL_S` (a recovery the run does not
    show).
    """
    t, speed, commanded = _as_arrays(t, speed, commanded)
    dev = np.abs(speed_deviation_pct(speed, commanded))
    outside = (dev > band_pct) & (t >= t_event)
    if not outside.any():
        return 0.0
    k = int(np.flatnonzero(outside)[-1])
    if k == t.size - 1:
        return None
    d0, d1 = dev[k], dev[k + 1]
    frac = (d0 - band_pct) / (d0 - d1) if d0 != d1 else 1.0
    t_cross = t[k] + frac * (t[k + 1] - t[k])
    recovery = max(t_cross - t_event, 0.0)
    if t[-1] - t_cross < max(MIN_DWELL_S, DWELL_FRACTION * recovery):
        return None
    return float(recovery)


def running_mean(t, y, window_s: float):
    """The mean of `y` over `window_s` centred on each time, by the trapezoidal rule; NaN within half
    a window of either end, where no whole window is recorded. A pump's flow and a crankshaft's
    speed ripple at the plunger frequency: their mean over a pump revolution is what the fracturing
    job sees."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    area = np.concatenate(([0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))))
    lo, hi = t - window_s / 2, t + window_s / 2
    whole = (lo >= t[0]) & (hi <= t[-1])
    mean = (np.interp(hi, t, area) - np.interp(lo, t, area)) / window_s
    return np.where(whole, mean, np.nan)


def speed_summary(t, speed, commanded, t_event: float, stalled: bool = False) -> dict:
    """The SPEC summary fields of one run, from the speed trace (rad/s).

    `stalled` is the FMU's latched `stalled` output at the end of the run; a
    stalled engine has not recovered whatever its last samples say.
    """
    t, speed, commanded = _as_arrays(t, speed, commanded)
    recovery = None if stalled else recovery_time_s(t, speed, commanded, t_event)
    return {
        "max_speed_deviation_pct": max_speed_deviation_pct(speed, commanded),
        "recovery_time_s": recovery,
        # back in the band for good, as far as the run shows (see recovery_time_s)
        "settled": recovery is not None,
        "min_speed_rpm": float(rads_to_rpm(np.min(speed))),
        "stalled": bool(stalled),
        "max_overspeed_pct": max_overspeed_pct(speed, commanded),
        "final_speed_rpm": float(rads_to_rpm(speed[-1])),
        "commanded_speed_rpm": float(rads_to_rpm(commanded[-1])),
    }


def limit_summary(t, trace, t_event: float, stalled: bool) -> dict:
    """How the engine's own limits took part, from whichever outputs it has.

    ``smoke_limited_s`` (diesel: time the fuel was held at the smoke limit),
    ``throttle_saturated_s`` (gas: time the throttle was wide open),
    ``min_air_fuel_ratio`` after the event, and the ``regime`` of the run:
    ``stall``, ``smoke-limited`` or ``throttle-saturated`` (a limit bound and
    the engine recovered), or ``clear``.
    """
    t = np.asarray(t, dtype=float)
    dt = np.diff(t, prepend=t[0])
    after = t >= t_event
    out: dict = {}
    regime = "clear"
    if "air_fuel_ratio" in trace:
        out["min_air_fuel_ratio"] = float(np.min(np.asarray(trace["air_fuel_ratio"])[after]))
    if "throttle_position" in trace:
        wide_open = np.asarray(trace["throttle_position"]) >= 0.999
        out["throttle_saturated_s"] = float(np.sum(dt[wide_open & after]))
        if out["throttle_saturated_s"] > 0:
            regime = "throttle-saturated"
    if "smoke_limited" in trace:
        on = np.asarray(trace["smoke_limited"]) > 0.5
        out["smoke_limited_s"] = float(np.sum(dt[on & after]))
        if out["smoke_limited_s"] > 0:
            regime = "smoke-limited"
    out["regime"] = "stall" if stalled else regime
    return out


@dataclass(frozen=True)
class IsoClass:
    """One ISO 8528-5 performance class, as reprinted in manufacturers' documents.

    `band_pct` is read as the half-width of the steady-state frequency band the
    frequency has to re-enter within `recovery_s` (the standard's editions word
    this differently; check the edition a contract cites).
    """

    name: str
    dip_pct: float
    rise_pct: float
    recovery_s: float
    band_pct: float


#: Strictest first, so the first class met is the best one.
ISO8528_CLASSES = (
    IsoClass("G3", dip_pct=7.0, rise_pct=10.0, recovery_s=3.0, band_pct=0.5),
    IsoClass("G2", dip_pct=10.0, rise_pct=12.0, recovery_s=5.0, band_pct=1.5),
    IsoClass("G1", dip_pct=15.0, rise_pct=18.0, recovery_s=10.0, band_pct=2.5),
)


def iso8528_class(t, frequency, rated_frequency, t_event: float, stalled: bool = False):
    """The best ISO 8528-5 class (G3, G2, G1) the frequency response meets, or None.

    A class is met when the dip below and the rise above the rated frequency stay
    within its limits and the frequency is back in its band for good within its
    recovery time. The rise limit is the standard's one for a 100 % load
    rejection, applied to any load decrease (stricter than the standard for
    partial rejections).
    """
    if stalled:
        return None
    t, frequency, rated = _as_arrays(t, frequency, rated_frequency)
    dip = max_speed_deviation_pct(frequency, rated)
    rise = max_overspeed_pct(frequency, rated)
    for cls in ISO8528_CLASSES:
        rec = recovery_time_s(t, frequency, rated, t_event, band_pct=cls.band_pct)
        if dip <= cls.dip_pct and rise <= cls.rise_pct and rec is not None and rec <= cls.recovery_s:
            return cls.name
    return None


def frequency_summary(t, speed, commanded, t_event: float, stalled: bool = False, pole_pairs: int = 2) -> dict:
    """Generator frequency figures for a genset whose shaft turns at `speed` (rad/s).

    The frequency is rpm * pole_pairs / 60 (a 4-pole machine: 60 Hz at 1800
    rpm); the rated frequency is the one at the commanded speed, so the dip in %
    equals the speed deviation in %.
    """
    t, speed, commanded = _as_arrays(t, speed, commanded)
    f = frequency_hz(rads_to_rpm(speed), pole_pairs)
    f_rated = frequency_hz(rads_to_rpm(commanded), pole_pairs)
    cls = iso8528_class(t, f, f_rated, t_event, stalled)
    band = next((c.band_pct for c in ISO8528_CLASSES if c.name == cls), None)
    return {
        "rated_frequency_hz": float(f_rated[-1]),
        "frequency_nadir_hz": float(np.min(f)),
        "frequency_peak_hz": float(np.max(f)),
        "frequency_dip_pct": max_speed_deviation_pct(f, f_rated),
        "frequency_rise_pct": max_overspeed_pct(f, f_rated),
        "frequency_recovery_time_s": None if stalled else recovery_time_s(t, f, f_rated, t_event),
        "iso8528_class": cls,
        # the class is judged on its own band, not on the +-1 % band of recovery_time_s
        "iso8528_band_pct": band,
        "iso8528_recovery_time_s": None if band is None else recovery_time_s(t, f, f_rated, t_event, band_pct=band),
    }


#: Order of the classes, worst first: no class, G1, G2, G3.
ISO8528_RANK = {None: 0, **{c.name: len(ISO8528_CLASSES) - i for i, c in enumerate(ISO8528_CLASSES)}}


def class_rank(name: str | None) -> int:
    """0 for no class, 1 for G1, 2 for G2, 3 for G3: a bigger number is a better class."""
    return ISO8528_RANK[name or None]


def largest_step_per_class(steps, classes) -> dict:
    """For each class, the largest load step of a sweep that reaches it (or a better one), or None.

    A sweep whose classes are not monotonic in the step (a smaller step doing
    worse than a bigger one: an engine whose governor is slow at light load)
    is flagged by `steps_worse_than_bigger`, not hidden here.
    """
    pairs = [(float(s), c) for s, c in zip(steps, classes)]
    out = {}
    for cls in ISO8528_CLASSES:
        reached = [s for s, c in pairs if class_rank(c) >= class_rank(cls.name)]
        out[cls.name] = max(reached) if reached else None
    return out


def steps_worse_than_bigger(steps, classes) -> list[float]:
    """The steps of a sweep that get a worse class than some bigger step (physically suspicious)."""
    pairs = [(float(s), class_rank(c)) for s, c in zip(steps, classes)]
    return sorted(s for s, r in pairs if any(s2 > s and r2 > r for s2, r2 in pairs))
