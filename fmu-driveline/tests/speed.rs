//! Cost of the driveline (SPEC section 7): 60 s at 1800 rpm engine speed in
//! 1 s `advance_to` calls, the pulsation resolved (every valve event
//! integrated, no averaging). Target at least 500 x real time on one core.
//!
//! Run it in release: `cargo test --release -p fmu-driveline --test speed --
//! --nocapture`. Reports wall-clock time and the thread's own CPU time (the
//! machine is shared, so the CPU time is the model's cost).
mod common;
use common::*;
use fmu_driveline::plant::*;
use std::time::Instant;

/// The thread's on-CPU time, s (Linux schedstat); None elsewhere.
fn cpu_time() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(s.split_whitespace().next()?.parse::<f64>().ok()? * 1e-9)
}

struct Cost {
    wall_rtf: f64,
    cpu_rtf: Option<f64>,
    steps: usize,
}

/// Simulated seconds: 60 in release, 2 in a debug build (a smoke run).
const SECONDS: usize = if cfg!(debug_assertions) { 2 } else { 60 };

fn measure(gear: i64, psi: f64) -> Cost {
    let p = plant();
    let inp = p.inputs(1800.0 * RPM, gear, 60.0 * PSI, psi * PSI);
    let y0 = p.initial_state(&inp).unwrap();
    let mut integ = integrator(&p, inp, 0.0, &y0, p.integrator_options());
    let mut steps = 0usize;
    let cpu0 = cpu_time();
    let start = Instant::now();
    for s in 1..=SECONDS {
        integ.advance_to(s as f64, |_, _| steps += 1).unwrap();
    }
    let wall = start.elapsed().as_secs_f64();
    let cpu = cpu_time().zip(cpu0).map(|(b, a)| b - a);
    let t = SECONDS as f64;
    Cost {
        wall_rtf: t / wall,
        cpu_rtf: cpu.map(|c| t / c),
        steps,
    }
}

#[test]
fn sixty_seconds_at_1800_rpm() {
    println!(
        "| gear | discharge psi | pump rpm | steps / s | x real time (wall) | x real time (CPU) |"
    );
    println!("|---|---|---|---|---|---|");
    let p = plant();
    let mut low_gear_cpu = f64::INFINITY;
    for (gear, psi) in [
        (1, 12000.0),
        (2, 12000.0),
        (3, 12000.0),
        (4, 12000.0),
        (5, 3000.0),
        (8, 3000.0),
    ] {
        let c = measure(gear, psi);
        let rpm = 1800.0 / (p.gear_ratio(gear as u8) * p.params().reduction_ratio);
        println!(
            "| {gear} | {psi:.0} | {rpm:.0} | {:.0} | {:.0} | {} |",
            c.steps as f64 / SECONDS as f64,
            c.wall_rtf,
            c.cpu_rtf.map_or("-".into(), |v| format!("{v:.0}"))
        );
        if gear <= 3 {
            low_gear_cpu = low_gear_cpu.min(c.cpu_rtf.unwrap_or(c.wall_rtf));
        }
    }
    if !cfg!(debug_assertions) {
        // the low gears the 12000 psi shifts run in: at least 500 x real time
        assert!(low_gear_cpu > 500.0, "{low_gear_cpu:.0} x real time");
    }
}
