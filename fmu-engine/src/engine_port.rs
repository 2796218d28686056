//! What every engine FMU shows its host, written once: the shared variables
//! (SPEC section 3) and the crankshaft port in its two modes.
//!
//! `shaft_mode` 0: the FMU integrates the crankshaft, `J dw/dt = T_brake -
//! T_load` (dissertation eq. 28), with `load_torque` in and `engine_speed` out.
//! `shaft_mode` 1: a grid tool's machine model owns the rotor; the FMU is
//! driven by `shaft_speed` and returns `brake_torque` (the inertia is then the
//! machine model's to carry).

use spool_fmi::units::{
    DIMENSIONLESS, JOULE, KELVIN, KILOGRAM_METRE2, KILOGRAM_PER_S, METRE_PER_S, NEWTON_METRE,
    PASCAL, RAD_PER_S, RPM_PER_RAD_S, SECOND, WATT,
};
use spool_fmi::variables::{BoolVar, IntVar, RealVar, Values, Var};
use spool_physics::engine::components::rotor::TURBO_RUNDOWN_TIME;
use spool_physics::engine::components::turbo_assist::DEFAULT_ASSIST;

/// Value references of the port variables.
#[derive(Debug, Clone, Copy)]
pub struct PortVars {
    pub speed_setpoint: RealVar,
    pub load_torque: RealVar,
    pub shaft_speed: RealVar,
    pub engine_speed: RealVar,
    pub brake_torque: RealVar,
    pub mechanical_power: RealVar,
    pub shaft_inertia: RealVar,
    pub stall_speed: RealVar,
    pub shaft_mode: IntVar,
    pub stalled: BoolVar,
}

/// The port's value references: the same in every engine FMU, so a host
/// that drives one engine drives them all. An engine's own variables follow
/// (Real from 8, Integer and Boolean from 1).
pub const PORT: PortVars = PortVars {
    speed_setpoint: RealVar(0),
    load_torque: RealVar(1),
    shaft_speed: RealVar(2),
    engine_speed: RealVar(3),
    brake_torque: RealVar(4),
    mechanical_power: RealVar(5),
    shaft_inertia: RealVar(6),
    stall_speed: RealVar(7),
    shaft_mode: IntVar(0),
    stalled: BoolVar(0),
};

/// 1800 rpm, the commanded speed of the dissertation's tests.
pub const RPM_1800: f64 = 1800.0 / RPM_PER_RAD_S;

pub const fn speed_setpoint() -> Var {
    Var::real(
        PORT.speed_setpoint,
        "speed_setpoint",
        "commanded engine speed",
    )
    .input()
    .unit(RAD_PER_S)
    .display("rpm")
    .start(RPM_1800)
    .range(1.0, 400.0)
}

pub const fn load_torque() -> Var {
    Var::real(
        PORT.load_torque,
        "load_torque",
        "torque the driven machine applies to the crankshaft; positive opposes rotation (shaft_mode 1: the torque to trim to at the steady start)",
    )
    .input()
    .unit(NEWTON_METRE)
    .display("lbf.ft")
    .start(0.0)
    .range(-1e6, 1e6)
}

pub const fn shaft_speed() -> Var {
    Var::real(
        PORT.shaft_speed,
        "shaft_speed",
        "shaft speed imposed by the machine model when shaft_mode = 1 (unused in shaft_mode 0); must be positive",
    )
    .input()
    .unit(RAD_PER_S)
    .display("rpm")
    .start(RPM_1800)
    .range(1e-3, 1000.0)
}

pub const fn engine_speed() -> Var {
    Var::real(
        PORT.engine_speed,
        "engine_speed",
        "crankshaft speed (shaft_mode 1: the imposed shaft_speed)",
    )
    .output()
    .unit(RAD_PER_S)
    .display("rpm")
    .depends_on(&["shaft_speed"])
    .initially_depends_on(STEADY_SPEED)
}

/// What the steady speed depends on: the reference (shaft_mode 0; with
/// droop it falls with the load) or the imposed shaft speed (shaft_mode 1),
/// and the knowns a model adds (what its maximum torque is set by).
macro_rules! steady_speed_knowns {
    ($($extra:literal),*) => {
        &[
            "speed_setpoint",
            "speed_bias",
            "droop",
            "load_torque",
            "shaft_speed",
            "shaft_mode",
            "rated_speed",
            $($extra),*
        ]
    };
}
pub(crate) use steady_speed_knowns;

const STEADY_SPEED: &[&str] = steady_speed_knowns!();

pub const fn brake_torque(description: &'static str) -> Var {
    Var::real(PORT.brake_torque, "brake_torque", description)
        .output()
        .unit(NEWTON_METRE)
        .display("lbf.ft")
        .depends_on(&["shaft_speed"])
        // at a steady start the engine carries its load
        .initially_depends_on(&["load_torque"])
}

pub const fn mechanical_power() -> Var {
    Var::real(
        PORT.mechanical_power,
        "mechanical_power",
        "brake torque times speed",
    )
    .output()
    .unit(WATT)
    .display("kW")
    .depends_on(&["shaft_speed"])
    .initially_depends_on(STEADY_SPEED)
}

pub const fn shaft_inertia(start: f64, description: &'static str) -> Var {
    Var::real(PORT.shaft_inertia, "shaft_inertia", description)
        .tunable()
        .unit(KILOGRAM_METRE2)
        .start(start)
        .range(0.01, 1e5)
}

pub const fn stall_speed(start: f64) -> Var {
    Var::real(
        PORT.stall_speed,
        "stall_speed",
        "below this speed the engine has stalled: fuel is cut and stalled latches",
    )
    .tunable()
    .unit(RAD_PER_S)
    .display("rpm")
    .start(start)
    .range(0.0, 400.0)
}

/// Value references of what parallel units share a load by: the speed
/// reference's bias and droop, and the rating a master builds per-unit
/// quantities from. Each engine's own (added after its variables were
/// numbered; the kit numbers them densely).
#[derive(Debug, Clone, Copy)]
pub struct SharingVars {
    pub speed_bias: RealVar,
    pub droop: RealVar,
    pub rated_power: RealVar,
    pub rated_speed: RealVar,
}

/// The engine's rated power: the base of its per-unit quantities, checked
/// at the start against what the engine makes at `rated_speed` (a rating may
/// be below it, as a prime rating is below a standby one); with
/// `turbo_sizing` 1 the engine is sized for it.
pub const fn rated_power(v: RealVar, start: f64, description: &'static str) -> Var {
    Var::real(v, "rated_power", description)
        .fixed()
        .unit(WATT)
        .display("kW")
        .start(start)
        .range(1e3, 1e8)
}

/// The engine's rated speed: the speed droop is a fraction of, and where the
/// rating is checked (or, with `turbo_sizing` 1, sized).
pub const fn rated_speed(v: RealVar, start: f64, description: &'static str) -> Var {
    Var::real(v, "rated_speed", description)
        .fixed()
        .unit(RAD_PER_S)
        .display("rpm")
        .start(start)
        .range(50.0, 500.0)
}

/// Turbochargers in parallel in each stage (N_TC of eq. 59); `start`, the
/// engine's own.
pub const fn turbochargers(v: IntVar, start: f64, description: &'static str) -> Var {
    Var::integer(v, "turbochargers", description)
        .fixed()
        .start(start)
        .range(1.0, 16.0)
}

/// 0: the engine as given; 1: an engine of the chapter 5 series sized at the
/// start for its rating (`description`: what the engine's sizing sets).
pub const fn turbo_sizing(v: IntVar, description: &'static str) -> Var {
    Var::integer(v, "turbo_sizing", description)
        .fixed()
        .start(0.0)
        .range(0.0, 1.0)
}

pub const fn speed_bias(v: RealVar) -> Var {
    Var::real(
        v,
        "speed_bias",
        "added to speed_setpoint in the governor's speed reference: what a load-sharing controller or a secondary frequency control sets",
    )
    .input()
    .unit(RAD_PER_S)
    .display("rpm")
    .start(0.0)
    .range(-50.0, 50.0)
}

pub const fn droop(v: RealVar) -> Var {
    Var::real(
        v,
        "droop",
        "speed droop: the governor's reference is speed_setpoint + speed_bias - droop * rated speed * its load-fraction estimate; a fraction of rated speed per unit of load, 0 isochronous",
    )
    .tunable()
    .unit(DIMENSIONLESS)
    .start(0.0)
    .range(0.0, 0.1)
}

/// The time constant of the governor's load estimate (`LoadEstimate`).
pub const fn load_filter_time(v: RealVar, start: f64, description: &'static str) -> Var {
    Var::real(v, "load_filter_time", description)
        .fixed()
        .unit(SECOND)
        .start(start)
        .range(0.001, 10.0)
}

pub const fn shaft_mode() -> Var {
    Var::integer(
        PORT.shaft_mode,
        "shaft_mode",
        "0: the FMU integrates the crankshaft (load_torque in, engine_speed out); 1: speed-driven by shaft_speed for grid tools whose machine model owns the rotor (brake_torque out)",
    )
    .fixed()
    .start(0.0)
    .range(0.0, 1.0)
}

pub const fn stalled() -> Var {
    Var::boolean(
        PORT.stalled,
        "stalled",
        "the engine has shut down (speed fell below stall_speed); latches",
    )
    .output()
    .initially_depends_on(&[])
}

/// Which side owns the crankshaft's inertia.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShaftMode {
    Integrated,
    SpeedDriven,
}

impl ShaftMode {
    pub fn from_values(v: &Values, mode: IntVar) -> ShaftMode {
        if v.integer(mode) == 1 {
            ShaftMode::SpeedDriven
        } else {
            ShaftMode::Integrated
        }
    }

    /// Number of states the crankshaft adds.
    pub fn states(self) -> usize {
        match self {
            ShaftMode::Integrated => 1,
            ShaftMode::SpeedDriven => 0,
        }
    }
}

// Outputs and parameters the state-based engines share (same name, unit and
// meaning in DieselEngine and GasEngine).

pub const fn pressure_output(v: RealVar, name: &'static str, description: &'static str) -> Var {
    Var::real(v, name, description)
        .output()
        .unit(PASCAL)
        .display("bar")
}

pub const fn mass_flow_output(v: RealVar, name: &'static str, description: &'static str) -> Var {
    Var::real(v, name, description)
        .output()
        .unit(KILOGRAM_PER_S)
}

pub const fn air_mass_flow(v: RealVar) -> Var {
    mass_flow_output(
        v,
        "air_mass_flow",
        "air mass flow into the cylinders (speed-density, eq. 23)",
    )
}

pub const fn air_fuel_ratio(v: RealVar, description: &'static str) -> Var {
    Var::real(v, "air_fuel_ratio", description)
        .output()
        .unit(DIMENSIONLESS)
}

pub const fn load_fraction(v: RealVar) -> Var {
    Var::real(
        v,
        "load_fraction",
        "brake torque over the maximum torque at the current speed",
    )
    .output()
    .unit(DIMENSIONLESS)
}

pub const fn turbo_speed(v: RealVar) -> Var {
    Var::real(
        v,
        "turbo_speed",
        "high-pressure (or only) turbocharger rotor speed",
    )
    .output()
    .unit(RAD_PER_S)
    .display("rpm")
}

pub const fn turbo_speed_lp(v: RealVar) -> Var {
    Var::real(
        v,
        "turbo_speed_lp",
        "low-pressure turbocharger rotor speed; 0 with one stage",
    )
    .output()
    .unit(RAD_PER_S)
    .display("rpm")
}

pub const fn exhaust_manifold_temperature(v: RealVar) -> Var {
    Var::real(
        v,
        "exhaust_manifold_temperature",
        "exhaust manifold gas temperature T3",
    )
    .output()
    .unit(KELVIN)
    .display("degC")
}

pub const fn max_torque_at_speed(v: RealVar) -> Var {
    Var::real(
        v,
        "max_torque_at_speed",
        "maximum brake torque at the current speed",
    )
    .output()
    .unit(NEWTON_METRE)
    .display("lbf.ft")
}

pub const fn ambient_pressure(v: RealVar) -> Var {
    Var::real(
        v,
        "ambient_pressure",
        "compressor inlet and turbine outlet pressure (ISO 3046: 100 kPa)",
    )
    .fixed()
    .unit(PASCAL)
    .display("bar")
    .start(100e3)
    .range(50e3, 120e3)
}

pub const fn ambient_temperature(v: RealVar) -> Var {
    Var::real(
        v,
        "ambient_temperature",
        "compressor inlet temperature (ISO 3046: 298 K)",
    )
    .fixed()
    .unit(KELVIN)
    .display("degC")
    .start(298.0)
    .range(230.0, 330.0)
}

pub const fn turbo_rundown_time(v: RealVar) -> Var {
    Var::real(
        v,
        "turbo_rundown_time",
        "time constant of a turbocharger rotor's coast-down with no gas flow: its bearing friction, which the turbine map counts while the turbine drives the rotor and which brakes it once the gas stops (a stalled engine); 60 s, an estimate (2 % of the turbine's power at rated)",
    )
    .fixed()
    .unit(SECOND)
    .start(TURBO_RUNDOWN_TIME)
    .range(1.0, 3600.0)
}

// --- the turbocharger assist (section 4.4, Figure 4-19), both engines ---

pub const fn turbo_assist_power(v: RealVar) -> Var {
    Var::real(
        v,
        "turbo_assist_power",
        "electrical power commanded of the turbocharger assist, an electric machine on the high-pressure rotor through a one-way clutch (section 4.4, Figure 4-19): it draws at most turbo_assist_rating and gives nothing at or above turbo_assist_speed_limit; 0: idle",
    )
    .input()
    .unit(WATT)
    .display("kW")
    .start(0.0)
    .range(0.0, 1e7)
}

pub const fn turbo_assist_rating(v: RealVar) -> Var {
    Var::real(
        v,
        "turbo_assist_rating",
        "largest electrical power the turbocharger assist draws; 100 kW [E: tens to a few hundred kW for large engines]",
    )
    .fixed()
    .unit(WATT)
    .display("kW")
    .start(DEFAULT_ASSIST.rating)
    .range(0.0, 1e7)
}

pub const fn turbo_assist_efficiency(v: RealVar) -> Var {
    Var::real(
        v,
        "turbo_assist_efficiency",
        "shaft power over electrical power of the turbocharger assist; 0.9 [E: a high-speed permanent-magnet machine with its inverter]",
    )
    .fixed()
    .unit(DIMENSIONLESS)
    .start(DEFAULT_ASSIST.efficiency)
    .range(0.01, 1.0)
}

pub const fn turbo_assist_tip_speed_limit(v: RealVar) -> Var {
    Var::real(
        v,
        "turbo_assist_tip_speed_limit",
        "compressor tip speed the turbocharger assist never drives the high-pressure rotor beyond (a wheel-stress limit, so one figure for any wheel size; turbo_assist_speed_limit is the rotor speed it gives): the power fades to zero over the last 2 % below it; 480 m/s [E: just below the top speed line of the generic compressor map, 482 m/s]",
    )
    .fixed()
    .unit(METRE_PER_S)
    .start(DEFAULT_ASSIST.tip_speed_limit)
    .range(50.0, 1000.0)
}

pub const fn turbo_assist_speed_limit(v: RealVar) -> Var {
    Var::real(
        v,
        "turbo_assist_speed_limit",
        "high-pressure rotor speed the turbocharger assist respects: turbo_assist_tip_speed_limit over the compressor wheel's radius (constant)",
    )
    .output()
    .unit(RAD_PER_S)
    .display("rpm")
}

pub const fn turbo_assist_shaft_power(v: RealVar) -> Var {
    Var::real(
        v,
        "turbo_assist_shaft_power",
        "mechanical power the turbocharger assist gives the high-pressure rotor(s) (never negative: the one-way clutch)",
    )
    .output()
    .unit(WATT)
    .display("kW")
}

pub const fn turbo_assist_energy(v: RealVar) -> Var {
    Var::real(
        v,
        "turbo_assist_energy",
        "electrical energy the turbocharger assist has used since the start (the integral of its drawn power, turbo_assist_shaft_power / turbo_assist_efficiency)",
    )
    .output()
    .unit(JOULE)
    .display("kJ")
}
