//! Each of the five pump chambers' peak pressure over a crank revolution, at
//! gears 3 and 8 and 3000 and 12000 psi, against the model as it was before
//! its solver was made faster (the driveline-speed issue: the pulsation stays
//! resolved, the peaks within 0.5 %).
#[path = "driveline_common/mod.rs"]
mod common;
use common::*;
use spool_physics::driveline::plant::*;
use std::f64::consts::TAU;

const ENGINE: f64 = 1800.0 * RPM;
const SUCTION: f64 = 60.0 * PSI;
/// Sampling interval of the chamber pressures, s.
const SAMPLE: f64 = 1e-4;

/// Peak pressure of each chamber, Pa gauge, over the last whole crank
/// revolution of a 3 s run from the periodic steady start (engine held at
/// 1800 rpm, converter locked, suction 60 psi), sampled every 0.1 ms.
fn chamber_peaks(gear: i64, psi: f64) -> [f64; CYLINDERS] {
    let p = plant();
    let inp = p.inputs(ENGINE, gear, SUCTION, psi * PSI);
    let (y0, chambers) = p.initial_state(&inp).unwrap_or_else(|e| panic!("{e}"));
    let mut integ = integrator(&p, inp, chambers, 0.0, &y0, p.integrator_options());
    let revolution = TAU * p.gear_ratio(gear as u8) * p.params().reduction_ratio / ENGINE;
    let (t_end, n) = (3.0, (revolution / SAMPLE).ceil() as usize);
    run_to(&mut integ, t_end - n as f64 * SAMPLE, |_, _| {});
    let mut peaks = [f64::NEG_INFINITY; CYLINDERS];
    for k in (0..n).rev() {
        let t = t_end - k as f64 * SAMPLE;
        run_to(&mut integ, t, |_, _| {});
        let o = integ.system().outputs(t, integ.state());
        for (peak, p) in peaks.iter_mut().zip(o.chamber_pressure) {
            *peak = peak.max(p);
        }
    }
    peaks
}

/// Recorded from the model at commit ee53667 (before the driveline-speed
/// change) by this test's own `chamber_peaks`, printed with `cargo test -p
/// spool-physics --test driveline_chamber_peaks -- --nocapture`: (gear, psi,
/// peak of chambers 1..5 in Pa gauge).
const RECORDED: [(i64, f64, [f64; CYLINDERS]); 4] = [
    (
        3,
        3000.0,
        [
            20839459.719778907,
            20839459.722500745,
            20839459.737165358,
            20839460.15393661,
            20839459.713828266,
        ],
    ),
    (
        3,
        12000.0,
        [
            82895252.48066421,
            82895252.46073392,
            82895252.48168603,
            82895252.58507363,
            82895252.48071595,
        ],
    ),
    (
        8,
        3000.0,
        [
            20935624.042809688,
            20935618.44652823,
            20935604.459837202,
            20935618.919924613,
            20935623.129287288,
        ],
    ),
    (
        8,
        12000.0,
        [
            82988990.44896336,
            82988985.81451589,
            82988967.14447688,
            82988978.17145073,
            82988986.08668867,
        ],
    ),
];

#[test]
fn each_chamber_peaks_where_it_did() {
    let now = RECORDED.map(|(gear, psi, _)| chamber_peaks(gear, psi));
    for ((gear, psi, _), now) in RECORDED.iter().zip(&now) {
        println!("({gear}, {psi:.1}, {now:?}),");
    }
    for ((gear, psi, recorded), now) in RECORDED.into_iter().zip(now) {
        for (i, (a, b)) in now.iter().zip(recorded).enumerate() {
            let what = format!(
                "gear {gear}, {psi} psi, chamber {}: {a} Pa against {b} Pa recorded",
                i + 1
            );
            assert!((a - b).abs() <= 0.005 * b, "{what}");
            // the peak's rise above the discharge pressure (the discharge valve's drop at the
            // peak flow, 150-300 kPa) within 2 %: the 0.5 % of the peak is more than it
            let over = |p: f64| p - psi * PSI;
            assert!((over(*a) - over(b)).abs() <= 0.02 * over(b), "{what}");
        }
    }
}
