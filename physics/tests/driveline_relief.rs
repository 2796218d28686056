//! The discharge relief (`components::discharge_header`): the driveline
//! locked in 4th at 1800 rpm against 12000 psi, the relief stepped
//! 0 -> 1 -> 0 (and to partial openings, where the header leaves the
//! discharge pressure only in the pump flow's troughs). The header balances
//! at every step, the relief passes its orifice flow at the header pressure,
//! a fully open relief unloads the pump, and shut it is the pump without
//! the relief.
#[path = "driveline_common/mod.rs"]
mod common;
use common::*;
use spool_numerics::integrator::Integrator;
use spool_physics::driveline::plant::*;
use std::f64::consts::TAU;

const ENGINE: f64 = 1800.0 * RPM;
const SUCTION: f64 = 60.0 * PSI;
const DISCHARGE: f64 = 12_000.0 * PSI;
const GEAR: i64 = 4;

fn start(p: &DrivelinePlant) -> Integrator<DrivelineOde> {
    let inp = p.inputs(ENGINE, GEAR, SUCTION, DISCHARGE);
    let (y0, chambers) = p.initial_state(&inp).unwrap_or_else(|e| panic!("{e}"));
    integrator(p, inp, chambers, 0.0, &y0, p.integrator_options())
}

/// One pump revolution at the nominal pump speed, s.
fn revolution(p: &DrivelinePlant) -> f64 {
    TAU * p.gear_ratio(GEAR as u8) * p.params().reduction_ratio / ENGINE
}

fn set_relief(integ: &mut Integrator<DrivelineOde>, u: f64) {
    let inp = DrivelineInputs {
        relief_command: u,
        ..integ.system().inputs()
    };
    integ.system().set_inputs(inp);
}

/// Runs to `t_end` checking the header at every accepted step and event;
/// returns the time means of pump torque, impeller torque, header pressure
/// and relief flow over the run.
fn run_checked(integ: &mut Integrator<DrivelineOde>, t_end: f64) -> [f64; 4] {
    let relief = *integ.system().plant().relief_valve();
    let u = integ.system().inputs().relief_command;
    let mut m = [Trapz::new(), Trapz::new(), Trapz::new(), Trapz::new()];
    let mut steps = 0usize;
    run_to(integ, t_end, |t, o| {
        steps += 1;
        let q = o.pump_flow_rate;
        let balance = (q - o.well_flow_rate - o.relief_flow_rate).abs();
        assert!(balance <= 1e-12 * q.abs(), "t {t}: {o:?}");
        assert!(o.well_flow_rate >= 0.0 && o.relief_flow_rate >= 0.0);
        assert!(o.header_pressure <= DISCHARGE && o.header_pressure >= SUCTION);
        if o.header_pressure < DISCHARGE {
            assert_eq!(o.well_flow_rate, 0.0, "t {t}: the check valve is shut");
        }
        // the relief passes the orifice flow at the header pressure
        let orifice = relief.flow(u, o.header_pressure - SUCTION);
        assert!(
            (orifice - o.relief_flow_rate).abs() <= 1e-9 * q,
            "t {t}: {orifice} vs {}",
            o.relief_flow_rate
        );
        // the discharging chambers sit above the header by their valve's drop
        for (i, f) in o.outlet_flow.iter().enumerate() {
            if *f > 0.0 {
                assert!(o.chamber_pressure[i] >= o.header_pressure, "t {t}: {o:?}");
            }
        }
        if u == 0.0 {
            assert_eq!(o.header_pressure.to_bits(), DISCHARGE.to_bits());
            assert_eq!(o.well_flow_rate.to_bits(), q.to_bits());
            assert_eq!(o.relief_flow_rate, 0.0);
        }
        for (m, v) in m.iter_mut().zip([
            o.pump_torque,
            o.impeller_torque,
            o.header_pressure,
            o.relief_flow_rate,
        ]) {
            m.add(t, v);
        }
    });
    assert!(steps > 10);
    m.map(|m| m.mean())
}

#[test]
fn a_fully_open_relief_unloads_the_pump_and_shut_again_it_loads_it_again() {
    let p = plant();
    let rev = revolution(&p);
    let mut integ = start(&p);
    let shut = run_checked(&mut integ, rev);
    set_relief(&mut integ, 1.0);
    // the transmission's spring unwinds over a few tenths of a second
    run_checked(&mut integ, 2.0 * rev);
    let open = run_checked(&mut integ, 3.0 * rev);
    set_relief(&mut integ, 0.0);
    run_checked(&mut integ, 5.0 * rev);
    let reshut = run_checked(&mut integ, 6.0 * rev);
    println!(
        "pump torque, impeller torque (N.m), header pressure (psi), relief flow (gal/min) over a revolution:"
    );
    for (name, m) in [("shut", shut), ("open", open), ("shut again", reshut)] {
        println!(
            "{name:>10}: {:.1}, {:.1}, {:.1}, {:.1}",
            m[0],
            m[1],
            m[2] / PSI,
            m[3] / GPM
        );
    }
    // 12000 psi x 8.24 L / 2 pi at 91 % volumetric efficiency: about 100 kN.m
    assert!(shut[0] > 9e4 && shut[3] == 0.0, "{shut:?}");
    // fully open the header falls to within a few psi of the suction: what is
    // left is the valves' drops
    assert!(open[2] - SUCTION < 5.0 * PSI, "{open:?}");
    assert!(open[0] < 0.01 * shut[0], "{open:?} vs {shut:?}");
    assert!(open[1] < 0.01 * shut[1], "{open:?} vs {shut:?}");
    // shut again, the load is back (the spring-inertia transient has not
    // quite died away)
    assert!(
        (reshut[0] / shut[0] - 1.0).abs() < 0.03,
        "{reshut:?} vs {shut:?}"
    );
}

#[test]
fn partial_openings_balance_and_lower_the_load_monotonically() {
    let p = plant();
    let rev = revolution(&p);
    let mut last = f64::INFINITY;
    // the relief at 12000 psi passes the pump's whole flow at about 1.3 %
    // open: below, the header leaves the discharge pressure only in the
    // flow's troughs
    for u in [0.0, 0.01, 0.0125, 0.015, 0.02, 0.05] {
        let mut integ = start(&p);
        set_relief(&mut integ, u);
        run_checked(&mut integ, 2.0 * rev);
        let m = run_checked(&mut integ, 3.0 * rev);
        println!(
            "relief {u}: pump torque {:.0} N.m, header {:.0} psi",
            m[0],
            m[2] / PSI
        );
        assert!(m[0] < last * 1.005, "relief {u}: {} after {last}", m[0]);
        last = m[0];
    }
}

#[test]
fn steady_starts_with_the_relief_open_and_bad_commands_are_refused() {
    let unlocked = DrivelinePlant::new(DrivelineParams {
        start_locked: false,
        ..DrivelineParams::default()
    })
    .unwrap();
    for p in [plant(), unlocked] {
        let inp = DrivelineInputs {
            relief_command: 1.0,
            ..p.inputs(ENGINE, GEAR, SUCTION, DISCHARGE)
        };
        let (y, chambers) = p.initial_state(&inp).unwrap_or_else(|e| panic!("{e}"));
        let o = p.outputs(0.0, &y, &inp, &chambers);
        assert!(o.header_pressure - SUCTION < 5.0 * PSI, "{o:?}");
        assert_eq!(o.well_flow_rate, 0.0);
        assert!(o.impeller_torque.abs() < 200.0, "{o:?}");
        // the unloaded pump at 1800 rpm: the converter slips next to nothing
        assert!(o.turbine_speed > 0.99 * ENGINE, "{o:?}");
    }
    let p = plant();
    for u in [f64::NAN, -0.1, 1.5, f64::INFINITY] {
        let inp = DrivelineInputs {
            relief_command: u,
            ..p.inputs(ENGINE, GEAR, SUCTION, DISCHARGE)
        };
        let e = p.initial_state(&inp).unwrap_err().to_string();
        assert!(e.contains("relief_command"), "{e}");
    }
}

#[test]
fn the_relief_at_rest_drains_the_header_to_the_suction() {
    let p = plant();
    let inp = DrivelineInputs {
        relief_command: 0.5,
        ..p.inputs(0.0, GEAR, SUCTION, DISCHARGE)
    };
    let (y, chambers) = p.initial_state(&inp).unwrap_or_else(|e| panic!("{e}"));
    let o = p.outputs(0.0, &y, &inp, &chambers);
    assert_eq!(o.pump_flow_rate, 0.0);
    assert_eq!(o.header_pressure, SUCTION);
    assert_eq!((o.well_flow_rate, o.relief_flow_rate), (0.0, 0.0));
}
