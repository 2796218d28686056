//! `DieselEngine`: the two-stage turbocharged state-based diesel of
//! dissertation chapter 2 as an FMU. `plant` holds the equations (the shared
//! components wired into a state vector); this module declares the FMU's
//! variables and runs the plant on the kit's integrator.
//!
//! What the FMU adds to the plant:
//! - the crankshaft port of [`crate::engine_port`] (shaft_mode 0 or 1, the
//!   tunable `shaft_inertia`, the stall latch);
//! - the governor's load signal for its gain schedule, a first-order filter of
//!   the load fraction (an engine controller's load estimate). The gains are
//!   then a continuous function of the state, so the trajectory does not depend
//!   on the communication step.

use crate::load_estimated::{EstimatedModel, LoadEstimated};
use spool_physics::engine::diesel::*;
use spool_physics::engine::series::{DESIGN_AIR_FUEL_RATIO, Rating, one_stage, size_diesel};

use std::path::Path;

use spool_fmi::declared::{self, Declared};
use spool_fmi::model::ModelInfo;
use spool_fmi::units::{
    DIMENSIONLESS, KELVIN, KILOGRAM_METRE2, METRE, METRE3, RPM_PER_RAD_S, W_PER_HP,
};
use spool_fmi::variables::{BoolVar, IntVar, RealVar, Values, Var};

use crate::engine_fmu::{EngineFmu, PortInputs};
use crate::engine_port as port;

// Value references the adapter reads itself (every other variable is one
// row of TABLE below, with the field it fills or shows).
const LOAD_FILTER_TIME: RealVar = RealVar(24);
const TURBO_SIZING: IntVar = IntVar(3);
const DESIGN_AFR: RealVar = RealVar(40);
const TURBO_ASSIST_POWER: RealVar = RealVar(41);
const SHARING: port::SharingVars = port::SharingVars {
    speed_bias: RealVar(36),
    droop: RealVar(37),
    rated_power: RealVar(38),
    rated_speed: RealVar(39),
};

const fn diameter(v: RealVar, name: &'static str, start: f64, description: &'static str) -> Var {
    Var::real(v, name, description)
        .fixed()
        .unit(METRE)
        .start(start)
        .range(0.02, 1.0)
}

const fn rotor_inertia(
    v: RealVar,
    name: &'static str,
    start: f64,
    description: &'static str,
) -> Var {
    Var::real(v, name, description)
        .fixed()
        .unit(KILOGRAM_METRE2)
        .start(start)
        .range(1e-5, 10.0)
}

type Row = Declared<DieselParams, DieselOutputs>;

/// Every variable of the FMU, once. The high- and low-pressure wheels fill
/// the two-stage parameters; a one-stage engine uses its own (`single`).
const TABLE: &[Row] = &[
    Row::adapter(port::speed_setpoint()),
    Row::adapter(port::load_torque()),
    Row::adapter(port::shaft_speed()),
    Row::adapter(port::engine_speed()),
    Row::adapter(port::brake_torque("brake torque: indicated torque from the thermal-efficiency map minus friction (eqs. 26-27)",
    )),
    Row::adapter(port::mechanical_power()),
    Row::param(port::shaft_inertia(40.0,
        "rotating inertia on the crankshaft (shaft_mode 0): engine, flywheel and dynamometer; 40 kg.m2 calibrated on the Table 2-6 experiment ramps (a test cell; a genset carries about 80-120 kg.m2)",
    ), |p, x| p.crank_inertia = x),
    Row::param(port::stall_speed(300.0 / RPM_PER_RAD_S), |p, x| p.stall_speed = x.max(1e-3)),
    Row::output(port::mass_flow_output(RealVar(8), "fuel_mass_flow", "fuel mass flow, the governor's output after its limits"), |o| o.fuel_mass_flow),
    Row::output(port::air_mass_flow(RealVar(9)), |o| o.air_mass_flow),
    Row::output(port::air_fuel_ratio(RealVar(10), "air-fuel ratio in the cylinders (1000 with the fuel cut)"), |o| o.air_fuel_ratio),
    Row::output(port::load_fraction(RealVar(11)), |o| o.load_fraction),
    Row::output(port::pressure_output(RealVar(12), "intake_manifold_pressure", "intake manifold (boost) pressure p2"), |o| o.intake_manifold_pressure),
    Row::output(port::pressure_output(RealVar(13), "exhaust_manifold_pressure", "exhaust manifold pressure p3"), |o| o.exhaust_manifold_pressure),
    Row::output(port::turbo_speed(RealVar(14)), |o| o.turbo_speed),
    Row::output(port::turbo_speed_lp(RealVar(15)), |o| o.turbo_speed_lp),
    Row::output(port::pressure_output(
        RealVar(16),
        "compressor_interstage_pressure",
        "pressure between the low- and high-pressure compressors p1 (ambient with one stage)",
    ), |o| o.compressor_interstage_pressure),
    Row::output(port::pressure_output(
        RealVar(17),
        "turbine_interstage_pressure",
        "pressure between the high- and low-pressure turbines p4 (ambient with one stage)",
    ), |o| o.turbine_interstage_pressure),
    Row::output(port::exhaust_manifold_temperature(RealVar(18)), |o| o.exhaust_manifold_temperature),
    Row::output(port::mass_flow_output(RealVar(19), "fuel_demand", "governor PID output before its limits"), |o| o.fuel_demand),
    Row::output(port::mass_flow_output(RealVar(20), "fuel_limit_smoke", "smoke limit: air mass flow / afr_min"), |o| o.fuel_limit_smoke),
    Row::output(port::mass_flow_output(RealVar(21), "fuel_limit_max_fueling", "maximum-fueling curve at the current speed"), |o| o.fuel_limit_max_fueling),
    Row::output(port::max_torque_at_speed(RealVar(22)), |o| o.max_torque),
    Row::param(Var::real(RealVar(23), "afr_min", "smoke limit R_min (section 2.2.7): the governor holds fuel at most at air mass flow / afr_min. 25.75, calibrated on the section 2.1.1 ramps (700 -> 3700 lb-ft at 1800 rpm: clear at 294 lb-ft/s, met at 500 and 833); the Table 2-6 ramps stay clear of it and the full-load AFR at 1800 rpm is 26.9. With turbo_stages 1 use about 20: one stage reaches less boost")
        .fixed()
        .unit(DIMENSIONLESS)
        .start(25.75)
        .range(10.0, 60.0), |p, x| p.afr_min = x),
    Row::adapter(port::load_filter_time(LOAD_FILTER_TIME, 0.02, "time constant of the governor's load estimate that schedules its gains and that droop acts on (an engine controller's filter; 20 ms, near the 10 ms sample-and-hold the gains were calibrated with)")),
    Row::param(Var::real(RealVar(25), "displacement", "total displacement (QSK50: 50.3 L)")
        .fixed()
        .unit(METRE3)
        .start(0.0503)
        .range(0.001, 1.0), |p, x| p.displacement = x),
    Row::param(port::ambient_pressure(RealVar(26)), |p, x| p.ambient.pressure = x),
    Row::param(port::ambient_temperature(RealVar(27)), |p, x| p.ambient.temperature = x),
    Row::param(Var::real(RealVar(28), "intake_manifold_temperature", "intake manifold temperature held by the aftercooler (325 K, an estimate for low-temperature aftercooled Tier 2 engines)")
        .fixed()
        .unit(KELVIN)
        .display("degC")
        .start(325.0)
        .range(260.0, 400.0), |p, x| p.intake_manifold_temperature = x),
    Row::param(diameter(RealVar(29), "hp_compressor_diameter", 0.108, "high-pressure compressor wheel diameter, two stages (eq. 59, by hand at the rated air flow); with one stage the engine uses its own match, 130 mm compressor and 160 mm turbine wheels"), |p, x| p.hp.compressor_diameter = x),
    Row::param(diameter(RealVar(30), "hp_turbine_diameter", 0.14, "high-pressure turbine wheel diameter, two stages (with the LP wheel: boost from 1.6 bar at 10 % load to 4.3 bar at full load at 1800 rpm)"), |p, x| p.hp.turbine_diameter = x),
    Row::param(diameter(RealVar(31), "lp_compressor_diameter", 0.144, "low-pressure compressor wheel diameter, two stages (eq. 59, by hand)"), |p, x| p.lp.compressor_diameter = x),
    Row::param(diameter(RealVar(32), "lp_turbine_diameter", 0.18, "low-pressure turbine wheel diameter, two stages"), |p, x| p.lp.turbine_diameter = x),
    Row::param(rotor_inertia(RealVar(33), "hp_rotor_inertia", 4.2e-3, "polar inertia of one high-pressure turbocharger rotor, two stages: 2e-4 kg.m2 x [(r_C / 40 mm)^5 + (r_T / 40 mm)^5] (the wheel-radius scaling of the modeling notes, both wheels); the turbocharger lag of section 2.1.1 rests on it"), |p, x| p.hp.inertia = x),
    Row::param(rotor_inertia(RealVar(34), "lp_rotor_inertia", 1.53e-2, "polar inertia of one low-pressure turbocharger rotor, two stages (the same scaling)"), |p, x| p.lp.inertia = x),
    Row::param(port::turbo_rundown_time(RealVar(35)), |p, x| p.turbo_rundown_time = x),
    Row::adapter(port::speed_bias(SHARING.speed_bias)),
    Row::adapter(port::droop(SHARING.droop)),
    Row::adapter(port::rated_power(SHARING.rated_power, 2500.0 * W_PER_HP,
        "rated brake power (2500 hp, Table 2-1): the base of per-unit quantities; with turbo_sizing 1 the engine is sized for it at rated_speed")),
    Row::param(port::rated_speed(SHARING.rated_speed, 1900.0 / RPM_PER_RAD_S,
        "rated speed (1900 rpm, Table 2-1): the speed droop is a fraction of; with turbo_sizing 1 the speed the engine is sized at"), |p, x| p.rated_speed = x),
    Row::adapter(port::shaft_mode()),
    Row::param(Var::integer(IntVar(1), "turbo_stages", "turbocharger stages: 1 (permutation 1) or 2 (permutation 2, QSK50-class default)")
        .fixed()
        .start(2.0)
        .range(1.0, 2.0), |p, x| p.turbo_stages = x as u32),
    Row::param(port::turbochargers(IntVar(2), 2.0, "turbochargers in parallel in each stage (N_TC, eq. 59; QSK50: 2)"), |p, x| {
            p.hp.parallel = x;
            p.lp.parallel = x;
            p.single.parallel = x;
        }),
    Row::adapter(Var::real(DESIGN_AFR, "design_air_fuel_ratio", "air-fuel ratio at the rating the turbocharger is sized for with turbo_sizing 1 (eq. 56; 23: lambda 1.6, clear of the one-stage smoke limit of 20)")
        .fixed()
        .unit(DIMENSIONLESS)
        .start(DESIGN_AIR_FUEL_RATIO)
        .range(15.0, 40.0)),
    Row::adapter(port::turbo_assist_power(TURBO_ASSIST_POWER)),
    Row::param(port::turbo_assist_rating(RealVar(42)), |p, x| p.turbo_assist.rating = x),
    Row::param(port::turbo_assist_efficiency(RealVar(43)), |p, x| p.turbo_assist.efficiency = x),
    Row::param(port::turbo_assist_tip_speed_limit(RealVar(44)), |p, x| p.turbo_assist.tip_speed_limit = x),
    Row::output(port::turbo_assist_shaft_power(RealVar(45)), |o| o.turbo_assist_shaft_power),
    Row::output(port::turbo_assist_energy(RealVar(46)), |o| o.turbo_assist_energy),
    Row::output(port::turbo_assist_speed_limit(RealVar(47)), |o| o.turbo_assist_speed_limit),
    Row::adapter(port::turbo_sizing(TURBO_SIZING, "0: the wheels as given; 1: an engine of the chapter 5 series sized at the start for rated_power at rated_speed with this displacement and turbochargers (one stage: set turbo_stages 1); the sizing sets the wheels, rotor inertia, manifold volumes, friction, maximum torque and fueling, governor gains and the one-stage smoke limit (afr_min 20) and checks the engine at its rating")),
    Row::adapter(port::stalled()),
    Row::output(Var::boolean(BoolVar(1), "smoke_limited", "fuel is held at the smoke limit now").output(), |o| f64::from(u8::from(o.smoke_limited))),
];

static VARIABLES: [Var; TABLE.len()] = declared::variables(TABLE);

static INFO: ModelInfo = ModelInfo {
    identifier: "DieselEngine",
    description: "State-based mean-value turbocharged diesel (dissertation chapter 2): one or two turbocharger stages, governor PID with smoke limit, maximum fueling and load gain schedule",
    documentation: "<h2>Model</h2>\n<p>Dissertation section 2.2 and Appendix I, permutations 1 (one stage) and 2 (two stages, the QSK50-class default). \
States: crankshaft speed, turbocharger rotor speeds, pressures and temperatures of the compressor interstage, intake manifold (isothermal), exhaust \
manifold and turbine interstage plenums, the governor integrator and its derivative filter, and the governor's load estimate.</p>\n\
<ul><li>Compressors and turbines read the generic non-dimensional maps of chapter 5 (<code>compressor_map.json</code>, <code>turbine_map.json</code>: \
mass-flow coefficient and efficiency against the surge-normalized pressure index or expansion ratio and the tip Mach number), scaled by wheel \
diameter and two turbochargers in parallel per stage (eqs. 9-16, 66-72).</li>\n\
<li>Rotors (eq. 17), adiabatic plenums (eqs. 18-19), isothermal intake manifold (eq. 20).</li>\n\
<li>Combustion: speed-density air flow with the volumetric-efficiency map (eqs. 23-24, Table 8-6), exhaust flow (eq. 25), indicated torque from the \
thermal-efficiency map (eq. 26, Table 8-8), exhaust temperature map (Table 8-7), maximum torque curve (Table 8-9), friction linear in speed.</li>\n\
<li>Governor (section 2.2.7, Figure 2-6): PID on the speed error with clamping anti-windup; fuel limited to min(air mass flow / afr_min, maximum \
fueling at the current speed); proportional and integral gains scheduled on load (the low-load set up to 30 % of maximum torque, the high-load \
set from 40 %, linear between: <code>gain_schedule.json</code>).</li></ul>\n\
<p>Calibrated (only what the dissertation leaves open): shaft_inertia and the gains on the Table 2-6 experiment ramps; afr_min on the section 2.1.1 \
ramps (700 -> 3700 lbf.ft at 1800 rpm): at 294 lbf.ft/s the engine stays clear of the smoke limit, at 500 lbf.ft/s it meets it and recovers after a \
large dip, at 833 lbf.ft/s it meets it and stalls, because the turbocharger rotors (hp_rotor_inertia, lp_rotor_inertia) cannot bring the air up as \
fast as the fuel. The Table 2-6 ramps stay clear of the limit. Rated 2500 hp at 1900 rpm and 7081 lbf.ft at 1500 rpm are reproduced within 1 %. \
Below 1500 rpm the part-load boost is too low for afr_min: there the engine carries only up to 40-55 % of its maximum torque (the lug region).</p>\n\
<p>Turbocharger assist (section 4.4, Figure 4-19; an addition): an electric machine on the high-pressure rotor through a one-way clutch. It draws <code>turbo_assist_power</code> up to <code>turbo_assist_rating</code> and gives the rotor <code>turbo_assist_efficiency</code> of it, never braking the rotor and fading to nothing over the last 2 % below the rotor speed where the compressor tip reaches <code>turbo_assist_tip_speed_limit</code> (<code>turbo_assist_speed_limit</code>); <code>turbo_assist_energy</code> is the electrical energy used. Idle (0, the default) it changes nothing. A change of the command restarts the solver at the step.</p>\n\
<p>A stall (speed below stall_speed) latches <code>stalled</code> and cuts the fuel; the engine then coasts down against its load and friction, its turbocharger rotors run down against their bearings (turbo_rundown_time) and the manifolds empty back through the compressors to ambient.</p>\n\
<p>shaft_mode 1 (grid port): the crankshaft speed is the imposed shaft_speed (its state is held inert); brake_torque is the output the machine \
model takes; everything else behaves as in shaft_mode 0.</p>",
    variables: &VARIABLES,
    resources: &DieselMaps::FILES,
    default_start: 0.0,
    default_stop: 30.0,
    default_step: 0.01,
};

/// The engine of the chapter 5 series for `rated_power` at `air_fuel_ratio`
/// and the parameters in `p` (rated speed, displacement, turbochargers), scaled from the default
/// QSK50-class plant and checked at its rating (`series`); the shaft inertia
/// stays the user's (the driven machine is not the engine's to size).
fn sized(
    p: DieselParams,
    maps: &DieselMaps,
    rated_power: f64,
    air_fuel_ratio: f64,
) -> Result<DieselPlant, String> {
    one_stage(p.turbo_stages)?;
    let rating = Rating {
        power: rated_power,
        speed: p.rated_speed,
        displacement: p.displacement,
        turbochargers: p.single.parallel,
        air_fuel_ratio,
    };
    let reference = DieselParams {
        displacement: DieselParams::default().displacement,
        ..p.clone()
    };
    let mut engine = size_diesel(&rating, &reference, maps).map_err(|e| e.to_string())?;
    engine.params.crank_inertia = p.crank_inertia;
    let plant = engine.plant().map_err(|e| e.to_string())?;
    engine.check(&plant).map_err(|e| e.to_string())?;
    Ok(plant)
}

/// The FMU: the shared engine port around the diesel plant and its load
/// estimate.
pub type DieselEngine = EngineFmu<LoadEstimated<DieselPlant>>;

impl EstimatedModel for DieselPlant {
    type Maps = DieselMaps;
    type Params = DieselParams;
    /// The turbocharger assist's commanded power, W.
    type OwnInputs = f64;

    fn own_inputs(values: &Values) -> f64 {
        values.real(TURBO_ASSIST_POWER)
    }

    fn with_own_inputs(inputs: DieselInputs, assist: &f64) -> DieselInputs {
        DieselInputs {
            turbo_assist_power: *assist,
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

    fn load_maps(resources: &Path) -> Result<DieselMaps, String> {
        DieselMaps::from_dir(resources).map_err(|e| e.to_string())
    }

    fn build(maps: &DieselMaps, v: &Values) -> Result<DieselPlant, String> {
        let mut p = DieselParams::default();
        declared::read_params(TABLE, v, &mut p);
        if v.integer(TURBO_SIZING) == 0 {
            return DieselPlant::new(p, maps.clone()).map_err(|e| e.to_string());
        }
        sized(p, maps, v.real(SHARING.rated_power), v.real(DESIGN_AFR))
            .map_err(|e| format!("turbo_sizing 1: {e}"))
    }

    /// The estimate also schedules the governor's gains.
    fn port_inputs(&self, port: &PortInputs, speed: f64, load: f64) -> DieselInputs {
        DieselInputs {
            speed_setpoint: speed,
            load_torque: port.load_torque,
            gains: self.governor_gains(load),
            shut_down: port.stalled,
            turbo_assist_power: 0.0,
        }
    }
}
