//! `GasEngine`: the lean-burn spark-ignited natural gas engine of
//! dissertation chapter 3 as an FMU. `plant` holds the equations; this module
//! declares the FMU's variables and hands the plant to the shared engine port
//! ([`crate::engine_fmu`]).

use spool_physics::engine::gas::*;

use std::path::Path;

use spool_fmi::model::ModelInfo;
use spool_fmi::units::{DIMENSIONLESS, RPM_PER_RAD_S};
use spool_fmi::variables::{BoolVar, IntVar, RealVar, Values, Var};

use crate::engine_fmu::{EngineFmu, EnginePlant, PortInputs};
use crate::engine_port as port;

// Value references (each variable's properties are in VARIABLES below).
pub const FUEL_MASS_FLOW: RealVar = RealVar(8);
pub const AIR_MASS_FLOW: RealVar = RealVar(9);
pub const AIR_FUEL_RATIO: RealVar = RealVar(10);
pub const LOAD_FRACTION: RealVar = RealVar(11);
pub const INTAKE_MANIFOLD_PRESSURE: RealVar = RealVar(12);
pub const EXHAUST_MANIFOLD_PRESSURE: RealVar = RealVar(13);
pub const TURBO_SPEED: RealVar = RealVar(14);
pub const TURBO_SPEED_LP: RealVar = RealVar(15);
pub const THROTTLE_POSITION: RealVar = RealVar(16);
pub const THROTTLE_DEMAND: RealVar = RealVar(17);
pub const COMPRESSOR_OUTLET_PRESSURE: RealVar = RealVar(18);
pub const EXHAUST_MANIFOLD_TEMPERATURE: RealVar = RealVar(19);
pub const MAX_TORQUE_AT_SPEED: RealVar = RealVar(20);
pub const COMMANDED_AFR: RealVar = RealVar(21);
pub const AMBIENT_PRESSURE: RealVar = RealVar(22);
pub const AMBIENT_TEMPERATURE: RealVar = RealVar(23);
pub const TURBO_STAGES: IntVar = IntVar(1);
pub const ENGINE_SIZE: IntVar = IntVar(2);
pub const THROTTLE_WIDE_OPEN: BoolVar = BoolVar(1);

static VARIABLES: &[Var] = &[
    port::speed_setpoint(),
    port::load_torque(),
    port::shaft_speed(),
    port::engine_speed(),
    port::brake_torque("brake torque: indicated torque from the thermal-efficiency map minus friction (eqs. 26-27)",
    ),
    port::mechanical_power(),
    port::shaft_inertia(40.0,
        "rotating inertia on the crankshaft (shaft_mode 0): engine, flywheel and driven machine; 40 kg.m2, the diesel's test cell, with which the section 3.2 ramps were calibrated (a genset carries about 80-120 kg.m2)",
    ),
    port::stall_speed(600.0 / RPM_PER_RAD_S),
    port::mass_flow_output(FUEL_MASS_FLOW, "fuel_mass_flow", "natural gas mass flow: air mass flow / commanded_air_fuel_ratio, limited to the valve's maximum"),
    port::air_mass_flow(AIR_MASS_FLOW),
    port::air_fuel_ratio(AIR_FUEL_RATIO, "air-fuel ratio in the cylinders"),
    port::load_fraction(LOAD_FRACTION),
    port::pressure_output(INTAKE_MANIFOLD_PRESSURE, "intake_manifold_pressure", "intake manifold pressure p2, downstream of the throttle"),
    port::pressure_output(EXHAUST_MANIFOLD_PRESSURE, "exhaust_manifold_pressure", "exhaust manifold pressure p3"),
    port::turbo_speed(TURBO_SPEED),
    port::turbo_speed_lp(TURBO_SPEED_LP),
    Var::real(THROTTLE_POSITION, "throttle_position", "throttle position: 0 closed .. 1 wide open (the speed governor's output, saturated)")
        .output()
        .unit(DIMENSIONLESS),
    Var::real(THROTTLE_DEMAND, "throttle_demand", "speed governor PID output before saturation to [0, 1]")
        .output()
        .unit(DIMENSIONLESS),
    port::pressure_output(COMPRESSOR_OUTLET_PRESSURE, "compressor_outlet_pressure", "compressor outlet (intercooler) pressure p1, upstream of the throttle"),
    port::exhaust_manifold_temperature(EXHAUST_MANIFOLD_TEMPERATURE),
    port::max_torque_at_speed(MAX_TORQUE_AT_SPEED),
    Var::real(COMMANDED_AFR, "commanded_air_fuel_ratio", "air-fuel ratio the fuel valve holds (27.5, dissertation section 3.1)")
        .fixed()
        .unit(DIMENSIONLESS)
        .start(27.5)
        .range(15.0, 50.0),
    port::ambient_pressure(AMBIENT_PRESSURE),
    port::ambient_temperature(AMBIENT_TEMPERATURE),
    port::shaft_mode(),
    Var::integer(TURBO_STAGES, "turbo_stages", "turbocharger stages: 1 (permutation 3, QSK60G-class default) or 2 (permutation 4)")
        .fixed()
        .start(1.0)
        .range(1.0, 2.0),
    Var::integer(ENGINE_SIZE, "engine_size", "0: QSK60G-class, 60.3 L, 1456 kWm at 1800 rpm; 1: the same engine scaled by the chapter 5 method to the diesel's 2500 hp at 1900 rpm (77 L), for the frac study")
        .fixed()
        .start(0.0)
        .range(0.0, 1.0),
    port::stalled(),
    Var::boolean(THROTTLE_WIDE_OPEN, "throttle_wide_open", "the throttle is saturated wide open now").output(),
];

static INFO: ModelInfo = ModelInfo {
    identifier: "GasEngine",
    description: "State-based mean-value lean-burn spark-ignited natural gas engine (dissertation chapter 3): throttle orifice with PID on speed, constant-AFR fuel valve, one or two turbocharger stages",
    documentation: "<h2>Model</h2>\n<p>Dissertation section 3.1 and Appendix II, permutations 3 (one stage, the QSK60G-class default) and 4 (two stages). \
The intercooler and the intake manifold are two volumes separated by the throttle: a variable-area orifice with choked, subsonic and laminar regimes \
(eqs. 29-33), constant discharge coefficient, area from a position table (<code>gas_throttle_area.json</code>). The speed governor is a PID on the speed \
error whose output, saturated to [0, 1] with clamping anti-windup, is the throttle position. The fuel valve holds the commanded air-fuel ratio on the \
measured air flow, saturated between zero and its maximum. Compressor, turbine, rotors, plenums and combustion are the diesel's components \
(chapter 2) with the gas engine's maps (<code>gas_*.json</code>) and the generic turbocharger maps of chapter 5.</p>\n\
<p>What limits a load step is what limits the real engine: the air-fuel ratio window leaves no fuel to add without air, so torque follows the \
manifold pressure, which follows the throttle and, once the throttle is wide open, the turbocharger's spool-up.</p>\n\
<p>engine_size 1 is the same engine scaled to 2500 hp (displacement with power at the same mean effective pressure, wheel diameters with its square \
root, inertias and volumes accordingly) for the frac driveline study.</p>\n\
<p>A stall (speed below stall_speed) latches <code>stalled</code> and closes the throttle; shaft_mode 1 drives the engine by shaft_speed (see DieselEngine).</p>",
    variables: VARIABLES,
    resources: &GasMaps::FILES,
    default_start: 0.0,
    default_stop: 30.0,
    default_step: 0.01,
};

/// The FMU: the shared engine port around the gas plant.
pub type GasEngine = EngineFmu<GasPlant>;

impl EnginePlant for GasPlant {
    type Maps = GasMaps;
    type Outputs = GasOutputs;

    fn info() -> &'static ModelInfo {
        &INFO
    }

    fn load_maps(resources: &Path) -> Result<GasMaps, String> {
        GasMaps::from_dir(resources).map_err(|e| e.to_string())
    }

    fn build(maps: &GasMaps, v: &Values) -> Result<GasPlant, String> {
        let base = if v.integer(ENGINE_SIZE) == 1 {
            GasParams::frac_2500hp()
        } else {
            GasParams::default()
        };
        let mut p = GasParams {
            turbo_stages: v.integer(TURBO_STAGES) as u32,
            air_fuel_ratio: v.real(COMMANDED_AFR),
            crank_inertia: v.real(port::PORT.shaft_inertia),
            ..base
        };
        p.ambient.pressure = v.real(AMBIENT_PRESSURE);
        p.ambient.temperature = v.real(AMBIENT_TEMPERATURE);
        GasPlant::new(p, maps.clone()).map_err(|e| e.to_string())
    }

    fn dim(&self) -> usize {
        GasPlant::dim(self)
    }

    fn omega_index(&self) -> usize {
        self.layout().omega_e
    }

    fn atol(&self) -> Vec<f64> {
        self.state_nominal().iter().map(|n| n * 1e-6).collect()
    }

    fn steady_state(&self, speed: f64, load_torque: f64) -> Result<Vec<f64>, String> {
        GasPlant::steady_state(self, &self.inputs(speed, load_torque)).map_err(|e| e.to_string())
    }

    fn rhs(&self, _t: f64, y: &[f64], port: &PortInputs, dy: &mut [f64]) -> GasOutputs {
        self.rhs_outputs(
            y,
            &self.inputs(port.commanded_speed(), port.load_torque),
            dy,
        )
    }

    fn outputs(&self, _t: f64, y: &[f64], port: &PortInputs) -> GasOutputs {
        GasPlant::outputs(
            self,
            y,
            &self.inputs(port.commanded_speed(), port.load_torque),
        )
    }

    fn brake_torque(out: &GasOutputs) -> f64 {
        out.brake_torque
    }

    fn write_outputs(o: &GasOutputs, _stalled: bool, values: &mut Values) {
        for (v, x) in [
            (FUEL_MASS_FLOW, o.fuel_mass_flow),
            (AIR_MASS_FLOW, o.air_mass_flow),
            (AIR_FUEL_RATIO, o.air_fuel_ratio),
            (LOAD_FRACTION, o.load_fraction),
            (INTAKE_MANIFOLD_PRESSURE, o.intake_manifold_pressure),
            (EXHAUST_MANIFOLD_PRESSURE, o.exhaust_manifold_pressure),
            (TURBO_SPEED, o.turbo_speed),
            (TURBO_SPEED_LP, o.turbo_speed_lp),
            (THROTTLE_POSITION, o.throttle_position),
            (THROTTLE_DEMAND, o.throttle_demand),
            (COMPRESSOR_OUTLET_PRESSURE, o.compressor_outlet_pressure),
            (EXHAUST_MANIFOLD_TEMPERATURE, o.exhaust_manifold_temperature),
            (MAX_TORQUE_AT_SPEED, o.max_torque),
        ] {
            values.set_real(v, x);
        }
        values.set_boolean(THROTTLE_WIDE_OPEN, o.throttle_wide_open);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variable_table_is_valid() {
        INFO.table().unwrap();
    }
}
