//! Locking torque converter with lagged torque transfer (dissertation section
//! 4.1.1, equations 34 to 40, Table 4-1, Figures 4-2 to 4-6; after the
//! SimDriveline torque converter [37]).
//!
//! Ports: impeller speed omega_I (imposed by the engine), rad/s; turbine speed
//! omega_T (a state: the turbine inertia is inside this component), rad/s; the
//! load torque the turbine drives (the transmission input torque), N.m; the
//! lock signal. The impeller inertia is upstream (the engine's crankshaft).
//!
//! Unlocked (eqs. 34-38):
//!
//!   k1 dR_t/dt = R_t* - R_t,          R_t* = f(R_omega),  R_omega = omega_T / omega_I
//!   tau_I = omega_I^2 / K(R_omega)^2,  tau_T = R_t tau_I,
//!   I_T domega_T/dt = tau_T - tau_load.
//!
//! Locked (eqs. 39-40): R_t* = 1 and k2 domega_T/dt = omega_I - omega_T. The
//! turbine torque is then whatever makes the turbine follow,
//! tau_T = I_T domega_T/dt + tau_load, and the impeller torque follows from the
//! definition of the torque ratio, tau_I = tau_T / R_t (so it reaches the load
//! torque as R_t rolls to 1, Figures 4-5 and 4-6).
//!
//! The lookup is tabulated in SI as the torque coefficient C(R_omega) =
//! 1 / K_SI^2, N.m s^2/rad^2, so that tau_I = C omega_I |omega_I| is continuous
//! through coupling: C(1) = 0 (no torque without slip, where K is infinite).
//! K in Table 4-1 is rpm / sqrt(lb-ft): K_SI = K / 11.12 (modeling notes).
//! Overrun (R_omega > 1, the turbine driving the impeller) mirrors the curve,
//! C(R) = -C(2 - R), with the torque ratio held at its R = 1 value (Project
//! Chrono's ChShaftsTorqueConverter mirrors the same way); a reversed turbine
//! (R_omega < 0) reads the stall values.

use spool_numerics::table::Table1D;

pub use spool_units::{NM_PER_LBFFT as LBFT, RAD_S_PER_RPM as RPM};

/// Converts a capacity factor K in rpm / sqrt(lb-ft) to the SI torque
/// coefficient 1 / K_SI^2 in N.m / (rad/s)^2: tau = (n / K)^2 lb-ft.
pub fn torque_coefficient_si(k_rpm_per_sqrt_lbft: f64) -> f64 {
    LBFT / (RPM * RPM) / (k_rpm_per_sqrt_lbft * k_rpm_per_sqrt_lbft)
}

/// The converter at one state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ConverterFlow {
    /// R_omega = omega_T / omega_I (regularised at standstill).
    pub speed_ratio: f64,
    /// Target torque ratio R_t* (eq. 35 or 39).
    pub torque_ratio_target: f64,
    /// Lagged torque ratio R_t in use (the state, kept in [0.05, 10]).
    pub torque_ratio: f64,
    /// Torque the converter takes from the impeller shaft, N.m (eq. 37; locked:
    /// tau_T / R_t).
    pub impeller_torque: f64,
    /// Torque on the turbine from fluid and clutch, N.m (R_t tau_I).
    pub turbine_torque: f64,
    /// domega_T/dt, rad/s^2 (eq. 38 or 40).
    pub turbine_acceleration: f64,
    /// dR_t/dt, 1/s (eq. 34).
    pub torque_ratio_rate: f64,
}

/// A locking torque converter.
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueConverter {
    /// R_t*(R_omega) on [0, 1].
    pub torque_ratio: Table1D,
    /// C(R_omega) = 1 / K_SI^2 on [0, 1], N.m s^2/rad^2, C(1) = 0.
    pub torque_coefficient: Table1D,
    /// Turbine inertia I_T, kg m^2.
    pub turbine_inertia: f64,
    /// Torque-ratio lag time constant k1, s (eq. 34).
    pub ratio_time_constant: f64,
    /// Clutch slip time constant k2, s (eq. 40).
    pub clutch_time_constant: f64,
    /// Impeller speed below which R_omega is regularised, rad/s:
    /// R_omega = omega_T omega_I / max(omega_I^2, floor^2) (exact above the
    /// floor; the impeller speed is an input, so the kink is not in the
    /// Jacobian).
    pub speed_floor: f64,
}

impl TorqueConverter {
    /// Builds the converter from Table 4-1-style curves: speed ratios in
    /// [0, 1) strictly increasing from 0, torque ratios, and capacity factors
    /// in rpm / sqrt(lb-ft); R = 1 with zero torque is appended.
    pub fn new(
        speed_ratio: &[f64],
        torque_ratio: &[f64],
        capacity_factor: &[f64],
        turbine_inertia: f64,
        ratio_time_constant: f64,
        clutch_time_constant: f64,
        speed_floor: f64,
    ) -> Result<Self, String> {
        let n = speed_ratio.len();
        if torque_ratio.len() != n || capacity_factor.len() != n {
            return Err(format!(
                "{n} speed ratios, {} torque ratios, {} capacity factors; the lengths must match",
                torque_ratio.len(),
                capacity_factor.len()
            ));
        }
        if n < 2 || speed_ratio[0] != 0.0 || speed_ratio[n - 1] >= 1.0 {
            return Err("speed_ratio must start at 0, end below 1 and have >= 2 points".into());
        }
        if let Some(i) = torque_ratio
            .iter()
            .position(|v| !(v.is_finite() && *v > 0.05 && *v < 10.0))
        {
            return Err(format!(
                "torque_ratio[{i}] = {} must be in (0.05, 10)",
                torque_ratio[i]
            ));
        }
        if let Some(i) = capacity_factor
            .iter()
            .position(|v| !(v.is_finite() && *v > 0.0))
        {
            return Err(format!(
                "capacity_factor[{i}] = {} must be a finite number > 0",
                capacity_factor[i]
            ));
        }
        for (name, v) in [
            ("turbine_inertia", turbine_inertia),
            ("converter_ratio_time_constant", ratio_time_constant),
            ("converter_clutch_time_constant", clutch_time_constant),
            ("converter_speed_floor", speed_floor),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} is {v}, must be a finite number > 0"));
            }
        }
        let mut x = speed_ratio.to_vec();
        x.push(1.0);
        let mut tr = torque_ratio.to_vec();
        // R_t* at coupling: continue the last interval's slope, kept positive
        let slope = (tr[n - 1] - tr[n - 2]) / (x[n - 1] - x[n - 2]);
        tr.push((tr[n - 1] + slope * (1.0 - x[n - 1])).max(0.1));
        let mut c: Vec<f64> = capacity_factor
            .iter()
            .map(|k| torque_coefficient_si(*k))
            .collect();
        c.push(0.0);
        Ok(TorqueConverter {
            torque_ratio: Table1D::new(x.clone(), tr).map_err(|e| format!("torque ratio: {e}"))?,
            torque_coefficient: Table1D::new(x, c).map_err(|e| format!("capacity factor: {e}"))?,
            turbine_inertia,
            ratio_time_constant,
            clutch_time_constant,
            speed_floor,
        })
    }

    /// R_omega = omega_T / omega_I, regularised through omega_I = 0.
    #[inline]
    pub fn speed_ratio(&self, omega_i: f64, omega_t: f64) -> f64 {
        let f = self.speed_floor;
        omega_t * omega_i / (omega_i * omega_i).max(f * f)
    }

    /// R_t*(R_omega), eq. 35 (clamped at the stall value for R < 0, at the
    /// coupling value for R > 1).
    #[inline]
    pub fn torque_ratio_target(&self, speed_ratio: f64) -> f64 {
        self.torque_ratio.eval(speed_ratio)
    }

    /// C(R_omega) = 1 / K^2 in SI (eq. 36), mirrored for overrun.
    #[inline]
    pub fn torque_coefficient(&self, speed_ratio: f64) -> f64 {
        if speed_ratio <= 1.0 {
            self.torque_coefficient.eval(speed_ratio)
        } else {
            -self.torque_coefficient.eval(2.0 - speed_ratio)
        }
    }

    /// Impeller torque unlocked, eq. 37: tau_I = C(R_omega) omega_I |omega_I|.
    #[inline]
    pub fn fluid_impeller_torque(&self, omega_i: f64, speed_ratio: f64) -> f64 {
        self.torque_coefficient(speed_ratio) * omega_i * omega_i.abs()
    }

    /// The converter at impeller speed `omega_i`, turbine speed `omega_t`,
    /// lagged torque ratio `r_t`, turbine load `load_torque` (N.m) and lock
    /// signal `locked`.
    #[inline]
    pub fn evaluate(
        &self,
        omega_i: f64,
        omega_t: f64,
        r_t: f64,
        load_torque: f64,
        locked: bool,
    ) -> ConverterFlow {
        let speed_ratio = self.speed_ratio(omega_i, omega_t);
        let r_t = r_t.clamp(0.05, 10.0);
        let (target, impeller_torque, turbine_torque, turbine_acceleration) = if locked {
            let acc = (omega_i - omega_t) / self.clutch_time_constant; // eq. 40
            let tau_t = self.turbine_inertia * acc + load_torque;
            (1.0, tau_t / r_t, tau_t, acc) // eq. 39
        } else {
            let tau_i = self.fluid_impeller_torque(omega_i, speed_ratio); // eqs. 36-37
            let tau_t = r_t * tau_i;
            let acc = (tau_t - load_torque) / self.turbine_inertia; // eq. 38
            (self.torque_ratio_target(speed_ratio), tau_i, tau_t, acc) // eq. 35
        };
        ConverterFlow {
            speed_ratio,
            torque_ratio_target: target,
            torque_ratio: r_t,
            impeller_torque,
            turbine_torque,
            turbine_acceleration,
            torque_ratio_rate: (target - r_t) / self.ratio_time_constant, // eq. 34
        }
    }

    /// The steady unlocked speed ratio at which the turbine carries
    /// `load_torque` at impeller speed `omega_i` (R_t = R_t*): bisection of
    /// R_t*(R) C(R) omega_I^2 = tau_load on [0, 1]. None when the load exceeds
    /// the stall torque (the turbine stalls) or is not positive.
    pub fn steady_speed_ratio(&self, omega_i: f64, load_torque: f64) -> Option<f64> {
        let f = |r: f64| {
            self.torque_ratio_target(r) * self.fluid_impeller_torque(omega_i, r) - load_torque
        };
        if load_torque.is_nan() || load_torque <= 0.0 || f(0.0) < 0.0 || omega_i <= 0.0 {
            return None;
        }
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(0.5 * (lo + hi))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tc() -> TorqueConverter {
        let c = crate::driveline::equipment::Equipment::shipped().converter;
        TorqueConverter::new(
            &c.speed_ratio,
            &c.torque_ratio,
            &c.capacity_factor,
            1.0,
            0.05,
            0.2,
            1.0,
        )
        .unwrap()
    }

    #[test]
    fn table_4_1_rows_and_si_capacity() {
        let c = tc();
        for (r, tr, k) in [
            (0.0, 1.61, 25.61),
            (0.1, 1.55, 25.29),
            (0.98, 0.941, 59.16),
            (0.99, 0.917, 92.87),
        ] {
            assert!((c.torque_ratio_target(r) - tr).abs() < 1e-12);
            // K = n_rpm / sqrt(tau_lbft)
            let w = 1800.0 * RPM;
            let tau = c.fluid_impeller_torque(w, r) / LBFT;
            assert!((1800.0 / tau.sqrt() - k).abs() < 1e-9);
        }
        // stall at 1800 rpm absorbs about 4900 lb-ft (modeling notes)
        let stall = c.fluid_impeller_torque(1800.0 * RPM, 0.0) / LBFT;
        assert!((stall - 4940.0).abs() < 5.0, "{stall}");
        // K_SI = K / 11.12
        let k_si = 1.0 / torque_coefficient_si(25.61).sqrt();
        assert!((25.61 / k_si - 11.12).abs() < 0.01);
        // no torque at coupling, mirrored beyond
        assert_eq!(c.fluid_impeller_torque(100.0, 1.0), 0.0);
        assert!(c.fluid_impeller_torque(100.0, 1.02) < 0.0);
    }

    #[test]
    fn steady_slip_at_6000_lbft() {
        let c = tc();
        let r = c.steady_speed_ratio(1800.0 * RPM, 6000.0 * LBFT).unwrap();
        assert!(r > 0.4 && r < 0.7, "{r}");
        assert!(c.steady_speed_ratio(1800.0 * RPM, 9000.0 * LBFT).is_none());
    }
}
