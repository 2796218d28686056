"""The frac master: an engine FMU driving FracDriveline through an upshift (dissertation section 4.3);
`spool.scenarios.frac` turns its run into `spool run frac-shift`.

The master couples two FMUs on `spool.cosim.run_coupled`: every
communication step it hands the engine's
``engine_speed`` to the driveline's ``engine_speed`` and the driveline's
``impeller_torque`` to the engine's ``load_torque`` (Jacobi: both FMUs step
from the outputs of the step before), and sets the engine's commanded speed
and the driveline's gear command from the shift schedule.

Schedule (Figures 4-16 to 4-18; times from ``frac_section_4_3`` of the
dissertation's data): the commanded speed is held, then ramped to 1950 rpm to
raise the pump rate; at 31.0 s the next gear is commanded (the converter
unlocks), at 31.5 s the new gear engages and the commanded speed is cut by the
ratio of the two gears, so that the pump speed before and after the shift is
the same; at 32.0 s the lock-up clutch closes.

Coupled steady start: the engine's steady state depends on its load torque and
the driveline's on the engine speed (an algebraic loop through the initial
unknowns). The master starts them as a loop-solving host does
(`spool.cosim.coupled_start`): both in initialization mode, where their
outputs are their steady starts, it passes the engine speed to the driveline
and the impeller torque to the engine until neither moves, then both exit
(two rounds: an isochronous engine's steady speed does not depend on its load,
as its InitialUnknowns declare).

Gears: the pump load on the engine with the clutch locked is
(discharge - suction) V_rev / (2 pi n_red G). The upshift is the highest one
whose new gear keeps that load within 85 % of the 2500 hp diesel's rated
torque (9370 N.m at 1900 rpm) and within 2500 hp at the cut speed: with the
default 4 in quintuplex this is 7th -> 8th at 3000 psi (3150 lb-ft after the
shift: the pump runs at its top rate, 16 bbl/min) and 3rd -> 4th at 12000 psi
(5720 lb-ft, about 2100 hp: only the low gears carry 12000 psi).
``--from-gear`` overrides it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from .cosim import ENGINE_FMUS, Connection, Fmu, Instance, TimeGrid, coupled_start, find_fmu, run_coupled
from .units import PA_PER_PSI, W_PER_HP, rpm_to_rads

#: Section 4.3 (``frac_section_4_3`` in the dissertation's data tables).
MAX_RPM = 1950.0
GEAR_COMMAND_S = 31.0
GEAR_ENGAGED_S = 31.5
CLUTCH_CLOSED_S = 32.0

#: The 2500 hp diesel's rated torque (2500 hp at 1900 rpm), N.m: the yardstick of the gear choice.
RATED_POWER_W = 2500 * W_PER_HP
RATED_TORQUE_NM = RATED_POWER_W / rpm_to_rads(1900.0)
LOAD_LIMIT = 0.85
#: GasEngine as the frac study's engine (section 4.3: "a natural gas engine of similar power"): the
#: QSK60G-class engine scaled to the diesel's rating (``engine_size`` 1, rated 2500 hp at 1900 rpm).
GAS_2500HP = {"engine_size": 1, "rated_power": RATED_POWER_W, "rated_speed": rpm_to_rads(1900.0)}
#: Pump speed held: the mean after the shift within this much of the mean before it.
PUMP_HOLD_PCT = 3.0


@dataclass(frozen=True)
class PumpData:
    """FracDriveline's pump as the frac master and the spread's operator reckon with it (from its
    parameters): the gear choice's load, the engine speed that pumps a rate."""

    displacement: float      # m3 per pump revolution, five plungers
    clearance_ratio: float   # clearance volume over swept volume, per cylinder
    bulk_modulus: float      # Pa
    reduction_ratio: float
    gear_ratios: tuple[float, ...]

    @classmethod
    def of(cls, drv: Fmu, parameters: Mapping[str, object] | None = None) -> "PumpData":
        d, stroke = drv.value("plunger_diameter", parameters), drv.value("stroke", parameters)
        swept = math.pi / 4 * d * d * stroke
        return cls(5 * swept, drv.value("clearance_volume", parameters) / swept,
                   drv.value("bulk_modulus", parameters), drv.value("reduction_ratio", parameters),
                   tuple(drv.value(f"gear_ratio[{g}]", parameters) for g in range(1, 9)))

    def volumetric_efficiency(self, dp: float) -> float:
        """Delivered over swept volume: the swept and clearance fluid compressed by dp before the
        discharge valve opens, 1 - (1 + V_c / V_s) dp / K."""
        return 1.0 - (1.0 + self.clearance_ratio) * dp / self.bulk_modulus

    def load_torque(self, gear: int, dp: float) -> float:
        """Mean pump load at the engine in `gear` with the clutch locked, N.m (no compressibility loss)."""
        return dp * self.displacement / (2 * math.pi * self.reduction_ratio * self.gear_ratios[gear - 1])

    def carries(self, gear: int, dp: float) -> bool:
        """`gear` keeps the pump's load within LOAD_LIMIT of the 2500 hp rated torque."""
        return self.load_torque(gear, dp) <= LOAD_LIMIT * RATED_TORQUE_NM

    def engine_speed(self, flow: float, gear: int, dp: float) -> float:
        """Engine speed [rad/s] that pumps `flow` [m3/s] in `gear` against `dp` [Pa] with the clutch locked."""
        pump = flow / (self.displacement * self.volumetric_efficiency(dp)) * 2.0 * math.pi
        return pump * self.reduction_ratio * self.gear_ratios[gear - 1]


def engine_parameters(engine: str, params: Mapping[str, object] | None = None) -> dict:
    """An engine's parameters in the frac study: the gas engine is the 2500 hp one (GAS_2500HP)
    unless its size is set otherwise."""
    params = dict(params or {})
    if engine == "gas" and params.get("engine_size", 1) == 1:
        params = {**GAS_2500HP, **params}
    return params


def choose_gears(drv, dp_pa: float, parameters=None) -> int:
    """The gear to shift up from: the highest whose next gear carries the pump within the limits."""
    pump = PumpData.of(drv, parameters)
    for g in range(7, 0, -1):
        cut_speed = rpm_to_rads(MAX_RPM * pump.gear_ratios[g] / pump.gear_ratios[g - 1])
        if pump.carries(g + 1, dp_pa) and pump.load_torque(g + 1, dp_pa) * cut_speed <= RATED_POWER_W:
            return g
    raise ValueError(f"no gear carries {dp_pa / PA_PER_PSI:.0f} psi within {LOAD_LIMIT:.0%} of the rated torque")


class ShiftSchedule:
    """Commanded engine speed and gear against time."""

    def __init__(self, start_rpm, ramp_start_s, ramp_rate_rpm_s, from_gear, speed_cut):
        self.start_rpm = start_rpm
        self.ramp_start_s = ramp_start_s
        self.rate = ramp_rate_rpm_s
        self.from_gear = from_gear
        self.cut = speed_cut

    @property
    def ramp_end_s(self) -> float:
        return self.ramp_start_s + (MAX_RPM - self.start_rpm) / self.rate

    def rpm(self, t: float) -> float:
        if t >= GEAR_ENGAGED_S - 1e-9:
            return MAX_RPM * self.cut
        return min(MAX_RPM, self.start_rpm + self.rate * max(0.0, t - self.ramp_start_s))

    def gear(self, t: float) -> int:
        return self.from_gear + 1 if t >= GEAR_COMMAND_S - 1e-9 else self.from_gear


def start_coupled(eng_fmu, drv_fmu, eng_params, drv_params, speed_setpoint, drv_inputs, t0=0.0):
    """Engine and driveline started together as a loop-solving host starts them.

    Both enter initialization mode, where their outputs are their steady
    starts; `cosim.coupled_start` then iterates engine_speed -> driveline ->
    impeller_torque -> load_torque to a fixed point before both exit, so the
    engine carries exactly the torque the driveline takes at the start (the
    instantaneous one of the pump's periodic state). Returns (engine,
    driveline, connections, rounds).
    """
    eng = drv = None
    try:
        eng = Instance(eng_fmu, eng_fmu.model_identifier).enter(eng_params, {"speed_setpoint": speed_setpoint}, t0)
        drv = Instance(drv_fmu, "FracDriveline").enter(drv_params, drv_inputs, t0)
        links = [Connection(eng, "engine_speed", drv, "engine_speed"),
                 Connection(drv, "impeller_torque", eng, "load_torque")]
        rounds = coupled_start(links)
    except BaseException:
        for inst in (eng, drv):
            if inst is not None:
                inst.free()
        raise
    return eng, drv, links, rounds


def run_frac(engine: str, pressure_psi: float, dt: float = 0.005, fmu_option=None, from_gear=None,
             start_rpm=1600.0, ramp_start_s=5.0, ramp_rate_rpm_s=15.0, stop_s=45.0, suction_psi=60.0,
             eng_params=None, drv_params=None, extra_inputs=None):
    """One coupled upshift; returns (trace, info dict, engine Fmu, driveline Fmu).

    `extra_inputs(t)`, if given, returns (engine inputs, driveline inputs) set each step on top of the
    schedule's (a transient support's commands, `spool.scenarios.support`); they are recorded in the trace.
    """
    eng_fmu = Fmu.open(find_fmu(ENGINE_FMUS[engine], fmu_option))
    drv_fmu = Fmu.open(find_fmu("FracDriveline", fmu_option))
    eng_params = engine_parameters(engine, eng_params)
    drv_params = dict(drv_params or {})
    p_d, p_s = pressure_psi * PA_PER_PSI, suction_psi * PA_PER_PSI
    g0 = from_gear or choose_gears(drv_fmu, p_d - p_s, drv_params)
    if not 1 <= g0 <= 7:
        raise ValueError(f"--from-gear must be 1..7 (the next gear must exist), got {g0}")
    ratio_old = drv_fmu.value(f"gear_ratio[{g0}]", drv_params)
    ratio_new = drv_fmu.value(f"gear_ratio[{g0 + 1}]", drv_params)
    sched = ShiftSchedule(start_rpm, ramp_start_s, ramp_rate_rpm_s, g0, ratio_new / ratio_old)
    grid = TimeGrid.from_seconds(0.0, stop_s, dt)
    t0 = grid.time(0)
    drv_in = {"gear_command": g0, "discharge_pressure": p_d, "suction_pressure": p_s}
    extra = extra_inputs or (lambda t: ({}, {}))

    def inputs(t, ys):
        more_eng, more_drv = extra(t)
        return [{"speed_setpoint": rpm_to_rads(sched.rpm(t)), **more_eng},
                {"gear_command": sched.gear(t), "discharge_pressure": p_d, "suction_pressure": p_s, **more_drv}]

    eng, drv, links, rounds = start_coupled(eng_fmu, drv_fmu, eng_params, drv_params,
                                            rpm_to_rads(sched.rpm(t0)), drv_in, t0)
    try:
        trace = run_coupled(
            grid, [eng, drv], inputs, connections=links,
            recorded=["speed_setpoint", "load_torque", "gear_command", "discharge_pressure", "suction_pressure",
                      *(name for more in extra(t0) for name in more)])
    finally:
        eng.free()
        drv.free()
    info = {"from_gear": g0, "to_gear": g0 + 1, "gear_ratio_from": ratio_old, "gear_ratio_to": ratio_new,
            "speed_cut_rpm": MAX_RPM * sched.cut, "start_rounds": rounds, "schedule": sched,
            "engine_parameters": eng_params, "driveline_parameters": drv_params}
    return trace, info, eng_fmu, drv_fmu
