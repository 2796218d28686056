//! Heap allocations and cost of one doStep in steady operation, counted by a
//! global allocator wrapper, for every engine model (SPEC section 7: "no heap
//! allocation inside doStep in steady operation"). Run by `make bench`.

use std::path::PathBuf;
use std::time::Instant;

use fmu_engine::diesel_engine::DieselEngine;
use fmu_engine::engine_port::PORT;
use fmu_engine::gas_engine::GasEngine;
use fmu_engine::simplified_diesel::SimplifiedDiesel;
use spool_fmi::instance::{Fmi2Api, Instance};
use spool_fmi::logger::{Logger, Status};
use spool_fmi::model::Model;
use spool_fmi::variables::VarType;

#[global_allocator]
static A: alloc_count::Counting = alloc_count::Counting;

fn measure<M: Model>(load_vr: u32, loads: (f64, f64)) -> (f64, f64) {
    let info = M::info();
    let guid = info.guid().expect("valid table");
    let res = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("resources");
    let mut i = Instance::<M>::new(info.identifier, &guid, res, Logger::silent())
        .map_err(|(_, e)| e)
        .expect("instantiate");
    assert_eq!(i.set(VarType::Real, &[load_vr], &[loads.0]), Status::Ok);
    i.setup_experiment(0.0, None, None);
    i.enter_initialization_mode();
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    let outputs: Vec<u32> = info
        .variables
        .iter()
        .filter(|v| v.ty == VarType::Real)
        .map(|v| v.vr)
        .collect();
    let mut out = vec![0.0; outputs.len()];
    let (h, warm, n) = (1e-3, 2000, 20000);
    let mut t = 0.0;
    let mut step = |i: &mut Instance<M>, k: usize| {
        let load = loads.0 + (loads.1 - loads.0) * ((k as f64) * h / 20.0).min(1.0);
        assert_eq!(i.set(VarType::Real, &[load_vr], &[load]), Status::Ok);
        assert_eq!(i.do_step(t, h), Status::Ok);
        assert_eq!(i.get(VarType::Real, &outputs, &mut out), Status::Ok);
        t = (k + 1) as f64 * h;
    };
    for k in 0..warm {
        step(&mut i, k);
    }
    let t0 = Instant::now();
    let count = alloc_count::count_allocations(|| {
        for k in warm..warm + n {
            step(&mut i, k);
        }
    });
    let us = t0.elapsed().as_secs_f64() / n as f64 * 1e6;
    let allocs = count as f64 / n as f64;
    (allocs, us)
}

fn main() {
    let lbft = spool_units::NM_PER_LBFFT;
    println!(
        "{:<18}{:>20}{:>22}",
        "model", "allocations/doStep", "1 ms doStep (Rust)"
    );
    let (a, us) = measure::<SimplifiedDiesel>(PORT.load_torque.0, (700.0 * lbft, 5200.0 * lbft));
    println!("{:<18}{:>20.3}{:>19.2} us", "SimplifiedDiesel", a, us);
    let load = PORT.load_torque.0;
    let (a, us) = measure::<DieselEngine>(load, (700.0 * lbft, 5200.0 * lbft));
    println!("{:<18}{:>20.3}{:>19.2} us", "DieselEngine", a, us);
    let load = PORT.load_torque.0;
    let (a, us) = measure::<GasEngine>(load, (700.0 * lbft, 3000.0 * lbft));
    println!("{:<18}{:>20.3}{:>19.2} us", "GasEngine", a, us);
}
