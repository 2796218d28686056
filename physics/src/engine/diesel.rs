//! The state-based mean-value diesel engine of dissertation chapter 2 (section
//! 2.2, Figure 2-5; Appendix II permutations 1 and 2): the shared components of
//! `crate::engine::components` wired into a state vector and a right-hand side, with
//! one or two turbocharger stages. No FMI code here.
//!
//! State vector (`DieselPlant::state_names` gives the names in order):
//!
//! | two stages (`turbo_stages` = 2, 12 states) | one stage (7 states) |
//! |---|---|
//! | 0 `omega_e` crankshaft speed, rad/s (eq. 28) | 0 `omega_e` |
//! | 1 `omega_hp` high-pressure rotor, rad/s (eq. 17) | 1 `omega_hp` the only rotor |
//! | 2 `omega_lp` low-pressure rotor, rad/s | 2 `p2` intake manifold, Pa (eq. 20) |
//! | 3 `p1` compressor interstage, Pa (eqs. 18-19) | 3 `p3` exhaust manifold, Pa |
//! | 4 `t1` compressor interstage, K | 4 `t3` exhaust manifold, K |
//! | 5 `p2` intake manifold, Pa (eq. 20) | 5 `x_i` governor integrator, kg/s |
//! | 6 `p3` exhaust manifold, Pa (eqs. 18-19) | 6 `x_d` governor derivative filter, rad/s |
//! | 7 `t3` exhaust manifold, K | |
//! | 8 `p4` turbine interstage, Pa (eqs. 18-19) | |
//! | 9 `t4` turbine interstage, K | |
//! | 10 `x_i` governor integrator, kg/s | |
//! | 11 `x_d` governor derivative filter, rad/s | |
//!
//! Inputs: speed setpoint (rad/s), load torque (N.m, positive opposes
//! rotation), and the governor gains held since the last governor sample
//! (`DieselPlant::governor_gains` samples the schedule; the caller holds the
//! result, e.g. on a fixed governor period, so the trajectory does not depend
//! on the communication step).
//!
//! Algebraic loop: the load L = tau_B / tau_max indexes the thermal- and
//! volumetric-efficiency maps that determine tau_B; the right-hand side solves
//! it by a fixed number of secant steps on the fixed point (a contraction:
//! the thermal efficiency varies slowly with load;
//! `plant::EngineCore::cylinders`), so `rhs` stays a smooth, allocation-free
//! function of the state.
//!
//! Stalls: the plant keeps answering at any finite state (speeds near zero or
//! negative included); latching `stalled` below a stall speed is the caller's.

use crate::engine::common::{
    P_CEIL, RPM, SteadyPoint, T_CEIL, TurboIndices, W_CEIL, X_CEIL, positive,
};
pub use crate::engine::common::{ParamError, SteadyStateError, TurboStageParams};
use crate::engine::components::ambient::Ambient;
use crate::engine::components::combustion::{SpeedCurve, SpeedLoadMap, air_fuel_ratio};
use crate::engine::components::compressor::{CompressorFlow, CompressorMap};
use crate::engine::components::friction::LinearFriction;
use crate::engine::components::gas::{GasProperties, P_FLOOR, T_FLOOR};
use crate::engine::components::governor::{GainSchedule, Governor, GovernorGains};
use crate::engine::components::intercooler::IsothermalPlenum;
use crate::engine::components::rotor::TURBO_RUNDOWN_TIME;
use crate::engine::components::turbine::{TurbineFlow, TurbineMap};
use crate::engine::components::turbo_assist::{DEFAULT_ASSIST, TurboAssistParams};
pub use crate::engine::maps::MapSet;
use crate::engine::plant::{EngineCore, EngineMaps, EngineParams, StateTable, evaluate_checked};
use serde::{Deserialize, Serialize};
use spool_numerics::steady::{settle_transient, solve_steady};
use spool_numerics::table::MapError;
use spool_units::{KILOGRAM_PER_S, NEWTON_METRE};

/// Parameters of the diesel plant. Every default says where it comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DieselParams {
    /// 1 or 2 turbocharger stages. Default 2 (QSK50: two-stage aftercooled,
    /// Table 2-1).
    pub turbo_stages: u32,
    /// Total displacement, m^3. Default 0.0503 (QSK50 50.3 L, modeling notes).
    pub displacement: f64,
    /// Fuel lower heating value, J/kg. Default 42.8e6 (diesel, modeling notes).
    pub lhv: f64,
    /// Ambient (compressor inlet, turbine outlet). Default 100 kPa, 298 K
    /// (ISO 3046 reference conditions; air-filter and exhaust-system pressure
    /// losses neglected, as in the dissertation's infinite chambers).
    pub ambient: Ambient,
    /// Intake manifold temperature held by the aftercooler, K. Default 325 K
    /// (52 degC: low-temperature aftercooled Tier 2 engines run 45-60 degC;
    /// estimate).
    pub intake_manifold_temperature: f64,
    /// Compressor interstage plenum volume V_1, m^3. Default 0.0375
    /// (0.75 V_d; modeling notes: 0.5-1 V_d).
    pub volume_compressor_interstage: f64,
    /// Intercooler + intake manifold volume V_2, m^3. Default 0.10 (2 V_d;
    /// modeling notes: 1.5-2 V_d).
    pub volume_intake: f64,
    /// Exhaust manifold volume V_3, m^3. Default 0.075 (1.5 V_d).
    pub volume_exhaust: f64,
    /// Turbine interstage plenum volume V_4, m^3. Default 0.0375 (0.75 V_d).
    pub volume_turbine_interstage: f64,
    /// High-pressure stage (two stages). Defaults: two turbochargers in
    /// parallel per stage (QSK50 two-stage layout); compressor wheels 108 mm
    /// (HP) and 144 mm (LP) from eq. 59 by hand at the rated air flow
    /// (about 2.8 kg/s, phi_req about 0.2, equal stage pressure ratios);
    /// turbine wheels 140 mm (HP) and 180 mm (LP), about 1.3 times the
    /// compressor wheels (the generic maps' speed ranges, c0 up to 2.79 on
    /// the compressor and 1.78 on the turbine, put the original rotor's
    /// wheels at about equal size; larger turbine wheels here give the
    /// two-stage pressure ratio at rated flow), picked so the boost rises
    /// from 1.6 bar at 10 % load to 4.3 bar at full load at 1800 rpm with a
    /// full-load AFR of 27 (not the full eq. 61-65 solve, which is for one
    /// stage). Rotor inertia of one HP turbocharger 4.2e-3 kg m^2: the r^5
    /// scaling of the modeling notes from 2e-4 kg m^2 at 40 mm radius,
    /// applied to both wheels, 2e-4 [(54/40)^5 + (70/40)^5] (the turbine
    /// wheel scaled like the compressor wheel: its nickel alloy is denser,
    /// its blades thinner); the notes' band is a factor of 3 either way.
    pub hp: TurboStageParams,
    /// Low-pressure stage (two stages); inertia 1.53e-2 kg m^2, the same
    /// scaling: 2e-4 [(72/40)^5 + (90/40)^5].
    pub lp: TurboStageParams,
    /// The only stage when `turbo_stages` = 1 (permutation 1): two
    /// turbochargers, 130 mm compressor and 160 mm turbine wheels (hand
    /// estimate, not calibrated), inertia 8.7e-3 kg m^2 (the scaling above).
    /// One stage of the generic compressor map cannot reach the two-stage
    /// boost (its surge line ends at a pressure ratio of 4.0): at 1800 rpm the
    /// full-load AFR is 21, so with the two-stage smoke limit (`afr_min` 25.75)
    /// this engine carries about 45 % of the maximum torque; give it
    /// `ONE_STAGE_AFR_MIN` to use its whole range.
    pub single: TurboStageParams,
    /// Linear friction. Default 20 kW at 600 rpm (FMEP 0.8 bar) and 100 kW at
    /// 1900 rpm (FMEP 1.25 bar on 50.3 L; large diesels 1-1.5 bar at rated);
    /// checked against the QSK50 BSFC data (brake efficiency at 1800 rpm).
    pub friction: LinearFriction,
    /// Crankshaft inertia J of engine, flywheel and dynamometer, kg m^2.
    /// Default 40: calibrated on the Table 2-6 experiment ramps at 31 -> 53 %
    /// and 53 -> 74 % jointly with the high-load governor gains (the fit is
    /// flat in J between about 40 and 120 with re-tuned gains; 40 was kept as
    /// the test cell's, which has far less inertia than a genset with its
    /// alternator, 80-120 kg m^2).
    pub crank_inertia: f64,
    /// Minimum air-fuel ratio R_min of the smoke limit (section 2.2.7:
    /// m_f,smoke = m_a / R_min, with m_a the air flow into the cylinders).
    /// Default 25.75, calibrated on the section 2.1.1 ramps (700 -> 3700
    /// lb-ft at 1800 rpm): at 294 lb-ft/s the lowest AFR is 26.9 (clear), at
    /// 500 lb-ft/s and 833 lb-ft/s the limit binds; the Table 2-6 ramps stay
    /// clear of it (their lowest AFR is 27.0, on 53 -> 74 %) and the
    /// full-load AFR at 1800 rpm is 26.9. Modeling notes: 17.7 hard floor,
    /// 18-25 a reasonable Tier 2 range. The three 2.1.1 outcomes hold from
    /// about 25.25 (the 500 lb-ft/s ramp dips 8.1 %) to below 26.25 (there
    /// it stalls too): 25.75 is the middle of that window (RK4 on the plant).
    pub afr_min: f64,
    /// Lower fuel limit, kg/s. Default 0 (fuel cut).
    pub fuel_min: f64,
    /// Governor derivative filter coefficient N_f, 1/s. Default 50 (a 20 ms
    /// filter; inert while the scheduled kd is 0).
    pub derivative_filter: f64,
    /// Speed floor in the indicated-torque division, rad/s. Default 5.
    pub speed_floor: f64,
    /// Compressor flow coefficient per unit pressure deficit below PR = 1
    /// (restriction-like flow of a slow wheel). Default 1.0.
    pub compressor_restriction: f64,
    /// Coast-down time constant of a turbocharger rotor with no gas flow, s
    /// (`components::rotor`). Default 60 s [E].
    pub turbo_rundown_time: f64,
    /// Electric assist on the high-pressure rotor (`components::turbo_assist`,
    /// section 4.4). Default `DEFAULT_ASSIST` [E], idle until commanded.
    pub turbo_assist: TurboAssistParams,
    /// Rated speed, rad/s: the speed the governor's droop is a fraction of.
    /// Default 1900 rpm (QSK50: 2500 hp at 1900 rpm) [D].
    pub rated_speed: f64,
    /// Stall speed, rad/s, for the caller's stall detection. Default 300 rpm
    /// (half the 600 rpm low idle of Table 8-9).
    pub stall_speed: f64,
}

impl Default for DieselParams {
    fn default() -> Self {
        DieselParams {
            turbo_stages: 2,
            displacement: 0.0503,
            lhv: 42.8e6,
            ambient: Ambient::default(),
            intake_manifold_temperature: 325.0,
            volume_compressor_interstage: 0.0375,
            volume_intake: 0.10,
            volume_exhaust: 0.075,
            volume_turbine_interstage: 0.0375,
            hp: TurboStageParams {
                compressor_diameter: 0.108,
                turbine_diameter: 0.14,
                parallel: 2.0,
                inertia: 4.2e-3,
            },
            lp: TurboStageParams {
                compressor_diameter: 0.144,
                turbine_diameter: 0.18,
                parallel: 2.0,
                inertia: 1.53e-2,
            },
            single: TurboStageParams {
                compressor_diameter: 0.130,
                turbine_diameter: 0.16,
                parallel: 2.0,
                inertia: 8.7e-3,
            },
            friction: LinearFriction {
                power_idle: 20.0e3,
                speed_idle: 600.0 * RPM,
                power_rated: 100.0e3,
                speed_rated: 1900.0 * RPM,
            },
            crank_inertia: 40.0,
            afr_min: 25.75,
            fuel_min: 0.0,
            derivative_filter: 50.0,
            speed_floor: 5.0,
            compressor_restriction: 1.0,
            turbo_rundown_time: TURBO_RUNDOWN_TIME,
            turbo_assist: DEFAULT_ASSIST,
            rated_speed: 1900.0 * RPM,
            stall_speed: 300.0 * RPM,
        }
    }
}

impl DieselParams {
    /// The smoke limit `afr_min` for a one-stage engine (see `single`): one
    /// stage of the generic compressor map does not reach the two-stage
    /// boost, and the chapter-5 sizing matches one stage at an AFR of 23.
    pub const ONE_STAGE_AFR_MIN: f64 = 20.0;

    /// Check every parameter is in range.
    pub fn validate(&self) -> Result<(), ParamError> {
        EngineParams::from(self).validate()?;
        positive(
            "intake_manifold_temperature",
            self.intake_manifold_temperature,
        )?;
        positive("volume_intake", self.volume_intake)?;
        self.governor()
            .validate()
            .map_err(|m| ParamError::new("governor", m))
    }

    fn governor(&self) -> Governor {
        Governor {
            afr_min: self.afr_min,
            fuel_min: self.fuel_min,
            derivative_filter: self.derivative_filter,
        }
    }
}

/// Every map the diesel plant reads.
#[derive(Debug, Clone, PartialEq)]
pub struct DieselMaps {
    pub compressor: CompressorMap,
    pub turbine: TurbineMap,
    pub volumetric_efficiency: SpeedLoadMap,
    pub thermal_efficiency: SpeedLoadMap,
    pub exhaust_temperature: SpeedLoadMap,
    pub max_torque: SpeedCurve,
    pub max_fueling: SpeedCurve,
    pub gain_schedule: GainSchedule,
}

impl DieselMaps {
    /// File names of the maps, in `resources/`.
    pub const FILES: [&'static str; 8] = [
        "compressor_map.json",
        "turbine_map.json",
        "volumetric_efficiency.json",
        "thermal_efficiency.json",
        "exhaust_temperature.json",
        "max_torque.json",
        "max_fueling.json",
        "gain_schedule.json",
    ];
}

impl MapSet for DieselMaps {
    fn read(text: &mut dyn FnMut(&str) -> Result<String, MapError>) -> Result<Self, MapError> {
        let [cm, tm, ve, th, tx, mt, mf, gs] = Self::FILES;
        Ok(DieselMaps {
            compressor: CompressorMap::from_json(cm, &text(cm)?)?,
            turbine: TurbineMap::from_json(tm, &text(tm)?)?,
            volumetric_efficiency: SpeedLoadMap::from_json(ve, &text(ve)?, &["1"], 0.05, 1.5)?,
            thermal_efficiency: SpeedLoadMap::from_json(th, &text(th)?, &["1"], 0.01, 0.7)?,
            exhaust_temperature: SpeedLoadMap::from_json(tx, &text(tx)?, &["K"], 200.0, 2000.0)?,
            max_torque: SpeedCurve::from_json(mt, &text(mt)?, NEWTON_METRE, 1.0, 1e7)?,
            max_fueling: SpeedCurve::from_json(mf, &text(mf)?, KILOGRAM_PER_S, 1e-6, 100.0)?,
            gain_schedule: GainSchedule::from_json(gs, &text(gs)?)?,
        })
    }
}

/// Inputs of the right-hand side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DieselInputs {
    /// Commanded engine speed, rad/s.
    pub speed_setpoint: f64,
    /// Torque the driven machine applies, N.m (positive opposes rotation).
    pub load_torque: f64,
    /// Governor gains held since the last governor sample.
    pub gains: GovernorGains,
    /// The engine controller has shut the engine down (a stall): the fuel is
    /// off whatever the governor asks (its derivative on a falling speed
    /// would otherwise fuel an engine that is coasting down under its load).
    pub shut_down: bool,
    /// Electrical power commanded of the turbocharger assist, W.
    pub turbo_assist_power: f64,
}

/// Everything the plant reports at one state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DieselOutputs {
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
    /// Intake manifold pressure p2, Pa.
    pub intake_manifold_pressure: f64,
    /// Intake manifold temperature T2, K.
    pub intake_manifold_temperature: f64,
    /// Exhaust manifold pressure p3, Pa.
    pub exhaust_manifold_pressure: f64,
    /// Exhaust manifold temperature T3, K.
    pub exhaust_manifold_temperature: f64,
    /// Compressor interstage pressure p1, Pa (ambient with one stage).
    pub compressor_interstage_pressure: f64,
    /// Compressor interstage temperature T1, K.
    pub compressor_interstage_temperature: f64,
    /// Turbine interstage pressure p4, Pa (ambient with one stage).
    pub turbine_interstage_pressure: f64,
    /// Turbine interstage temperature T4, K.
    pub turbine_interstage_temperature: f64,
    /// Gas temperature leaving the cylinders (Table 8-7), K.
    pub cylinder_exhaust_temperature: f64,
    /// High-pressure (or only) rotor speed, rad/s.
    pub turbo_speed: f64,
    /// Low-pressure rotor speed, rad/s; 0 with one stage.
    pub turbo_speed_lp: f64,
    /// Fuel held at the smoke limit now.
    pub smoke_limited: bool,
    /// Fuel held at an upper limit (smoke or maximum fueling).
    pub fuel_limited: bool,
    /// Brake torque times speed, W.
    pub mechanical_power: f64,
    /// Unsaturated governor output, kg/s.
    pub fuel_demand: f64,
    /// Upper fuel limit min(smoke, max fueling), kg/s.
    pub fuel_limit: f64,
    /// Smoke limit m_a / AFR_min, kg/s.
    pub fuel_limit_smoke: f64,
    /// Maximum fueling at the current speed, kg/s.
    pub fuel_limit_max_fueling: f64,
    /// High-pressure (or only) compressor.
    pub hp_compressor: CompressorFlow,
    /// Low-pressure compressor (zero with one stage).
    pub lp_compressor: CompressorFlow,
    /// High-pressure (or only) turbine.
    pub hp_turbine: TurbineFlow,
    /// Low-pressure turbine (zero with one stage).
    pub lp_turbine: TurbineFlow,
    /// Mechanical power the turbocharger assist gives the rotor(s), W.
    pub turbo_assist_shaft_power: f64,
    /// Electrical energy the assist has used, J.
    pub turbo_assist_energy: f64,
    /// The rotor speed the assist respects (its tip speed limit on the
    /// high-pressure compressor wheel), rad/s.
    pub turbo_assist_speed_limit: f64,
}

/// Indices of the states (None where a stage is absent).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateLayout {
    pub omega_e: usize,
    /// The turbocharger train's: rotors `omega_hp`, `omega_lp`, compressor
    /// interstage `p1`, `t1`, turbine interstage `p4`, `t4`.
    pub turbo: TurboIndices,
    pub p2: usize,
    pub p3: usize,
    pub t3: usize,
    pub x_i: usize,
    pub x_d: usize,
    pub dim: usize,
}

const STATES_2: StateTable = StateTable {
    names: &[
        "omega_e", "omega_hp", "omega_lp", "p1", "t1", "p2", "p3", "t3", "p4", "t4", "x_i", "x_d",
        "e_assist",
    ],
    nominal: &[
        100.0, 1000.0, 1000.0, 1e5, 300.0, 1e5, 1e5, 300.0, 1e5, 300.0, 0.01, 100.0, 1.0,
    ],
};
const STATES_1: StateTable = StateTable {
    names: &[
        "omega_e", "omega_hp", "p2", "p3", "t3", "x_i", "x_d", "e_assist",
    ],
    nominal: &[100.0, 1000.0, 1e5, 1e5, 300.0, 0.01, 100.0, 1.0],
};

/// Scaled-residual tolerance of the steady-state solve.
const STEADY_TOL: f64 = 1e-9;

/// The two-stage (or one-stage) turbocharged diesel plant.
#[derive(Debug, Clone)]
pub struct DieselPlant {
    params: DieselParams,
    maps: DieselMaps,
    layout: StateLayout,
    states: StateTable,
    /// The turbocharger train into the intake manifold, the exhaust
    /// manifold, the cylinders and the crankshaft (shared wiring).
    core: EngineCore,
    intake: IsothermalPlenum,
    governor: Governor,
}

impl DieselPlant {
    /// Build the plant from validated parameters and loaded maps.
    pub fn new(params: DieselParams, maps: DieselMaps) -> Result<Self, ParamError> {
        params.validate()?;
        let (layout, states) = if params.turbo_stages == 2 {
            let layout = StateLayout {
                omega_e: 0,
                turbo: TurboIndices::two_stages(1, 8, 12),
                p2: 5,
                p3: 6,
                t3: 7,
                x_i: 10,
                x_d: 11,
                dim: 13,
            };
            (layout, STATES_2)
        } else {
            let layout = StateLayout {
                omega_e: 0,
                turbo: TurboIndices::one_stage(1, 7),
                p2: 2,
                p3: 3,
                t3: 4,
                x_i: 5,
                x_d: 6,
                dim: 8,
            };
            (layout, STATES_1)
        };
        Ok(DieselPlant {
            layout,
            states,
            core: EngineCore::new(&EngineParams::from(&params), EngineMaps::from(&maps)),
            intake: IsothermalPlenum {
                volume: params.volume_intake,
                temperature: params.intake_manifold_temperature,
                gas: GasProperties::AIR,
            },
            governor: params.governor(),
            params,
            maps,
        })
    }

    /// The default QSK50-class two-stage plant with the shipped maps.
    pub fn qsk50() -> Result<Self, String> {
        let maps = DieselMaps::shipped().map_err(|e| e.to_string())?;
        DieselPlant::new(DieselParams::default(), maps).map_err(|e| e.to_string())
    }

    pub fn params(&self) -> &DieselParams {
        &self.params
    }

    pub fn maps(&self) -> &DieselMaps {
        &self.maps
    }

    /// Number of states.
    pub fn dim(&self) -> usize {
        self.layout.dim
    }

    pub fn layout(&self) -> &StateLayout {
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

    /// Maximum brake torque at engine speed `omega`, N.m (Table 8-9).
    pub fn max_torque(&self, omega: f64) -> f64 {
        self.maps.max_torque.eval(omega.abs())
    }

    /// Sample the gain schedule at load fraction `load` (held by the caller
    /// until the next governor sample).
    pub fn governor_gains(&self, load: f64) -> GovernorGains {
        self.maps.gain_schedule.gains(load)
    }

    /// Inputs at a speed setpoint and load, with the gains scheduled at the
    /// load fraction the load is of the maximum torque at the setpoint.
    pub fn inputs(&self, speed_setpoint: f64, load_torque: f64) -> DieselInputs {
        let l = load_torque / self.max_torque(speed_setpoint).max(1.0);
        DieselInputs {
            speed_setpoint,
            load_torque,
            gains: self.governor_gains(l),
            shut_down: false,
            turbo_assist_power: 0.0,
        }
    }

    /// Right-hand side dy/dt = f(y, inputs). Allocation-free; finite for any
    /// finite state. `y` and `dy` must have `dim()` elements (shorter slices
    /// leave `dy` untouched).
    pub fn rhs(&self, y: &[f64], inputs: &DieselInputs, dy: &mut [f64]) {
        self.rhs_outputs(y, inputs, dy);
    }

    /// Right-hand side and the outputs at the same state, in one evaluation
    /// (the FMU layer needs the brake torque and load inside its own
    /// right-hand side).
    pub fn rhs_outputs(&self, y: &[f64], inputs: &DieselInputs, dy: &mut [f64]) -> DieselOutputs {
        evaluate_checked(self.layout.dim, y, Some(dy), |dy| {
            self.evaluate(y, inputs, dy, &self.governor)
        })
    }

    /// Outputs at a state.
    pub fn outputs(&self, y: &[f64], inputs: &DieselInputs) -> DieselOutputs {
        evaluate_checked(self.layout.dim, y, None, |dy| {
            self.evaluate(y, inputs, dy, &self.governor)
        })
    }

    fn evaluate(
        &self,
        y: &[f64],
        inputs: &DieselInputs,
        dy: Option<&mut [f64]>,
        governor: &Governor,
    ) -> DieselOutputs {
        let l = &self.layout;
        // States are read through bounds far outside any operating point, so
        // that no product below overflows for any finite state.
        let w = y[l.omega_e].clamp(-W_CEIL, W_CEIL);
        let p2 = y[l.p2].clamp(P_FLOOR, P_CEIL);
        let p3 = y[l.p3].clamp(P_FLOOR, P_CEIL);
        let t3 = y[l.t3].clamp(T_FLOOR, T_CEIL);
        let x_i = y[l.x_i].clamp(-X_CEIL, X_CEIL);
        let x_d = y[l.x_d].clamp(-W_CEIL, W_CEIL);

        // --- turbocharging (compressors into the intake manifold, turbines
        // from the exhaust manifold, interstage plenums) ---
        let c = &self.core;
        let ts = c.turbo.state(y, &l.turbo);
        let tf = c.turbo.evaluate(&ts, p2, p3, t3, inputs.turbo_assist_power);
        let hpc = tf.hp_compressor;

        // --- combustion, friction, governor (load loop) ---
        let wa = w.abs();
        let tau_max = self.maps.max_torque.eval(wa);
        let mf_curve = self.maps.max_fueling.eval(wa);
        let error = inputs.speed_setpoint - w;
        let cyl = c.cylinders(self.intake.density(p2), w, tau_max, |air| {
            let limits = governor.limits(air, mf_curve);
            let gov = governor.output(&inputs.gains, error, x_i, w, x_d, &limits);
            (if inputs.shut_down { 0.0 } else { gov.fuel }, (limits, gov))
        });
        let (limits, gov) = cyl.control;
        let (load, air, fuel) = (cyl.load, cyl.air, cyl.fuel);
        let (tau_i, tau_f, tau_b) = (cyl.indicated_torque, cyl.friction_torque, cyl.brake_torque);
        let (m_exh, t_exh) = (cyl.exhaust_mass_flow, cyl.exhaust_temperature);

        if let Some(dy) = dy {
            dy[l.omega_e] = c.crankshaft.acceleration(tau_b, inputs.load_torque);
            c.turbo.write_rates(&tf, &l.turbo, dy);
            dy[l.p2] = self.intake.pressure_rate(hpc.mass_flow, air);
            let (dp3, dt3) =
                c.exhaust_manifold
                    .derivatives(p3, t3, m_exh, t_exh, tf.hp_turbine.mass_flow);
            dy[l.p3] = dp3;
            dy[l.t3] = dt3;
            dy[l.x_i] = governor.integrator_rate(&inputs.gains, error, &gov);
            dy[l.x_d] = governor.filter_rate(w, x_d);
        }

        DieselOutputs {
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
            intake_manifold_pressure: p2,
            intake_manifold_temperature: self.intake.temperature,
            exhaust_manifold_pressure: p3,
            exhaust_manifold_temperature: t3,
            compressor_interstage_pressure: ts.p_ci,
            compressor_interstage_temperature: ts.t_ci,
            turbine_interstage_pressure: ts.p_ti,
            turbine_interstage_temperature: ts.t_ti,
            cylinder_exhaust_temperature: t_exh,
            turbo_speed: ts.omega_hp,
            turbo_speed_lp: ts.omega_lp,
            smoke_limited: gov.smoke_limited && !inputs.shut_down,
            fuel_limited: gov.saturated_high,
            mechanical_power: tau_b * w,
            fuel_demand: gov.demand,
            fuel_limit: limits.upper,
            fuel_limit_smoke: limits.smoke,
            fuel_limit_max_fueling: limits.max_fueling,
            hp_compressor: tf.hp_compressor,
            lp_compressor: tf.lp_compressor,
            hp_turbine: tf.hp_turbine,
            lp_turbine: tf.lp_turbine,
            turbo_assist_shaft_power: tf.assist.shaft_power,
            turbo_assist_energy: y[l.turbo.assist_energy],
            turbo_assist_speed_limit: c.turbo.assist.speed_limit,
        }
    }

    /// A physically reasonable starting point for the steady-state solve.
    pub fn initial_guess(&self, inputs: &DieselInputs) -> Vec<f64> {
        let l = &self.layout;
        let amb = self.params.ambient;
        let c = &self.core;
        let w = inputs.speed_setpoint;
        let load = (inputs.load_torque / self.max_torque(w)).clamp(0.0, 1.0);
        let fuel = c.fuel_guess(inputs.load_torque, w, load).max(0.0);
        let afr = 45.0 - 20.0 * load;
        let air = (afr * fuel).max(1e-3);
        let t2 = self.params.intake_manifold_temperature;
        let p2 = c
            .intake_port
            .manifold_pressure_for(air, w, load, t2)
            .max(1.05 * amb.pressure);
        let (p3, t_exh) = c.exhaust_guess(w, load, p2);
        let mut y = vec![0.0; l.dim];
        y[l.omega_e] = w;
        y[l.p2] = p2;
        y[l.p3] = p3;
        y[l.t3] = t_exh;
        y[l.x_i] = fuel;
        y[l.x_d] = w;
        c.turbo.guess(p2, p3, t_exh, &l.turbo, &mut y);
        y
    }

    /// Steady operating point at `inputs` for every state, the governor
    /// integrator included: pseudo-transient continuation (implicit Euler with
    /// a growing pseudo time step) ending in plain Newton iterations on
    /// rhs = 0, with a finite-difference Jacobian and nalgebra's LU.
    ///
    /// Errors when an input is not finite, when the load exceeds the maximum
    /// torque at the commanded speed (or needs the engine to be motored), when
    /// the solution needs more fuel than the governor's limits allow (smoke
    /// limit), and when the solver does not converge; the message names the
    /// load and the maximum torque at that speed.
    pub fn steady_state(&self, inputs: &DieselInputs) -> Result<Vec<f64>, SteadyStateError> {
        let w = inputs.speed_setpoint;
        let point = SteadyPoint::check(
            w,
            inputs.load_torque,
            || check_gains(&inputs.gains),
            |w| self.max_torque(w),
            &self.core.friction,
            "the fuel cut",
        )?;

        let n = self.layout.dim;
        let positive: Vec<bool> = (0..n).map(|i| i != self.layout.x_i).collect();
        let scale = self.state_nominal();
        // Solved without the smoke limit, then checked against it below: a
        // steady state the limit does not cap is one whatever the limit, but
        // a path to it that crosses the limit (the air path lags the fuel on
        // the way from the guess) would stall the solver short of it.
        let unlimited = Governor {
            afr_min: f64::MIN_POSITIVE,
            ..self.governor
        };
        let rhs = |y: &[f64], dy: &mut [f64]| {
            self.evaluate(y, inputs, Some(&mut *dy), &unlimited);
            self.core.turbo.hold_stores(&self.layout.turbo, y, dy);
        };
        let solve = |y0: Vec<f64>| solve_steady(y0, scale, &positive, STEADY_TOL, rhs);
        // Newton with pseudo-transient continuation from the guess; where it
        // stalls (on a kink of the tabulated maps, or cycling between the
        // pieces of the bilinear maps a few ulps from the root: residuals of
        // 1e-7 have been seen), follow the implicit transient from the guess
        // (`settle_steady`, which goes wherever the dynamics go) and polish
        // the result with Newton. The tolerance stays 1e-9 scaled.
        let y = match solve(self.initial_guess(inputs)) {
            Ok(y) => y,
            Err(r) => {
                let (y, rs) =
                    settle_transient(self.initial_guess(inputs), scale, STEADY_TOL, 600.0, rhs);
                if rs < STEADY_TOL {
                    solve(y.clone()).unwrap_or(y)
                } else {
                    // A transient that does not come to rest with the fuel
                    // held at its limit and the speed below the setpoint is
                    // creeping along the smoke limit: the load is beyond what
                    // the limits allow (reported below), not a solver failure.
                    let out = self.outputs(&y, inputs);
                    if !(out.fuel_limited && out.engine_speed < w) {
                        return Err(point.not_converged(rs.min(r)));
                    }
                    y
                }
            }
        };
        let out = self.outputs(&y, inputs);
        if out.fuel_limited && out.fuel_demand > out.fuel_limit * (1.0 + 1e-6) {
            let why = if out.smoke_limited {
                "needs more fuel than the smoke limit (minimum air-fuel ratio) allows"
            } else {
                "needs more fuel than the maximum-fueling curve allows"
            };
            return Err(point.infeasible(why));
        }
        if (out.engine_speed - w).abs() > 1e-6 * w {
            return Err(point.not_converged((out.engine_speed - w).abs() / w));
        }
        Ok(y)
    }
}

/// The governor gains a steady state is solved with: finite and >= 0, and an
/// integral gain > 0 (without one the integrator has no steady value).
fn check_gains(gains: &GovernorGains) -> Result<(), SteadyStateError> {
    for (name, v) in [
        ("gains.kp", gains.kp),
        ("gains.ki", gains.ki),
        ("gains.kd", gains.kd),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(SteadyStateError::InvalidInput { name, value: v });
        }
    }
    if gains.ki <= 0.0 {
        return Err(SteadyStateError::InvalidInput {
            name: "gains.ki",
            value: gains.ki,
        });
    }
    Ok(())
}
