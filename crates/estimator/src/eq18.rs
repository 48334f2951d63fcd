//! Eq. (18) of the paper, in one place: the rates from the mean coil currents and the
//! four coefficients of Eq. (26),
//!
//! ω_cx = −k_ty·i_y − δ_rex,  ω_cy = k_tx·i_x − δ_rey.
//!
//! The networks of Eq. (28) give the coefficients at the telemetry's operating point;
//! a rate-table fit of Eq. (20) gives them at one condition.
use crate::compiled::Coefficients;

impl Coefficients {
    /// Eq. (18): (ω_cx, ω_cy) in rad/s from the mean coil currents (A).
    #[inline(always)]
    pub fn rates(&self, i_x: f64, i_y: f64) -> (f64, f64) {
        (
            -(self.k_ty * i_y) - self.delta_rex,
            self.k_tx * i_x - self.delta_rey,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq18_signs_and_gains() {
        let c = Coefficients {
            delta_rex: 1e-3,
            delta_rey: -2e-3,
            k_tx: 0.5,
            k_ty: 0.25,
        };
        let (wx, wy) = c.rates(0.1, 0.2);
        assert_eq!(wx, -(0.25 * 0.2) - 1e-3);
        assert_eq!(wy, 0.5 * 0.1 + 2e-3);
    }
}
