//! The manifold plant (issue 19): steady start, conservation of the fluid
//! pumped, and the pressure's time constant.

use spool_numerics::integrator::Integrator;
use spool_physics::manifold::equipment::ManifoldEquipment;
use spool_physics::manifold::plant::*;
use spool_units::{M3_S_PER_BBL_MIN as BBL_MIN, PA_PER_PSI as PSI};

/// The brief's well: 7000 psi closure, 5000 psi of friction at 100 bbl/min.
fn inputs(bbl_min: f64) -> ManifoldInputs {
    let q100 = 100.0 * BBL_MIN;
    ManifoldInputs {
        pump_flow: bbl_min * BBL_MIN,
        well_pressure: 7000.0 * PSI,
        friction_coefficient: 5000.0 * PSI / (q100 * q100),
    }
}

fn integrator(u: ManifoldInputs) -> Integrator<ManifoldOde> {
    let plant = ManifoldPlant::new(&ManifoldEquipment::shipped());
    let y0 = plant.steady_state(&u);
    let opts = plant.integrator_options();
    Integrator::new(ManifoldOde::new(plant, u, y0[PRESSURE]), 0.0, &y0, opts).unwrap()
}

#[test]
fn four_units_at_25_bbl_min_start_at_12000_psi_and_stay() {
    let u = inputs(4.0 * 25.0);
    let mut int = integrator(u);
    let p0 = int.state()[PRESSURE];
    assert!(
        (p0 / (12000.0 * PSI) - 1.0).abs() < 1e-9,
        "{} psi",
        p0 / PSI
    );
    let mut dy = [0.0; DIM];
    int.system().plant().rhs(int.state(), &u, &mut dy);
    assert!(dy[PRESSURE].abs() < 1e-6, "dp/dt {}", dy[PRESSURE]);
    int.advance_to(30.0, |_, _| {}).unwrap();
    let y = int.outputs_now();
    assert!((y.discharge_pressure / p0 - 1.0).abs() < 1e-9);
    assert!((y.well_flow_rate / u.pump_flow - 1.0).abs() < 1e-9);
    assert!((y.friction_pressure - 5000.0 * PSI).abs() < 1e-6 * y.friction_pressure);
}

/// The outputs at the integrator's state.
trait Now {
    fn outputs_now(&self) -> ManifoldOutputs;
}

impl Now for Integrator<ManifoldOde> {
    fn outputs_now(&self) -> ManifoldOutputs {
        let sys = self.system();
        sys.outputs(self.state(), &sys.inputs())
    }
}

/// Pulsating flows, changed every 50 ms (the solver restarted there, as the
/// FMU does), then stopped so the well flows back: what went in is what the
/// well took plus what is stored, within 1e-6 of what went in.
#[test]
fn what_is_pumped_is_what_the_well_took_plus_what_is_stored() {
    let mut int = integrator(inputs(40.0));
    let mut worst: f64 = 0.0;
    for k in 1..=400 {
        let t = 0.05 * f64::from(k);
        let rate = if t < 15.0 {
            40.0 * (1.0 + 0.5 * (2.0 * std::f64::consts::PI * 0.7 * t).sin())
        } else {
            0.0
        };
        let mut u = int.system().inputs();
        u.pump_flow = rate * BBL_MIN;
        int.system().set_inputs(u);
        let y = int.state().to_vec();
        int.reset(int.time(), &y).unwrap();
        int.advance_to(t, |_, _| {}).unwrap();
        let o = int.outputs_now();
        let imbalance = o.pumped_volume - o.well_volume - o.stored_volume;
        worst = worst.max(imbalance.abs() / o.pumped_volume);
    }
    let o = int.outputs_now();
    assert!(worst < 1e-6, "imbalance {worst:e} of the pumped volume");
    // stopped: the formation pushed the stored fluid back, p at p_well
    assert!(o.well_flow_rate <= 0.0 && o.stored_volume < 0.0, "{o:?}");
    assert!(
        (o.discharge_pressure / (7000.0 * PSI) - 1.0).abs() < 1e-3,
        "{o:?}"
    );
}

/// After a 1 % flow step the pressure approaches its new steady value as
/// exp(-t / tau), tau = (V / K) 2 k Q (about 0.2 s at 40 bbl/min).
#[test]
fn the_pressure_settles_with_the_time_constant_of_capacitance_and_well() {
    let mut int = integrator(inputs(40.0));
    let p0 = int.state()[PRESSURE];
    let u = inputs(40.4);
    int.system().set_inputs(u);
    let plant = *int.system().plant();
    let tau = plant.time_constant(&u);
    let p1 = plant.steady_state(&u)[PRESSURE];
    let expected = 3.0 / 1.5e9 * 2.0 * u.friction_coefficient * u.pump_flow;
    assert!((tau / expected - 1.0).abs() < 1e-9, "{tau} vs {expected}");
    let y = int.state().to_vec();
    int.reset(0.0, &y).unwrap();
    int.advance_to(tau, |_, _| {}).unwrap();
    let reached = (int.state()[PRESSURE] - p0) / (p1 - p0);
    assert!(
        (reached - (1.0 - (-1.0f64).exp())).abs() < 0.01,
        "{reached}"
    );
    int.advance_to(20.0 * tau, |_, _| {}).unwrap();
    assert!((int.state()[PRESSURE] / p1 - 1.0).abs() < 1e-8);
}
