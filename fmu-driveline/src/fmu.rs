//! The FracDriveline FMU: [`spool_physics::driveline::plant::DrivelinePlant`] behind the kit's
//! [`Model`] trait, with the variables of SPEC section 3.
//!
//! * Steady (periodic) start at `fmi2ExitInitializationMode` from the inputs
//!   (engine speed, gear command, pressures): [`DrivelinePlant::initial_state`].
//! * Gear commands: a change of `gear_command` seen at the start of a
//!   communication step starts a shift at that time (clutch open at once, new
//!   ratio 0.5 s later, clutch closed 1 s after the command). The right-hand
//!   side jumps at those instants, so every step stops the integrator at
//!   [`DrivelinePlant::next_event_after`] and restarts it there: the events
//!   are exact whatever the communication step.
//! * Valve events: every step also stops and restarts the integrator where a
//!   pump chamber's valve opens or closes ([`spool_physics::driveline::plant::advance`]).
//! * State: the integrator snapshot plus the [`ShiftState`] and the pump
//!   chambers, bit for bit.
//! * Steady stepping allocates nothing (see `benches/step_alloc.rs`).

use std::path::Path;

use spool_fmi::declared::{self, Declared};
use spool_fmi::logger::Logger;
use spool_fmi::model::{Model, ModelInfo, StepError};
use spool_fmi::units::{
    DIMENSIONLESS, KILOGRAM_METRE2, METRE, METRE3, METRE3_PER_S, NEWTON_METRE,
    NEWTON_METRE_PER_RAD, NEWTON_METRE_SECOND_PER_RAD, PASCAL, RAD_PER_S, RPM_PER_RAD_S, SECOND,
    WATT,
};
use spool_fmi::variables::{BoolVar, IntVar, RealVar, Values, Var};
use spool_numerics::integrator::{Integrator, IntegratorSnapshot};
use spool_numerics::state_words::{StateReader, StateWriter};

use spool_physics::driveline::components::pump_cylinder::Chamber;
use spool_physics::driveline::components::shift_logic::{GEARS, ShiftState};
use spool_physics::driveline::equipment::Equipment;
use spool_physics::driveline::plant::{
    CYLINDERS, Chambers, DIM, DrivelineInputs, DrivelineOde, DrivelineOutputs, DrivelineParams,
    DrivelinePlant, INCH, PSI, advance,
};

// Value references the adapter reads itself (every other variable is one
// row of TABLE below, with the field it fills or shows).
pub const ENGINE_SPEED: RealVar = RealVar(0);
pub const DISCHARGE_PRESSURE: RealVar = RealVar(1);
pub const SUCTION_PRESSURE: RealVar = RealVar(2);
pub const IMPELLER_TORQUE: RealVar = RealVar(3);
pub const PUMP_SPEED: RealVar = RealVar(5);
/// The first value reference after the parameters.
const R0: u32 = P0 + 17;
pub const RELIEF_COMMAND: RealVar = RealVar(R0);
pub const RELIEF_FLOW_RATE: RealVar = RealVar(R0 + 1);
pub const WELL_FLOW_RATE: RealVar = RealVar(R0 + 2);
pub const DISCHARGE_HEADER_PRESSURE: RealVar = RealVar(R0 + 3);
/// `gear_ratio[1]`; gear g is `RealVar(GEAR_RATIO_1.0 + g - 1)`.
const GEAR_RATIO_1: RealVar = RealVar(14);
/// The first parameter after the gear ratios.
const P0: u32 = 14 + GEARS as u32;
pub const GEAR_COMMAND: IntVar = IntVar(0);
pub const GEAR: IntVar = IntVar(1);
pub const LOCKUP_ENGAGED: BoolVar = BoolVar(0);
pub const START_LOCKED: BoolVar = BoolVar(1);

const fn gear_ratio(g: u32, name: &'static str, start: f64, description: &'static str) -> Var {
    Var::real(RealVar(GEAR_RATIO_1.0 + g - 1), name, description)
        .fixed()
        .unit(DIMENSIONLESS)
        .start(start)
        .range(0.05, 50.0)
}

const GEAR_NOTE: &str = "transmission ratio (input / output speed); the dissertation's eight ratios are not published: Allison 9000-series frac ratios 3.75/2.69/2.20/1.77/1.58/1.27/1.00 with 1st-2nd split at the geometric mean 3.17";

type Row = Declared<DrivelineParams, DrivelineOutputs>;

/// The inputs the discharge header's pressure and flows follow at once (and
/// with it the chamber pressures and the pump torque).
const HEADER_INPUTS: &[&str] = &["discharge_pressure", "suction_pressure", "relief_command"];

/// Every variable of the FMU, once.
const TABLE: &[Row] = &[
    Row::adapter(Var::real(ENGINE_SPEED, "engine_speed", "impeller (engine crankshaft) speed imposed by the engine")
        .input().unit(RAD_PER_S).display("rpm").start(1800.0 / RPM_PER_RAD_S).range(0.0, 1000.0)),
    Row::adapter(Var::real(DISCHARGE_PRESSURE, "discharge_pressure", "pump outlet pressure, gauge (constant-pressure sink: the well, behind the discharge header's check valve); default 3000 psi; below suction_pressure a step is an fmi2Error")
        .input().unit(PASCAL).display("psi").start(3000.0 * PSI).range(0.0, 3e8)),
    Row::adapter(Var::real(SUCTION_PRESSURE, "suction_pressure", "pump inlet pressure, gauge (boost from the blender); default 60 psi [E: frac suction manifolds run 50-100 psi]")
        .input().unit(PASCAL).display("psi").start(60.0 * PSI).range(-1e5, 1e8)),
    Row::output(Var::real(IMPELLER_TORQUE, "impeller_torque", "torque the driveline takes from the engine (positive opposes rotation): feed it to the engine's load_torque")
        .unit(NEWTON_METRE).display("lbf.ft").depends_on(&["engine_speed"]), |o| finite(o.impeller_torque)),
    Row::output(Var::real(RealVar(4), "turbine_speed", "torque converter turbine (transmission input) speed")
        .unit(RAD_PER_S).display("rpm"), |o| finite(o.turbine_speed)),
    Row::output(Var::real(PUMP_SPEED, "pump_speed", "pump crankshaft speed")
        .unit(RAD_PER_S).display("rpm"), |o| finite(o.pump_speed)),
    Row::output(Var::real(RealVar(6), "pump_flow_rate", "net discharge of the five cylinders (sum of the discharge valve flows)")
        .unit(METRE3_PER_S).display("gal/min").depends_on(&["discharge_pressure"]), |o| finite(o.pump_flow_rate)),
    Row::output(Var::real(RealVar(7), "speed_ratio", "torque converter speed ratio turbine / impeller")
        .unit(DIMENSIONLESS).depends_on(&["engine_speed"]), |o| finite(o.speed_ratio)),
    Row::output(Var::real(RealVar(8), "torque_ratio", "torque converter torque ratio R_t (lagged, eq. 34; 1 when locked)")
        .unit(DIMENSIONLESS), |o| finite(o.torque_ratio)),
    Row::output(Var::real(RealVar(9), "pump_torque", "torque the cylinders take from the pump crankshaft (eq. 47 summed; the ripple of Figure 4-12)")
        .unit(NEWTON_METRE).display("lbf.ft").depends_on(HEADER_INPUTS), |o| finite(o.pump_torque)),
    Row::output(Var::real(RealVar(10), "chamber_pressure_1", "pressure in the chamber of cylinder 1, gauge (the pulsation of Figure 4-10)")
        .unit(PASCAL).display("psi").depends_on(HEADER_INPUTS), |o| finite(o.chamber_pressure[0])),
    Row::output(Var::real(RealVar(11), "output_shaft_speed", "transmission output shaft speed (reduction gear box input)")
        .unit(RAD_PER_S).display("rpm"), |o| finite(o.output_shaft_speed)),
    Row::output(Var::real(RealVar(12), "hydraulic_power", "hydraulic power the pump delivers: (discharge header - suction pressure) x net discharge; with the relief shut the header is at discharge_pressure")
        .unit(WATT).display("hp").depends_on(HEADER_INPUTS), |o| finite(o.hydraulic_power)),
    Row::output(Var::real(RealVar(13), "impeller_power", "impeller torque x engine speed: the power the driveline takes from the engine")
        .unit(WATT).display("hp").depends_on(&["engine_speed"]), |o| finite(o.impeller_torque * o.impeller_speed)),
    Row::param(gear_ratio(1, "gear_ratio[1]", 3.75, GEAR_NOTE), |p, x| p.gear_ratio[0] = x),
    Row::param(gear_ratio(2, "gear_ratio[2]", 3.17, GEAR_NOTE), |p, x| p.gear_ratio[1] = x),
    Row::param(gear_ratio(3, "gear_ratio[3]", 2.69, GEAR_NOTE), |p, x| p.gear_ratio[2] = x),
    Row::param(gear_ratio(4, "gear_ratio[4]", 2.20, GEAR_NOTE), |p, x| p.gear_ratio[3] = x),
    Row::param(gear_ratio(5, "gear_ratio[5]", 1.77, GEAR_NOTE), |p, x| p.gear_ratio[4] = x),
    Row::param(gear_ratio(6, "gear_ratio[6]", 1.58, GEAR_NOTE), |p, x| p.gear_ratio[5] = x),
    Row::param(gear_ratio(7, "gear_ratio[7]", 1.27, GEAR_NOTE), |p, x| p.gear_ratio[6] = x),
    Row::param(gear_ratio(8, "gear_ratio[8]", 1.00, GEAR_NOTE), |p, x| p.gear_ratio[7] = x),
    Row::param(Var::real(RealVar(P0), "reduction_ratio", "pump reduction gear box ratio (input / crank speed); 6.353 [D: 2500 hp quintuplex power end]")
        .fixed().unit(DIMENSIONLESS).start(6.353).range(1.0, 50.0), |p, x| p.reduction_ratio = x),
    Row::param(Var::real(RealVar(P0 + 1), "plunger_diameter", "plunger diameter; 4 in [D: 2500 hp quintuplex, 4-4.5 in plungers, 4 in rated for 12000 psi]")
        .fixed().unit(METRE).start(4.0 * INCH).range(0.02, 0.3), |p, x| p.plunger_diameter = x),
    Row::param(Var::real(RealVar(P0 + 2), "stroke", "plunger stroke (twice the crank radius); 8 in [D]")
        .fixed().unit(METRE).start(8.0 * INCH).range(0.02, 1.0), |p, x| p.stroke = x),
    Row::param(Var::real(RealVar(P0 + 3), "rod_length", "connecting rod length; 20 in [E: rod ratio 5, usual for crosshead pumps]; must exceed the crank radius")
        .fixed().unit(METRE).start(20.0 * INCH).range(0.02, 5.0), |p, x| p.rod_length = x),
    Row::param(Var::real(RealVar(P0 + 4), "clearance_volume", "chamber volume at top dead centre per cylinder (fluid-end bore, valve pockets); 1 L [E: volumetric efficiency about 91 % at 12000 psi]")
        .fixed().unit(METRE3).start(1.0e-3).range(1e-6, 0.1), |p, x| p.clearance_volume = x),
    Row::param(Var::real(RealVar(P0 + 5), "bulk_modulus", "effective bulk modulus of fluid and fluid end; 1.5 GPa [E: water 2.2 GPa, 1-2 GPa with slurry and compliance]")
        .fixed().unit(PASCAL).display("bar").start(1.5e9).range(1e7, 1e10), |p, x| p.bulk_modulus = x),
    Row::param(Var::real(RealVar(P0 + 6), "inlet_cracking_pressure", "suction valve cracking pressure; 5 psi [E: frac valve springs 5-15 psi]")
        .fixed().unit(PASCAL).display("psi").start(5.0 * PSI).range(0.0, 1e6), |p, x| p.inlet_cracking_pressure = x),
    Row::param(Var::real(RealVar(P0 + 7), "outlet_cracking_pressure", "discharge valve cracking pressure; 10 psi [E: frac valve springs 5-15 psi]")
        .fixed().unit(PASCAL).display("psi").start(10.0 * PSI).range(0.0, 1e6), |p, x| p.outlet_cracking_pressure = x),
    Row::param(Var::real(RealVar(P0 + 8), "turbine_inertia", "turbine and transmission input inertia; 1 kg.m2 [E: 23 in frac converter, Twin Disc 8-FLW-2302 class]")
        .fixed().unit(KILOGRAM_METRE2).start(1.0).range(1e-3, 1e3), |p, x| p.turbine_inertia = x),
    Row::param(Var::real(RealVar(P0 + 9), "output_shaft_inertia", "transmission output shaft, driveshaft and reduction pinion inertia; 1 kg.m2 [E]")
        .fixed().unit(KILOGRAM_METRE2).start(1.0).range(1e-3, 1e3), |p, x| p.output_shaft_inertia = x),
    Row::param(Var::real(RealVar(P0 + 10), "pump_inertia", "pump inertia at the crankshaft (crankshaft, bull gears, rods, crossheads); 100 kg.m2 [E: two 400 kg bull gears of 0.45 m radius]")
        .fixed().unit(KILOGRAM_METRE2).start(100.0).range(0.1, 1e5), |p, x| p.pump_inertia = x),
    Row::param(Var::real(RealVar(P0 + 11), "transmission_stiffness", "transmission torsional spring k (eq. 41); 1000 N.m/rad (Table 4-2)")
        .fixed().unit(NEWTON_METRE_PER_RAD).start(1000.0).range(1.0, 1e9), |p, x| p.transmission_stiffness = x),
    Row::param(Var::real(RealVar(P0 + 12), "transmission_damping", "transmission damping c (eq. 42); 50 N.m.s/rad (Table 4-2)")
        .fixed().unit(NEWTON_METRE_SECOND_PER_RAD).start(50.0).range(0.0, 1e7), |p, x| p.transmission_damping = x),
    Row::param(Var::real(RealVar(P0 + 13), "converter_ratio_time_constant", "torque-ratio lag k1 (eq. 34); 0.05 s [E: a fluid coupling's torque builds within hundredths of a second]")
        .fixed().unit(SECOND).start(0.05).range(1e-4, 10.0), |p, x| p.converter_ratio_time_constant = x),
    Row::param(Var::real(RealVar(P0 + 14), "converter_clutch_time_constant", "lock-up clutch slip time constant k2 (eq. 40); 0.2 s [E: a wet clutch engages in a few tenths of a second]")
        .fixed().unit(SECOND).start(0.2).range(1e-4, 10.0), |p, x| p.converter_clutch_time_constant = x),
    Row::param(Var::real(RealVar(P0 + 15), "engage_delay", "time from a gear command to the new ratio; 0.5 s (section 4.3)")
        .fixed().unit(SECOND).start(0.5).range(0.0, 100.0), |p, x| p.engage_delay = x),
    Row::param(Var::real(RealVar(P0 + 16), "relock_delay", "time from a gear command to the relocked clutch; 1 s (section 4.3); not shorter than engage_delay")
        .fixed().unit(SECOND).start(1.0).range(0.0, 100.0), |p, x| p.relock_delay = x),
    Row::adapter(Var::real(RELIEF_COMMAND, "relief_command", "opening of the discharge relief (bleed-off) valve from the discharge header back to the suction, 0 shut .. 1 fully open (flow area relief_command x the bore area of relief_valve.json): opened, the pump's load falls, e.g. during a gear shift; 0 is the pump without the relief")
        .input().unit(DIMENSIONLESS).start(0.0).range(0.0, 1.0)),
    Row::output(Var::real(RELIEF_FLOW_RATE, "relief_flow_rate", "flow through the relief valve back to the suction; pump_flow_rate = well_flow_rate + relief_flow_rate")
        .unit(METRE3_PER_S).display("gal/min").depends_on(HEADER_INPUTS), |o| finite(o.relief_flow_rate)),
    Row::output(Var::real(WELL_FLOW_RATE, "well_flow_rate", "flow from the discharge header through its check valve to the well (discharge_pressure); pump_flow_rate with the relief shut")
        .unit(METRE3_PER_S).display("gal/min").depends_on(HEADER_INPUTS), |o| finite(o.well_flow_rate)),
    Row::output(Var::real(DISCHARGE_HEADER_PRESSURE, "discharge_header_pressure", "pressure of the discharge header the cylinders discharge into, gauge: discharge_pressure while the well takes flow (always with the relief shut); below it when the open relief takes all of the pump's flow")
        .unit(PASCAL).display("psi").depends_on(HEADER_INPUTS), |o| finite(o.header_pressure)),
    Row::adapter(Var::integer(GEAR_COMMAND, "gear_command", "commanded gear 1..8: a change unlocks the converter, engages the new ratio after engage_delay and relocks after relock_delay; the value at initialization is the start gear")
        .input().start(3.0).range(1.0, 8.0)),
    Row::output(Var::integer(GEAR, "gear", "engaged gear").range(1.0, 8.0).start(3.0)
        .initially_depends_on(&["gear_command"]), |o| f64::from(o.gear)),
    Row::output(Var::boolean(LOCKUP_ENGAGED, "lockup_engaged", "torque converter lock-up clutch engaged")
        .initially_depends_on(&["start_locked"]), |o| f64::from(u8::from(o.lockup_engaged))),
    Row::param(Var::boolean(START_LOCKED, "start_locked", "lock-up clutch engaged at the start, before any gear command (pumping, section 4.3); false starts slipping through the converter")
        .fixed().start(1.0), |p, x| p.start_locked = x != 0.0),
];

static VARIABLES: [Var; TABLE.len()] = declared::variables(TABLE);

static INFO: ModelInfo = ModelInfo {
    identifier: "FracDriveline",
    description: "Hydraulic-fracturing driveline: locking torque converter, 8-speed transmission, quintuplex plunger pump with check valves and compressible chambers (dissertation chapter 4)",
    documentation: "<h2>Model</h2>\n<p>Dissertation chapter 4 (section 4.1, Figures 4-1 and 4-13 to 4-15). The engine imposes the impeller speed \
(<code>engine_speed</code>) on a locking torque converter (eqs. 34-40: lagged torque ratio, torque ratio and capacity factor against speed ratio \
from Table 4-1, impeller torque (omega/K)<sup>2</sup>, turbine inertia; locked: torque ratio 1 and the first-order slip of eq. 40), an \
eight-speed transmission with a torsional spring and damper (eqs. 41-43, Table 4-2), the output shaft, a rigid reduction gear box and a \
crank-driven quintuplex plunger pump (five cylinders 72 degrees apart, eqs. 44-48) whose chambers are compressible (bulk_modulus) and open \
through inlet and outlet check valves to the constant suction pressure and to the discharge header, which feeds the constant discharge \
pressure (the inputs) and the relief valve (below). A sealed chamber's pressure is the \
chamber equation dp = -E dV/V solved from where it sealed; an open one follows its valve's pressure drop at the displaced flow (the \
quasi-static limit: the valve transients last microseconds). The valves open at their cracking pressures and shut where the plunger \
reverses; the integrator (Tsitouras 5(4), explicit, with error control) stops at each such event, 20 per crank revolution. The pump pulsation \
and the torque ripple of Figure 4-12 are resolved, not averaged.</p>\n\
<h2>Discharge relief</h2>\n<p>An addition to the dissertation's pump, which discharges straight into the well: the discharge valves \
discharge into a header of no volume, at <code>discharge_header_pressure</code> p<sub>h</sub>, joined to the well (<code>discharge_pressure</code> \
p<sub>d</sub>) by an ideal check valve and to the suction by the relief (bleed-off) valve, an orifice of area <code>relief_command</code> x \
the bore area (3 in, <code>relief_valve.json</code>) with the pump valves' law Q<sub>r</sub> = C<sub>d</sub> A \
sqrt(2 (p<sub>h</sub> - p<sub>s</sub>) / rho). An open chamber passes all it displaces, so the pump flow does not depend on p<sub>h</sub> \
and the header's balance pump_flow_rate = well_flow_rate + relief_flow_rate is solved in closed form: while the relief at p<sub>d</sub> passes \
less than the pump, p<sub>h</sub> = p<sub>d</sub> and the well takes the rest; otherwise the check valve shuts and p<sub>h</sub> falls to where \
the relief takes all of the pump flow. The chamber pressures, and with them the pump torque and the engine's load, follow p<sub>h</sub>: \
open the relief during a gear shift to unload the pump. With <code>relief_command</code> 0 (the default) the model is the pump without \
the relief, bit for bit. The area is linear in the command, and a 3 in valve is large against one pump: at 12000 psi it would pass \
1.3 m3/s fully open, 80 times the pump's 16 L/s in 4th at 1800 rpm, so p<sub>h</sub> falls below p<sub>d</sub> in the flow's troughs from \
a command of about 0.01, the relief takes all of the flow from about 0.015, and fully open p<sub>h</sub> is about 2 psi above the suction \
(pump torque 0.4 % of its value shut). Values outside [0, 1] are refused.</p>\n\
<h2>Shift logic</h2>\n<p>The value of <code>gear_command</code> at initialization is the start gear. A change of <code>gear_command</code> \
(seen at the start of a communication step) opens the lock-up clutch at once, engages the new ratio engage_delay (0.5 s) later and closes \
the clutch relock_delay (1 s) after the command (section 4.3 timings). The FMU stops its integrator at these instants and restarts it \
there, so they are exact on any communication step. A pump that stalls while the converter slips is the equations' result.</p>\n\
<h2>Steady start</h2>\n<p>At fmi2ExitInitializationMode the plant is integrated from a first guess at the inputs until it is on its \
periodic orbit (speeds, twist and torque ratio repeat from one cylinder period to the next); the outputs at the start are those of the \
periodic state, so with held inputs the means stay put (the pulsation continues). An unlocked start whose pump load exceeds the \
converter's stall torque is refused with a message.</p>\n\
<h2>Equipment data (resources)</h2>\n<p>Three JSON files in <code>resources/</code>, read at instantiation, hold what is not a \
parameter: <code>torque_converter.json</code>, the converter's characteristic (speed ratio, torque ratio R<sub>t</sub>*, capacity factor K \
in rpm/sqrt(lbf.ft); Table 4-1 and its sources), <code>pump_valves.json</code>, the check valves' flow area, discharge coefficient and \
opening bands and the fluid density, and <code>relief_valve.json</code>, the relief valve's bore (m) and discharge coefficient, each value \
with its unit (psi, bar or Pa; m2 or in2) and source. To model another torque converter, \
unzip the FMU, replace the three lists of <code>torque_converter.json</code> with the data sheet's curves (speed ratios from 0, strictly \
increasing, below 1; torque ratios in (0.05, 10); K &gt; 0 in rpm/sqrt(lbf.ft), impeller torque in lbf.ft = (impeller rpm / K)<sup>2</sup>; \
the FMU appends R = 1 with no torque), and zip it again; the turbine inertia and time constants stay parameters. A missing, truncated or \
inconsistent file makes fmi2Instantiate fail with a message that names the file and the field. The pump's geometry, cracking pressures, \
bulk modulus, inertias and gear ratios are parameters, set per instance.</p>\n\
<h2>Sizing</h2>\n<p>2500 hp quintuplex: 4 in plungers, 8 in stroke, 6.353:1 reduction, 8.24 L per crank revolution. Load on the \
engine when locked: (discharge - suction) x 8.24 L / (2 pi x 6.353 x gear ratio), e.g. 5720 lbf.ft in 4th at 12000 psi, 3150 lbf.ft in \
8th at 3000 psi. [D] datasheet, [T] dissertation table, [E] estimate, as in each parameter's description.</p>",
    variables: &VARIABLES,
    resources: &Equipment::FILES,
    default_start: 0.0,
    default_stop: 10.0,
    default_step: 0.01,
};

/// The plant parameters now in `values`, with the equipment read at
/// instantiation.
fn params_from(equipment: &Equipment, values: &Values) -> DrivelineParams {
    let mut p = DrivelineParams::with_equipment(equipment);
    declared::read_params(TABLE, values, &mut p);
    p
}

fn build_plant(equipment: &Equipment, values: &Values) -> Result<DrivelinePlant, String> {
    DrivelinePlant::new(params_from(equipment, values)).map_err(|e| e.to_string())
}

/// The inputs in `values` with the shift state `shift`.
fn inputs_from(values: &Values, shift: ShiftState) -> DrivelineInputs {
    DrivelineInputs {
        engine_speed: values.real(ENGINE_SPEED),
        suction_pressure: values.real(SUCTION_PRESSURE),
        discharge_pressure: values.real(DISCHARGE_PRESSURE),
        relief_command: values.real(RELIEF_COMMAND),
        shift,
    }
}

fn finite(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

/// The FracDriveline model.
pub struct FracDriveline {
    /// The converter and valves from `resources/`.
    equipment: Equipment,
    integrator: Option<Integrator<DrivelineOde>>,
    shift: ShiftState,
    /// The relief command the integrator last ran with: a new one restarts
    /// it (the right-hand side jumps with the header pressure).
    relief: f64,
    /// The host's relative tolerance, if it set one.
    tolerance: Option<f64>,
}

impl FracDriveline {
    fn integrator_for(
        &self,
        plant: DrivelinePlant,
        inputs: DrivelineInputs,
        chambers: Chambers,
        t: f64,
        y: &[f64],
    ) -> Result<Integrator<DrivelineOde>, String> {
        let opts = fmu_integrator_options(&plant, self.tolerance);
        Integrator::new(DrivelineOde::new(plant, inputs, chambers), t, y, opts)
            .map_err(|e| e.to_string())
    }

    fn write_current_outputs(&self, values: &mut Values) {
        if let Some(int) = &self.integrator {
            let sys = int.system();
            let out = sys.outputs(int.time(), int.state());
            declared::write_outputs(TABLE, &out, values);
        }
    }
}

/// Relative tolerance of the FMU's integrator. The plant's own options
/// (rtol 1e-4) resolve the pulsation for the component tests; a co-simulation
/// host compares runs over different step sequences and across state
/// snapshots (the solver restarts there), where the crank phase error
/// shows in every pulsating output: rtol 1e-6, with every absolute tolerance
/// 100 x tighter, as the engine FMUs run.
pub const FMU_RTOL: f64 = 1e-6;

/// The integrator options of the FMU at the host's relative tolerance, else
/// at [`FMU_RTOL`].
pub fn fmu_integrator_options(
    plant: &DrivelinePlant,
    tolerance: Option<f64>,
) -> spool_numerics::integrator::IntegratorOptions {
    plant
        .integrator_options()
        .at_tolerance(Some(tolerance.unwrap_or(FMU_RTOL)))
}

/// Restart the integrator at its own time and state (after a discontinuity).
fn restart(int: &mut Integrator<DrivelineOde>) -> Result<(), String> {
    let mut y = [0.0; DIM];
    y.copy_from_slice(int.state());
    let t = int.time();
    int.reset(t, &y).map_err(|e| e.to_string())
}

/// Writes the shift state into a saved state.
fn save_shift(s: &ShiftState, w: &mut StateWriter) {
    w.option(s.command_time);
    w.whole(u64::from(s.from_gear));
    w.whole(u64::from(s.to_gear));
    w.flag(s.start_locked);
}

/// Reads what [`save_shift`] wrote.
fn restore_shift(r: &mut StateReader) -> Result<ShiftState, String> {
    Ok(ShiftState {
        command_time: r.option()?,
        from_gear: r.whole(1, GEARS as u64)? as u8,
        to_gear: r.whole(1, GEARS as u64)? as u8,
        start_locked: r.flag()?,
    })
}

impl Model for FracDriveline {
    fn info() -> &'static ModelInfo {
        &INFO
    }

    fn instantiate(resources: &Path, start: &Values) -> Result<Self, String> {
        let equipment = Equipment::from_dir(resources)?;
        // the defaults must build with this equipment; checked here once
        build_plant(&equipment, start)?;
        Ok(FracDriveline {
            equipment,
            integrator: None,
            shift: ShiftState::new(
                i64::from(start.integer(GEAR_COMMAND)),
                start.boolean(START_LOCKED),
            ),
            relief: start.real(RELIEF_COMMAND),
            tolerance: None,
        })
    }

    fn use_tolerance(&mut self, tolerance: Option<f64>) {
        self.tolerance = tolerance;
    }

    fn initialize(&mut self, time: f64, values: &mut Values, log: &Logger) -> Result<(), String> {
        let plant = build_plant(&self.equipment, values)?;
        let shift = ShiftState::new(
            i64::from(values.integer(GEAR_COMMAND)),
            values.boolean(START_LOCKED),
        );
        let inputs = inputs_from(values, shift);
        let locked = shift.locked_at(plant.shift_logic(), time);
        let (y0, chambers) = plant.initial_state(&inputs).map_err(|e| e.to_string())?;
        self.integrator = Some(self.integrator_for(plant, inputs, chambers, time, &y0)?);
        self.shift = shift;
        self.relief = inputs.relief_command;
        self.write_current_outputs(values);
        log.event(&format!(
            "steady start in gear {} ({}) at {:.1} rpm, {:.0} psi discharge: impeller torque {:.1} N.m",
            shift.to_gear,
            if locked { "locked" } else {
                "converter slipping"
            },
            values.real(ENGINE_SPEED) * RPM_PER_RAD_S,
            values.real(DISCHARGE_PRESSURE) / PSI,
            values.real(IMPELLER_TORQUE)
        ));
        Ok(())
    }

    fn do_step(
        &mut self,
        time: f64,
        end: f64,
        values: &mut Values,
        log: &Logger,
    ) -> Result<(), StepError> {
        let Some(int) = self.integrator.as_mut() else {
            return Err("the model was not initialized".into());
        };
        let (p_s, p_d) = (
            values.real(SUCTION_PRESSURE),
            values.real(DISCHARGE_PRESSURE),
        );
        if p_d < p_s {
            return Err(format!(
                "discharge_pressure ({:.1} psi) is below suction_pressure ({:.1} psi): the pump's \
                 check valves would both stand open; keep discharge_pressure >= suction_pressure",
                p_d / PSI,
                p_s / PSI
            )
            .into());
        }
        let logic = *int.system().plant().shift_logic();
        let command = i64::from(values.integer(GEAR_COMMAND));
        let shifted = self.shift.command(&logic, time, command);
        let inputs = inputs_from(values, self.shift);
        let relieved = inputs.relief_command != self.relief;
        self.relief = inputs.relief_command;
        int.system().set_inputs(inputs);
        if shifted {
            log.event(&format!(
                "gear command {} -> {} at t = {time} s: clutch open, new ratio at {} s, relock at {} s",
                self.shift.from_gear,
                self.shift.to_gear,
                time + logic.engage_delay,
                time + logic.relock_delay
            ));
        }
        if shifted || relieved {
            // the clutch opens now, or the header pressure moved: the right-hand side jumps
            restart(int)?;
        }
        if let Err(e) = advance(int, end, |_, _, _| {}) {
            let reached = int.stopped_short(&e);
            if reached.is_some() {
                self.write_current_outputs(values);
            }
            return Err(StepError::stopped(
                reached,
                format!("integration from {time} s to {end} s failed: {e}"),
            ));
        }
        self.write_current_outputs(values);
        Ok(())
    }

    fn refresh_outputs(&mut self, values: &mut Values) -> Result<(), String> {
        // new inputs show at once in the outputs that depend on them; a new
        // gear command takes effect at the start of the next step
        if let Some(int) = &self.integrator {
            int.system().set_inputs(inputs_from(values, self.shift));
        }
        self.write_current_outputs(values);
        Ok(())
    }

    fn save(&self, out: &mut Vec<f64>) {
        let mut w = StateWriter::new(out);
        save_shift(&self.shift, &mut w);
        w.flag(self.integrator.is_some());
        if let Some(int) = &self.integrator {
            w.real(self.relief);
            for c in &int.system().chambers() {
                c.save(&mut w);
            }
            int.snapshot().write(&mut w);
        }
    }

    fn restore(&mut self, data: &[f64], values: &Values) -> Result<(), String> {
        let mut r = StateReader::new(data, "the saved FracDriveline state");
        let shift = restore_shift(&mut r)?;
        if !r.flag()? {
            r.finish()?;
            self.integrator = None;
            self.shift = shift;
            return Ok(());
        }
        let relief = r.real()?;
        if !(0.0..=1.0).contains(&relief) {
            return Err(r.corrupt(format!("relief command {relief} is not in [0, 1]")));
        }
        let mut chambers = [Chamber::default(); CYLINDERS];
        for c in &mut chambers {
            *c = Chamber::restore(&mut r)?;
        }
        let snap = IntegratorSnapshot::read(&mut r).map_err(|e| e.to_string())?;
        r.finish()?;
        if snap.state().len() != DIM {
            return Err(format!(
                "the saved FracDriveline state has {} states, the model {DIM}",
                snap.state().len()
            ));
        }
        let inputs = inputs_from(values, shift);
        match self.integrator.as_mut() {
            Some(int) => {
                int.system().set_inputs(inputs);
                int.system().set_chambers(chambers);
                int.restore(&snap).map_err(|e| e.to_string())?;
            }
            None => {
                let plant = build_plant(&self.equipment, values)?;
                let mut int =
                    self.integrator_for(plant, inputs, chambers, snap.time(), snap.state())?;
                int.restore(&snap).map_err(|e| e.to_string())?;
                self.integrator = Some(int);
            }
        }
        self.shift = shift;
        self.relief = relief;
        Ok(())
    }
}

const _: () = assert!(CYLINDERS == 5);

#[cfg(test)]
mod tests {
    use super::*;
    use spool_fmi::instance::{Fmi2Api, Instance};
    use spool_fmi::logger::Status;
    use spool_fmi::variables::VarType;

    #[test]
    fn variable_table_is_valid() {
        INFO.table().unwrap();
        assert_eq!(
            VARIABLES
                .iter()
                .filter(|v| v.name.starts_with("gear_ratio["))
                .count(),
            GEARS
        );
    }

    fn running(gear: i32, psi: f64) -> Instance<FracDriveline> {
        let guid = INFO.guid().unwrap();
        let mut i = Instance::<FracDriveline>::new(
            "FracDriveline",
            &guid,
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("resources"),
            Logger::silent(),
        )
        .map_err(|(_, e)| e)
        .unwrap();
        assert_eq!(
            i.set(VarType::Integer, &[GEAR_COMMAND.0], &[f64::from(gear)]),
            Status::Ok
        );
        assert_eq!(
            i.set(VarType::Real, &[DISCHARGE_PRESSURE.0], &[psi * PSI]),
            Status::Ok
        );
        i.setup_experiment(0.0, None, None);
        i.enter_initialization_mode();
        assert_eq!(i.exit_initialization_mode(), Status::Ok);
        i
    }

    fn get(i: &mut Instance<FracDriveline>, ty: VarType, vr: u32) -> f64 {
        let mut out = [0.0];
        assert_eq!(i.get(ty, &[vr], &mut out), Status::Ok);
        out[0]
    }

    #[test]
    fn discharge_below_suction_is_an_error_not_a_panic() {
        let mut i = running(3, 3000.0);
        assert_eq!(i.do_step(0.0, 0.1), Status::Ok);
        assert_eq!(
            i.set(VarType::Real, &[DISCHARGE_PRESSURE.0], &[10.0 * PSI]),
            Status::Ok
        );
        assert_eq!(i.do_step(0.1, 0.1), Status::Error);
    }

    #[test]
    fn relief_command_outside_zero_to_one_is_refused_and_open_it_unloads_the_pump() {
        let mut i = running(4, 12000.0);
        assert_eq!(i.do_step(0.0, 0.1), Status::Ok);
        for bad in [1.5, -0.1, f64::NAN, f64::INFINITY] {
            assert_eq!(
                i.set(VarType::Real, &[RELIEF_COMMAND.0], &[bad]),
                Status::Error,
                "{bad}"
            );
        }
        let loaded = get(&mut i, VarType::Real, IMPELLER_TORQUE.0);
        assert_eq!(
            get(&mut i, VarType::Real, DISCHARGE_HEADER_PRESSURE.0),
            12000.0 * PSI
        );
        assert_eq!(
            i.set(VarType::Real, &[RELIEF_COMMAND.0], &[1.0]),
            Status::Ok
        );
        assert_eq!(i.do_step(0.1, 0.5), Status::Ok);
        let q = get(&mut i, VarType::Real, RealVar(6).0);
        assert!(get(&mut i, VarType::Real, DISCHARGE_HEADER_PRESSURE.0) < 70.0 * PSI);
        assert_eq!(get(&mut i, VarType::Real, WELL_FLOW_RATE.0), 0.0);
        assert_eq!(get(&mut i, VarType::Real, RELIEF_FLOW_RATE.0), q);
        let unloaded = get(&mut i, VarType::Real, IMPELLER_TORQUE.0);
        assert!(unloaded.abs() < 0.05 * loaded, "{unloaded} vs {loaded}");
    }

    /// Gear and lock around a shift commanded at 0.3 s, with communication
    /// steps of 0.7 s (events fall inside steps) and 0.05 s: the same
    /// trajectory at the common points.
    #[test]
    fn shift_timing_is_exact_on_any_step() {
        let run = |h: f64| {
            let mut i = running(7, 3000.0);
            let mut t = 0.0;
            let mut samples = vec![];
            let n = (2.1 / h).round() as usize;
            for k in 0..n {
                let cmd = if t >= 0.3 - 1e-9 { 8.0 } else { 7.0 };
                i.set(VarType::Integer, &[GEAR_COMMAND.0], &[cmd]);
                assert_eq!(i.do_step(t, h), Status::Ok);
                t = (k + 1) as f64 * h;
                samples.push((
                    t,
                    get(&mut i, VarType::Integer, GEAR.0),
                    get(&mut i, VarType::Boolean, LOCKUP_ENGAGED.0),
                    get(&mut i, VarType::Real, PUMP_SPEED.0),
                ));
            }
            samples
        };
        let fine = run(0.1);
        // command at 0.3: gear 8 from 0.8, locked again from 1.3
        for &(t, g, l, _) in &fine {
            assert_eq!(g, if t >= 0.8 - 1e-9 { 8.0 } else { 7.0 }, "t {t}");
            let locked = !(0.3 + 1e-9..1.3 - 1e-9).contains(&t);
            assert_eq!(l, if locked { 1.0 } else { 0.0 }, "t {t}");
        }
        let coarse = run(0.3);
        let (_, _, _, w_fine) = fine.iter().find(|s| (s.0 - 2.1).abs() < 1e-9).unwrap();
        let (_, _, _, w_coarse) = coarse.last().unwrap();
        assert!(
            (w_fine - w_coarse).abs() < 2e-3 * w_fine.abs(),
            "{w_fine} vs {w_coarse}"
        );
    }

    #[test]
    fn state_round_trip_through_a_shift_is_bit_for_bit() {
        let mut i = running(3, 12000.0);
        i.do_step(0.0, 0.2);
        i.set(VarType::Integer, &[GEAR_COMMAND.0], &[4.0]);
        i.do_step(0.2, 0.1);
        replays_bit_for_bit(&mut i, |i| {
            (0..8)
                .map(|k| {
                    assert_eq!(i.do_step(0.3 + 0.2 * k as f64, 0.2), Status::Ok);
                    get(i, VarType::Real, IMPELLER_TORQUE.0).to_bits()
                })
                .collect()
        });
    }

    /// Runs `run` from the state now, restores a serialized snapshot of that
    /// state and runs it again: the two runs must agree bit for bit.
    fn replays_bit_for_bit(
        i: &mut Instance<FracDriveline>,
        run: impl Fn(&mut Instance<FracDriveline>) -> Vec<u64>,
    ) {
        let s = i.get_fmu_state().unwrap();
        let bytes = i.serialize_fmu_state(&s).unwrap();
        let a = run(i);
        let s2 = i.deserialize_fmu_state(&bytes).unwrap();
        assert_eq!(i.set_fmu_state(&s2), Status::Ok);
        assert_eq!(a, run(i));
    }

    /// The relief command the integrator last ran with is part of the state:
    /// a run restored to a snapshot restarts its integrator at the same
    /// relief changes as the run it was taken from.
    #[test]
    fn state_round_trip_through_relief_changes_is_bit_for_bit() {
        let mut i = running(4, 12000.0);
        i.do_step(0.0, 0.2);
        i.set(VarType::Real, &[RELIEF_COMMAND.0], &[1.0]);
        i.do_step(0.2, 0.1);
        replays_bit_for_bit(&mut i, |i| {
            [0.0, 0.0, 1.0, 0.5, 0.0, 1.0, 0.0, 0.0]
                .iter()
                .enumerate()
                .map(|(k, u)| {
                    assert_eq!(i.set(VarType::Real, &[RELIEF_COMMAND.0], &[*u]), Status::Ok);
                    assert_eq!(i.do_step(0.3 + 0.05 * k as f64, 0.05), Status::Ok);
                    get(i, VarType::Real, IMPELLER_TORQUE.0).to_bits()
                })
                .collect()
        });
    }

    #[test]
    fn corrupt_shift_state_is_refused() {
        let read = |v: &[f64]| restore_shift(&mut StateReader::new(v, "shift"));
        assert!(read(&[1.0, f64::NAN, 3.0, 4.0, 1.0]).is_err());
        assert!(read(&[0.0, 9.0, 4.0, 1.0]).is_err());
        assert!(read(&[0.0, 3.0]).is_err());
        for s in [ShiftState::new(5, false), ShiftState::new(2, true)] {
            let mut v = vec![];
            save_shift(&s, &mut StateWriter::new(&mut v));
            assert_eq!(read(&v).unwrap(), s);
        }
    }
}
