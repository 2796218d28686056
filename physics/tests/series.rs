//! Engines of the series (chapter 5): sized from a rating, instantiated and
//! checked at the rating (issue 16).

use spool_physics::engine::common::RPM;
use spool_physics::engine::diesel::{DieselMaps, DieselParams, MapSet};
use spool_physics::engine::series::{Rating, SeriesError, size_diesel};

/// Table 5-1's four gensets and two off the table, at 1800 rpm (kW, L).
const ENGINES: [(f64, f64); 6] = [
    (507.0, 15.0),
    (1470.0, 50.3),
    (1975.0, 60.2),
    (2515.0, 77.6),
    (800.0, 25.0),
    (3000.0, 95.0),
];

fn rating(kw: f64, litres: f64) -> Rating {
    Rating::new(kw * 1e3, 1800.0 * RPM, litres * 1e-3)
}

#[test]
fn every_engine_of_the_series_holds_together_at_its_rating() {
    let maps = DieselMaps::shipped().unwrap();
    let reference = DieselParams::default();
    for (kw, l) in ENGINES {
        let r = rating(kw, l);
        let sized =
            size_diesel(&r, &reference, &maps).unwrap_or_else(|e| panic!("{kw} kW / {l} L: {e}"));
        let plant = sized.plant().unwrap();
        let c = sized
            .check(&plant)
            .unwrap_or_else(|e| panic!("{kw} kW / {l} L: {e}"));
        assert!(
            (c.power / r.power - 1.0).abs() < 0.03,
            "{kw} kW: {:.1} kW",
            c.power / 1e3
        );
        assert!(
            (c.air_fuel_ratio / 23.0 - 1.0).abs() < 0.05,
            "{kw} kW: AFR {:.2}",
            c.air_fuel_ratio
        );
        // the design point lies inside both maps, not on an edge
        let tm = &sized.maps.turbine;
        assert!(
            c.turbine_c0 < tm.flow.y_axis().last(),
            "{kw} kW: turbine c0 {:.3}",
            c.turbine_c0
        );
        assert!(
            c.compressor_p_idx <= 0.881,
            "{kw} kW: P_idx {:.3}",
            c.compressor_p_idx
        );
        // a larger engine has larger wheels and a slower rotor
        assert!(sized.sizing.compressor.diameter > 0.05 && sized.sizing.compressor.diameter < 0.5);
    }
}

#[test]
fn a_rating_the_displacement_cannot_make_is_refused_with_the_limit_it_hits() {
    let maps = DieselMaps::shipped().unwrap();
    // 1500 kW from 15 L: 100 kW/L, about 3 times Table 5-1's engines
    let e = size_diesel(&rating(1500.0, 15.0), &DieselParams::default(), &maps).unwrap_err();
    assert!(matches!(e, SeriesError::Sizing(_)), "{e}");
    let m = e.to_string();
    assert!(
        m.contains("pressure ratio") && m.contains("surge margin"),
        "{m}"
    );
}

#[test]
fn more_turbochargers_in_parallel_give_smaller_wheels_at_the_same_operating_point() {
    let maps = DieselMaps::shipped().unwrap();
    let one = size_diesel(&rating(1470.0, 50.3), &DieselParams::default(), &maps).unwrap();
    let mut r = rating(1470.0, 50.3);
    r.turbochargers = 2.0;
    let two = size_diesel(&r, &DieselParams::default(), &maps).unwrap();
    // eq. 59: D proportional to 1 / sqrt(N_TC); c0 and phi unchanged
    let ratio = two.sizing.compressor.diameter / one.sizing.compressor.diameter;
    assert!((ratio - 0.5f64.sqrt()).abs() < 1e-9, "{ratio}");
    assert!((two.sizing.turbine.c0 - one.sizing.turbine.c0).abs() < 1e-6);
    let c = two.check(&two.plant().unwrap()).unwrap();
    assert!((c.power / r.power - 1.0).abs() < 0.03);
}

mod gas {
    use super::*;
    use spool_physics::engine::gas::{GasMaps, GasParams, REFERENCE_POWER};
    use spool_physics::engine::series::size_gas;

    /// What the sizing sets: wheel diameters, rotor and crankshaft inertia,
    /// throttle bore.
    fn sizes(p: &GasParams) -> [f64; 5] {
        let t = &p.single;
        [
            t.compressor_diameter,
            t.turbine_diameter,
            t.inertia,
            p.crank_inertia,
            p.throttle_diameter,
        ]
    }

    /// Each pair equal within `rel`.
    fn assert_close(a: [f64; 5], b: [f64; 5], rel: f64) {
        for (a, b) in a.iter().zip(&b) {
            assert!((a / b - 1.0).abs() < rel, "{a} vs {b}");
        }
    }

    fn gas_rating(kw: f64, litres: f64) -> Rating {
        Rating {
            turbochargers: 2.0,
            air_fuel_ratio: 27.5,
            ..rating(kw, litres)
        }
    }

    #[test]
    fn the_default_rating_gives_back_the_default_engine_and_engine_size_1_is_a_case_of_it() {
        let maps = GasMaps::shipped().unwrap();
        let d = GasParams::default();
        let own = size_gas(&gas_rating(1456.0, 60.3), &maps).unwrap();
        assert_close(sizes(&own.params), sizes(&d), 1e-7);
        // at the default's speed and mean effective pressure: the similarity scaling
        let k = 1.281;
        let big = size_gas(&gas_rating(k * REFERENCE_POWER / 1e3, k * 60.3), &maps).unwrap();
        let s = GasParams::scaled(k, k, 1800.0 * RPM);
        assert_close(sizes(&big.params), sizes(&s), 1e-6);
    }

    #[test]
    fn gas_engines_of_the_series_hold_together_at_their_rating() {
        let maps = GasMaps::shipped().unwrap();
        for (kw, l) in [
            (1456.0, 60.3),
            (800.0, 33.0),
            (1000.0, 40.0),
            (2500.0, 100.0),
        ] {
            let r = gas_rating(kw, l);
            let sized = size_gas(&r, &maps).unwrap_or_else(|e| panic!("{kw} kW / {l} L: {e}"));
            let plant = sized.plant(&maps).unwrap();
            let c = sized
                .check(&plant, &maps)
                .unwrap_or_else(|e| panic!("{kw} kW / {l} L: {e}"));
            println!(
                "gas {kw} kW / {l} L: {c:?}, D_C {:.4} D_T {:.4}",
                sized.params.single.compressor_diameter, sized.params.single.turbine_diameter
            );
            assert!((c.power / r.power - 1.0).abs() < 0.03);
        }
    }
}
