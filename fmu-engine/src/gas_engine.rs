//! `GasEngine`: the lean-burn spark-ignited natural gas engine of
//! dissertation chapter 3 as an FMU. `plant` holds the equations; this module
//! declares the FMU's variables and hands the plant to the shared engine port
//! ([`crate::engine_fmu`]).

use crate::load_estimated::{EstimatedModel, LoadEstimated};
use spool_physics::engine::gas::*;
use spool_physics::engine::series::{Rating, one_stage, size_gas};

use std::path::Path;

use spool_fmi::declared::{self, Declared};
use spool_fmi::model::ModelInfo;
use spool_fmi::units::{
    DIMENSIONLESS, KELVIN, KILOGRAM, METRE3, PASCAL, PER_RAD, PER_SECOND, RPM_PER_RAD_S,
    SECOND_PER_RAD, SECOND2_PER_RAD,
};
use spool_fmi::variables::{BoolVar, IntVar, RealVar, Values, Var};
use spool_physics::engine::components::air_assist::DEFAULT_TANK;

use crate::engine_fmu::{EngineFmu, PortInputs};
use crate::engine_port as port;

/// The switch between the engine's two parameter sets, read by the adapter
/// before the table's parameters fill the chosen one.
const ENGINE_SIZE: IntVar = IntVar(2);
const TURBO_SIZING: IntVar = IntVar(4);
const TURBOCHARGERS: IntVar = IntVar(3);
const DISPLACEMENT: RealVar = RealVar(42);
const TURBO_ASSIST_POWER: RealVar = RealVar(44);
const AIR_ASSIST_COMMAND: RealVar = RealVar(51);
const AIR_FUEL_RATIO: RealVar = RealVar(21);

type Row = Declared<GasParams, GasOutputs>;

/// A multiplier on a value each engine size sets its own way (the start value
/// is the size's own: 1).
const fn factor(v: RealVar, name: &'static str, description: &'static str) -> Var {
    Var::real(v, name, description)
        .fixed()
        .unit(DIMENSIONLESS)
        .start(1.0)
        .range(0.1, 10.0)
}

/// The defaults the parameters' start values come from (the controller's
/// gains are the same in both engine sizes).
const DEFAULT: GasParams = GasParams::DEFAULT;

/// Every variable of the FMU, once.
const TABLE: &[Row] = &[
    Row::adapter(port::speed_setpoint()),
    Row::adapter(port::load_torque()),
    Row::adapter(port::shaft_speed()),
    Row::adapter(port::engine_speed()),
    Row::adapter(port::brake_torque("brake torque: indicated torque from the thermal-efficiency map minus friction (eqs. 26-27)",
    )),
    Row::adapter(port::mechanical_power()),
    Row::param(port::shaft_inertia(40.0,
        "rotating inertia on the crankshaft (shaft_mode 0): engine, flywheel and driven machine; 40 kg.m2, the diesel's test cell, with which the section 3.2 ramps were calibrated (a genset carries about 80-120 kg.m2)",
    ), |p, x| p.crank_inertia = x),
    Row::adapter(port::stall_speed(600.0 / RPM_PER_RAD_S)),
    Row::output(port::mass_flow_output(RealVar(8), "fuel_mass_flow", "natural gas mass flow: air mass flow / commanded_air_fuel_ratio, limited to the valve's maximum"), |o| o.fuel_mass_flow),
    Row::output(port::air_mass_flow(RealVar(9)), |o| o.air_mass_flow),
    Row::output(port::air_fuel_ratio(RealVar(10), "air-fuel ratio in the cylinders"), |o| o.air_fuel_ratio),
    Row::output(port::load_fraction(RealVar(11)), |o| o.load_fraction),
    Row::output(port::pressure_output(RealVar(12), "intake_manifold_pressure", "intake manifold pressure p2, downstream of the throttle"), |o| o.intake_manifold_pressure),
    Row::output(port::pressure_output(RealVar(13), "exhaust_manifold_pressure", "exhaust manifold pressure p3"), |o| o.exhaust_manifold_pressure),
    Row::output(port::turbo_speed(RealVar(14)), |o| o.turbo_speed),
    Row::output(port::turbo_speed_lp(RealVar(15)), |o| o.turbo_speed_lp),
    Row::output(Var::real(RealVar(16), "throttle_position", "throttle position: 0 closed .. 1 wide open (the speed governor's output, saturated)")
        .output()
        .unit(DIMENSIONLESS), |o| o.throttle_position),
    Row::output(Var::real(RealVar(17), "throttle_demand", "speed governor PID output before saturation to [0, 1]")
        .output()
        .unit(DIMENSIONLESS), |o| o.throttle_demand),
    Row::output(port::pressure_output(RealVar(18), "compressor_outlet_pressure", "compressor outlet (intercooler) pressure p1, upstream of the throttle"), |o| o.compressor_outlet_pressure),
    Row::output(port::exhaust_manifold_temperature(RealVar(19)), |o| o.exhaust_manifold_temperature),
    Row::output(port::max_torque_at_speed(RealVar(20)), |o| o.max_torque),
    Row::param(Var::real(RealVar(21), "commanded_air_fuel_ratio", "air-fuel ratio the fuel valve holds (27.5, dissertation section 3.1)")
        .fixed()
        .unit(DIMENSIONLESS)
        .start(27.5)
        .range(15.0, 50.0), |p, x| p.air_fuel_ratio = x),
    Row::param(port::ambient_pressure(RealVar(22)), |p, x| p.ambient.pressure = x),
    Row::param(port::ambient_temperature(RealVar(23)), |p, x| p.ambient.temperature = x),
    Row::param(Var::real(RealVar(24), "governor_kp", "throttle governor proportional gain: throttle position per rad/s of speed error")
        .fixed().unit(SECOND_PER_RAD).start(DEFAULT.governor_kp).range(0.0, 10.0), |p, x| p.governor_kp = x),
    Row::param(Var::real(RealVar(25), "governor_ki", "throttle governor integral gain: throttle position per rad of integrated speed error")
        .fixed().unit(PER_RAD).start(DEFAULT.governor_ki).range(1e-6, 10.0), |p, x| p.governor_ki = x),
    Row::param(Var::real(RealVar(26), "governor_kd", "throttle governor derivative gain on the measured speed (filtered by governor_derivative_filter): throttle position per rad/s2")
        .fixed().unit(SECOND2_PER_RAD).start(DEFAULT.governor_kd).range(0.0, 10.0), |p, x| p.governor_kd = x),
    Row::param(Var::real(RealVar(27), "throttle_pressure_reserve", "pressure drop across the throttle the wastegate controller holds, as a fraction of the compressor outlet pressure: 1 - p2 / p1 (its setpoint of p2 / p1 is 1 - this)")
        .fixed().unit(DIMENSIONLESS).start(THROTTLE_PRESSURE_RESERVE).range(0.001, 0.5), |p, x| p.boost_pressure_ratio_setpoint = 1.0 - x),
    Row::param(Var::real(RealVar(28), "boost_kp", "wastegate controller proportional gain: valve position per unit of pressure-ratio error")
        .fixed().unit(DIMENSIONLESS).start(DEFAULT.boost_kp).range(0.0, 100.0), |p, x| p.boost_kp = x),
    Row::param(Var::real(RealVar(29), "boost_ki", "wastegate controller integral gain: valve position per unit of pressure-ratio error per second")
        .fixed().unit(PER_SECOND).start(DEFAULT.boost_ki).range(0.0, 100.0), |p, x| p.boost_ki = x),
    Row::output(Var::real(RealVar(30), "wastegate_position", "wastegate (turbine bypass) position: 0 closed .. 1 open (the boost controller's output, saturated)")
        .output().unit(DIMENSIONLESS), |o| o.wastegate_position),
    Row::output(port::mass_flow_output(RealVar(31), "wastegate_mass_flow", "exhaust mass flow bypassing the turbine through the wastegate"), |o| o.wastegate_mass_flow),
    Row::param(factor(RealVar(32), "throttle_diameter_factor", "multiplies the engine size's throttle bore (a calibrated estimate; engine_size 1 scales it with the square root of the power)"),
        |p, x| p.throttle_diameter *= x),
    Row::param(factor(RealVar(33), "rotor_inertia_factor", "multiplies the engine size's turbocharger rotor inertias (the wheel-radius scaling of the modeling notes, a factor of 3 uncertain)"),
        |p, x| {
            p.single.inertia *= x;
            p.hp.inertia *= x;
            p.lp.inertia *= x;
        }),
    Row::param(factor(RealVar(34), "manifold_volume_factor", "multiplies the engine size's intercooler, intake manifold, exhaust manifold and interstage volumes (estimates from the displacement)"),
        |p, x| {
            p.volume_intercooler *= x;
            p.volume_intake_manifold *= x;
            p.volume_exhaust *= x;
            p.volume_compressor_interstage *= x;
            p.volume_turbine_interstage *= x;
        }),
    Row::param(Var::real(RealVar(35), "governor_derivative_filter", "bandwidth N_f of the first-order filter on the measured speed that the governor's derivative acts on")
        .fixed().unit(PER_SECOND).start(DEFAULT.derivative_filter).range(0.1, 1000.0), |p, x| p.derivative_filter = x),
    Row::param(port::turbo_rundown_time(RealVar(36)), |p, x| p.turbo_rundown_time = x),
    Row::adapter(port::load_filter_time(LOAD_FILTER_TIME, 0.1, "time constant of the governor's load estimate that droop acts on (an engine controller's filter)")),
    Row::adapter(port::speed_bias(SHARING.speed_bias)),
    Row::adapter(port::droop(SHARING.droop)),
    Row::adapter(port::rated_power(SHARING.rated_power, 1456.0e3,
        "rated brake power (QSK60G-class gas rating 1456 kWm): the base of per-unit quantities; with engine_size 1 the engine is scaled to it (2500 hp for the frac study)")),
    Row::adapter(port::rated_speed(SHARING.rated_speed, port::RPM_1800,
        "rated speed (1800 rpm): the speed droop is a fraction of; with engine_size 1 the speed the scaled engine is rated at (1900 rpm for the frac study)")),
    Row::adapter(port::shaft_mode()),
    Row::param(Var::integer(IntVar(1), "turbo_stages", "turbocharger stages: 1 (permutation 3, QSK60G-class default) or 2 (permutation 4)")
        .fixed()
        .start(1.0)
        .range(1.0, 2.0), |p, x| p.turbo_stages = x as u32),
    Row::adapter(Var::integer(ENGINE_SIZE, "engine_size", "0: QSK60G-class, 60.3 L, 1456 kWm at 1800 rpm; 1: the same engine scaled to rated_power at rated_speed by the chapter 5 similarity rules (the frac study's engine: rated_power 2500 hp, rated_speed 1900 rpm, 77 L)")
        .fixed()
        .start(0.0)
        .range(0.0, 1.0)),
    Row::param(port::turbochargers(TURBOCHARGERS, 2.0, "turbochargers in parallel in each stage (N_TC, eq. 59; QSK60G: 2)"), |p, x| {
            p.single.parallel = x;
            p.hp.parallel = x;
            p.lp.parallel = x;
        }),
    Row::adapter(port::turbo_sizing(TURBO_SIZING, "0: the engine of engine_size; 1: an engine of the chapter 5 series sized at the start for rated_power at rated_speed with this displacement and turbochargers (one stage): the default engine scaled by its torque and displacement ratios, its wheels from the chapter 5 match (eqs. 56-65) with the default's calibration carried over, checked at its rating")),
    Row::adapter(Var::real(DISPLACEMENT, "displacement", "total displacement of the engine turbo_sizing 1 builds (engine_size 0 is the QSK60G's 60.3 L, engine_size 1 scales it with the rating)")
        .fixed()
        .unit(METRE3)
        .start(DEFAULT.displacement)
        .range(0.001, 1.0)),
    Row::param(Var::real(RealVar(43), "boost_override_gain", "split-range override: the pressure-ratio error the wastegate controller takes per unit of the throttle governor's demand beyond wide open, so that a demand the wide-open throttle cannot meet closes the wastegate (more air can then only come from more boost); 0: no override (the default, which keeps SPEC's gas stalls)")
        .fixed().unit(DIMENSIONLESS).start(DEFAULT.boost_override_gain).range(0.0, 100.0), |p, x| p.boost_override_gain = x),
    Row::adapter(port::turbo_assist_power(TURBO_ASSIST_POWER)),
    Row::param(port::turbo_assist_rating(RealVar(45)), |p, x| p.turbo_assist.rating = x),
    Row::param(port::turbo_assist_efficiency(RealVar(46)), |p, x| p.turbo_assist.efficiency = x),
    Row::param(port::turbo_assist_tip_speed_limit(RealVar(47)), |p, x| p.turbo_assist.tip_speed_limit = x),
    Row::output(port::turbo_assist_shaft_power(RealVar(48)), |o| o.turbo_assist_shaft_power),
    Row::output(port::turbo_assist_energy(RealVar(49)), |o| o.turbo_assist_energy),
    Row::output(port::turbo_assist_speed_limit(RealVar(50)), |o| o.turbo_assist_speed_limit),
    Row::adapter(Var::real(AIR_ASSIST_COMMAND, "air_assist_command", "opening of the compressed-air boost's valve from the air tank into the intake manifold (section 4.4, Figures 4-20 and 4-21; valve data in gas_air_assist_valve.json): 0 shut .. 1 open; the fuel valve meters on the cylinders' air, so the extra air is fuelled at the commanded air-fuel ratio")
        .input().unit(DIMENSIONLESS).start(0.0).range(0.0, 1.0)),
    Row::param(Var::real(RealVar(52), "air_tank_volume", "volume of the compressed-air boost's tank; 0.5 m3 [E: an engine room's air-start receiver]")
        .fixed().unit(METRE3).start(DEFAULT_TANK.volume).range(1e-4, 100.0), |p, x| p.air_tank.volume = x),
    Row::param(Var::real(RealVar(53), "air_tank_initial_pressure", "absolute pressure of the air tank at the start; 30 bar [E: air-start receivers are charged to about 30 bar]")
        .fixed().unit(PASCAL).display("bar").start(DEFAULT_TANK.initial_pressure).range(1e5, 1e8), |p, x| p.air_tank.initial_pressure = x),
    Row::param(Var::real(RealVar(54), "air_tank_temperature", "temperature of the air in the tank, held through a blowdown (isothermal tank); 298.15 K")
        .fixed().unit(KELVIN).start(DEFAULT_TANK.temperature).range(200.0, 500.0), |p, x| p.air_tank.temperature = x),
    Row::output(port::pressure_output(RealVar(55), "air_tank_pressure", "pressure in the compressed-air boost's tank"), |o| o.air_tank_pressure),
    Row::output(port::mass_flow_output(RealVar(56), "air_assist_mass_flow", "air from the tank into the intake manifold (never back: a non-return valve)"), |o| o.air_assist_mass_flow),
    Row::output(Var::real(RealVar(57), "air_assist_mass_used", "air the tank has given the intake manifold since the start")
        .output().unit(KILOGRAM), |o| o.air_assist_mass_used),
    Row::param(factor(RealVar(58), "wastegate_diameter_factor", "multiplies the engine size's wastegate bore (a calibrated estimate; engine_size 1 scales it with the square root of the power)"),
        |p, x| p.wastegate_diameter *= x),
    Row::adapter(port::stalled()),
    Row::output(Var::boolean(BoolVar(1), "throttle_wide_open", "the throttle is saturated wide open now").output(), |o| f64::from(u8::from(o.throttle_wide_open))),
];

static VARIABLES: [Var; TABLE.len()] = declared::variables(TABLE);

static INFO: ModelInfo = ModelInfo {
    identifier: "GasEngine",
    description: "State-based mean-value lean-burn spark-ignited natural gas engine (dissertation chapter 3): throttle orifice with PID on speed, constant-AFR fuel valve, one or two turbocharger stages",
    documentation: "<h2>Model</h2>\n<p>Dissertation section 3.1 and Appendix II, permutations 3 (one stage, the QSK60G-class default) and 4 (two stages). \
The intercooler and the intake manifold are two volumes separated by the throttle: a variable-area orifice with choked, subsonic and laminar regimes \
(eqs. 29-33), constant discharge coefficient, area from a position table (<code>gas_throttle_area.json</code>). The speed governor is a PID on the speed \
error (its derivative on the measured speed) whose output, saturated to [0, 1] with clamping anti-windup, is the throttle position. A wastegate \
(turbine bypass) is positioned by a PI controller that holds the throttle pressure ratio p2 / p1 at boost_pressure_ratio_setpoint (a small pressure \
drop kept as the throttle's reserve). With boost_override_gain above 0 the two are one split-range controller: the throttle demand the governor makes beyond wide open, u - 1, enters the wastegate controller's error as -boost_override_gain (u - 1), so the demand the throttle cannot meet closes the wastegate through that controller's integrator. It is 0 by default: with it ramp B of section 3.2 and the 12000 psi upshift of section 4.3 no longer stall (see the README). The derivative action (governor_kd) is what lets the engine settle: with a PI governor the throttle, the \
wastegate controller and the turbocharger rotor form a loop that is unstable at every steady point from 35 % to 95 % load, and a genset hunts by \
about 1 % with a period of 4-7 s. The fuel valve holds the commanded air-fuel ratio on the \
measured air flow, saturated between zero and its maximum. Compressor, turbine, rotors, plenums and combustion are the diesel's components \
(chapter 2) with the gas engine's maps (<code>gas_*.json</code>) and the generic turbocharger maps of chapter 5.</p>\n\
<p>What limits a load step is what limits the real engine: the air-fuel ratio window leaves no fuel to add without air, so torque follows the \
manifold pressure, which follows the throttle and, once the throttle is wide open, the turbocharger's spool-up.</p>\n\
<p>engine_size 1 is the same engine scaled to rated_power at rated_speed by the torque ratio k to the default engine there (displacement, volumes, \
friction and the fuel limit x k at the same mean effective pressure, wheel diameters and the throttle bore x sqrt(k), rotor inertia x k^2.5, crankshaft \
inertia x k^(5/3)); the frac driveline study's engine is rated_power 2500 hp (1864 kW) at rated_speed 1900 rpm (77 L). turbo_sizing 1 builds an engine of any rated_power at rated_speed \
and displacement: the same rules with the displacement's ratio r for what goes with the displacement (volumes, friction, crankshaft inertia) and \
the wheels from the chapter 5 match at the rating (eqs. 56-65, compressor at P_idx 0.75) times the default's calibrated wheels over its own match; \
it is checked at its rating (power within 3 %, both wheels inside their maps). At the default's speed and mean effective pressure it is engine_size 1.</p>\n\
<p>Turbocharger assist (section 4.4, Figure 4-19; an addition): an electric machine on the high-pressure rotor through a one-way clutch. It draws <code>turbo_assist_power</code> up to <code>turbo_assist_rating</code> and gives the rotor <code>turbo_assist_efficiency</code> of it, never braking the rotor and fading to nothing over the last 2 % below the rotor speed where the compressor tip reaches <code>turbo_assist_tip_speed_limit</code> (<code>turbo_assist_speed_limit</code>); <code>turbo_assist_energy</code> is the electrical energy used. Idle (0, the default) it changes nothing. A change of the command restarts the solver at the step.</p>\n\
<p>Compressed-air boost (section 4.4, Figures 4-20 and 4-21; an addition): <code>air_assist_command</code> opens a valve \
(<code>gas_air_assist_valve.json</code>) from an isothermal tank (<code>air_tank_volume</code>, <code>air_tank_initial_pressure</code>, \
<code>air_tank_temperature</code>) into the intake manifold, through the throttle's orifice law and a non-return valve. The fuel valve meters \
on the cylinders' air, so the extra air is fuelled at the commanded air-fuel ratio and the governor loses authority while it flows: a \
controller opens it only while the throttle cannot give more. <code>air_tank_pressure</code>, <code>air_assist_mass_flow</code> and \
<code>air_assist_mass_used</code> report it; an emptied tank stops by itself.</p>\n\
<p>A stall (speed below stall_speed) latches <code>stalled</code>, shuts the gas off and closes the throttle; the turbocharger rotor then runs down against its bearings (turbo_rundown_time) and the manifolds empty back through the compressor to ambient; shaft_mode 1 drives the engine by shaft_speed (see DieselEngine).</p>",
    variables: &VARIABLES,
    resources: &GasMaps::FILES,
    default_start: 0.0,
    default_stop: 30.0,
    default_step: 0.01,
};

/// The value reference of the load estimate's time constant.
const LOAD_FILTER_TIME: RealVar = RealVar(37);
const SHARING: port::SharingVars = port::SharingVars {
    speed_bias: RealVar(38),
    droop: RealVar(39),
    rated_power: RealVar(40),
    rated_speed: RealVar(41),
};

/// The FMU: the shared engine port around the gas plant and its load
/// estimate.
pub type GasEngine = EngineFmu<LoadEstimated<GasPlant>>;

impl EstimatedModel for GasPlant {
    type Maps = GasMaps;
    type Params = GasParams;
    /// The turbocharger assist's commanded power (W) and the air assist's
    /// valve command.
    type OwnInputs = (f64, f64);

    fn own_inputs(values: &Values) -> (f64, f64) {
        (
            values.real(TURBO_ASSIST_POWER),
            values.real(AIR_ASSIST_COMMAND),
        )
    }

    fn with_own_inputs(inputs: GasInputs, &(power, air): &(f64, f64)) -> GasInputs {
        GasInputs {
            turbo_assist_power: power,
            air_assist_command: air,
            ..inputs
        }
    }
    const SHARING: port::SharingVars = SHARING;
    const LOAD_FILTER_TIME: RealVar = LOAD_FILTER_TIME;

    fn info() -> &'static ModelInfo {
        &INFO
    }

    fn table() -> &'static [Row] {
        TABLE
    }

    fn load_maps(resources: &Path) -> Result<GasMaps, String> {
        GasMaps::from_dir(resources).map_err(|e| e.to_string())
    }

    fn build(maps: &GasMaps, v: &Values) -> Result<GasPlant, String> {
        let sizing = v.integer(TURBO_SIZING) == 1;
        let w = v.real(SHARING.rated_speed);
        let rated_power = v.real(SHARING.rated_power);
        if !sizing && (v.real(DISPLACEMENT) / DEFAULT.displacement - 1.0).abs() > 1e-9 {
            return Err("displacement builds an engine only with turbo_sizing 1 (engine_size 0 is 60.3 L, engine_size 1 scales it with the rating)".into());
        }
        let (mut p, sized) = match (sizing, v.integer(ENGINE_SIZE)) {
            (true, 1) => {
                return Err("engine_size 1 and turbo_sizing 1 both build the engine from its rating: choose one".into());
            }
            (true, _) => {
                let rating = Rating {
                    power: rated_power,
                    speed: w,
                    displacement: v.real(DISPLACEMENT),
                    turbochargers: f64::from(v.integer(TURBOCHARGERS)),
                    air_fuel_ratio: v.real(AIR_FUEL_RATIO),
                };
                let s = size_gas(&rating, maps).map_err(|e| format!("turbo_sizing 1: {e}"))?;
                (s.params.clone(), Some(s))
            }
            (false, 1)
                if (rated_power / REFERENCE_POWER - 1.0).abs() < 1e-12
                    && (w / DEFAULT.rated_speed - 1.0).abs() < 1e-12 =>
            {
                // before the rating was a parameter, engine_size 1 alone meant 2500 hp
                return Err("engine_size 1 scales the engine to rated_power at rated_speed, which are still the default engine's (1456 kW at 1800 rpm): set them (the frac study's engine: rated_power 1864e3 W, rated_speed 198.97 rad/s, 2500 hp at 1900 rpm)".into());
            }
            (false, 1) => {
                // the torque ratio to the default engine at the rated speed
                let k = maps.torque_ratio(rated_power, w);
                (GasParams::scaled(k, k, w), None)
            }
            (false, _) => (
                GasParams {
                    rated_speed: w,
                    ..GasParams::default()
                },
                None,
            ),
        };
        declared::read_params(TABLE, v, &mut p);
        if sized.is_some() {
            one_stage(p.turbo_stages).map_err(|e| format!("turbo_sizing 1: {e}"))?;
        }
        let plant = GasPlant::new(p, maps.clone()).map_err(|e| e.to_string())?;
        if let Some(s) = sized {
            s.check(&plant, maps)
                .map_err(|e| format!("turbo_sizing 1: {e}"))?;
        }
        Ok(plant)
    }

    /// A stalled engine is shut down (gas off, throttle shut).
    fn port_inputs(&self, port: &PortInputs, speed: f64, _load: f64) -> GasInputs {
        GasInputs {
            shut_down: port.stalled,
            ..self.inputs(speed, port.load_torque)
        }
    }
}
