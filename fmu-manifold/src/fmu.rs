//! The FracManifold FMU: [`spool_physics::manifold::plant::ManifoldPlant`]
//! behind the kit's [`Model`] trait.
//!
//! * Ports: `pump_flow[1]` .. `pump_flow[32]`, of which the first
//!   `pump_units` are in use; a flow on another is refused at the exit of
//!   initialization and at every step ([`Model::check_values`]).
//! * Steady start at `fmi2ExitInitializationMode`: the pressure at which the
//!   well takes the pumps' total flow, in closed form; the volumes count
//!   from 0 there.
//! * A change of the inputs or of the tunable well at a communication point
//!   makes the right-hand side jump, so the solver restarts there (BDF's
//!   history would span the jump).
//! * State: the integrator snapshot plus the inputs it held and the start
//!   pressure, bit for bit.

use std::path::Path;

use spool_fmi::declared::{self, Declared};
use spool_fmi::logger::Logger;
use spool_fmi::model::{Model, ModelInfo, StepError};
use spool_fmi::units::{METRE3, METRE3_PER_S, PASCAL, PASCAL_SECOND2_PER_METRE6};
use spool_fmi::variables::{IntVar, RealVar, Values, Var};
use spool_numerics::integrator::{Integrator, IntegratorSnapshot};
use spool_numerics::state_words::{StateReader, StateWriter};
use spool_physics::manifold::equipment::ManifoldEquipment;
use spool_physics::manifold::plant::{
    DIM, ManifoldInputs, ManifoldOde, ManifoldOutputs, ManifoldPlant, PRESSURE,
};
use spool_units::{M3_S_PER_BBL_MIN, PA_PER_PSI};

/// Pump ports: the most pump units one manifold takes.
pub const PORTS: usize = 32;
/// `pump_flow[k]` has value reference k - 1.
pub const fn pump_flow_var(k: usize) -> RealVar {
    RealVar(k as u32 - 1)
}
pub const DISCHARGE_PRESSURE: RealVar = RealVar(PORTS as u32);
pub const WELL_FLOW_RATE: RealVar = RealVar(PORTS as u32 + 1);
pub const TOTAL_PUMP_FLOW: RealVar = RealVar(PORTS as u32 + 2);
pub const PUMPED_VOLUME: RealVar = RealVar(PORTS as u32 + 4);
pub const WELL_VOLUME: RealVar = RealVar(PORTS as u32 + 5);
pub const STORED_VOLUME: RealVar = RealVar(PORTS as u32 + 6);
pub const WELL_PRESSURE: RealVar = RealVar(PORTS as u32 + 7);
pub const FRICTION_COEFFICIENT: RealVar = RealVar(PORTS as u32 + 8);
pub const PUMP_UNITS: IntVar = IntVar(0);

/// The default well [E: a deep shale stage]: 7000 psi closure, 5000 psi of
/// friction at 100 bbl/min, so 12000 psi at 100 bbl/min.
const DEFAULT_WELL_PRESSURE: f64 = 7000.0 * PA_PER_PSI;
const DEFAULT_FRICTION: f64 =
    5000.0 * PA_PER_PSI / (100.0 * M3_S_PER_BBL_MIN * (100.0 * M3_S_PER_BBL_MIN));

/// What the table's parameters fill: the ports in use and the well.
#[derive(Debug, Default)]
struct Setting {
    units: usize,
    well_pressure: f64,
    friction_coefficient: f64,
}

type Row = Declared<Setting, ManifoldOutputs>;

const fn pump_flow(k: usize) -> Var {
    Var::real(
        pump_flow_var(k),
        PORT_NAMES[k - 1],
        "pump_flow[k]: the flow pump unit k discharges into the manifold (its FracDriveline's \
         pump_flow_rate); the ports above pump_units must stay 0",
    )
    .input()
    .unit(METRE3_PER_S)
    .display("bbl/min")
    .start(0.0)
    .range(0.0, 1.0)
}

/// The port names followed by `extra`: what a start value depends on.
const fn knowns<const N: usize>(extra: &[&'static str]) -> [&'static str; N] {
    assert!(N == PORTS + extra.len(), "N must count the ports and extra");
    let mut out = [""; N];
    let mut i = 0;
    while i < N {
        out[i] = if i < PORTS {
            PORT_NAMES[i]
        } else {
            extra[i - PORTS]
        };
        i += 1;
    }
    out
}

/// The steady flows depend on the flows in use only; the friction on k too.
const FLOW_KNOWNS: &[&str] = &knowns::<{ PORTS + 1 }>(&["pump_units"]);
const FRICTION_KNOWNS: &[&str] = &knowns::<{ PORTS + 2 }>(&["pump_units", "friction_coefficient"]);

/// Declares the ports (a name is a `&'static str`, so each is spelled out
/// here: `PORT_NAMES`) and the table: the ports' rows, then `$row`s.
macro_rules! table_with_ports {
    ($($k:literal)+; $($row:expr,)+) => {
        /// `pump_flow[1]` .. `pump_flow[32]`.
        const PORT_NAMES: [&str; PORTS] = [$(concat!("pump_flow[", $k, "]")),+];
        /// Every variable of the FMU, once.
        const TABLE: &[Row] = &[$(Row::adapter(pump_flow($k))),+, $($row,)+];
    };
}

table_with_ports!(
    1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32;
    Row::output(Var::real(DISCHARGE_PRESSURE, "discharge_pressure", "manifold gauge pressure, which every pump unit pumps against: feed it to each FracDriveline's discharge_pressure; steady start p_well + k Q^2 (12000 psi at 100 bbl/min with the default well)")
        .unit(PASCAL).display("psi"), |o| o.discharge_pressure),
    Row::output(Var::real(WELL_FLOW_RATE, "well_flow_rate", "flow into the well, sqrt((p - p_well) / k), laminar within the laminar blend pressure of p_well; negative while the formation pushes fluid back (p below well_pressure)")
        .unit(METRE3_PER_S).display("bbl/min").initially_depends_on(FLOW_KNOWNS), |o| o.well_flow_rate),
    Row::output(Var::real(TOTAL_PUMP_FLOW, "total_pump_flow", "sum of the flows of the ports in use, pump_flow[1] .. pump_flow[pump_units]")
        .unit(METRE3_PER_S).display("bbl/min").depends_on(&PORT_NAMES).initially_depends_on(FLOW_KNOWNS), |o| o.total_pump_flow),
    Row::output(Var::real(RealVar(PORTS as u32 + 3), "friction_pressure", "k Q_well |Q_well|: the part of the discharge pressure the well's rate costs (casing and perforation friction); negative while the well flows back")
        .unit(PASCAL).display("psi").initially_depends_on(FRICTION_KNOWNS), |o| o.friction_pressure),
    Row::output(Var::real(PUMPED_VOLUME, "pumped_volume", "volume pumped into the manifold since the start (the integral of total_pump_flow)")
        .unit(METRE3).display("bbl").initially_depends_on(&[]), |o| o.pumped_volume),
    Row::output(Var::real(WELL_VOLUME, "well_volume", "volume the well took since the start (the integral of well_flow_rate)")
        .unit(METRE3).display("bbl").initially_depends_on(&[]), |o| o.well_volume),
    Row::output(Var::real(STORED_VOLUME, "stored_volume", "volume packed into the manifold by compression since the start, V (p - p_start) / K: pumped_volume = well_volume + stored_volume")
        .unit(METRE3).display("bbl").initially_depends_on(&[]), |o| o.stored_volume),
    Row::param(Var::real(WELL_PRESSURE, "well_pressure", "p_well, the wellhead pressure at which the well takes no flow (surface-equivalent closure pressure of the formation); 7000 psi [E: a deep shale stage]; with the default friction_coefficient the well takes 100 bbl/min at 12000 psi")
        .tunable().unit(PASCAL).display("psi").start(DEFAULT_WELL_PRESSURE).range(0.0, 3e8), |s, x| s.well_pressure = x),
    Row::param(Var::real(FRICTION_COEFFICIENT, "friction_coefficient", "k of the well's friction k Q^2 (p = p_well + k Q^2); default 5000 psi at 100 bbl/min [E: casing and perforation friction of a slickwater stage], so the default well takes 100 bbl/min at 12000 psi")
        .tunable().unit(PASCAL_SECOND2_PER_METRE6).display("psi/(bbl/min)2").start(DEFAULT_FRICTION).range(1e5, 1e13), |s, x| s.friction_coefficient = x),
    Row::param(Var::integer(PUMP_UNITS, "pump_units", "N, the pump units on the manifold: pump_flow[1] .. pump_flow[N] are in use, a nonzero flow on a higher port is an fmi2Error")
        .fixed().start(1.0).range(1.0, PORTS as f64), |s, x| s.units = x as usize),
);

static VARIABLES: [Var; TABLE.len()] = declared::variables(TABLE);

static INFO: ModelInfo = ModelInfo {
    identifier: "FracManifold",
    description: "Frac site discharge manifold: N pump units fill one compressible volume that the well drains; its pressure is the discharge pressure every unit pumps against (an addition to the dissertation)",
    documentation: "<h2>Model</h2>\n<p>An addition to the dissertation, which has no manifold (its pumps discharge into a constant \
pressure; issue 19). A frac site runs N pump units, each an engine FMU and a FracDriveline, into one discharge manifold: the \
missile, the treating iron and the wellhead, a compressible volume V of fluid with the effective bulk modulus K of the fluid and \
the iron. The units' flows (<code>pump_flow[1]</code> .. <code>pump_flow[pump_units]</code>, each a FracDriveline's \
<code>pump_flow_rate</code>) pack fluid in; the well takes Q<sub>well</sub>(p), so the pressure p is the one state that matters: \
dp/dt = (K / V) (&#931; Q<sub>i</sub> &#8722; Q<sub>well</sub>(p)). Feed <code>discharge_pressure</code> to every FracDriveline's \
<code>discharge_pressure</code>. The well is its closure pressure plus friction, p = p<sub>well</sub> + k Q<sup>2</sup>, blended to \
laminar within a few psi of p<sub>well</sub> so that dQ/dp stays finite at zero flow; below p<sub>well</sub> the formation pushes \
fluid back until p = p<sub>well</sub>. The default well (<code>well_pressure</code> 7000 psi, <code>friction_coefficient</code> \
5000 psi at 100 bbl/min) takes 100 bbl/min at 12000 psi. About the steady state the pressure moves with the time constant \
(V / K) dp/dQ = (V / K) 2 k Q: 0.5 s at 100 bbl/min, 0.2 s at 40 bbl/min with the defaults.</p>\n\
<h2>Bookkeeping</h2>\n<p><code>pumped_volume</code> and <code>well_volume</code> integrate the pumps' total flow and the well's \
flow from the start; <code>stored_volume</code>, what compression packed in since the start, is V (p &#8722; p<sub>start</sub>) / K, \
from the pressure and not integrated: pumped_volume = well_volume + stored_volume holds to round-off (a linear invariant of the \
equations, which the integrator keeps whatever its step).</p>\n\
<h2>Steady start</h2>\n<p>At fmi2ExitInitializationMode the pressure is the one at which the well takes the pumps' total flow \
(closed form; the blend's cubic by its trigonometric root); the volumes start at 0. Outputs read in initialization mode are that \
start at what is set so far, from the ports in use; a nonzero flow on a port above <code>pump_units</code> is an fmi2Error at the \
exit and at every step, with a message that names the port and N. The integrator is BDF with error control (rtol 1e-6), restarted \
where the inputs or the tunable well change.</p>\n\
<h2>Equipment data (resources)</h2>\n<p><code>resources/manifold.json</code>, read at instantiation, holds the volume (3 m<sup>3</sup> \
[E: the missile about 0.6 m<sup>3</sup>, the treating iron and the wellhead; the wellbore's own compressibility is left out]), the \
bulk modulus (1.5 GPa [E: the driveline's fluid value]) and the laminar blend pressure (10 psi [E]), each value with its unit and \
source. To model other iron, unzip the FMU, edit the file and zip it again; a missing, truncated or inconsistent file makes \
fmi2Instantiate fail with a message that names the file and the field. The well is set per stage through the two tunable \
parameters. [E] estimate, as in each description.</p>",
    variables: &VARIABLES,
    resources: &ManifoldEquipment::FILES,
    default_start: 0.0,
    default_stop: 10.0,
    default_step: 0.01,
};

/// The parameters now in `values`.
fn setting(values: &Values) -> Setting {
    let mut s = Setting::default();
    declared::read_params(TABLE, values, &mut s);
    s
}

/// What the right-hand side holds for the values now set: the total flow of
/// the ports in use and the well.
fn inputs_from(values: &Values) -> ManifoldInputs {
    let s = setting(values);
    ManifoldInputs {
        pump_flow: (1..=s.units).map(|k| values.real(pump_flow_var(k))).sum(),
        well_pressure: s.well_pressure,
        friction_coefficient: s.friction_coefficient,
    }
}

/// The outputs at the integrator's state with the values now set.
fn write_outputs(int: &Integrator<ManifoldOde>, values: &mut Values) {
    let out = int.system().outputs(int.state(), &inputs_from(values));
    declared::write_outputs(TABLE, &out, values);
}

/// The FracManifold model.
pub struct FracManifold {
    /// The volume and the blend from `resources/manifold.json`.
    plant: ManifoldPlant,
    integrator: Option<Integrator<ManifoldOde>>,
    /// The host's relative tolerance, if it set one.
    tolerance: Option<f64>,
}

impl FracManifold {
    fn integrator_for(
        &self,
        inputs: ManifoldInputs,
        start_pressure: f64,
        t: f64,
        y: &[f64],
    ) -> Result<Integrator<ManifoldOde>, String> {
        let ode = ManifoldOde::new(self.plant, inputs, start_pressure);
        let opts = self.plant.integrator_options().at_tolerance(self.tolerance);
        Integrator::new(ode, t, y, opts).map_err(|e| e.to_string())
    }
}

impl Model for FracManifold {
    fn info() -> &'static ModelInfo {
        &INFO
    }

    fn instantiate(resources: &Path, _start: &Values) -> Result<Self, String> {
        let equipment = ManifoldEquipment::from_dir(resources)?;
        Ok(FracManifold {
            plant: ManifoldPlant::new(&equipment),
            integrator: None,
            tolerance: None,
        })
    }

    fn use_tolerance(&mut self, tolerance: Option<f64>) {
        self.tolerance = tolerance;
    }

    fn initialize(&mut self, time: f64, values: &mut Values, log: &Logger) -> Result<(), String> {
        let u = inputs_from(values);
        let y0 = self.plant.steady_state(&u);
        let int = self.integrator_for(u, y0[PRESSURE], time, &y0)?;
        write_outputs(&int, values);
        self.integrator = Some(int);
        let p = y0[PRESSURE];
        log.event(&format!(
            "steady start: {} pump units, {:.2} bbl/min into a {:.0} psi well: discharge {:.1} psi",
            setting(values).units,
            u.pump_flow / M3_S_PER_BBL_MIN,
            u.well_pressure / PA_PER_PSI,
            p / PA_PER_PSI
        ));
        Ok(())
    }

    fn check_values(&self, values: &Values) -> Result<(), String> {
        let n = setting(values).units;
        match (n + 1..=PORTS).find(|&k| values.real(pump_flow_var(k)) != 0.0) {
            None => Ok(()),
            Some(k) => {
                let q = values.real(pump_flow_var(k));
                Err(format!(
                    "pump_flow[{k}] = {q} m3/s ({:.3} bbl/min) but pump_units = {n}: only pump_flow[1] .. \
                     pump_flow[{n}] are in use; set pump_flow[{k}] to 0, or pump_units to {k} or more before \
                     initialization",
                    q / M3_S_PER_BBL_MIN
                ))
            }
        }
    }

    fn do_step(
        &mut self,
        time: f64,
        end: f64,
        values: &mut Values,
        _log: &Logger,
    ) -> Result<(), StepError> {
        let Some(int) = self.integrator.as_mut() else {
            return Err("the model was not initialized".into());
        };
        let u = inputs_from(values);
        if u != int.system().inputs() {
            int.system().set_inputs(u);
            // the right-hand side jumps here: restart the solver
            let mut y = [0.0; DIM];
            y.copy_from_slice(int.state());
            int.reset(int.time(), &y).map_err(|e| e.to_string())?;
        }
        if let Err(e) = int.advance_to(end, |_, _| {}) {
            let reached = int.stopped_short(&e);
            if reached.is_some() {
                write_outputs(int, values);
            }
            return Err(StepError::stopped(
                reached,
                format!("integration from {time} s to {end} s failed: {e}"),
            ));
        }
        write_outputs(int, values);
        Ok(())
    }

    fn refresh_outputs(&mut self, values: &mut Values) -> Result<(), String> {
        // total_pump_flow shows new flows at once; the state moves at the step
        if let Some(int) = &self.integrator {
            write_outputs(int, values);
        }
        Ok(())
    }

    fn save(&self, out: &mut Vec<f64>) {
        let mut w = StateWriter::new(out);
        w.flag(self.integrator.is_some());
        if let Some(int) = &self.integrator {
            let sys = int.system();
            let u = sys.inputs();
            w.reals(&[
                u.pump_flow,
                u.well_pressure,
                u.friction_coefficient,
                sys.start_pressure(),
            ]);
            int.snapshot().write(&mut w);
        }
    }

    fn restore(&mut self, data: &[f64], _values: &Values) -> Result<(), String> {
        let mut r = StateReader::new(data, "the saved FracManifold state");
        if !r.flag()? {
            r.finish()?;
            self.integrator = None;
            return Ok(());
        }
        // the inputs the solver held, so that it restarts where the saved
        // run would (and only there)
        let u = ManifoldInputs {
            pump_flow: r.real()?,
            well_pressure: r.real()?,
            friction_coefficient: r.real()?,
        };
        let start_pressure = r.real()?;
        let snap = IntegratorSnapshot::read(&mut r).map_err(|e| e.to_string())?;
        r.finish()?;
        if snap.state().len() != DIM || !(u.pump_flow >= 0.0 && u.friction_coefficient > 0.0) {
            return Err(format!(
                "the saved FracManifold state is not this model's ({} states, flow {}, friction coefficient {})",
                snap.state().len(),
                u.pump_flow,
                u.friction_coefficient
            ));
        }
        let mut int = self.integrator_for(u, start_pressure, snap.time(), snap.state())?;
        int.restore(&snap).map_err(|e| e.to_string())?;
        self.integrator = Some(int);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use spool_fmi::instance::{Fmi2Api, Instance};
    use spool_fmi::logger::Status;
    use spool_fmi::variables::VarType;

    const BBL_MIN: f64 = M3_S_PER_BBL_MIN;
    const PSI: f64 = PA_PER_PSI;

    #[test]
    fn variable_table_is_valid_with_a_port_per_unit() {
        let table = INFO.table().unwrap();
        for k in [1, 17, PORTS] {
            let v = table.get(VarType::Real, pump_flow_var(k).0).unwrap();
            assert_eq!(v.name, format!("pump_flow[{k}]"));
        }
        assert_eq!(FRICTION_KNOWNS.last(), Some(&"friction_coefficient"));
        // the default well: 12000 psi at 100 bbl/min
        let q = 100.0 * BBL_MIN;
        let p = DEFAULT_WELL_PRESSURE + DEFAULT_FRICTION * q * q;
        assert!((p / (12000.0 * PSI) - 1.0).abs() < 1e-12);
    }

    fn instance() -> (
        Instance<FracManifold>,
        std::sync::Arc<std::sync::Mutex<Vec<String>>>,
    ) {
        let got = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let g = got.clone();
        let sink: spool_fmi::logger::Sink =
            Box::new(move |_, _, m| g.lock().unwrap().push(m.to_string()));
        let i = Instance::<FracManifold>::new(
            "FracManifold",
            &INFO.guid().unwrap(),
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("resources"),
            Logger::new(Some(sink), false),
        )
        .map_err(|(_, e)| e)
        .unwrap();
        (i, got)
    }

    fn set_flows(i: &mut Instance<FracManifold>, flows: &[f64]) {
        let vrs: Vec<u32> = (1..=flows.len()).map(|k| pump_flow_var(k).0).collect();
        assert_eq!(i.set(VarType::Real, &vrs, flows), Status::Ok);
    }

    /// Initialized with `units` ports each at `bbl_min`.
    fn running(units: usize, bbl_min: f64) -> Instance<FracManifold> {
        let (mut i, _) = instance();
        assert_eq!(
            i.set(VarType::Integer, &[PUMP_UNITS.0], &[units as f64]),
            Status::Ok
        );
        set_flows(&mut i, &vec![bbl_min * BBL_MIN; units]);
        i.setup_experiment(0.0, None, None);
        i.enter_initialization_mode();
        assert_eq!(i.exit_initialization_mode(), Status::Ok);
        i
    }

    fn get(i: &mut Instance<FracManifold>, v: RealVar) -> f64 {
        let mut out = [0.0];
        assert_eq!(i.get(VarType::Real, &[v.0], &mut out), Status::Ok);
        out[0]
    }

    #[test]
    fn four_units_at_25_bbl_min_start_at_12000_psi_with_the_default_well() {
        let mut i = running(4, 25.0);
        let p = get(&mut i, DISCHARGE_PRESSURE);
        assert!((p / (12000.0 * PSI) - 1.0).abs() < 1e-9, "{} psi", p / PSI);
        assert!((get(&mut i, TOTAL_PUMP_FLOW) / (100.0 * BBL_MIN) - 1.0).abs() < 1e-12);
        assert_eq!(i.do_step(0.0, 5.0), Status::Ok);
        assert!((get(&mut i, DISCHARGE_PRESSURE) / p - 1.0).abs() < 1e-9);
        assert!((get(&mut i, PUMPED_VOLUME) / (500.0 * BBL_MIN) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_flow_on_a_port_not_in_use_fails_the_exit_and_the_step_naming_port_and_units() {
        let (mut i, log) = instance();
        set_flows(&mut i, &[0.1, 0.0, 0.05]);
        i.enter_initialization_mode();
        // a host may still be setting values: the read gives the start from port 1
        let p = get(&mut i, DISCHARGE_PRESSURE);
        assert!(p > DEFAULT_WELL_PRESSURE);
        assert_eq!(i.exit_initialization_mode(), Status::Error);
        let last = log.lock().unwrap().last().cloned().unwrap();
        assert!(
            last.contains("pump_flow[3]") && last.contains("pump_units = 1"),
            "{last}"
        );
        let mut i = running(2, 10.0);
        assert_eq!(i.do_step(0.0, 0.1), Status::Ok);
        assert_eq!(
            i.set(VarType::Real, &[pump_flow_var(32).0], &[0.01]),
            Status::Ok
        );
        assert_eq!(i.do_step(0.1, 0.1), Status::Error);
    }

    /// After a flow step, one 10 s doStep against 1000 of 10 ms: the same
    /// pressure within 1e-6 of it at the end, and mid-transient at 0.3 s.
    #[test]
    fn the_trajectory_does_not_depend_on_the_communication_step() {
        let run = |h: f64, t_end: f64| {
            let mut i = running(4, 10.0);
            set_flows(&mut i, &[12.0 * BBL_MIN; 4]);
            let n = (t_end / h).round() as usize;
            for k in 0..n {
                assert_eq!(i.do_step(k as f64 * h, h), Status::Ok);
            }
            get(&mut i, DISCHARGE_PRESSURE)
        };
        for t in [0.3, 10.0] {
            let (coarse, fine) = (run(t, t), run(0.01, t));
            assert!(
                (coarse / fine - 1.0).abs() < 1e-6,
                "t {t}: {coarse} vs {fine}"
            );
        }
    }

    #[test]
    fn a_restored_state_reproduces_the_outputs_bit_for_bit() {
        let flows = |t: f64| {
            let q = 10.0 * BBL_MIN * (1.0 + 0.3 * (7.0 * t).sin());
            [q, 0.8 * q, 1.1 * q]
        };
        let mut i = running(3, 10.0);
        let h = 0.05;
        let step = |i: &mut Instance<FracManifold>, k: usize| {
            let t = k as f64 * h;
            set_flows(i, &flows(t));
            assert_eq!(i.do_step(t, h), Status::Ok);
            [
                DISCHARGE_PRESSURE,
                WELL_FLOW_RATE,
                WELL_VOLUME,
                STORED_VOLUME,
            ]
            .map(|v| get(i, v).to_bits())
        };
        for k in 0..20 {
            step(&mut i, k);
        }
        set_flows(&mut i, &flows(1.0));
        let s = i.get_fmu_state().unwrap();
        let bytes = i.serialize_fmu_state(&s).unwrap();
        let run = |i: &mut Instance<FracManifold>| (20..60).map(|k| step(i, k)).collect::<Vec<_>>();
        let first = run(&mut i);
        assert_eq!(i.set_fmu_state(&s), Status::Ok);
        assert_eq!(run(&mut i), first);
        let mut fresh = running(3, 10.0);
        let s2 = fresh.deserialize_fmu_state(&bytes).unwrap();
        assert_eq!(fresh.set_fmu_state(&s2), Status::Ok);
        assert_eq!(run(&mut fresh), first);
    }
}
