//! One sampler of random operating conditions and one steady-state probe, shared by
//! every study.
//!
//! **Sampler** (model.md §9): φ uniform in [0, tilt_max], λ uniform in
//! [λ_min, λ_max], ωs uniform in [spin_min, spin_max], ω_cx and ω_cy uniform in
//! ±rate_max, drawn in that order per condition from one `ChaCha12Rng` of the seed,
//! each as lo + (hi − lo)·u with u = `random::<f64>()`; φx = φ cos λ, φy = φ sin λ.
//!
//! **Probe**: at one condition the sensor-mode steady state of the unit's *true*
//! parameters (model.md §6), then the networks (Eq. 28) on that telemetry and the
//! linearized Eq. (14) with the *design* values.
use crate::error::{ensure_condition, Context as _, Result};
use gyrowheel_dynamics::linear::rates_from_currents;
use gyrowheel_dynamics::steady::{steady_state_with, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::model::PaperModel;
use gyrowheel_estimator::{PaperEstimator, Telemetry};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha12Rng;
use serde::{Deserialize, Serialize};

/// Where random conditions are drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sampling {
    /// Largest tilt φ drawn, degrees (for people; converted to rad when drawn).
    pub tilt_max_deg: f64,
    /// Smallest tilt direction λ drawn, degrees.
    pub lambda_min_deg: f64,
    /// Largest tilt direction λ drawn, degrees.
    pub lambda_max_deg: f64,
    /// Smallest spin rate ωs drawn, rad/s.
    pub spin_min: f64,
    /// Largest spin rate ωs drawn, rad/s.
    pub spin_max: f64,
    /// Largest |ω_cx|, |ω_cy| drawn, rad/s (each uniform in ±`rate_max`).
    pub rate_max: f64,
    /// How the conditions are drawn from the seed, for people (the stream and the order).
    pub rng: String,
}

const RNG_DOC: &str = "ChaCha12Rng::seed_from_u64(seed); per condition, in order: φ, λ, ωs, ω_cx, ω_cy, each lo + (hi − lo)·u, u = random::<f64>()";

impl Sampling {
    /// The unit's whole envelope in the trained quadrant λ ∈ [0°, 90°].
    pub fn of_unit(unit: &Unit, rate_max: f64) -> Sampling {
        Sampling {
            tilt_max_deg: unit.envelope.tilt_max().to_degrees(),
            lambda_min_deg: 0.0,
            lambda_max_deg: 90.0,
            spin_min: unit.envelope.spin_min,
            spin_max: unit.envelope.spin_max,
            rate_max,
            rng: RNG_DOC.into(),
        }
    }

    /// The model's trained envelope within the unit's.
    pub fn of_model(model: &PaperModel, unit: &Unit, rate_max: f64) -> Result<Sampling> {
        let e = model.envelope;
        let tilt_max = e.tilt_max.min(unit.envelope.tilt_max());
        let spin_min = e.spin_min.max(unit.envelope.spin_min);
        let spin_max = e.spin_max.min(unit.envelope.spin_max);
        ensure_condition!(
            tilt_max > 0.0,
            "the model's tilt range and the unit's do not overlap"
        );
        ensure_condition!(
            spin_max > spin_min,
            "the model's spin range [{}, {}] and the unit's [{}, {}] do not overlap",
            e.spin_min,
            e.spin_max,
            unit.envelope.spin_min,
            unit.envelope.spin_max
        );
        Ok(Sampling {
            tilt_max_deg: tilt_max.to_degrees(),
            lambda_min_deg: e.lambda_min.to_degrees(),
            lambda_max_deg: e.lambda_max.to_degrees(),
            spin_min,
            spin_max,
            rate_max,
            rng: RNG_DOC.into(),
        })
    }

    /// Draws `n` conditions serially from one ChaCha12 stream of `seed`.
    ///
    /// ```
    /// use gyrowheel_dynamics::Unit;
    /// use gyrowheel_studies::kit::sampling::Sampling;
    /// let unit = Unit::design();
    /// let s = Sampling::of_unit(&unit, 0.05);
    /// let a = s.draw(100, 7);
    /// assert_eq!(a, s.draw(100, 7), "a seed fixes the draw");
    /// assert_ne!(a, s.draw(100, 8));
    /// for c in &a {
    ///     assert!(c.phi <= unit.envelope.tilt_max() && (0.0..=std::f64::consts::FRAC_PI_2).contains(&c.lambda));
    ///     assert!((c.phi_x.hypot(c.phi_y) - c.phi).abs() < 1e-15);
    ///     assert!(c.w_x.abs() <= 0.05 && c.w_y.abs() <= 0.05);
    /// }
    /// ```
    pub fn draw(&self, n: usize, seed: u64) -> Vec<Sample> {
        let mut rng = ChaCha12Rng::seed_from_u64(seed);
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.random::<f64>();
        (0..n)
            .map(|_| {
                let phi = u(0.0, self.tilt_max_deg.to_radians());
                let lambda = u(
                    self.lambda_min_deg.to_radians(),
                    self.lambda_max_deg.to_radians(),
                );
                let omega_s = u(self.spin_min, self.spin_max);
                let w_x = u(-self.rate_max, self.rate_max);
                let w_y = u(-self.rate_max, self.rate_max);
                Sample {
                    phi,
                    lambda,
                    phi_x: phi * lambda.cos(),
                    phi_y: phi * lambda.sin(),
                    omega_s,
                    w_x,
                    w_y,
                }
            })
            .collect()
    }
}

/// One random operating condition with its two rates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Tilt magnitude φ (model.md §4), rad.
    pub phi: f64,
    /// Tilt direction λ, rad.
    pub lambda: f64,
    /// Tilt φx = φ cos λ, rad.
    pub phi_x: f64,
    /// Tilt φy = φ sin λ, rad.
    pub phi_y: f64,
    /// Spin rate ωs, rad/s.
    pub omega_s: f64,
    /// The rate ω_cx drawn, rad/s (applied by a [`Run::X`] or [`Run::Xy`] run).
    pub w_x: f64,
    /// The rate ω_cy drawn, rad/s (applied by a [`Run::Y`] or [`Run::Xy`] run).
    pub w_y: f64,
}

/// Which rates are applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Run {
    /// ω_cx alone.
    X,
    /// ω_cy alone.
    Y,
    /// Both at once.
    Xy,
}

impl Run {
    /// `x`, `y` or `xy`.
    pub fn name(self) -> &'static str {
        match self {
            Run::X => "x",
            Run::Y => "y",
            Run::Xy => "xy",
        }
    }

    /// The rates (ω_cx, ω_cy) this run applies at a sample.
    pub fn rates(self, s: &Sample) -> (f64, f64) {
        match self {
            Run::X => (s.w_x, 0.0),
            Run::Y => (0.0, s.w_y),
            Run::Xy => (s.w_x, s.w_y),
        }
    }
}

/// The telemetry and the estimates of one probe.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunOut {
    /// The applied rate ω_cx, rad/s.
    pub omega_cx: f64,
    /// The applied rate ω_cy, rad/s.
    pub omega_cy: f64,
    /// The steady mean coil current i_x (model.md §6), A.
    pub i_x: f64,
    /// The steady mean coil current i_y, A.
    pub i_y: f64,
    /// The networks' estimate (NaN without networks).
    pub net: (f64, f64),
    /// Whether the networks' inputs were inside the envelope they were trained over.
    pub in_envelope: bool,
    /// Eq. (14) with design values.
    pub eq14: (f64, f64),
}

impl RunOut {
    /// The networks' error (ω̂_x − ω_cx, ω̂_y − ω_cy), rad/s.
    pub fn net_err(&self) -> (f64, f64) {
        (self.net.0 - self.omega_cx, self.net.1 - self.omega_cy)
    }
    /// Eq. (14)'s error (ω̂_x − ω_cx, ω̂_y − ω_cy), rad/s.
    pub fn eq14_err(&self) -> (f64, f64) {
        (self.eq14.0 - self.omega_cx, self.eq14.1 - self.omega_cy)
    }
}

/// One operating point with the rates applied.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Tilt φx, rad.
    pub phi_x: f64,
    /// Tilt φy, rad.
    pub phi_y: f64,
    /// Spin rate ωs, rad/s.
    pub omega_s: f64,
    /// Applied rate ω_cx, rad/s.
    pub omega_cx: f64,
    /// Applied rate ω_cy, rad/s.
    pub omega_cy: f64,
}

impl Point {
    /// The point of `run` at sample `s`.
    pub fn of(s: &Sample, run: Run) -> Point {
        let (omega_cx, omega_cy) = run.rates(s);
        Point {
            phi_x: s.phi_x,
            phi_y: s.phi_y,
            omega_s: s.omega_s,
            omega_cx,
            omega_cy,
        }
    }
}

/// The probe: the unit's true steady state at `p` (`points` quadrature points per
/// spin period), the networks' estimate (when given) and Eq. (14).
///
/// Without networks, only the linearized Eq. (14) reads the true steady currents:
///
/// ```
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_dynamics::steady::DEFAULT_POINTS;
/// use gyrowheel_studies::kit::sampling::{probe, Point};
/// let unit = Unit::design();
/// let p = Point { phi_x: 0.0, phi_y: 0.0, omega_s: 157.08, omega_cx: 0.01, omega_cy: 0.0 };
/// let o = probe(&unit, None, &p, DEFAULT_POINTS).unwrap();
/// assert!(o.net.0.is_nan());
/// // Untilted, the design's linear map is close: Eq. (14)'s error is a small part of ω.
/// assert!(o.eq14_err().0.abs() < 1e-3 * 0.01, "{:?}", o.eq14_err());
/// ```
pub fn probe(
    unit: &Unit,
    est: Option<&PaperEstimator>,
    p: &Point,
    points: usize,
) -> Result<RunOut> {
    let cond = Condition {
        phi_x: p.phi_x,
        phi_y: p.phi_y,
        omega_s: p.omega_s,
        omega_c: Vector3::new(p.omega_cx, p.omega_cy, 0.0),
    };
    let ss = steady_state_with(&unit.truth, &cond, points).with_context(|| {
        format!(
            "steady state at φx = {}, φy = {}, ωs = {}",
            p.phi_x, p.phi_y, p.omega_s
        )
    })?;
    let (net, in_envelope) = match est {
        Some(est) => {
            let r = est.estimate(&Telemetry {
                phi_x: p.phi_x,
                phi_y: p.phi_y,
                omega_s: p.omega_s,
                i_x: ss.i_x,
                i_y: ss.i_y,
            });
            ((r.omega_cx, r.omega_cy), r.in_envelope)
        }
        None => ((f64::NAN, f64::NAN), true),
    };
    let eq14 = rates_from_currents(&unit.design, p.phi_x, p.phi_y, p.omega_s, ss.i_x, ss.i_y);
    Ok(RunOut {
        omega_cx: p.omega_cx,
        omega_cy: p.omega_cy,
        i_x: ss.i_x,
        i_y: ss.i_y,
        net,
        in_envelope,
        eq14,
    })
}

/// The single-axis errors of the networks and of Eq. (14) at `conds`: for each
/// condition the x run (error of ω_cx) then the y run (error of ω_cy).
pub fn single_axis_errors(
    unit: &Unit,
    est: Option<&PaperEstimator>,
    conds: &[Sample],
    points: usize,
) -> Result<(Vec<f64>, Vec<f64>, usize)> {
    let (mut en, mut e14, mut out) = (Vec::new(), Vec::new(), 0usize);
    for c in conds {
        for run in [Run::X, Run::Y] {
            let o = probe(unit, est, &Point::of(c, run), points)?;
            out += usize::from(!o.in_envelope);
            let (n, l) = (o.net_err(), o.eq14_err());
            if run == Run::X {
                en.push(n.0);
                e14.push(l.0);
            } else {
                en.push(n.1);
                e14.push(l.1);
            }
        }
    }
    Ok((en, e14, out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_reproducible_and_inside_the_domain() {
        let u = Unit::design();
        let s = Sampling::of_unit(&u, 0.05);
        let a = s.draw(200, 7);
        assert_eq!(a, s.draw(200, 7));
        assert_ne!(a, s.draw(200, 8));
        for c in &a {
            assert!(c.phi >= 0.0 && c.phi <= u.envelope.tilt_max());
            assert!((0.0..=std::f64::consts::FRAC_PI_2).contains(&c.lambda));
            assert!(c.omega_s >= u.envelope.spin_min && c.omega_s <= u.envelope.spin_max);
            assert!(c.w_x.abs() <= 0.05 && c.w_y.abs() <= 0.05);
        }
    }

    #[test]
    fn probe_without_networks_gives_eq14_and_nan_networks() {
        let u = Unit::design();
        let p = Point {
            phi_x: 0.01,
            phi_y: 0.02,
            omega_s: 160.0,
            omega_cx: 0.01,
            omega_cy: 0.0,
        };
        let o = probe(&u, None, &p, 64).unwrap();
        assert!(o.net.0.is_nan());
        // Eq. (14) is first order: at 1.3° it reads the rate to better than 1e-3 rad/s.
        assert!((o.eq14.0 - 0.01).abs() < 1e-3, "{:?}", o.eq14);
    }
}
