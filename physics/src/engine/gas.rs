//! The state-based mean-value lean-burn natural gas engine of dissertation
//! chapter 3 (section 3.1, Figure 3-1; Appendix II permutations 3 and 4): the
//! shared components of `crate::engine::components` wired into a state vector and a
//! right-hand side. No FMI code here.
//!
//! What differs from the diesel (section 3.1): the intercooler and the intake
//! manifold are two volumes separated by the throttle (the intercooler
//! isothermal, eq. 20; the intake manifold adiabatic, eqs. 18-19, Appendix II
//! section 9.2), the governor moves the throttle (a PID on the speed error,
//! output saturated to [0, 1], clamping anti-windup; section 3.1.1), and the
//! fuel follows the measured air flow at a constant commanded air-fuel ratio
//! (section 3.1.2). Fuel therefore cannot run ahead of air: load acceptance
//! waits on the turbocharger, which is what limits this engine.
//!
//! Boost control (not in the dissertation, which does not say how its
//! engine's boost is limited; a modelling choice): a wastegate
//! (`components::wastegate`) bypasses exhaust from the exhaust manifold
//! around the turbine(s) to the stack, opened by a PI on the throttle
//! pressure ratio p2 / p1 that holds the compressor outlet a little above the
//! intake manifold (`GasParams::boost_pressure_ratio_setpoint`). A turbine
//! bypass rather than a compressor recirculation valve because (1) it is what
//! takes the boost reserve away at part load: the rotor runs slower and has
//! to spool up on a load step (the mechanism of section 3.2), whereas a
//! recirculation valve keeps the rotor spinning fast on the full exhaust flow
//! and answers a load step at once by closing; (2) it needs no model of the
//! recirculated hot air mixing at the compressor inlet. With two stages the
//! same valve bypasses both turbines (exhaust manifold to stack).
//! Without it the throttled compressor ran at its surge line with about
//! 2 bar in the intercooler at 40 % load, enough for 65 % load the moment
//! the throttle opened, and ramp B recovered.
//!
//! State vector (`GasPlant::state_names` gives the names in order):
//!
//! | one stage (`turbo_stages` = 1, permutation 3, 10 states) | two stages (permutation 4, 15 states) |
//! |---|---|
//! | 0 `omega_e` crankshaft speed, rad/s (eq. 28) | 0 `omega_e` |
//! | 1 `omega_hp` the only rotor, rad/s (eq. 17) | 1 `omega_hp` high-pressure rotor |
//! | 2 `p1` intercooler (compressor outlet) pressure, Pa (eq. 20) | 2 `omega_lp` low-pressure rotor |
//! | 3 `p2` intake manifold pressure, Pa (eqs. 18-19) | 3 `p_ci` compressor interstage pressure, Pa |
//! | 4 `t2` intake manifold temperature, K | 4 `t_ci` compressor interstage temperature, K |
//! | 5 `p3` exhaust manifold pressure, Pa (eqs. 18-19) | 5 `p1` intercooler |
//! | 6 `t3` exhaust manifold temperature, K | 6 `p2`, 7 `t2` intake manifold |
//! | 7 `x_i` throttle PID integrator, 1 | 8 `p3`, 9 `t3` exhaust manifold |
//! | 8 `x_d` PID derivative filter (filtered speed), rad/s | 10 `p4`, 11 `t4` turbine interstage; 12 `x_i`; 13 `x_d` |
//! | 9 `x_wg` boost controller (wastegate) integrator, 1 | 14 `x_wg` |
//!
//! Inputs: speed setpoint (rad/s) and load torque (N.m, positive opposes
//! rotation). The governor gains are parameters (constant, hence continuous
//! in the state): the right-hand side has no sampled or held values and
//! needs no governor period.
//!
//! Algebraic loop: the load L = tau_B / tau_max indexes the volumetric- and
//! thermal-efficiency maps that determine tau_B; solved as the diesel's, by
//! the fixed-evaluation secant iteration of `plant::EngineCore::cylinders`.
//!
//! Stalls: the plant keeps answering at any finite state (speeds near zero or
//! negative included); latching `stalled` below `stall_speed` is the caller's.

use crate::engine::common::{
    P_CEIL, RPM, SteadyPoint, T_CEIL, TurboIndices, W_CEIL, X_CEIL, positive,
};
pub use crate::engine::common::{ParamError, SteadyStateError, TurboStageParams};
use crate::engine::components::air_assist::{AirAssist, AirTank, AirValveData, DEFAULT_TANK};
use crate::engine::components::ambient::Ambient;
use crate::engine::components::combustion::{SpeedCurve, SpeedLoadMap, air_fuel_ratio};
use crate::engine::components::compressor::{CompressorFlow, CompressorMap};
use crate::engine::components::friction::LinearFriction;
use crate::engine::components::fuel_valve::FuelValve;
use crate::engine::components::gas::{GasProperties, P_FLOOR, T_FLOOR};
use crate::engine::components::governor::{GovernorGains, Pid, ThrottleGovernor};
use crate::engine::components::intercooler::IsothermalPlenum;
use crate::engine::components::plenum::AdiabaticPlenum;
use crate::engine::components::rotor::TURBO_RUNDOWN_TIME;
use crate::engine::components::throttle::{OrificeRegime, Throttle, ThrottleAreaTable};
use crate::engine::components::turbine::{TurbineFlow, TurbineMap};
use crate::engine::components::turbo_assist::{DEFAULT_ASSIST, TurboAssistParams};
use crate::engine::components::wastegate::{BoostController, Wastegate};
pub use crate::engine::maps::MapSet;
use crate::engine::plant::{EngineCore, EngineMaps, EngineParams, StateTable, evaluate_checked};
use crate::engine::turbo_sizing::{self, SizingError, SizingInputs, SizingResult};
use serde::{Deserialize, Serialize};
use spool_numerics::steady::{FreeStates, settle_steady, solve_steady};
use spool_numerics::table::MapError;
use spool_units::NEWTON_METRE;

use std::f64::consts::PI;

/// Fraction of the wide-open torque within which a steady start that was not
/// found is reported as at the edge of wide open (`GasPlant::steady_state`).
const WIDE_OPEN_EDGE: f64 = 0.01;

/// Parameters of the gas plant. Every default says where it comes from:
/// [D] a QSK60G data sheet figure (modeling notes), [Diss] the dissertation,
/// [E] an estimate, [Cal] calibrated (on what is said).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GasParams {
    /// 1 (permutation 3, default: the QSK60G has one stage of two parallel
    /// turbochargers [D]) or 2 (permutation 4).
    pub turbo_stages: u32,
    /// Total displacement, m^3. Default 0.0603 (QSK60G 60.3 L [D]).
    pub displacement: f64,
    /// Fuel lower heating value, J/kg. Default 46.3e6: the data sheet gives
    /// the intake air (2.39 kg/s) and the fuel energy (4021 kW LHV) at
    /// 1456 kWm but not the gas; at the dissertation's AFR 27.5 the two are
    /// consistent only with LHV = 4021 kW x 27.5 / 2.39 kg/s = 46.3 MJ/kg, a
    /// pipeline natural gas with some inerts (pure methane 50.0 MJ/kg,
    /// pipeline gas 45-49 MJ/kg) [D + E]. With 50 MJ/kg the fuel mass would be
    /// 8 % off one of the two data.
    pub lhv: f64,
    /// Commanded air-fuel ratio of the fuel valve. Default 27.5 [Diss 3.1.2].
    pub air_fuel_ratio: f64,
    /// Maximum fueling limit of the fuel valve, kg/s. Default 0.10: 115 % of
    /// the rated fuel flow (2.39 kg/s / 27.5 = 0.087 kg/s) [E]; it never binds
    /// at the default AFR below the WOT air flow.
    pub fuel_max: f64,
    /// Ambient (compressor inlet, turbine outlet). Default 100 kPa, 298 K
    /// (ISO 3046).
    pub ambient: Ambient,
    /// Intercooler gas temperature held by the aftercooler, K. Default 323 K
    /// (50 degC: lean-burn gas engines run cool charge air against knock,
    /// 45-55 degC) [E].
    pub intercooler_temperature: f64,
    /// Intercooler volume V_1 (compressor outlets, cooler core and piping up
    /// to the throttle), m^3. Default 0.06 (1 V_d; the diesel's intercooler +
    /// manifold are 2 V_d, modeling notes 1.5-2 V_d, split here in two) [E].
    pub volume_intercooler: f64,
    /// Intake manifold volume V_2 (throttle to intake valves), m^3. Default
    /// 0.06 (1 V_d) [E].
    pub volume_intake_manifold: f64,
    /// Exhaust manifold volume V_3, m^3. Default 0.09 (1.5 V_d, as the
    /// diesel) [E].
    pub volume_exhaust: f64,
    /// Compressor interstage volume (two stages), m^3. Default 0.045
    /// (0.75 V_d, as the diesel) [E].
    pub volume_compressor_interstage: f64,
    /// Turbine interstage volume (two stages), m^3. Default 0.045 [E].
    pub volume_turbine_interstage: f64,
    /// The only stage (one stage): two turbochargers in parallel [D].
    /// Compressor wheel 0.1269 m: eq. 59 of the chapter-5 match
    /// (`GasPlant::match_turbocharger`: 1456 kWm, 1800 rpm, AFR 27.5, brake
    /// efficiency 0.362, eta_v 0.90, T_m 323 K, compressor at P_idx 0.75,
    /// pressure ratio 2.99). Turbine wheel 0.149 m [Cal]: the plant makes
    /// 105 % of rated torque wide open at 1800 rpm with it, so rated torque
    /// is reached with the throttle just below wide open (0.158 m did so with
    /// the earlier turbine map, whose throttling at low expansion ratio faded
    /// over the same expansion ratio at every rotor speed). Rotor inertia
    /// 4.5e-3 kg m^2 [E, Cal]: the r^5 scaling of the modeling notes from
    /// 2e-4 kg m^2 at 40 mm gives 2.3e-3 for the compressor wheel alone (63 mm
    /// radius); the denser turbine wheel (75 mm radius) and the shaft add about as
    /// much again (the notes' corrected estimate). Calibrated within that band
    /// with the wastegate bore and the governor on sections 3.2 and 4.3: with
    /// the governor gain the 3000 psi upshift needs, 3e-3 made ramp A dip only
    /// to 1771 rpm (the dissertation: 1711 rpm), 4.5e-3 to 1734 rpm.
    pub single: TurboStageParams,
    /// High-pressure stage (two stages) [E]: hand estimate for about half the
    /// pressure ratio per stage (not matched by eqs. 56-65, not calibrated).
    pub hp: TurboStageParams,
    /// Low-pressure stage (two stages) [E].
    pub lp: TurboStageParams,
    /// Throttle bore diameter D (wide-open area pi D^2 / 4), m. Default 0.14
    /// [Cal]: with the wastegate holding p2 / p1 at 0.96 the throttle is
    /// 90 % open from 50 % load to rated at 1800 rpm; the former 0.13 m
    /// (sized for p1 / p2 = 1.08 at rated without boost control) cannot pass
    /// the 1900 rpm rated flow of `frac_2500hp` with a 4 % drop.
    pub throttle_diameter: f64,
    /// Throttle discharge coefficient C_D, constant (section 3.1.1). Default
    /// 0.7 (butterfly valves 0.6-0.8) [E]; only C_D A matters, so the
    /// calibration is carried by `throttle_diameter`.
    pub throttle_discharge_coefficient: f64,
    /// Laminar limit B_lam of the orifice pressure ratio. Default 0.999 (the
    /// Simscape pneumatic orifice default, the dissertation's [36]).
    pub throttle_laminar_ratio: f64,
    /// Throttle PID proportional gain, 1 per rad/s. Default 0.3 [Cal]: with
    /// `governor_ki`, `governor_kd`, the wastegate bore and the rotor inertia
    /// on ramp A of section 3.2 (15 -> 40 % at 833 lb-ft/s, 1800 rpm: minimum
    /// 1734 rpm against the dissertation's 1711 rpm), on the 3000 psi upshift
    /// of section 4.3 (0.1 left the engine just over 1 % below its command
    /// for 8 s after a 5 % dip: the governor did not take the new gear's load
    /// back quickly enough) and on the closed loop's stability. The dissertation's
    /// gains are "a guess" and not printed.
    pub governor_kp: f64,
    /// Throttle PID integral gain, 1 per rad/s per s. Default 0.04 [Cal],
    /// with `governor_kp`. With the derivative on the measured speed, a
    /// closed-loop pole sits near -k_i / k_p: the last tenths of a percent of
    /// a speed error fade with a time constant k_p / k_i (7.5 s; 15 s at
    /// 0.02, which left a drooped genset 0.04 % off its speed 38 s after a
    /// step). Higher still brings the 3000 psi upshift back later (0.06:
    /// 4.2 s, 0.08: 4.4 s, against 3.9 s).
    pub governor_ki: f64,
    /// Throttle PID derivative gain on the measured speed, 1 per rad/s^2.
    /// Default 0.05 [Cal]. A PI throttle governor (kd 0, the dissertation's
    /// "guess") makes a closed loop with the wastegate controller and the
    /// turbocharger rotor that is unstable at every steady point from 35 %
    /// to 95 % load (linearized: least-damped pair growing at 0.01-0.25 1/s,
    /// periods of 3-6 s, both engine sizes, 1800 and 1900 rpm, J 100 kg m^2),
    /// so a genset hunts by +-1 % after a step; the derivative action damps
    /// it (every such pair decays at 0.12 1/s or faster).
    pub governor_kd: f64,
    /// PID derivative filter N_f, 1/s: the bandwidth of the measured speed
    /// the derivative acts on. Default 5 (0.2 s) [Cal]: it passes the 3-6 s
    /// mode the derivative damps (a 22 degree lag at 2 rad/s) and attenuates
    /// a driven machine's torque ripple, which a governor must not chase: at
    /// 50 1/s the frac pump's 7.8 Hz ripple at 12000 psi (+-8 % of the torque)
    /// swung the throttle to wide open half of the time from the steady start
    /// and pulled the mean speed down 1.1 %; at 5 1/s it moves the throttle
    /// by +-0.12 and the mean speed by under 0.1 %.
    pub derivative_filter: f64,
    /// Linear friction. Default 100 kW at 1800 rpm (FMEP 1.1 bar on 60.3 L;
    /// large gas engines 1-1.3 bar at rated) and 20 kW at 600 rpm (FMEP
    /// 0.66 bar) [E]; with the thermal-efficiency map it reproduces the data
    /// sheet's brake efficiency (the map was derived with it).
    pub friction: LinearFriction,
    /// Crankshaft inertia J of engine, flywheel and driven machine, kg m^2.
    /// Default 40: the diesel's test-cell value (calibrated there on Table
    /// 2-6), kept so the two engines' ramps compare on the same rig; the
    /// gas ramp-A dip was then calibrated with the governor gains [Cal].
    pub crank_inertia: f64,
    /// Speed floor in the indicated-torque division, rad/s. Default 5.
    pub speed_floor: f64,
    /// Compressor flow coefficient per unit pressure deficit below PR = 1.
    /// Default 1.0 (as the diesel).
    pub compressor_restriction: f64,
    /// Coast-down time constant of a turbocharger rotor with no gas flow, s
    /// (`components::rotor`). Default 60 s, as the diesel [E].
    pub turbo_rundown_time: f64,
    /// Compressed-air boost tank (`components::air_assist`, section 4.4).
    /// Default `DEFAULT_TANK` [E]: 0.5 m^3 at 30 bar, its valve shut until
    /// commanded.
    pub air_tank: AirTank,
    /// Electric assist on the high-pressure rotor (`components::turbo_assist`,
    /// section 4.4). Default `DEFAULT_ASSIST` [E], idle until commanded.
    pub turbo_assist: TurboAssistParams,
    /// Rated speed, rad/s: the speed the governor's droop is a fraction of.
    /// Default 1800 rpm (QSK60G: 1456 kWm at 1800 rpm) [D].
    pub rated_speed: f64,
    /// Stall speed, rad/s: the engine has shut down below it (the caller
    /// latches `stalled`). Default 600 rpm (a third of rated speed: a
    /// lean-burn engine whose speed has fallen this far is misfiring and its
    /// controller shuts the gas off) [E].
    pub stall_speed: f64,
    /// Multiplier on the `gas_max_torque.json` curve (an engine scaled in
    /// displacement at the same BMEP, see `GasParams::frac_2500hp`). Default 1.
    pub max_torque_scale: f64,
    /// Wastegate (turbine bypass, `components::wastegate`) equivalent bore
    /// diameter, all parallel turbochargers together, m. Default 0.048 [Cal,
    /// section 3.2 ramp B and the 3000 psi upshift of section 4.3]: the boost
    /// controller holds its setpoint from about 50 % load to rated at 1800 rpm
    /// (98 % open at 50 %, 30 % at 95 %); below that the valve is wide open
    /// and the throttle drops more than the 4 % margin, which is the part-load
    /// boost reserve a load step draws on. Both outcomes hang on that
    /// reserve, on either side of it: with a bore 4 % smaller ramp B recovers,
    /// 2 % larger and the 3000 psi upshift is back within 1 % only 5.0 s after
    /// the gear command (the diesel: 1.2 s; the bound 4.2 s). The former 0.06 m (wide open
    /// only below 30 %) left the upshift a 29 % dip.
    pub wastegate_diameter: f64,
    /// Wastegate discharge coefficient. Default 0.8 (poppet valves 0.7-0.9)
    /// [E]; only C_D A matters, the calibration is `wastegate_diameter`.
    pub wastegate_discharge_coefficient: f64,
    /// Boost controller setpoint r_set of the throttle pressure ratio
    /// p2 / p1. Default 0.96 [E]: the compressor outlet held 4 % above the
    /// intake manifold, the small throttle pressure drop of wastegated
    /// lean-burn gensets (2-5 %). Ramp B of section 3.2 stalls from 0.95 to
    /// 0.97 (its wastegate is wide open at 40 % load) and recovers at 0.94.
    pub boost_pressure_ratio_setpoint: f64,
    /// Boost controller proportional gain, wastegate position per unit
    /// pressure ratio. Default 5 [Cal, with `boost_ki` on both
    /// ramps]: a 4 % pressure-ratio error moves the valve 0.2.
    pub boost_kp: f64,
    /// Boost controller integral gain, wastegate position per unit pressure
    /// ratio per s. Default 5 [Cal]. Wide open, the error cannot
    /// exceed the margin 1 - r_set, so the valve closes at no more than
    /// k_i (1 - r_set) = 0.2 per s: a boost controller slower than the speed
    /// governor, as such loops are tuned so they do not fight the throttle.
    /// With 4x faster gains ramp B recovers (minimum 1677 rpm).
    pub boost_ki: f64,
    /// Split-range override k_o (`BoostController::override_gain`): the
    /// throttle governor's demand beyond wide open, u - 1, enters the boost
    /// controller's error as -k_o (u - 1), so a demand the wide-open
    /// throttle cannot meet closes the wastegate (engine controllers
    /// sequence throttle and boost so). Default 0 (no override) [Cal, SPEC
    /// section 5 items 4 and 5]: from k_o 0.05 on ramp B (lowest 1597 rpm)
    /// and the 12000 psi upshift of section 4.3 (1423 rpm) recover, both of
    /// which must stall. Steady states do not depend on it (their throttle
    /// demand is at most 1).
    pub boost_override_gain: f64,
}

/// The default throttle pressure reserve 1 - r_set (see
/// `boost_pressure_ratio_setpoint`): the FMU's `throttle_pressure_reserve`
/// starts at exactly this.
pub const THROTTLE_PRESSURE_RESERVE: f64 = 0.04;

/// Eq. 58's P_loss2 fraction used to match the default turbocharger: the
/// aftercooler loss (about 1 %) plus the throttle's pressure reserve at
/// rated [Cal].
pub const MATCH_BOOST_LOSS: f64 = 0.10;
/// Surge-normalized pressure index the compressor is matched at (Figure 5-8:
/// high efficiency with a surge margin) [E].
pub const MATCH_PRESSURE_INDEX: f64 = 0.75;
/// Brake efficiency of eq. 56 in the match: the QSK60 gas rating's data, 1456
/// kWm from 4021 kW of fuel (modeling notes) [D].
pub const MATCH_BRAKE_EFFICIENCY: f64 = REFERENCE_POWER / 4021.0e3;
/// The default engine's rating, W: 1456 kWm at 1800 rpm (modeling notes) [D].
pub const REFERENCE_POWER: f64 = 1456.0e3;

impl Default for GasParams {
    fn default() -> Self {
        GasParams::DEFAULT
    }
}

impl GasParams {
    /// The QSK60G-class defaults (a constant, so an FMU's start values can
    /// be read from it).
    pub const DEFAULT: GasParams = GasParams {
        turbo_stages: 1,
        displacement: 0.0603,
        lhv: 46.3e6,
        air_fuel_ratio: 27.5,
        fuel_max: 0.10,
        ambient: Ambient::ISO,
        intercooler_temperature: 323.0,
        volume_intercooler: 0.06,
        volume_intake_manifold: 0.06,
        volume_exhaust: 0.09,
        volume_compressor_interstage: 0.045,
        volume_turbine_interstage: 0.045,
        single: TurboStageParams {
            compressor_diameter: 0.1269,
            turbine_diameter: 0.149,
            parallel: 2.0,
            inertia: 4.5e-3,
        },
        hp: TurboStageParams {
            compressor_diameter: 0.11,
            turbine_diameter: 0.14,
            parallel: 2.0,
            inertia: 6.0e-4,
        },
        lp: TurboStageParams {
            compressor_diameter: 0.15,
            turbine_diameter: 0.18,
            parallel: 2.0,
            inertia: 1.2e-3,
        },
        throttle_diameter: 0.14,
        throttle_discharge_coefficient: 0.7,
        throttle_laminar_ratio: 0.999,
        governor_kp: 0.3,
        governor_ki: 0.04,
        governor_kd: 0.05,
        derivative_filter: 5.0,
        friction: LinearFriction {
            power_idle: 20.0e3,
            speed_idle: 600.0 * RPM,
            power_rated: 100.0e3,
            speed_rated: 1800.0 * RPM,
        },
        crank_inertia: 40.0,
        speed_floor: 5.0,
        compressor_restriction: 1.0,
        turbo_rundown_time: TURBO_RUNDOWN_TIME,
        turbo_assist: DEFAULT_ASSIST,
        air_tank: DEFAULT_TANK,
        rated_speed: 1800.0 * RPM,
        stall_speed: 600.0 * RPM,
        max_torque_scale: 1.0,
        wastegate_diameter: 0.048,
        wastegate_discharge_coefficient: 0.8,
        boost_pressure_ratio_setpoint: 1.0 - THROTTLE_PRESSURE_RESERVE,
        boost_kp: 5.0,
        boost_ki: 5.0,
        boost_override_gain: 0.0,
    };
}

/// Brake power of the frac study's gas engine, W: the diesel's 2500 hp
/// (Table 2-1).
pub const FRAC_POWER: f64 = 2500.0 * spool_units::W_PER_HP;

impl GasParams {
    /// A gas engine of the diesel's power for the frac study (section 4.3:
    /// "a natural gas engine of similar power"): 2500 hp (1864 kW) at
    /// 1900 rpm, scaled from the QSK60G-class default by the power ratio
    /// k = 1864 / 1456 = 1.281 with the chapter-5 method: the same BMEP, so
    /// displacement x k (77.2 L; Table 5-1's 2515 kW engine has 77.6 L), the
    /// same operating points on the non-dimensional maps, so air flow x k and
    /// by eqs. 59 and 64 (m proportional to D^2 at equal phi, P_idx and
    /// expansion ratio) both wheel diameters x sqrt(k) (0.1436 / 0.1788 m),
    /// rotor inertia x sqrt(k)^5 (r^5, modeling notes), volumes x k, throttle
    /// bore x sqrt(k) (area with the flow), friction and the fuel limit x k,
    /// crankshaft inertia x k^(5/3) (mass x radius^2 of a geometrically
    /// similar engine), the maximum-torque curve x k (`max_torque_scale`).
    /// The same constant-power curve then gives 1864 kW at 1900 rpm. Gains,
    /// AFR, temperatures and the maps are the default's.
    pub fn frac_2500hp() -> Self {
        let k = FRAC_POWER / 1456.0e3;
        GasParams::scaled(k, k, 1900.0 * RPM)
    }

    /// The default engine carried to `k` times its torque at every speed and
    /// `r` times its displacement, rated at `rated_speed`, by the rules of
    /// [`GasParams::frac_2500hp`] (which is k = r = 1.281 at 1900 rpm): what
    /// goes with the displacement (volumes, friction, crankshaft inertia x
    /// r^(5/3)) by r; what goes with the flows (the fuel limit, the torque
    /// curve; the wheel diameters, throttle bore and wastegate x sqrt(k),
    /// rotor inertia x k^2.5) by k. `engine::series` replaces the wheels by
    /// the chapter-5 match when r differs from k.
    pub fn scaled(k: f64, r: f64, rated_speed: f64) -> Self {
        let d = GasParams::default();
        let s = k.sqrt();
        let stage = |t: TurboStageParams| TurboStageParams {
            compressor_diameter: t.compressor_diameter * s,
            turbine_diameter: t.turbine_diameter * s,
            parallel: t.parallel,
            inertia: t.inertia * s.powi(5),
        };
        GasParams {
            displacement: d.displacement * r,
            fuel_max: d.fuel_max * k,
            volume_intercooler: d.volume_intercooler * r,
            volume_intake_manifold: d.volume_intake_manifold * r,
            volume_exhaust: d.volume_exhaust * r,
            volume_compressor_interstage: d.volume_compressor_interstage * r,
            volume_turbine_interstage: d.volume_turbine_interstage * r,
            single: stage(d.single),
            hp: stage(d.hp),
            lp: stage(d.lp),
            throttle_diameter: d.throttle_diameter * s,
            wastegate_diameter: d.wastegate_diameter * s,
            friction: LinearFriction {
                power_idle: d.friction.power_idle * r,
                power_rated: d.friction.power_rated * r,
                ..d.friction
            },
            crank_inertia: d.crank_inertia * r.powf(5.0 / 3.0),
            max_torque_scale: k,
            rated_speed,
            ..d
        }
    }

    /// Check every parameter is in range.
    pub fn validate(&self) -> Result<(), ParamError> {
        EngineParams::from(self).validate()?;
        positive("intercooler_temperature", self.intercooler_temperature)?;
        positive("volume_intercooler", self.volume_intercooler)?;
        positive("volume_intake_manifold", self.volume_intake_manifold)?;
        positive("throttle_diameter", self.throttle_diameter)?;
        positive("max_torque_scale", self.max_torque_scale)?;
        self.fuel_valve()
            .validate()
            .map_err(|m| ParamError::new("fuel_valve", m))?;
        self.governor()
            .validate()
            .map_err(|m| ParamError::new("governor", m))?;
        positive("wastegate_diameter", self.wastegate_diameter)?;
        let cd = self.wastegate_discharge_coefficient;
        if !(cd.is_finite() && cd > 0.0 && cd <= 1.0) {
            return Err(ParamError::new(
                "wastegate_discharge_coefficient",
                format!("is {cd}, must lie in (0, 1]"),
            ));
        }
        self.air_tank
            .validate()
            .map_err(|m| ParamError::new("air_tank", m))?;
        self.boost_controller()
            .validate()
            .map_err(|m| ParamError::new("boost_controller", m))?;
        Ok(())
    }

    fn fuel_valve(&self) -> FuelValve {
        FuelValve {
            air_fuel_ratio: self.air_fuel_ratio,
            fuel_max: self.fuel_max,
        }
    }

    fn boost_controller(&self) -> BoostController {
        BoostController {
            pressure_ratio_setpoint: self.boost_pressure_ratio_setpoint,
            kp: self.boost_kp,
            ki: self.boost_ki,
            override_gain: self.boost_override_gain,
        }
    }

    fn governor(&self) -> ThrottleGovernor {
        ThrottleGovernor {
            pid: Pid {
                derivative_filter: self.derivative_filter,
            },
            gains: GovernorGains {
                kp: self.governor_kp,
                ki: self.governor_ki,
                kd: self.governor_kd,
            },
        }
    }
}

/// Every map the gas plant reads.
#[derive(Debug, Clone, PartialEq)]
pub struct GasMaps {
    pub compressor: CompressorMap,
    pub turbine: TurbineMap,
    pub volumetric_efficiency: SpeedLoadMap,
    pub thermal_efficiency: SpeedLoadMap,
    pub exhaust_temperature: SpeedLoadMap,
    pub max_torque: SpeedCurve,
    pub throttle_area: ThrottleAreaTable,
    /// The compressed-air boost's valve (`components::air_assist`).
    pub air_valve: AirValveData,
}

impl GasMaps {
    /// File names of the maps, in `resources/`: the generic turbocharger maps
    /// are shared with the diesel (scaled by wheel diameter).
    pub const FILES: [&'static str; 8] = [
        "compressor_map.json",
        "turbine_map.json",
        "gas_volumetric_efficiency.json",
        "gas_thermal_efficiency.json",
        "gas_exhaust_temperature.json",
        "gas_max_torque.json",
        "gas_throttle_area.json",
        "gas_air_assist_valve.json",
    ];

    /// The torque ratio k of an engine of `power` at `speed` (W, rad/s) to
    /// the default engine's maximum-torque curve there: the `k` of
    /// [`GasParams::scaled`].
    pub fn torque_ratio(&self, power: f64, speed: f64) -> f64 {
        power / (self.max_torque.eval(speed) * speed)
    }
}

impl MapSet for GasMaps {
    fn read(text: &mut dyn FnMut(&str) -> Result<String, MapError>) -> Result<Self, MapError> {
        let [cm, tm, ve, th, tx, mt, ta, av] = Self::FILES;
        Ok(GasMaps {
            compressor: CompressorMap::from_json(cm, &text(cm)?)?,
            turbine: TurbineMap::from_json(tm, &text(tm)?)?,
            volumetric_efficiency: SpeedLoadMap::from_json(ve, &text(ve)?, &["1"], 0.05, 1.5)?,
            thermal_efficiency: SpeedLoadMap::from_json(th, &text(th)?, &["1"], 0.01, 0.7)?,
            exhaust_temperature: SpeedLoadMap::from_json(tx, &text(tx)?, &["K"], 200.0, 2000.0)?,
            max_torque: SpeedCurve::from_json(mt, &text(mt)?, NEWTON_METRE, 1.0, 1e7)?,
            throttle_area: ThrottleAreaTable::from_json(ta, &text(ta)?)?,
            air_valve: AirValveData::from_json(av, &text(av)?)?,
        })
    }
}

/// Inputs of the right-hand side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GasInputs {
    /// Commanded engine speed, rad/s.
    pub speed_setpoint: f64,
    /// Torque the driven machine applies, N.m (positive opposes rotation).
    pub load_torque: f64,
    /// The engine controller has shut the engine down (a stall): the gas is
    /// off and the throttle shut, whatever the governor asks (its derivative
    /// on a falling speed would otherwise open the throttle again and the
    /// fuel valve, which follows the air, would keep the engine firing).
    pub shut_down: bool,
    /// Electrical power commanded of the turbocharger assist, W.
    pub turbo_assist_power: f64,
    /// Opening of the compressed-air boost's valve, 0 shut .. 1 open.
    pub air_assist_command: f64,
}

/// Everything the plant reports at one state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GasOutputs {
    /// Crankshaft speed, rad/s.
    pub engine_speed: f64,
    /// Brake torque tau_B, N.m (eq. 27).
    pub brake_torque: f64,
    /// Indicated torque tau_S, N.m (eq. 26).
    pub indicated_torque: f64,
    /// Friction torque tau_F, N.m.
    pub friction_torque: f64,
    /// Fuel mass flow, kg/s.
    pub fuel_mass_flow: f64,
    /// Air mass flow into the cylinders, kg/s (eq. 23).
    pub air_mass_flow: f64,
    /// Exhaust mass flow out of the cylinders, kg/s (eq. 25).
    pub exhaust_mass_flow: f64,
    /// Air-fuel ratio (capped at 1000 when the fuel is cut).
    pub air_fuel_ratio: f64,
    /// Brake torque over the maximum torque at the current speed.
    pub load_fraction: f64,
    /// Maximum torque at the current speed, N.m (eq. 21).
    pub max_torque: f64,
    /// Throttle position x_T, 1 (0 closed .. 1 wide open).
    pub throttle_position: f64,
    /// Unsaturated PID output, 1.
    pub throttle_demand: f64,
    /// The throttle is held wide open by the saturation.
    pub throttle_wide_open: bool,
    /// Mass flow through the throttle, kg/s (negative: backwards).
    pub throttle_mass_flow: f64,
    /// Throttle downstream / upstream pressure ratio.
    pub throttle_pressure_ratio: f64,
    /// Which orifice equation gave the throttle flow (eqs. 30-32).
    pub throttle_regime: OrificeRegime,
    /// Intercooler (compressor outlet) pressure p1, Pa (P_1 of Figure 3-7).
    pub compressor_outlet_pressure: f64,
    /// Intercooler temperature, K.
    pub intercooler_temperature: f64,
    /// Intake manifold pressure p2, Pa (P_2 of Figure 3-7).
    pub intake_manifold_pressure: f64,
    /// Intake manifold temperature T2, K.
    pub intake_manifold_temperature: f64,
    /// Exhaust manifold pressure p3, Pa.
    pub exhaust_manifold_pressure: f64,
    /// Exhaust manifold temperature T3, K.
    pub exhaust_manifold_temperature: f64,
    /// Compressor interstage pressure, Pa (ambient with one stage).
    pub compressor_interstage_pressure: f64,
    /// Compressor interstage temperature, K.
    pub compressor_interstage_temperature: f64,
    /// Turbine interstage pressure, Pa (ambient with one stage).
    pub turbine_interstage_pressure: f64,
    /// Turbine interstage temperature, K.
    pub turbine_interstage_temperature: f64,
    /// Gas temperature leaving the cylinders, K.
    pub cylinder_exhaust_temperature: f64,
    /// High-pressure (or only) rotor speed, rad/s.
    pub turbo_speed: f64,
    /// Low-pressure rotor speed, rad/s; 0 with one stage.
    pub turbo_speed_lp: f64,
    /// Brake torque times speed, W.
    pub mechanical_power: f64,
    /// Fuel held at the fuel valve's maximum fueling limit.
    pub fuel_limited: bool,
    /// Wastegate position, 1 (0 shut .. 1 wide open).
    pub wastegate_position: f64,
    /// Unsaturated boost controller output, 1.
    pub wastegate_demand: f64,
    /// Exhaust mass flow bypassing the turbine(s), kg/s.
    pub wastegate_mass_flow: f64,
    /// Mechanical power the turbocharger assist gives the rotor(s), W.
    pub turbo_assist_shaft_power: f64,
    /// Electrical energy the assist has used, J.
    pub turbo_assist_energy: f64,
    /// The rotor speed the assist respects (its tip speed limit on the
    /// high-pressure compressor wheel), rad/s.
    pub turbo_assist_speed_limit: f64,
    /// Air tank pressure, Pa.
    pub air_tank_pressure: f64,
    /// Air from the tank into the intake manifold, kg/s.
    pub air_assist_mass_flow: f64,
    /// Air the tank has given the intake manifold since the start, kg.
    pub air_assist_mass_used: f64,
    pub hp_compressor: CompressorFlow,
    pub lp_compressor: CompressorFlow,
    pub hp_turbine: TurbineFlow,
    pub lp_turbine: TurbineFlow,
}

/// Indices of the states (None where a stage is absent).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GasStateLayout {
    pub omega_e: usize,
    pub turbo: TurboIndices,
    pub p1: usize,
    pub p2: usize,
    pub t2: usize,
    pub p3: usize,
    pub t3: usize,
    pub x_i: usize,
    pub x_d: usize,
    /// Boost controller (wastegate) integrator.
    pub x_wg: usize,
    /// Air in the compressed-air boost's tank, kg, and the air it has given
    /// the intake manifold, kg (stores: held at their start in steady solves).
    pub m_tank: usize,
    pub m_air: usize,
    pub dim: usize,
}

const STATES_1: StateTable = StateTable {
    names: &[
        "omega_e", "omega_hp", "p1", "p2", "t2", "p3", "t3", "x_i", "x_d", "x_wg", "e_assist",
        "m_tank", "m_air",
    ],
    nominal: &[
        100.0, 1000.0, 1e5, 1e5, 300.0, 1e5, 300.0, 0.1, 100.0, 0.1, 1.0, 1.0, 1.0,
    ],
};
const STATES_2: StateTable = StateTable {
    names: &[
        "omega_e", "omega_hp", "omega_lp", "p_ci", "t_ci", "p1", "p2", "t2", "p3", "t3", "p4",
        "t4", "x_i", "x_d", "x_wg", "e_assist", "m_tank", "m_air",
    ],
    nominal: &[
        100.0, 1000.0, 1000.0, 1e5, 300.0, 1e5, 1e5, 300.0, 1e5, 300.0, 1e5, 300.0, 0.1, 100.0,
        0.1, 1.0, 1.0, 1.0,
    ],
};

/// The turbocharged lean-burn gas plant.
#[derive(Debug, Clone)]
pub struct GasPlant {
    params: GasParams,
    maps: GasMaps,
    layout: GasStateLayout,
    states: StateTable,
    /// The turbocharger train into the intercooler, the exhaust manifold,
    /// the cylinders and the crankshaft (shared wiring).
    core: EngineCore,
    intercooler: IsothermalPlenum,
    throttle: Throttle,
    intake_manifold: AdiabaticPlenum,
    governor: ThrottleGovernor,
    fuel_valve: FuelValve,
    wastegate: Wastegate,
    air_assist: AirAssist,
}

impl GasPlant {
    /// Build the plant from validated parameters and loaded maps.
    pub fn new(params: GasParams, maps: GasMaps) -> Result<Self, ParamError> {
        params.validate()?;
        let air = GasProperties::AIR;
        let exh = GasProperties::EXHAUST;
        let (layout, states) = if params.turbo_stages == 2 {
            let layout = GasStateLayout {
                omega_e: 0,
                turbo: TurboIndices::two_stages(1, 10, 15),
                p1: 5,
                p2: 6,
                t2: 7,
                p3: 8,
                t3: 9,
                x_i: 12,
                x_d: 13,
                x_wg: 14,
                m_tank: 16,
                m_air: 17,
                dim: 18,
            };
            (layout, STATES_2)
        } else {
            let layout = GasStateLayout {
                omega_e: 0,
                turbo: TurboIndices::one_stage(1, 10),
                p1: 2,
                p2: 3,
                t2: 4,
                p3: 5,
                t3: 6,
                x_i: 7,
                x_d: 8,
                x_wg: 9,
                m_tank: 11,
                m_air: 12,
                dim: 13,
            };
            (layout, STATES_1)
        };
        let throttle = Throttle {
            area: maps.throttle_area.clone(),
            max_area: PI / 4.0 * params.throttle_diameter * params.throttle_diameter,
            discharge_coefficient: params.throttle_discharge_coefficient,
            laminar_ratio: params.throttle_laminar_ratio,
            gas: air,
        };
        throttle
            .validate()
            .map_err(|m| ParamError::new("throttle", m))?;
        let wastegate = Wastegate::new(
            params.wastegate_diameter,
            params.wastegate_discharge_coefficient,
            exh,
            params.boost_controller(),
        )
        .map_err(|m| ParamError::new("wastegate", m))?;
        let air_assist = AirAssist::new(params.air_tank, &maps.air_valve)
            .map_err(|m| ParamError::new("air_assist", m))?;
        Ok(GasPlant {
            layout,
            states,
            core: EngineCore::new(&EngineParams::from(&params), EngineMaps::from(&maps)),
            intercooler: IsothermalPlenum {
                volume: params.volume_intercooler,
                temperature: params.intercooler_temperature,
                gas: air,
            },
            throttle,
            intake_manifold: AdiabaticPlenum {
                volume: params.volume_intake_manifold,
                gas: air,
            },
            governor: params.governor(),
            fuel_valve: params.fuel_valve(),
            wastegate,
            air_assist,
            params,
            maps,
        })
    }

    /// The default QSK60G-class one-stage plant with the shipped maps.
    pub fn qsk60g() -> Result<Self, String> {
        let maps = GasMaps::shipped().map_err(|e| e.to_string())?;
        GasPlant::new(GasParams::default(), maps).map_err(|e| e.to_string())
    }

    pub fn params(&self) -> &GasParams {
        &self.params
    }

    pub fn maps(&self) -> &GasMaps {
        &self.maps
    }

    /// Number of states.
    pub fn dim(&self) -> usize {
        self.layout.dim
    }

    pub fn layout(&self) -> &GasStateLayout {
        &self.layout
    }

    /// State names, in state-vector order.
    pub fn state_names(&self) -> &'static [&'static str] {
        self.states.names
    }

    /// A typical magnitude of each state (for error-control tolerances).
    pub fn state_nominal(&self) -> &'static [f64] {
        self.states.nominal
    }

    /// Maximum brake torque at engine speed `omega`, N.m (eq. 21).
    pub fn max_torque(&self, omega: f64) -> f64 {
        self.params.max_torque_scale * self.maps.max_torque.eval(omega.abs())
    }

    /// Inputs at a speed setpoint and load torque.
    pub fn inputs(&self, speed_setpoint: f64, load_torque: f64) -> GasInputs {
        GasInputs {
            speed_setpoint,
            load_torque,
            shut_down: false,
            turbo_assist_power: 0.0,
            air_assist_command: 0.0,
        }
    }

    /// The right-hand side a steady state and its modes are taken of: the
    /// stores a steady state does not determine held at their start (what
    /// the assists have used at zero, `TurboTrain::hold_stores`; the air tank
    /// full).
    pub fn steady_rhs(&self, y: &[f64], inputs: &GasInputs, dy: &mut [f64]) {
        self.rhs(y, inputs, dy);
        let l = &self.layout;
        if y.len() >= l.dim && dy.len() >= l.dim {
            self.core.turbo.hold_stores(&l.turbo, y, dy);
            dy[l.m_tank] = self.air_assist.initial_mass() - y[l.m_tank];
            dy[l.m_air] = -y[l.m_air];
        }
    }

    /// Right-hand side dy/dt = f(y, inputs). Allocation-free; finite for any
    /// finite state. `y` and `dy` must have `dim()` elements (shorter slices
    /// leave `dy` untouched).
    pub fn rhs(&self, y: &[f64], inputs: &GasInputs, dy: &mut [f64]) {
        self.rhs_outputs(y, inputs, dy);
    }

    /// The right-hand side and the outputs at the same state in one pass.
    pub fn rhs_outputs(&self, y: &[f64], inputs: &GasInputs, dy: &mut [f64]) -> GasOutputs {
        evaluate_checked(self.layout.dim, y, Some(dy), |dy| {
            self.evaluate(y, inputs, dy)
        })
    }

    /// Outputs at a state.
    pub fn outputs(&self, y: &[f64], inputs: &GasInputs) -> GasOutputs {
        evaluate_checked(self.layout.dim, y, None, |dy| self.evaluate(y, inputs, dy))
    }

    fn evaluate(&self, y: &[f64], inputs: &GasInputs, dy: Option<&mut [f64]>) -> GasOutputs {
        let l = &self.layout;
        let w = y[l.omega_e].clamp(-W_CEIL, W_CEIL);
        let p1 = y[l.p1].clamp(P_FLOOR, P_CEIL);
        let p2 = y[l.p2].clamp(P_FLOOR, P_CEIL);
        let t2 = y[l.t2].clamp(T_FLOOR, T_CEIL);
        let p3 = y[l.p3].clamp(P_FLOOR, P_CEIL);
        let t3 = y[l.t3].clamp(T_FLOOR, T_CEIL);
        let x_i = y[l.x_i].clamp(-X_CEIL, X_CEIL);
        let x_d = y[l.x_d].clamp(-W_CEIL, W_CEIL);
        let x_wg = y[l.x_wg].clamp(-X_CEIL, X_CEIL);
        let setpoint = if inputs.speed_setpoint.is_finite() {
            inputs.speed_setpoint.clamp(-W_CEIL, W_CEIL)
        } else {
            0.0
        };
        let load_torque = if inputs.load_torque.is_finite() {
            inputs.load_torque
        } else {
            0.0
        };

        // --- throttle governor and throttle (section 3.1.1, eqs. 29-33) ---
        let error = setpoint - w;
        let gov = self.governor.output(error, x_i, w, x_d);
        let t1 = self.intercooler.temperature;
        let throttle = if inputs.shut_down { 0.0 } else { gov.output };
        let thr = self.throttle.evaluate(throttle, p1, t1, p2, t2);
        let aa = self
            .air_assist
            .evaluate(inputs.air_assist_command, y[l.m_tank], p2, t2);

        // --- turbocharging into the intercooler ---
        let c = &self.core;
        let ts = c.turbo.state(y, &l.turbo);

        // --- cylinders: speed-density air, fuel valve, torque (load loop) ---
        let tau_max = self.params.max_torque_scale * self.maps.max_torque.eval(w.abs());
        let rho2 = p2 / (GasProperties::AIR.r * t2);
        let cyl = c.cylinders(rho2, w, tau_max, |air| {
            let valve = self.fuel_valve.fuel(air, inputs.shut_down);
            (valve.fuel, valve)
        });
        let valve = cyl.control;
        let (load, air, fuel) = (cyl.load, cyl.air, cyl.fuel);
        let (tau_i, tau_f, tau_b) = (cyl.indicated_torque, cyl.friction_torque, cyl.brake_torque);
        let (m_exh, t_exh) = (cyl.exhaust_mass_flow, cyl.exhaust_temperature);

        let tf = c.turbo.evaluate(&ts, p1, p3, t3, inputs.turbo_assist_power);
        // --- wastegate: exhaust manifold to the stack, around the turbine(s) ---
        let amb = self.params.ambient;
        let wg = self.wastegate.evaluate(
            p1,
            p2,
            x_wg,
            gov.demand,
            p3,
            t3,
            amb.pressure,
            amb.temperature,
        );

        if let Some(dy) = dy {
            dy[l.omega_e] = c.crankshaft.acceleration(tau_b, load_torque);
            c.turbo.write_rates(&tf, &l.turbo, dy);
            // intercooler: compressor in, throttle out (eq. 20)
            dy[l.p1] = self
                .intercooler
                .pressure_rate(tf.hp_compressor.mass_flow, thr.mass_flow);
            // intake manifold: throttle in at the upstream temperature (eq. 33)
            // and the air assist at the tank's, mixed; cylinders out (eqs.
            // 18-19); a backward throttle flow leaves it
            let (m_thr, m_out) = if thr.mass_flow >= 0.0 {
                (thr.mass_flow, air)
            } else {
                (0.0, air - thr.mass_flow)
            };
            let m_in = m_thr + aa.mass_flow;
            let t_in = if m_in > 0.0 {
                (m_thr * t1 + aa.mass_flow * self.air_assist.tank.temperature) / m_in
            } else {
                t1
            };
            let (dp2, dt2) = self.intake_manifold.derivatives(p2, t2, m_in, t_in, m_out);
            dy[l.m_tank] = -aa.mass_flow;
            dy[l.m_air] = aa.mass_flow;
            dy[l.p2] = dp2;
            dy[l.t2] = dt2;
            // exhaust manifold: cylinders in, turbine and wastegate out (a
            // backward wastegate flow enters at the stack temperature)
            let m_wg = wg.flow.mass_flow;
            let (m_in, t_in, m_out) = if m_wg >= 0.0 {
                (m_exh, t_exh, tf.hp_turbine.mass_flow + m_wg)
            } else {
                let m_in = m_exh - m_wg;
                let t_in = if m_in > 0.0 {
                    (m_exh * t_exh - m_wg * amb.temperature) / m_in
                } else {
                    t_exh
                };
                (m_in, t_in, tf.hp_turbine.mass_flow)
            };
            let (dp3, dt3) = c.exhaust_manifold.derivatives(p3, t3, m_in, t_in, m_out);
            dy[l.p3] = dp3;
            dy[l.t3] = dt3;
            dy[l.x_i] = self.governor.integrator_rate(error, &gov);
            dy[l.x_d] = self.governor.filter_rate(w, x_d);
            dy[l.x_wg] = self.wastegate.integrator_rate(&wg);
        }

        GasOutputs {
            engine_speed: w,
            brake_torque: tau_b,
            indicated_torque: tau_i,
            friction_torque: tau_f,
            fuel_mass_flow: fuel,
            air_mass_flow: air,
            exhaust_mass_flow: m_exh,
            air_fuel_ratio: air_fuel_ratio(air, fuel),
            load_fraction: load,
            max_torque: tau_max,
            throttle_position: throttle,
            throttle_demand: gov.demand,
            throttle_wide_open: !inputs.shut_down && gov.saturated_high,
            throttle_mass_flow: thr.mass_flow,
            throttle_pressure_ratio: thr.pressure_ratio,
            throttle_regime: thr.regime,
            compressor_outlet_pressure: p1,
            intercooler_temperature: t1,
            intake_manifold_pressure: p2,
            intake_manifold_temperature: t2,
            exhaust_manifold_pressure: p3,
            exhaust_manifold_temperature: t3,
            compressor_interstage_pressure: ts.p_ci,
            compressor_interstage_temperature: ts.t_ci,
            turbine_interstage_pressure: ts.p_ti,
            turbine_interstage_temperature: ts.t_ti,
            cylinder_exhaust_temperature: t_exh,
            turbo_speed: ts.omega_hp,
            turbo_speed_lp: ts.omega_lp,
            mechanical_power: tau_b * w,
            fuel_limited: valve.limited,
            wastegate_position: wg.command.output,
            wastegate_demand: wg.command.demand,
            wastegate_mass_flow: wg.flow.mass_flow,
            turbo_assist_shaft_power: tf.assist.shaft_power,
            turbo_assist_energy: y[l.turbo.assist_energy],
            turbo_assist_speed_limit: c.turbo.assist.speed_limit,
            air_tank_pressure: aa.tank_pressure,
            air_assist_mass_flow: aa.mass_flow,
            air_assist_mass_used: y[l.m_air],
            hp_compressor: tf.hp_compressor,
            lp_compressor: tf.lp_compressor,
            hp_turbine: tf.hp_turbine,
            lp_turbine: tf.lp_turbine,
        }
    }

    /// A physically reasonable starting point for the steady-state solve.
    pub fn initial_guess(&self, inputs: &GasInputs) -> Vec<f64> {
        let l = &self.layout;
        let amb = self.params.ambient;
        let c = &self.core;
        let w = inputs.speed_setpoint;
        let load = (inputs.load_torque / self.max_torque(w)).clamp(0.02, 1.0);
        let fuel = c.fuel_guess(inputs.load_torque, w, load).max(1e-4);
        let air = self.params.air_fuel_ratio * fuel;
        let t2 = self.params.intercooler_temperature;
        let p2 = c
            .intake_port
            .manifold_pressure_for(air, w, load, t2)
            .max(0.2 * amb.pressure);
        let p1 = (1.05 * p2).max(1.02 * amb.pressure);
        let (p3, t_exh) = c.exhaust_guess(w, load, p1);
        let mut y = vec![0.0; l.dim];
        y[l.omega_e] = w;
        y[l.p1] = p1;
        y[l.p2] = p2;
        y[l.t2] = t2;
        y[l.p3] = p3;
        y[l.t3] = t_exh;
        y[l.x_i] = 0.5;
        y[l.x_d] = w;
        y[l.x_wg] = 0.3;
        y[l.m_tank] = self.air_assist.initial_mass();
        c.turbo.guess(p1, p3, t_exh, &l.turbo, &mut y);
        y
    }

    /// Steady operating point at `inputs` for every state, the throttle PID
    /// integrator included (`spool_numerics::steady::solve_steady`).
    ///
    /// Errors when an input is not finite, when the load exceeds the maximum
    /// torque at the commanded speed (or needs the engine to be motored), when
    /// it would need the throttle to open beyond wide open (the turbocharger
    /// cannot supply the air at that speed: the message gives the wide-open
    /// torque), when it needs more fuel than the fuel valve's limit, and when
    /// the solver does not converge; the message names the load and the
    /// maximum torque at that speed.
    pub fn steady_state(&self, inputs: &GasInputs) -> Result<Vec<f64>, SteadyStateError> {
        let w = inputs.speed_setpoint;
        let load = inputs.load_torque;
        let point = SteadyPoint::check(
            w,
            load,
            || Ok(()),
            |w| self.max_torque(w),
            &self.core.friction,
            "the throttle closed",
        )?;
        let l = self.layout;
        let n = l.dim;
        let scale = self.state_nominal();
        let positive: Vec<bool> = (0..n).map(|i| i != l.x_i && i != l.x_wg).collect();
        let solve = |y0: Vec<f64>, inp: &GasInputs, tol: f64| {
            solve_steady(y0, scale, &positive, tol, |y, dy| {
                self.steady_rhs(y, inp, dy)
            })
        };
        // Directly from the initial guess; failing that (Newton can cycle on
        // the kinks of the tabulated compressor map near surge, where a
        // throttled engine's compressor runs), by following the implicit
        // transient from the guess.
        // From the wide-open point (when it exists and makes more than the
        // load) the transient only has to close the throttle, so it is tried
        // first at heavy load.
        let settle = |y0: Vec<f64>, tol: f64| {
            settle_steady(y0, scale, tol, 600.0, |y, dy| {
                self.steady_rhs(y, inputs, dy)
            })
        };
        // Within 1 % of the wide-open torque the throttle is on its stop and
        // the wastegate shut: the steady state sits on both kinks.
        let at_wide_open_edge = |wot_torque: f64| load > (1.0 - WIDE_OPEN_EDGE) * wot_torque;
        let mut wot_cache: Option<Option<(Vec<f64>, GasOutputs)>> = None;
        let mut wot = || {
            wot_cache
                .get_or_insert_with(|| self.wide_open_point(w))
                .clone()
        };
        let mut attempt = |tol: f64| {
            solve(self.initial_guess(inputs), inputs, tol).or_else(|r| {
                let first = match wot() {
                    // Wide open makes no more than the load: no throttle
                    // position carries it, and a transient could only stall.
                    Some((_, o)) if o.brake_torque <= load => return Err(r),
                    // At the edge: Newton from the wide-open point or nothing
                    // (a transient there runs its whole horizon for a point
                    // that is then refused anyway).
                    Some((y, o)) if at_wide_open_edge(o.brake_torque) => {
                        return solve(y, inputs, tol).map_err(|s| s.min(r));
                    }
                    Some((y, _)) => solve(y.clone(), inputs, tol).or_else(|_| settle(y, tol)),
                    None => Err(r),
                };
                first
                    .or_else(|_| settle(self.initial_guess(inputs), tol))
                    .map_err(|s| s.min(r))
            })
        };
        // A scaled residual of 1e-9 is the target; near the maximum torque at
        // low speed the finite-difference Newton can stall just above it, and
        // 1e-8 (rates of 1e-8 of each state's scale per second) is still a
        // steady start.
        let solved = attempt(1e-9).or_else(|r| {
            if r < 1e-7 {
                attempt(1e-8).map_err(|s| s.min(r))
            } else {
                Err(r)
            }
        });
        let beyond_wot = |wot: Option<f64>| {
            point.infeasible(match wot {
                Some(t) => format!(
                    "would need the throttle to open beyond wide open (wide open, the turbocharger supplies air for {t:.0} N.m at that speed)"
                ),
                None => "would need the throttle to open beyond wide open".into(),
            })
        };
        match solved {
            Ok(mut y) => {
                self.settle_wastegate_integrator(&mut y, inputs);
                let out = self.outputs(&y, inputs);
                if out.throttle_demand > 1.0 + 1e-6 || (out.engine_speed - w).abs() > 1e-6 * w {
                    return Err(beyond_wot(wot().map(|(_, o)| o.brake_torque)));
                }
                if out.fuel_limited {
                    return Err(point.infeasible(
                        "needs more fuel than the fuel valve's maximum fueling limit",
                    ));
                }
                Ok(y)
            }
            Err(residual) => match wot().map(|(_, o)| o.brake_torque) {
                Some(t) if load > t => Err(beyond_wot(Some(t))),
                // At the edge Newton's path turns on digits (it found or
                // missed such points as the rotors' bearing friction moved
                // by 1e-4 N.m): say where the load is instead of "not
                // converged".
                Some(t) if at_wide_open_edge(t) => Err(point.infeasible(format!(
                    "is within {:.0} % of what the turbocharger supplies with the throttle wide open ({t:.0} N.m at that speed): no steady start was found this close to the edge; start at a lower load",
                    100.0 * WIDE_OPEN_EDGE
                ))),
                _ => Err(point.not_converged(residual)),
            },
        }
    }

    /// At a steady state where the wastegate is saturated (wide open at light
    /// load, where the engine is throttled below ambient and the compressor
    /// cannot deliver less; shut near the wide-open torque), the clamped
    /// integrator has no rate at any value beyond the limit: put it on the
    /// limit (the value at which the clamping engaged), so a transient from
    /// this point leaves the saturation as soon as the error reverses.
    fn settle_wastegate_integrator(&self, y: &mut [f64], inputs: &GasInputs) {
        let l = &self.layout;
        let c = &self.wastegate.controller;
        let p1 = y[l.p1].clamp(P_FLOOR, P_CEIL);
        let p2 = y[l.p2].clamp(P_FLOOR, P_CEIL);
        let e = c.error(p1, p2, self.outputs(y, inputs).throttle_demand);
        let demand = c.kp * e + y[l.x_wg];
        if demand > 1.0 {
            y[l.x_wg] = 1.0 - c.kp * e;
        } else if demand < 0.0 {
            y[l.x_wg] = -c.kp * e;
        }
    }

    /// Brake torque at steady state with the throttle wide open and the
    /// crankshaft held at `omega` (the turbocharger in equilibrium), N.m;
    /// `None` if that operating point cannot be found.
    pub fn wide_open_torque(&self, omega: f64) -> Option<f64> {
        self.wide_open_point(omega).map(|(_, o)| o.brake_torque)
    }

    /// The wide-open steady point at crankshaft speed `omega`: the full
    /// state (throttle integrator at 1, speed at `omega`) and its outputs.
    pub fn wide_open_point(&self, omega: f64) -> Option<(Vec<f64>, GasOutputs)> {
        let l = self.layout;
        let fixed = [
            l.omega_e,
            l.x_i,
            l.x_d,
            l.x_wg,
            l.turbo.assist_energy,
            l.m_tank,
            l.m_air,
        ];
        let inputs = self.inputs(omega, 0.0);
        let mut full = self.initial_guess(&self.inputs(omega, self.max_torque(omega)));
        full[l.omega_e] = omega;
        full[l.x_i] = 1.0;
        full[l.x_d] = omega;
        // shut whatever the error (e = r_set - p2 / p1 < 1): the point of
        // maximum boost
        full[l.x_wg] = -self.params.boost_kp;
        let mut states = FreeStates::new(full, &fixed);
        let y0 = states.free_part(states.full());
        let scale = states.free_part(self.state_nominal());
        let positive = vec![true; y0.len()];
        let z = solve_steady(y0, &scale, &positive, 1e-9, |z, dz| {
            states.rhs(z, dz, |y, dy| self.rhs(y, &inputs, dy))
        })
        .ok()?;
        let full = states.expand(&z).to_vec();
        let o = self.outputs(&full, &inputs);
        Some((full, o))
    }

    /// The chapter-5 match (eqs. 56-65, `turbo_sizing`) of the generic maps
    /// to this plant's engine at brake power `power` (W) and speed `omega`
    /// (rad/s), with the maps' volumetric efficiency and exhaust temperature
    /// at full load, the data sheet's brake efficiency `efficiency`,
    /// `MATCH_BOOST_LOSS` and the compressor at `MATCH_PRESSURE_INDEX`: the
    /// wheel diameters of `GasParams::single`.
    pub fn match_turbocharger(
        &self,
        power: f64,
        omega: f64,
        efficiency: f64,
    ) -> Result<SizingResult, SizingError> {
        let p = &self.params;
        let mut s = SizingInputs::new(power, p.displacement);
        s.speed_rpm = omega / RPM;
        s.air_fuel_ratio = p.air_fuel_ratio;
        s.thermal_efficiency = efficiency;
        s.lhv = p.lhv;
        s.volumetric_efficiency = self.maps.volumetric_efficiency.eval(omega, 1.0);
        s.manifold_temperature = p.intercooler_temperature;
        s.boost_loss_fraction = MATCH_BOOST_LOSS;
        s.exhaust_temperature = self.maps.exhaust_temperature.eval(omega, 1.0);
        s.pressure_index = Some(MATCH_PRESSURE_INDEX);
        s.parallel = p.single.parallel;
        s.ambient_pressure = p.ambient.pressure;
        s.ambient_temperature = p.ambient.temperature;
        turbo_sizing::size(&s, &self.maps.compressor, &self.maps.turbine)
    }
}
