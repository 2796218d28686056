"""Unit conversions between the FMUs' SI interface and the units engineers read.

The FMUs speak SI only (rad/s, N.m, Pa, W); the dissertation, the CLI options
and the plots speak rpm, lb-ft, bar, psi, kW. Every conversion goes through
these constants so that no module carries its own copy of a factor.
"""

from __future__ import annotations

import math

#: N.m in one lbf.ft (0.3048 m x 4.4482216152605 N).
NM_PER_LBFT = 1.3558179483314004
#: rad/s in one rpm.
RADS_PER_RPM = 2.0 * math.pi / 60.0
#: Pa in one bar.
PA_PER_BAR = 1.0e5
#: Pa in one psi.
PA_PER_PSI = 6894.757293168361
#: W in one kW.
W_PER_KW = 1.0e3
#: W in one mechanical horsepower (550 ft.lbf/s).
W_PER_HP = 745.6998715822702
#: m3 in one US gallon.
M3_PER_GALLON = 3.785411784e-3
#: gal/min in one m3/s.
GPM_PER_M3S = 60.0 / M3_PER_GALLON
#: m3 in one oil barrel (42 US gallons), the frac industry's unit of rate (bbl/min).
M3_PER_BBL = 42.0 * M3_PER_GALLON
#: bbl/min in one m3/s.
BBL_MIN_PER_M3S = 60.0 / M3_PER_BBL


def lbft_to_nm(x):
    return x * NM_PER_LBFT


def nm_to_lbft(x):
    return x / NM_PER_LBFT


def rpm_to_rads(x):
    return x * RADS_PER_RPM


def rads_to_rpm(x):
    return x / RADS_PER_RPM


def frequency_hz(rpm, pole_pairs: int = 2):
    """Electrical frequency of a synchronous generator turning at `rpm`.

    f = rpm * pole_pairs / 60; a 4-pole machine (2 pole pairs) gives 60 Hz at
    1800 rpm and 50 Hz at 1500 rpm, i.e. f = rpm / 30.
    """
    return rpm * pole_pairs / 60.0
