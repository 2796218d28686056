//! The well a frac stage pumps into (an addition; the dissertation's pumps
//! discharge into a constant pressure): it takes fluid once the wellhead
//! pressure exceeds the formation's closure pressure (surface-equivalent)
//! and the friction of the casing and the perforations grows with the
//! square of the rate:
//!
//! p - p_well = k Q |Q|, so Q = sign(p - p_well) sqrt(|p - p_well| / k).
//!
//! Below a small pressure difference (the blend pressure) the square root
//! is replaced by the odd cubic that is laminar (linear) at zero flow and
//! meets the square root with its slope: dQ/dp stays finite through zero
//! flow, so the integrator's Jacobian does. Below p_well the formation
//! pushes fluid back (Q < 0).
//!
//! Ports: wellhead gauge pressure (Pa) in, flow into the well (m^3/s) out.

/// The well's flow law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Well {
    /// p_well, the wellhead pressure at which the well takes no flow, Pa gauge.
    pub pressure: f64,
    /// k, the friction pressure per squared rate, Pa / (m^3/s)^2; > 0.
    pub friction_coefficient: f64,
    /// dp_b: |p - p_well| below which the law is the laminar blend, Pa; > 0.
    pub blend_pressure: f64,
}

impl Well {
    /// Q_b = sqrt(dp_b / k), the flow where the blend meets the square root.
    fn blend_flow(&self) -> f64 {
        (self.blend_pressure / self.friction_coefficient).sqrt()
    }

    /// Flow into the well at wellhead pressure `p`, m^3/s: the square root
    /// above the blend pressure; below it Q = Q_b x (5 - x^2) / 4 with
    /// x = (p - p_well) / dp_b, which matches Q and dQ/dp at |x| = 1.
    pub fn flow(&self, p: f64) -> f64 {
        let dp = p - self.pressure;
        if dp.abs() >= self.blend_pressure {
            dp.signum() * (dp.abs() / self.friction_coefficient).sqrt()
        } else {
            let x = dp / self.blend_pressure;
            self.blend_flow() * x * (5.0 - x * x) / 4.0
        }
    }

    /// dQ/dp at `p`, m^3/(s Pa): finite everywhere (5/4 Q_b / dp_b at zero
    /// flow); with the volume's capacitance C it sets the time constant
    /// C / (dQ/dp) of the pressure.
    pub fn flow_slope(&self, p: f64) -> f64 {
        let dp = (p - self.pressure).abs();
        if dp >= self.blend_pressure {
            0.5 / (self.friction_coefficient * dp).sqrt()
        } else {
            let x = dp / self.blend_pressure;
            self.blend_flow() / self.blend_pressure * (5.0 - 3.0 * x * x) / 4.0
        }
    }

    /// The wellhead pressure at which the well takes `q`, Pa: the inverse of
    /// [`Self::flow`] in closed form (the blend's cubic by its
    /// trigonometric root), for the steady start.
    pub fn pressure_at(&self, q: f64) -> f64 {
        let qb = self.blend_flow();
        let dp = if q.abs() >= qb {
            self.friction_coefficient * q * q.abs()
        } else {
            // x^3 - 5 x + 4 s = 0 with s = q / Q_b in (-1, 1): the root in
            // (-1, 1) (the cubic is odd, the root too)
            let s = q.abs() / qb;
            let r = 2.0 * (5.0f64 / 3.0).sqrt();
            let phase = (-1.2 * 0.6f64.sqrt() * s).acos() / 3.0 - 2.0 * std::f64::consts::FRAC_PI_3;
            q.signum() * self.blend_pressure * (r * phase.cos()).min(1.0)
        };
        self.pressure + dp
    }

    /// The friction pressure k Q |Q| at flow `q`, Pa: the pressure above
    /// p_well the rate costs (negative while the well flows back).
    pub fn friction_pressure(&self, q: f64) -> f64 {
        self.friction_coefficient * q * q.abs()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const WELL: Well = Well {
        pressure: 4.8e7,
        friction_coefficient: 4.9e8,
        blend_pressure: 7.0e4,
    };

    #[test]
    fn the_flow_is_continuous_with_its_slope_where_the_blend_meets_the_square_root() {
        let dp = WELL.blend_pressure;
        for sign in [1.0, -1.0] {
            let edge = WELL.pressure + sign * dp;
            let (below, above) = (edge - sign * 1e-6, edge + sign * 1e-6);
            let q = (WELL.flow(below), WELL.flow(above));
            assert!((q.0 - q.1).abs() < 1e-8 * q.1.abs(), "{q:?}");
            let s = (WELL.flow_slope(below), WELL.flow_slope(above));
            assert!((s.0 - s.1).abs() < 1e-6 * s.1, "{s:?}");
            // the analytic slope is the flow's derivative
            let h = 1.0;
            let fd = (WELL.flow(edge + 3.0 * h) - WELL.flow(edge + h)) / (2.0 * h);
            assert!((fd - WELL.flow_slope(edge + 2.0 * h)).abs() < 1e-6 * s.1);
        }
        assert_eq!(WELL.flow(WELL.pressure), 0.0);
        assert!(WELL.flow_slope(WELL.pressure).is_finite());
    }

    #[test]
    fn the_steady_pressure_inverts_the_flow_law_both_ways_and_in_the_blend() {
        let qb = WELL.blend_flow();
        for q in [
            0.0,
            0.3 * qb,
            -0.7 * qb,
            0.999 * qb,
            qb,
            2.0 * qb,
            0.26,
            -0.05,
        ] {
            let p = WELL.pressure_at(q);
            assert!((WELL.flow(p) - q).abs() < 1e-12 * qb.max(q.abs()), "q {q}");
        }
        let q = 0.26;
        let p = WELL.pressure_at(q);
        assert!((p - WELL.pressure - WELL.friction_pressure(q)).abs() < 1e-9 * p);
        assert!(WELL.friction_pressure(-q) < 0.0);
    }
}
