//! The frac driveline of dissertation chapter 4 (section 4.2, Figures 4-1 and
//! 4-13 to 4-15): the components of [`crate::components`] wired into one state
//! vector and a right-hand side. No FMI code here.
//!
//! Power path: the engine imposes the impeller speed (input) -> locking torque
//! converter (eqs. 34-40, turbine inertia inside) -> transmission (eqs. 41-43,
//! gear ratio from the shift logic) -> output shaft inertia -> rigid reduction
//! gear box (6.353:1) -> pump crankshaft and its inertia -> five cylinders 72
//! degrees apart (eqs. 44-48, compressible chambers, check valves)
//! between a constant suction pressure and a discharge header, which feeds
//! the constant discharge pressure (the well; both pressures are inputs)
//! through a check valve and returns to the suction through the relief
//! valve the input `relief_command` opens (`components::discharge_header`:
//! with the relief shut the header is at the discharge pressure exactly).
//!
//! State vector (`DrivelinePlant::state_names`):
//!
//! | index | name | unit | equation |
//! |---|---|---|---|
//! | 0 | `omega_turbine` turbine speed | rad/s | 38 (unlocked), 40 (locked) |
//! | 1 | `torque_ratio` lagged converter torque ratio R_t | 1 | 34 |
//! | 2 | `twist` transmission angle phi | rad | 41 |
//! | 3 | `omega_output` transmission output shaft speed | rad/s | Newton, shaft + reflected pump inertia |
//! | 4 | `crank_cos` cos of the pump crank angle theta | 1 | d/dt = -omega_p sin |
//! | 5 | `crank_sin` sin of the pump crank angle theta | 1 | d/dt = omega_p cos |
//!
//! The crank angle is carried as (cos, sin) of a rotation, not as an angle:
//! the states stay bounded (an angle grows without end and the relative
//! tolerance on it loosens as it does), and the right-hand side needs no
//! trigonometry. A radial term k_r (1 - c^2 - s^2) keeps the pair on the unit
//! circle; the rhs reads the angle from the normalised pair. Cylinder i
//! (i = 0..4) sits at theta + 2 pi i / 5; cylinder 0 is at top dead centre
//! when theta = 0.
//!
//! The chamber pressures are not states: each chamber is sealed, filling or
//! discharging ([`Chambers`], see `components::pump_cylinder`), sealed its
//! pressure is the chamber equation solved in closed form from where it
//! sealed, open it follows the valve law (discharging, from the header
//! pressure, solved first, in closed form, from the discharging chambers'
//! flows; not at all with the relief shut). The modes switch at the zero
//! crossings of [`DrivelinePlant::events`], where [`advance`] stops the
//! integrator and restarts it.
//!
//! Pressures are gauge (Pa above the atmosphere on the back of the plungers).
//! The lock-up clutch and the engaged gear are pure functions of time since
//! the last gear command ([`ShiftState`]): the right-hand side is smooth in
//! the state but jumps at the new-ratio and relock times, so a caller stops
//! its integrator there ([`DrivelinePlant::next_event_after`]) and resets it.

use crate::driveline::components::check_valve::CheckValve;
use crate::driveline::components::discharge_header::{HeaderFlow, ReliefValve};
use crate::driveline::components::pump_cylinder::{
    Chamber, ChamberMode, CylinderFlow, PumpCylinder,
};
use crate::driveline::components::shift_logic::{GEARS, ShiftLogic, ShiftState};
use crate::driveline::components::torque_converter::{ConverterFlow, TorqueConverter};
use crate::driveline::components::transmission::{Transmission, TransmissionFlow};
use crate::driveline::equipment::Equipment;
use serde::{Deserialize, Serialize};
use spool_numerics::held::Held;
use spool_numerics::integrator::{
    Integrator, IntegratorError, IntegratorOptions, Method, OdeSystem,
};
use std::f64::consts::{PI, TAU};
use std::fmt;

/// Number of pump cylinders.
pub const CYLINDERS: usize = 5;
/// Number of states.
pub const DIM: usize = 6;
/// Number of event functions: two per chamber (see `PumpCylinder::events`).
pub const EVENTS: usize = 2 * CYLINDERS;

/// The five chambers' discrete states (valve mode, sealing pressure and
/// volume): the plant's discrete state besides the shift logic.
pub type Chambers = [Chamber; CYLINDERS];
pub use spool_units::{M_PER_INCH as INCH, PA_PER_PSI as PSI};

/// State indices.
pub const OMEGA_TURBINE: usize = 0;
pub const TORQUE_RATIO: usize = 1;
pub const TWIST: usize = 2;
pub const OMEGA_OUTPUT: usize = 3;
pub const CRANK_COS: usize = 4;
pub const CRANK_SIN: usize = 5;

const NAMES: [&str; DIM] = [
    "omega_turbine",
    "torque_ratio",
    "twist",
    "omega_output",
    "crank_cos",
    "crank_sin",
];

/// Rate at which the crank (cos, sin) pair is pulled back onto the unit
/// circle, 1/s.
const CRANK_RADIUS_GAIN: f64 = 10.0;
/// Bounds applied to the states inside the right-hand side (never reached in
/// operation), so nothing overflows for any finite state: speeds rad/s,
/// twist rad, pressures Pa.
const W_CEIL: f64 = 1e4;
const TWIST_CEIL: f64 = 1e7;
const P_CEIL: f64 = 1e10;

/// Parameters of the driveline. Every default says where it comes from
/// ([D] datasheet, [T] the dissertation's tables, [E] estimate, as in the
/// modeling notes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DrivelineParams {
    /// Converter speed-ratio breakpoints in [0, 1), strictly increasing from
    /// 0 (R = 1, no torque, is appended). Default: Table 4-1's rows 0, 0.1,
    /// 0.98, 0.99 [T] with 0.2 .. 0.95 filled in (see
    /// `components::torque_converter`).
    pub converter_speed_ratio: Vec<f64>,
    /// Converter torque ratio R_t* at those speed ratios. Default: Table 4-1
    /// ends [T], filled by 1.61 - 0.6 R - 0.1208 R^19.77 [E].
    pub converter_torque_ratio: Vec<f64>,
    /// Converter capacity factor K, rpm / sqrt(lb-ft). Default: Table 4-1
    /// ends [T] (25.61 at stall), the usual flat-then-rising shape between
    /// [E].
    pub converter_capacity_factor: Vec<f64>,
    /// Turbine inertia I_T (turbine and transmission input), kg m^2. Default
    /// 1.0 [E: the turbine of a 23 in frac converter, Twin Disc 8-FLW-2302
    /// class, with the transmission's input gears].
    pub turbine_inertia: f64,
    /// Torque-ratio lag k1, s (eq. 34). Default 0.05 [E: a fluid coupling's
    /// torque builds within a few hundredths of a second].
    pub converter_ratio_time_constant: f64,
    /// Clutch slip time constant k2, s (eq. 40). Default 0.2 [E: a wet
    /// lock-up clutch engages in a few tenths of a second].
    pub converter_clutch_time_constant: f64,
    /// Impeller speed below which the speed ratio is regularised, rad/s.
    /// Default 1 (numerical).
    pub converter_speed_floor: f64,
    /// Transmission spring k, N.m/rad. Default 1000 (Table 4-2) [T].
    pub transmission_stiffness: f64,
    /// Transmission damping c, N.m s/rad. Default 50 (Table 4-2) [T].
    pub transmission_damping: f64,
    /// Gear ratios G (input / output speed) of gears 1..8. The dissertation's
    /// eight-speed ratios are not published. Default 3.75, 3.17, 2.69, 2.20,
    /// 1.77, 1.58, 1.27, 1.00: the Allison 9000-series seven-speed frac ratios
    /// (3.75 / 2.69 / 2.20 / 1.77 / 1.58 / 1.27 / 1.00, modeling notes [D])
    /// with its widest step, 1st to 2nd (1.39), split at the geometric mean
    /// 3.17 to make the eighth; steps 1.18-1.27, as in the 8-speed frac
    /// transmissions (Twin Disc TA90-8500 class) [E].
    pub gear_ratio: [f64; GEARS],
    /// Inertia of the transmission output shaft, driveshaft and reduction
    /// pinion, kg m^2. Default 1.0 [E].
    pub output_shaft_inertia: f64,
    /// Reduction gear box ratio (input / crank speed). Default 6.353 [D:
    /// modeling notes, 2500 hp quintuplex].
    pub reduction_ratio: f64,
    /// Pump inertia at the crankshaft (crankshaft, bull gears, connecting rods,
    /// crossheads), kg m^2. Default 100 [E: two bull gears of about 400 kg and
    /// 0.45 m radius and the crankshaft]; 2.5 kg m^2 at the reduction input.
    pub pump_inertia: f64,
    /// Plunger diameter, m. Default 4 in [D: 2500 hp quintuplex, 4-4.5 in;
    /// 4 in is the 12000 psi plunger].
    pub plunger_diameter: f64,
    /// Stroke (twice the crank radius), m. Default 8 in [D].
    pub stroke: f64,
    /// Connecting rod length L2, m. Default 20 in [E: rod ratio L2 / L1 of 5,
    /// usual for crosshead pumps].
    pub rod_length: f64,
    /// Clearance volume per cylinder at top dead centre (fluid-end bore,
    /// valve pockets), m^3. Default 1.0e-3 [E]: with the default bulk modulus
    /// the volumetric efficiency is about 91 % at 12000 psi, 98 % at 3000 psi.
    pub clearance_volume: f64,
    /// Effective bulk modulus of fluid and fluid end, Pa. Default 1.5e9 [E:
    /// modeling notes, water 2.2 GPa, 1-2 GPa with slurry and compliance].
    pub bulk_modulus: f64,
    /// Fluid density, kg/m^3 (valve flow). Default: `pump_valves.json`, as
    /// are the valves' opening bands, flow area and discharge coefficient.
    pub fluid_density: f64,
    /// Suction valve cracking pressure, Pa. Default 5 psi [E: modeling notes,
    /// frac valve springs 5-15 psi; suction springs are the lighter].
    pub inlet_cracking_pressure: f64,
    /// Discharge valve cracking pressure, Pa. Default 10 psi [E: same source].
    pub outlet_cracking_pressure: f64,
    /// Pressure above cracking at which the suction valve is fully open, Pa;
    /// its area rises linearly over the band.
    pub inlet_opening_band: f64,
    /// The same for the discharge valve, Pa.
    pub outlet_opening_band: f64,
    /// Valve flow area fully open, m^2.
    pub valve_area: f64,
    /// Valve leakage area below cracking, m^2: the flow law of a valve barely
    /// open near a dead centre, where the displaced flow passes through it
    /// at less than the cracking pressure. Default 1e-8 [numerical].
    pub valve_leakage_area: f64,
    /// Valve discharge coefficient.
    pub valve_discharge_coefficient: f64,
    /// Bore of the discharge relief valve, m (flow area pi bore^2 / 4 fully
    /// open). Default: `relief_valve.json`, as is its discharge
    /// coefficient.
    pub relief_bore: f64,
    /// Discharge coefficient of the relief valve.
    pub relief_discharge_coefficient: f64,
    /// Laminar-turbulent transition pressure of the valve orifices, Pa.
    /// Default 1000 [numerical].
    pub valve_transition_pressure: f64,
    /// Lock-up clutch engaged at the start (before any gear command).
    /// Default true (pumping, section 4.3).
    pub start_locked: bool,
    /// Gear command to new ratio, s. Default 0.5 (section 4.3) [T].
    pub engage_delay: f64,
    /// Gear command to relocked clutch, s. Default 1.0 (section 4.3) [T].
    pub relock_delay: f64,
}

impl Default for DrivelineParams {
    /// The shipped equipment (`resources/`) with the default parameters.
    fn default() -> Self {
        DrivelineParams::with_equipment(&Equipment::shipped())
    }
}

impl DrivelineParams {
    /// The default parameters with the converter and valves of `eq`.
    pub fn with_equipment(eq: &Equipment) -> Self {
        let (c, v) = (&eq.converter, &eq.valves);
        DrivelineParams {
            converter_speed_ratio: c.speed_ratio.clone(),
            converter_torque_ratio: c.torque_ratio.clone(),
            converter_capacity_factor: c.capacity_factor.clone(),
            turbine_inertia: 1.0,
            converter_ratio_time_constant: 0.05,
            converter_clutch_time_constant: 0.2,
            converter_speed_floor: 1.0,
            transmission_stiffness: 1000.0,
            transmission_damping: 50.0,
            gear_ratio: [3.75, 3.17, 2.69, 2.20, 1.77, 1.58, 1.27, 1.00],
            output_shaft_inertia: 1.0,
            reduction_ratio: 6.353,
            pump_inertia: 100.0,
            plunger_diameter: 4.0 * INCH,
            stroke: 8.0 * INCH,
            rod_length: 20.0 * INCH,
            clearance_volume: 1.0e-3,
            bulk_modulus: 1.5e9,
            fluid_density: v.fluid_density,
            inlet_cracking_pressure: 5.0 * PSI,
            outlet_cracking_pressure: 10.0 * PSI,
            inlet_opening_band: v.inlet_opening_band,
            outlet_opening_band: v.outlet_opening_band,
            valve_area: v.flow_area,
            valve_leakage_area: 1.0e-8,
            valve_discharge_coefficient: v.discharge_coefficient,
            relief_bore: eq.relief.bore,
            relief_discharge_coefficient: eq.relief.discharge_coefficient,
            valve_transition_pressure: 1000.0,
            start_locked: true,
            engage_delay: 0.5,
            relock_delay: 1.0,
        }
    }
}

/// A parameter out of range.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamError {
    pub message: String,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "driveline parameter: {}", self.message)
    }
}

impl std::error::Error for ParamError {}

impl DrivelineParams {
    fn valve(&self, name: &str, cracking: f64, band: f64) -> Result<CheckValve, String> {
        CheckValve::new(
            name,
            cracking,
            band,
            self.valve_area,
            self.valve_leakage_area,
            self.valve_discharge_coefficient,
            self.fluid_density,
            self.valve_transition_pressure,
        )
    }

    fn cylinder(&self) -> Result<PumpCylinder, String> {
        let c = PumpCylinder {
            bore: self.plunger_diameter,
            crank_radius: 0.5 * self.stroke,
            rod_length: self.rod_length,
            clearance_volume: self.clearance_volume,
            bulk_modulus: self.bulk_modulus,
            inlet: self.valve(
                "inlet_",
                self.inlet_cracking_pressure,
                self.inlet_opening_band,
            )?,
            outlet: self.valve(
                "outlet_",
                self.outlet_cracking_pressure,
                self.outlet_opening_band,
            )?,
        };
        c.validate()?;
        Ok(c)
    }

    fn relief(&self) -> Result<ReliefValve, String> {
        ReliefValve::new(
            self.relief_bore,
            self.relief_discharge_coefficient,
            self.fluid_density,
        )
    }

    /// Check every parameter; the message names the parameter and its range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let err = |message: String| ParamError { message };
        for (i, g) in self.gear_ratio.iter().enumerate() {
            if !(g.is_finite() && *g >= 0.05 && *g <= 50.0) {
                return Err(err(format!(
                    "gear_ratio[{}] is {g}, must be in [0.05, 50]",
                    i + 1
                )));
            }
        }
        for (name, v) in [
            ("output_shaft_inertia", self.output_shaft_inertia),
            ("reduction_ratio", self.reduction_ratio),
            ("pump_inertia", self.pump_inertia),
            ("stroke", self.stroke),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(err(format!("{name} is {v}, must be a finite number > 0")));
            }
        }
        self.cylinder().map_err(err)?;
        self.relief().map_err(err)?;
        self.transmission().validate().map_err(err)?;
        self.logic().validate().map_err(err)?;
        self.converter().map(|_| ()).map_err(err)
    }

    fn transmission(&self) -> Transmission {
        Transmission {
            stiffness: self.transmission_stiffness,
            damping: self.transmission_damping,
        }
    }

    fn logic(&self) -> ShiftLogic {
        ShiftLogic {
            engage_delay: self.engage_delay,
            relock_delay: self.relock_delay,
        }
    }

    fn converter(&self) -> Result<TorqueConverter, String> {
        TorqueConverter::new(
            &self.converter_speed_ratio,
            &self.converter_torque_ratio,
            &self.converter_capacity_factor,
            self.turbine_inertia,
            self.converter_ratio_time_constant,
            self.converter_clutch_time_constant,
            self.converter_speed_floor,
        )
    }
}

/// Inputs of the right-hand side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrivelineInputs {
    /// Impeller (engine) speed, rad/s.
    pub engine_speed: f64,
    /// Pump suction pressure, Pa gauge.
    pub suction_pressure: f64,
    /// Pressure downstream of the discharge header's check valve (the
    /// well), Pa gauge.
    pub discharge_pressure: f64,
    /// Relief valve opening, 0 (shut) .. 1 (fully open).
    pub relief_command: f64,
    /// Gear commands so far (gear and lock as functions of time).
    pub shift: ShiftState,
}

/// Everything the plant reports at one state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DrivelineOutputs {
    /// Torque the driveline takes from the engine, N.m (feed it to the
    /// engine's `load_torque`).
    pub impeller_torque: f64,
    /// Impeller (engine) speed, rad/s.
    pub impeller_speed: f64,
    /// Turbine speed, rad/s.
    pub turbine_speed: f64,
    /// Torque on the turbine from fluid and clutch, N.m.
    pub turbine_torque: f64,
    /// Converter speed ratio R_omega.
    pub speed_ratio: f64,
    /// Lagged converter torque ratio R_t.
    pub torque_ratio: f64,
    /// Converter torque-ratio target R_t*.
    pub torque_ratio_target: f64,
    /// Engaged gear, 1..8.
    pub gear: u8,
    /// Ratio of the engaged gear.
    pub gear_ratio: f64,
    /// Lock-up clutch engaged.
    pub lockup_engaged: bool,
    /// Torque the transmission takes from the turbine, N.m (eq. 42).
    pub transmission_input_torque: f64,
    /// Torque the transmission delivers to the output shaft, N.m (eq. 43).
    pub transmission_output_torque: f64,
    /// Transmission output shaft speed, rad/s.
    pub output_shaft_speed: f64,
    /// Pump crankshaft speed, rad/s.
    pub pump_speed: f64,
    /// Pump crank angle theta in [0, 2 pi), rad (cylinder 1 at top dead
    /// centre at 0).
    pub crank_angle: f64,
    /// Torque the cylinders take from the pump crankshaft, N.m (minus the sum
    /// of eq. 47; positive while pumping).
    pub pump_torque: f64,
    /// Pump torque at the reduction gear box input, N.m.
    pub pump_torque_at_input: f64,
    /// Pump shaft power, W (pump torque times pump speed).
    pub pump_power: f64,
    /// Hydraulic power the pump delivers, (header - suction pressure) x net
    /// discharge, W (with the relief shut the header is at the discharge
    /// pressure).
    pub hydraulic_power: f64,
    /// Net discharge flow, m^3/s (sum of the discharge valve flows):
    /// `well_flow_rate` + `relief_flow_rate`.
    pub pump_flow_rate: f64,
    /// Discharge header pressure, Pa gauge.
    pub header_pressure: f64,
    /// Flow from the header to the well, m^3/s.
    pub well_flow_rate: f64,
    /// Flow through the relief valve back to the suction, m^3/s.
    pub relief_flow_rate: f64,
    /// Suction flow, m^3/s (sum of the suction valve flows).
    pub suction_flow_rate: f64,
    /// Chamber pressures, Pa gauge.
    pub chamber_pressure: [f64; CYLINDERS],
    /// Chamber volumes, m^3.
    pub chamber_volume: [f64; CYLINDERS],
    /// Suction valve opening fractions 0..1.
    pub inlet_opening: [f64; CYLINDERS],
    /// Discharge valve opening fractions 0..1.
    pub outlet_opening: [f64; CYLINDERS],
    /// Discharge flow of each cylinder, m^3/s.
    pub outlet_flow: [f64; CYLINDERS],
}

/// Why no steady start was found.
#[derive(Debug, Clone, PartialEq)]
pub enum SteadyStateError {
    /// An input is NaN, infinite or out of range.
    InvalidInput {
        name: &'static str,
        value: f64,
        range: &'static str,
    },
    /// Unlocked start: the pump load exceeds what the converter delivers at
    /// stall at this engine speed, so the pump cannot turn.
    ConverterStall {
        load_torque: f64,
        stall_torque: f64,
        engine_speed: f64,
    },
    /// The settling integration failed.
    Integration(String),
}

impl fmt::Display for SteadyStateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SteadyStateError::InvalidInput { name, value, range } => write!(
                f,
                "no steady start: input {name} = {value} is not usable (allowed: {range})"
            ),
            SteadyStateError::ConverterStall {
                load_torque,
                stall_torque,
                engine_speed,
            } => write!(
                f,
                "no steady start with the lock-up clutch open: the pump needs {load_torque:.0} N.m \
                 at the turbine but the converter delivers at most {stall_torque:.0} N.m at stall \
                 at {:.0} rpm (lower the discharge pressure, choose a lower gear or start locked)",
                engine_speed * 30.0 / PI
            ),
            SteadyStateError::Integration(m) => write!(f, "no steady start: {m}"),
        }
    }
}

impl std::error::Error for SteadyStateError {}

/// The frac driveline plant.
#[derive(Debug, Clone)]
pub struct DrivelinePlant {
    params: DrivelineParams,
    converter: TorqueConverter,
    transmission: Transmission,
    cylinder: PumpCylinder,
    relief: ReliefValve,
    logic: ShiftLogic,
    /// Output shaft inertia plus the pump's reflected through the reduction.
    reflected_inertia: f64,
    /// cos and sin of the cylinder offsets 2 pi i / 5.
    offsets: [(f64, f64); CYLINDERS],
}

impl DrivelinePlant {
    /// Build from validated parameters.
    pub fn new(params: DrivelineParams) -> Result<Self, ParamError> {
        params.validate()?;
        let converter = params
            .converter()
            .map_err(|message| ParamError { message })?;
        let mut offsets = [(1.0, 0.0); CYLINDERS];
        for (i, o) in offsets.iter_mut().enumerate() {
            let a = TAU * i as f64 / CYLINDERS as f64;
            *o = (a.cos(), a.sin());
        }
        Ok(DrivelinePlant {
            converter,
            transmission: params.transmission(),
            cylinder: params
                .cylinder()
                .map_err(|message| ParamError { message })?,
            relief: params.relief().map_err(|message| ParamError { message })?,
            logic: params.logic(),
            reflected_inertia: params.output_shaft_inertia
                + params.pump_inertia / (params.reduction_ratio * params.reduction_ratio),
            offsets,
            params,
        })
    }

    /// The default 2500 hp quintuplex driveline.
    pub fn default_2500hp() -> Self {
        DrivelinePlant::new(DrivelineParams::default()).expect("defaults are valid")
    }

    pub fn params(&self) -> &DrivelineParams {
        &self.params
    }

    pub fn converter(&self) -> &TorqueConverter {
        &self.converter
    }

    pub fn transmission(&self) -> &Transmission {
        &self.transmission
    }

    pub fn cylinder(&self) -> &PumpCylinder {
        &self.cylinder
    }

    pub fn relief_valve(&self) -> &ReliefValve {
        &self.relief
    }

    pub fn shift_logic(&self) -> &ShiftLogic {
        &self.logic
    }

    /// Number of states, [`DIM`].
    pub fn dim(&self) -> usize {
        DIM
    }

    /// State names, in state-vector order.
    pub fn state_names(&self) -> &'static [&'static str] {
        &NAMES
    }

    /// Displacement of the pump per crank revolution, m^3 (five swept volumes).
    pub fn displacement_per_revolution(&self) -> f64 {
        CYLINDERS as f64 * self.cylinder.swept_volume()
    }

    /// Output shaft plus reflected pump inertia, kg m^2.
    pub fn reflected_inertia(&self) -> f64 {
        self.reflected_inertia
    }

    /// Ratio of gear `gear` (clamped to 1..8).
    pub fn gear_ratio(&self, gear: u8) -> f64 {
        self.params.gear_ratio[(gear.clamp(1, GEARS as u8) - 1) as usize]
    }

    /// Inputs at an engine speed, commanded gear and pressures, with no gear
    /// command yet, the clutch as `start_locked` says and the relief shut.
    pub fn inputs(
        &self,
        engine_speed: f64,
        gear: i64,
        suction_pressure: f64,
        discharge_pressure: f64,
    ) -> DrivelineInputs {
        DrivelineInputs {
            engine_speed,
            suction_pressure,
            discharge_pressure,
            relief_command: 0.0,
            shift: ShiftState::new(gear, self.params.start_locked),
        }
    }

    /// The next shift discontinuity (new ratio, relock) strictly after `t`.
    pub fn next_event_after(&self, inputs: &DrivelineInputs, t: f64) -> Option<f64> {
        inputs.shift.next_event_after(&self.logic, t)
    }

    /// Options of the integrator: Tsitouras 5(4), explicit. The plant is not
    /// stiff where it pumps: locked, its fastest mode is the transmission
    /// spring and damper against the reflected inertia, poles near -22 and
    /// -180 /s in first gear, while accuracy holds the steps to a few
    /// milliseconds between valve events, inside the explicit method's
    /// stability region; it then needs no Jacobian and no Newton iteration,
    /// about a quarter of the cost per valve event of the implicit ESDIRK34
    /// it ran on before. A one-step method, it restarts at the valve events
    /// (20 per crank revolution) at full order with the step size it had. Slipping near coupling, the
    /// converter's torque falls with the turbine speed at up to about
    /// 400 N.m s/rad against the turbine inertia of 1 kg m^2 (Table 4-1's
    /// last rows): a mode of about -400 /s, which the error test keeps
    /// stable. Relative tolerance 1e-4 (of the states' own size), absolute
    /// per state at about 1e-4 of each state's scale.
    pub fn integrator_options(&self) -> IntegratorOptions {
        let mut atol = vec![0.0; DIM];
        atol[OMEGA_TURBINE] = 1e-3;
        atol[TORQUE_RATIO] = 1e-5;
        atol[TWIST] = 1e-4;
        atol[OMEGA_OUTPUT] = 1e-3;
        atol[CRANK_COS] = 1e-5;
        atol[CRANK_SIN] = 1e-5;
        let mut o = IntegratorOptions::new(1e-4, atol);
        o.max_steps_per_advance = 1_000_000;
        o.method = Method::Tsit45;
        o
    }

    /// Right-hand side dy/dt = f(t, y, inputs, chamber modes).
    /// Allocation-free; finite for any finite state. `y` and `dy` must have
    /// [`DIM`] elements (shorter slices leave `dy` untouched).
    pub fn rhs(
        &self,
        t: f64,
        y: &[f64],
        inputs: &DrivelineInputs,
        chambers: &Chambers,
        dy: &mut [f64],
    ) {
        if y.len() < DIM || dy.len() < DIM {
            return;
        }
        self.derivatives(t, y, inputs, chambers, dy);
    }

    /// Outputs at a state.
    pub fn outputs(
        &self,
        t: f64,
        y: &[f64],
        inputs: &DrivelineInputs,
        chambers: &Chambers,
    ) -> DrivelineOutputs {
        if y.len() < DIM {
            return DrivelineOutputs::default();
        }
        let mut out = self.evaluate(t, y, inputs, chambers);
        out.crank_angle = y[CRANK_SIN].atan2(y[CRANK_COS]).rem_euclid(TAU);
        if !out.crank_angle.is_finite() {
            out.crank_angle = 0.0;
        }
        out
    }

    /// The event functions, [`EVENTS`] of them: two per chamber
    /// (`PumpCylinder::events`), chamber i at 2 i and 2 i + 1.
    pub fn events(&self, y: &[f64], inputs: &DrivelineInputs, chambers: &Chambers, g: &mut [f64]) {
        if y.len() < DIM || g.len() < EVENTS {
            return;
        }
        let s = self.pump_state(y, inputs);
        let p_h = self.header_pressure(&s, chambers);
        for (i, c) in chambers.iter().enumerate() {
            let (ci, si) = s.angles[i];
            let e = self.cylinder.events(ci, si, s.w_p, c, s.p_s, p_h);
            g[2 * i] = e[0];
            g[2 * i + 1] = e[1];
        }
    }

    /// Event `index` has happened at state `y`: switch its chamber.
    pub fn switch(
        &self,
        index: usize,
        y: &[f64],
        inputs: &DrivelineInputs,
        chambers: &mut Chambers,
    ) {
        let i = index / 2;
        if i >= CYLINDERS || y.len() < DIM {
            return;
        }
        let s = self.pump_state(y, inputs);
        let p_h = self.header_pressure(&s, chambers);
        let f = self.cylinder_at(&s, i, &chambers[i], p_h);
        chambers[i] = self
            .cylinder
            .switch(&chambers[i], index % 2, &f, s.p_s, p_h);
    }

    /// Make the chambers consistent with the state (at a start, or after the
    /// manifold pressures or the relief changed between steps): see
    /// `PumpCylinder::settle`, one chamber after the other, the header
    /// pressure solved again after each change (a chamber that opens adds
    /// its flow to the header). Returns whether anything changed.
    pub fn settle(&self, y: &[f64], inputs: &DrivelineInputs, chambers: &mut Chambers) -> bool {
        if y.len() < DIM {
            return false;
        }
        let s = self.pump_state(y, inputs);
        let mut p_h = self.header_pressure(&s, chambers);
        let mut changed = false;
        for i in 0..CYLINDERS {
            let (ci, si) = s.angles[i];
            let next = self
                .cylinder
                .settle(ci, si, s.w_p, &chambers[i], s.p_s, p_h);
            if next != chambers[i] {
                changed = true;
                chambers[i] = next;
                p_h = self.header_pressure(&s, chambers);
            }
        }
        changed
    }

    /// The discharge header's pressure at a state: with the relief shut the
    /// discharge pressure, nothing computed (the model without the relief,
    /// at its cost); open, [`Self::header`]'s.
    #[inline]
    fn header_pressure(&self, s: &PumpState, chambers: &Chambers) -> f64 {
        if s.relief > 0.0 {
            self.header(s, chambers).pressure
        } else {
            s.p_d
        }
    }

    /// The discharge header at a state (`components::discharge_header`),
    /// solved from the discharging chambers' flows: their sum is the pump
    /// flow of the outputs, bit for bit (the same terms in the same order).
    fn header(&self, s: &PumpState, chambers: &Chambers) -> HeaderFlow {
        let mut q = 0.0;
        for (i, c) in chambers.iter().enumerate() {
            let (ci, si) = s.angles[i];
            q += self.cylinder.discharge_flow(ci, si, s.w_p, c);
        }
        self.relief.header(s.relief, q, s.p_s, s.p_d)
    }

    /// Where the cylinders are at a state, and the manifold pressures.
    fn pump_state(&self, y: &[f64], inputs: &DrivelineInputs) -> PumpState {
        let (c, s) = (y[CRANK_COS].clamp(-2.0, 2.0), y[CRANK_SIN].clamp(-2.0, 2.0));
        let r2 = c * c + s * s;
        let (cos_t, sin_t) = if r2 > 1e-12 {
            let r = r2.sqrt();
            (c / r, s / r)
        } else {
            (1.0, 0.0)
        };
        // cylinder i sits at theta + 2 pi i / 5
        let angles = self
            .offsets
            .map(|(co, so)| (cos_t * co - sin_t * so, sin_t * co + cos_t * so));
        PumpState {
            angles,
            w_p: y[OMEGA_OUTPUT].clamp(-W_CEIL, W_CEIL) / self.params.reduction_ratio,
            p_s: finite_or_zero(inputs.suction_pressure).clamp(-P_CEIL, P_CEIL),
            p_d: finite_or_zero(inputs.discharge_pressure).clamp(-P_CEIL, P_CEIL),
            relief: finite_or_zero(inputs.relief_command).clamp(0.0, 1.0),
        }
    }

    /// Cylinder i with its chamber, discharging into the header at `p_h`.
    fn cylinder_at(&self, s: &PumpState, i: usize, chamber: &Chamber, p_h: f64) -> CylinderFlow {
        let (ci, si) = s.angles[i];
        self.cylinder.evaluate(ci, si, s.w_p, chamber, s.p_s, p_h)
    }

    /// What the right-hand side and the outputs share: shift state,
    /// transmission (eqs. 41-43) and converter (eqs. 34-40).
    fn drivetrain(&self, t: f64, y: &[f64], inputs: &DrivelineInputs) -> Drivetrain {
        let gear = inputs.shift.gear_at(&self.logic, t);
        let locked = inputs.shift.locked_at(&self.logic, t);
        let ratio = self.gear_ratio(gear);
        let w_i = finite_or_zero(inputs.engine_speed).clamp(-W_CEIL, W_CEIL);
        let w_t = y[OMEGA_TURBINE].clamp(-W_CEIL, W_CEIL);
        let r_t = y[TORQUE_RATIO];
        let phi = y[TWIST].clamp(-TWIST_CEIL, TWIST_CEIL);
        let w_o = y[OMEGA_OUTPUT].clamp(-W_CEIL, W_CEIL);
        let tr = self.transmission.evaluate(w_t, w_o, ratio, phi);
        let conv = self
            .converter
            .evaluate(w_i, w_t, r_t, tr.input_torque, locked);
        Drivetrain {
            gear,
            locked,
            ratio,
            w_i,
            w_t,
            w_o,
            tr,
            conv,
        }
    }

    /// dy/dt; the pump enters through its crank torque alone.
    fn derivatives(
        &self,
        t: f64,
        y: &[f64],
        inputs: &DrivelineInputs,
        chambers: &Chambers,
        dy: &mut [f64],
    ) {
        let d = self.drivetrain(t, y, inputs);
        let s = self.pump_state(y, inputs);
        let p_h = self.header_pressure(&s, chambers);
        let mut crank_torque = 0.0;
        for (i, c) in chambers.iter().enumerate() {
            let (ci, si) = s.angles[i];
            crank_torque -= self.cylinder.torque(ci, si, s.w_p, c, s.p_s, p_h);
        }
        dy[OMEGA_TURBINE] = d.conv.turbine_acceleration;
        dy[TORQUE_RATIO] = d.conv.torque_ratio_rate;
        dy[TWIST] = d.tr.twist_rate;
        dy[OMEGA_OUTPUT] = (d.tr.output_torque - crank_torque / self.params.reduction_ratio)
            / self.reflected_inertia;
        // the pair turns at the pump speed and is pulled back onto the unit circle
        let (c_raw, s_raw) = (y[CRANK_COS].clamp(-2.0, 2.0), y[CRANK_SIN].clamp(-2.0, 2.0));
        let radial = CRANK_RADIUS_GAIN * (1.0 - (c_raw * c_raw + s_raw * s_raw));
        dy[CRANK_COS] = -s.w_p * s_raw + radial * c_raw;
        dy[CRANK_SIN] = s.w_p * c_raw + radial * s_raw;
    }

    fn evaluate(
        &self,
        t: f64,
        y: &[f64],
        inputs: &DrivelineInputs,
        chambers: &Chambers,
    ) -> DrivelineOutputs {
        let d = self.drivetrain(t, y, inputs);
        let s = self.pump_state(y, inputs);
        let header = (s.relief > 0.0).then(|| self.header(&s, chambers));
        let p_h = header.map_or(s.p_d, |h| h.pressure);
        let (p_s, w_p) = (s.p_s, s.w_p);
        let n_red = self.params.reduction_ratio;
        let mut out = DrivelineOutputs {
            impeller_torque: d.conv.impeller_torque,
            impeller_speed: d.w_i,
            turbine_speed: d.w_t,
            turbine_torque: d.conv.turbine_torque,
            speed_ratio: d.conv.speed_ratio,
            torque_ratio: d.conv.torque_ratio,
            torque_ratio_target: d.conv.torque_ratio_target,
            gear: d.gear,
            gear_ratio: d.ratio,
            lockup_engaged: d.locked,
            transmission_input_torque: d.tr.input_torque,
            transmission_output_torque: d.tr.output_torque,
            output_shaft_speed: d.w_o,
            pump_speed: w_p,
            ..DrivelineOutputs::default()
        };
        let mut crank_torque = 0.0;
        for (i, c) in chambers.iter().enumerate() {
            let f = self.cylinder_at(&s, i, c, p_h);
            crank_torque -= f.torque;
            out.chamber_pressure[i] = f.pressure;
            out.chamber_volume[i] = f.volume;
            out.inlet_opening[i] = f.inlet.opening;
            out.outlet_opening[i] = f.outlet.opening;
            out.outlet_flow[i] = f.outlet.flow;
            out.pump_flow_rate += f.outlet.flow;
            out.suction_flow_rate += f.inlet.flow;
        }
        out.pump_torque = crank_torque;
        out.pump_torque_at_input = crank_torque / n_red;
        out.pump_power = crank_torque * w_p;
        out.hydraulic_power = (p_h - p_s) * out.pump_flow_rate;
        let h = header.unwrap_or(HeaderFlow::shut(p_h, out.pump_flow_rate));
        out.header_pressure = h.pressure;
        out.well_flow_rate = h.well_flow;
        out.relief_flow_rate = h.relief_flow;
        out
    }

    /// A first guess of the periodic state: speeds from the gear and the
    /// converter's steady slip (unlocked) at the mean pump load
    /// (p_h - p_s) V_rev / (2 pi) (none with the engine at rest; p_h the
    /// header pressure at the pump's displacement flow without slip, p_d
    /// with the relief shut), the transmission twist that carries it,
    /// crank angle 0, each chamber discharging on its discharge stroke and
    /// filling on its suction stroke.
    pub fn initial_guess(
        &self,
        inputs: &DrivelineInputs,
    ) -> Result<(Vec<f64>, Chambers), SteadyStateError> {
        let shift = inputs.shift.settled();
        let gear = shift.gear_at(&self.logic, 0.0);
        let locked = shift.locked_at(&self.logic, 0.0);
        let ratio = self.gear_ratio(gear);
        let w_i = inputs.engine_speed;
        let (p_s, p_d) = (inputs.suction_pressure, inputs.discharge_pressure);
        let displacement = self.displacement_per_revolution();
        let flow = displacement * (w_i / (ratio * self.params.reduction_ratio)).abs() / TAU;
        let p_h = self
            .relief
            .header(inputs.relief_command, flow, p_s, p_d)
            .pressure;
        // an engine at rest pumps nothing: the check valves hold the discharge
        let crank_load = if w_i == 0.0 {
            0.0
        } else {
            ((p_h - p_s) * displacement / TAU).max(0.0)
        };
        let tau_in = crank_load / (self.params.reduction_ratio * ratio);
        let (w_t, r_t) = if locked {
            (w_i, 1.0)
        } else if w_i == 0.0 && tau_in == 0.0 {
            (0.0, self.converter.torque_ratio_target(0.0))
        } else {
            match self.converter.steady_speed_ratio(w_i, tau_in) {
                Some(r) => (r * w_i, self.converter.torque_ratio_target(r)),
                None if tau_in <= 0.0 => (w_i, self.converter.torque_ratio_target(1.0)),
                None => {
                    let stall = self.converter.torque_ratio_target(0.0)
                        * self.converter.fluid_impeller_torque(w_i, 0.0);
                    return Err(SteadyStateError::ConverterStall {
                        load_torque: tau_in,
                        stall_torque: stall,
                        engine_speed: w_i,
                    });
                }
            }
        };
        let mut y = vec![0.0; DIM];
        y[OMEGA_TURBINE] = w_t;
        y[TORQUE_RATIO] = r_t;
        y[TWIST] = self.transmission.steady_twist(tau_in);
        y[OMEGA_OUTPUT] = w_t / ratio;
        y[CRANK_COS] = 1.0;
        y[CRANK_SIN] = 0.0;
        let mut chambers = [Chamber::default(); CYLINDERS];
        for (i, c) in chambers.iter_mut().enumerate() {
            let (_, so) = self.offsets[i];
            c.mode = if so < 0.0 {
                ChamberMode::Discharging
            } else {
                ChamberMode::Filling
            };
        }
        self.settle(&y, inputs, &mut chambers);
        Ok((y, chambers))
    }

    /// The steady (periodic) start at the inputs' engine speed, gear (the one
    /// the shift state settles to, clutch as it settles) and pressures.
    ///
    /// From [`Self::initial_guess`] the plant is integrated (with the
    /// integrator options of [`Self::integrator_options`]) until it is on its
    /// periodic orbit: first for max(1.5 s, 4 crank revolutions) (capped at
    /// 30 s; the slowest transients, the spring-inertia mode of the
    /// transmission and the converter slip, decay within a few tenths of a
    /// second), then in steps of one cylinder period (72 degrees of crank)
    /// until speeds, twist and torque ratio repeat from one period to the next
    /// within 1e-5 of their scale (up to 20 periods). The state returned is
    /// the one at the end, with the crank wherever the run left it.
    pub fn initial_state(
        &self,
        inputs: &DrivelineInputs,
    ) -> Result<(Vec<f64>, Chambers), SteadyStateError> {
        let check = |name: &'static str, v: f64, ok: bool, range: &'static str| {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(SteadyStateError::InvalidInput {
                    name,
                    value: v,
                    range,
                })
            }
        };
        let w_i = inputs.engine_speed;
        check(
            "engine_speed",
            w_i,
            (0.0..=1000.0).contains(&w_i),
            "0 to 1000 rad/s",
        )?;
        let (p_s, p_d) = (inputs.suction_pressure, inputs.discharge_pressure);
        check(
            "suction_pressure",
            p_s,
            (-1e5..=1e8).contains(&p_s),
            "-1e5 to 1e8 Pa gauge",
        )?;
        check(
            "discharge_pressure",
            p_d,
            (p_s..=3e8).contains(&p_d),
            "suction_pressure to 3e8 Pa gauge",
        )?;
        let u = inputs.relief_command;
        check(
            "relief_command",
            u,
            (0.0..=1.0).contains(&u),
            "0 (shut) to 1 (fully open)",
        )?;
        let (y0, chambers) = self.initial_guess(inputs)?;
        let settled = DrivelineInputs {
            shift: inputs.shift.settled(),
            ..*inputs
        };
        let ode = DrivelineOde::new(self.clone(), settled, chambers);
        let opts = self.integrator_options();
        let fail = |e: IntegratorError| SteadyStateError::Integration(e.to_string());
        let mut integ = Integrator::new(ode, 0.0, &y0, opts).map_err(fail)?;
        let w_p = (y0[OMEGA_OUTPUT] / self.params.reduction_ratio).abs();
        let rev = if w_p > 1e-3 { TAU / w_p } else { f64::INFINITY };
        let t_settle = (4.0 * rev).clamp(1.5, 30.0);
        advance(&mut integ, t_settle, |_, _, _| {}).map_err(fail)?;
        let period = (rev / CYLINDERS as f64).min(1.0);
        let scale = [
            w_i.abs().max(1.0),
            1.0,
            y0[TWIST].abs().max(0.1),
            (w_i / self.gear_ratio(8)).abs().max(1.0),
        ];
        let watched = [OMEGA_TURBINE, TORQUE_RATIO, TWIST, OMEGA_OUTPUT];
        let mut prev: Vec<f64> = watched.iter().map(|&i| integ.state()[i]).collect();
        let mut t = t_settle;
        for _ in 0..20 {
            t += period;
            advance(&mut integ, t, |_, _, _| {}).map_err(fail)?;
            let now: Vec<f64> = watched.iter().map(|&i| integ.state()[i]).collect();
            let change = now
                .iter()
                .zip(&prev)
                .zip(&scale)
                .map(|((a, b), s)| (a - b).abs() / s)
                .fold(0.0, f64::max);
            prev = now;
            if change < 1e-5 {
                break;
            }
        }
        let (mut y, mut chambers) = at_mean_impeller_torque(&mut integ, t, period).map_err(fail)?;
        // back onto the unit circle exactly
        let r = (y[CRANK_COS].powi(2) + y[CRANK_SIN].powi(2)).sqrt();
        if r > 0.0 {
            y[CRANK_COS] /= r;
            y[CRANK_SIN] /= r;
        }
        self.settle(&y, &settled, &mut chambers);
        Ok((y, chambers))
    }
}

/// Samples per cylinder period when the start phase is chosen.
const PHASE_SAMPLES: usize = 512;

/// The state, on the periodic orbit `integ` is on at `t`, where the impeller
/// torque is nearest its mean over one cylinder `period`. The orbit's phase
/// at the start is free; starting where the instantaneous torque is the mean
/// one means an engine started at the torque it reads (a loop-solving host's
/// start) carries the mean load the pump puts on it, instead of a peak or a
/// trough of the ripple (at 12000 psi the ripple is +-8 %). Uniform samples
/// over a whole period give the mean of a periodic signal to high order; the
/// sample chosen is within half a sample's travel of the mean.
fn at_mean_impeller_torque(
    integ: &mut Integrator<DrivelineOde>,
    t: f64,
    period: f64,
) -> Result<(Vec<f64>, Chambers), IntegratorError> {
    let mut samples = Vec::with_capacity(PHASE_SAMPLES);
    for k in 1..=PHASE_SAMPLES {
        advance(
            integ,
            t + period * k as f64 / PHASE_SAMPLES as f64,
            |_, _, _| {},
        )?;
        let torque = integ
            .system()
            .outputs(integ.time(), integ.state())
            .impeller_torque;
        samples.push((torque, integ.state().to_vec(), integ.system().chambers()));
    }
    let mean = samples.iter().map(|s| s.0).sum::<f64>() / PHASE_SAMPLES as f64;
    let nearest = samples
        .into_iter()
        .min_by(|a, b| (a.0 - mean).abs().total_cmp(&(b.0 - mean).abs()))
        .map(|(_, y, c)| (y, c));
    Ok(nearest.unwrap_or_else(|| (integ.state().to_vec(), integ.system().chambers())))
}

/// The drivetrain at one state (see `DrivelinePlant::drivetrain`).
struct Drivetrain {
    gear: u8,
    locked: bool,
    ratio: f64,
    w_i: f64,
    w_t: f64,
    w_o: f64,
    tr: TransmissionFlow,
    conv: ConverterFlow,
}

/// The pump at one state (see `DrivelinePlant::pump_state`).
struct PumpState {
    /// (cos, sin) of each cylinder's crank angle.
    angles: [(f64, f64); CYLINDERS],
    /// Pump crankshaft speed, rad/s.
    w_p: f64,
    /// Suction and discharge pressures, Pa gauge.
    p_s: f64,
    p_d: f64,
    /// Relief command, 0 .. 1 (0 for NaN).
    relief: f64,
}

fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

/// What the right-hand side reads besides the state: the inputs (set between
/// communication steps) and the chambers (switched at valve events).
#[derive(Debug, Clone, Copy)]
struct HeldValues {
    inputs: DrivelineInputs,
    chambers: Chambers,
}

/// The plant as an [`OdeSystem`] for [`Integrator`], with its inputs and
/// chambers held between advances.
pub struct DrivelineOde {
    plant: DrivelinePlant,
    held: Held<HeldValues>,
}

impl DrivelineOde {
    pub fn new(plant: DrivelinePlant, inputs: DrivelineInputs, chambers: Chambers) -> Self {
        DrivelineOde {
            plant,
            held: Held::new(HeldValues { inputs, chambers }),
        }
    }

    pub fn plant(&self) -> &DrivelinePlant {
        &self.plant
    }

    pub fn inputs(&self) -> DrivelineInputs {
        self.held.get().inputs
    }

    pub fn set_inputs(&self, inputs: DrivelineInputs) {
        self.held.update(|h| h.inputs = inputs);
    }

    pub fn chambers(&self) -> Chambers {
        self.held.get().chambers
    }

    pub fn set_chambers(&self, chambers: Chambers) {
        self.held.update(|h| h.chambers = chambers);
    }

    /// Outputs at the integrator's state.
    pub fn outputs(&self, t: f64, y: &[f64]) -> DrivelineOutputs {
        let h = self.held.get();
        self.plant.outputs(t, y, &h.inputs, &h.chambers)
    }
}

impl OdeSystem for DrivelineOde {
    fn dim(&self) -> usize {
        DIM
    }

    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let h = self.held.get();
        self.plant.rhs(t, y, &h.inputs, &h.chambers, dy);
    }

    fn event_count(&self) -> usize {
        EVENTS
    }

    fn events(&self, _t: f64, y: &[f64], g: &mut [f64]) {
        let h = self.held.get();
        self.plant.events(y, &h.inputs, &h.chambers, g);
    }
}

/// Events at (nearly) the same time in a row after which [`advance`] gives
/// up: a chamber switching back and forth without the crank moving.
const MAX_STUCK_EVENTS: usize = 100;

/// Advances `integ` to `t_end`, stopping and restarting it at every shift
/// event (the right-hand side jumps there) and at every valve event (a
/// chamber switches, `DrivelinePlant::switch`). First makes the chambers
/// consistent with the state and the inputs, which a host may have changed
/// since the last call (`DrivelinePlant::settle`). Calls `on_step(t, y,
/// chambers)` at every accepted step and at every event.
pub fn advance(
    integ: &mut Integrator<DrivelineOde>,
    t_end: f64,
    mut on_step: impl FnMut(f64, &[f64], &Chambers),
) -> Result<(), IntegratorError> {
    let mut y = [0.0; DIM];
    let (mut last_event, mut stuck) = (f64::NEG_INFINITY, 0usize);
    loop {
        let t = integ.time();
        if t >= t_end {
            return Ok(());
        }
        let (inputs, mut chambers) = {
            let sys = integ.system();
            (sys.inputs(), sys.chambers())
        };
        y.copy_from_slice(integ.state());
        if integ.system().plant().settle(&y, &inputs, &mut chambers) {
            integ.system().set_chambers(chambers);
            integ.reset(t, &y)?;
        }
        let shift = integ.system().plant().next_event_after(&inputs, t);
        let stop = match shift {
            Some(e) if e < t_end => e,
            _ => t_end,
        };
        match integ.advance_to_event(stop, |t, y| on_step(t, y, &chambers))? {
            Some(ev) => {
                if ev.t - last_event <= 1e-12 * ev.t.abs().max(1.0) {
                    stuck += 1;
                    if stuck > MAX_STUCK_EVENTS {
                        return Err(IntegratorError::Solver {
                            t: ev.t,
                            message: format!(
                                "pump chamber {} switches valve back and forth without the crank moving",
                                ev.index / 2 + 1
                            ),
                        });
                    }
                } else {
                    stuck = 0;
                }
                last_event = ev.t;
                y.copy_from_slice(integ.event_state());
                integ
                    .system()
                    .plant()
                    .switch(ev.index, &y, &inputs, &mut chambers);
                integ.system().set_chambers(chambers);
                integ.reset(ev.t, &y)?;
            }
            None if Some(stop) == shift => {
                y.copy_from_slice(integ.state());
                integ.reset(stop, &y)?;
            }
            None => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rhs_is_finite_for_wild_states() {
        let p = DrivelinePlant::default_2500hp();
        let shut = p.inputs(188.0, 3, 4e5, 8.27e7);
        let open = DrivelineInputs {
            relief_command: 0.3,
            ..shut
        };
        let discharging = [Chamber {
            mode: ChamberMode::Discharging,
            ..Chamber::default()
        }; CYLINDERS];
        let mut dy = [0.0; DIM];
        for y in [
            [0.0; DIM],
            [1e300; DIM],
            [-1e300; DIM],
            [1.0, 0.0, -5.0, 3.0, 0.0, 0.0],
        ] {
            for inp in [shut, open] {
                for chambers in [[Chamber::default(); CYLINDERS], discharging] {
                    p.rhs(0.0, &y, &inp, &chambers, &mut dy);
                    assert!(dy.iter().all(|v| v.is_finite()), "{y:?} -> {dy:?}");
                }
            }
        }
    }

    #[test]
    fn params_round_trip_and_validate() {
        let d = DrivelineParams::default();
        let s = serde_json::to_string(&d).unwrap();
        let back: DrivelineParams = serde_json::from_str(&s).unwrap();
        assert_eq!(back, d);
        let mut bad = d.clone();
        bad.gear_ratio[4] = f64::NAN;
        assert!(
            bad.validate()
                .unwrap_err()
                .message
                .contains("gear_ratio[5]")
        );
        let mut bad = d;
        bad.rod_length = 0.05;
        assert!(bad.validate().is_err());
    }
}
