//! Telemetry as the sensors report it: the realistic sensor preset, the closed-loop
//! run averaged window by window from what the sensors read ([`simulate_reported`],
//! [`simulate_reported_about`]), the exact Eq. (18)/(20) coefficients at a condition
//! ([`exact_coefficients`]), the exact single-axis inverse ([`invert_single`]), the
//! current-noise floor ([`CurrentFloor`], docs/noise.md §2) and the rate gain of
//! Eq. (15) ([`rate_gain`]). Shared by the noise, Allan, dynamic, coupled-loop and
//! range studies.
use crate::error::{ensure_condition, ensure_solve, Context as _, Result, StudyError};
use gyrowheel_dynamics::steady::{steady_state, Condition};
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::{
    ClosedLoopSettings, Sample as SimSample, Segment, SensorModel, Simulation, Start,
};
use gyrowheel_ratetable::{fit_raw, Axis, FitRow, GridPoint, RawRow};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The realistic sensor preset of the noise study (docs/noise.md gives the reasoning for
/// every value; they are engineering assumptions, the paper gives no sensor data).
///
/// * Tilt pick-offs: a DTG pick-off (inductive bridge, carrier demodulated) read by an
///   18-bit converter over ±5°: resolution 2·5°/2¹⁸ = 0.666 µrad; white noise 1 µrad
///   RMS per sample at the loop rate (10.9–14.7 kHz, ≈ 12 nrad/√Hz), which also dithers
///   the converter (σ/Δ = 1.5).
/// * Tilt-rate signal of the nutation damping: 1e-5 rad/s RMS per sample.
/// * Spin: an interpolated optical encoder of 2²⁴ counts per turn (0.37 µrad) and a
///   spin-rate signal with 1e-3 rad/s RMS per sample.
/// * Coil currents: a shunt amplifier into the drive electronics' 12-bit ADC over
///   ±2 A: step Δ = 0.977 mA, white noise 1 mA RMS per sample (≈ 1 LSB: amplifier
///   noise and the ADC's own transition noise), which dithers the quantizer.
pub fn preset() -> SensorModel {
    SensorModel {
        tilt_noise: 1.0e-6,
        tilt_resolution: 2.0 * 5f64.to_radians() / 262144.0,
        tilt_rate_noise: 1.0e-5,
        spin_rate_noise: 1.0e-3,
        spin_angle_resolution: std::f64::consts::TAU / 16777216.0,
        current_noise: 1.0e-3,
        current_resolution: 4.0 / 4096.0,
    }
}

/// The telemetry of one averaging window, as the sensors report it, beside the truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reported {
    /// Window length, samples (= steps).
    pub samples: usize,
    /// Mean of the tilt pick-off readings, rad.
    pub phi_x: f64,
    /// Mean of the φy pick-off readings, rad.
    pub phi_y: f64,
    /// Mean of the spin-rate sensor readings, rad/s.
    pub omega_s: f64,
    /// Mean of the current-sensor readings, A.
    pub i_x: f64,
    /// Mean of the i_y current-sensor readings, A.
    pub i_y: f64,
    /// Mean true tilt, rad; mean true spin rate, rad/s.
    pub true_phi_x: f64,
    /// Mean true tilt φy, rad.
    pub true_phi_y: f64,
    /// Mean true spin rate ωs, rad/s.
    pub true_omega_s: f64,
    /// Mean applied (true) coil currents, A.
    pub applied_i_x: f64,
    /// Mean applied (true) coil current i_y, A.
    pub applied_i_y: f64,
}

pub(crate) fn quantize(v: f64, q: f64) -> f64 {
    if q > 0.0 {
        (v / q).round() * q
    } else {
        v
    }
}

#[derive(Default, Clone, Copy)]
struct Acc {
    n: usize,
    fx: f64,
    fy: f64,
    ws: f64,
    ix: f64,
    iy: f64,
    tfx: f64,
    tfy: f64,
    tws: f64,
    aix: f64,
    aiy: f64,
}

/// One closed-loop run of `unit` at `point` with the table about `axis` holding
/// `rate`: settle for `settings.settle_periods`, then consecutive averaging windows of
/// `windows` spin periods; the reported telemetry of each window, averaged from what
/// the simulation's sensors read at every step. `rng` is the run's noise generator
/// (ratetable's [`run_rng`](gyrowheel_ratetable::sim::run_rng)).
///
/// With ideal sensors the reported means are the true ones:
///
/// ```
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_ratetable::sim::{run_rng, ClosedLoopSettings, Sensors};
/// use gyrowheel_ratetable::{Axis, GridPoint};
/// use gyrowheel_studies::kit::telemetry::simulate_reported;
///
/// let unit = Unit::design();
/// let p = GridPoint { phi_x: 0.02, phi_y: 0.0, omega_s: 157.08 };
/// let s = ClosedLoopSettings { steps_per_period: 64, settle_periods: 2, sensors: Sensors::Ideal, ..ClosedLoopSettings::default() };
/// let r = simulate_reported(&unit, &p, Axis::X, 0.01, &s, &[2, 3], run_rng(1, 0, Axis::X)).unwrap();
/// assert_eq!((r[0].samples, r[1].samples), (128, 192));
/// assert!((r[1].i_x - r[1].applied_i_x).abs() < 1e-15 && (r[1].phi_x - r[1].true_phi_x).abs() < 1e-15);
/// ```
pub fn simulate_reported(
    unit: &Unit,
    point: &GridPoint,
    axis: Axis,
    rate: f64,
    settings: &ClosedLoopSettings,
    windows: &[usize],
    rng: ChaCha8Rng,
) -> Result<Vec<Reported>> {
    simulate_reported_about(unit, point, axis.direction(), rate, settings, windows, rng)
}

/// [`simulate_reported`] about a general table axis `direction` (a unit vector in
/// F_c): the case turns at ω_c = `rate` · `direction` (both rates at once for an
/// in-plane direction).
pub fn simulate_reported_about(
    unit: &Unit,
    point: &GridPoint,
    direction: nalgebra::Vector3<f64>,
    rate: f64,
    settings: &ClosedLoopSettings,
    windows: &[usize],
    rng: ChaCha8Rng,
) -> Result<Vec<Reported>> {
    let axis = format!(
        "({:.6}, {:.6}, {:.6})",
        direction.x, direction.y, direction.z
    );
    let mut sim = match settings.start {
        Start::Steady => Simulation::at_steady_state_about(
            unit, point, direction, rate, settings, rng,
        )
        .map_err(|m| StudyError::solve(format!("closed loop at {point:?}, axis {axis}"), m))?,
        Start::Rest => Simulation::new_about(unit, point, direction, settings, rng),
    };
    let mut profile = vec![Segment::Hold {
        rate,
        periods: settings.settle_periods,
        average: false,
    }];
    for &w in windows {
        profile.push(Segment::Hold {
            rate,
            periods: w,
            average: true,
        });
    }
    let bounds: Vec<usize> = windows
        .iter()
        .scan(0usize, |c, &w| {
            *c += w * settings.steps_per_period;
            Some(*c)
        })
        .collect();
    let (zx, zy, ws) = (point.phi_x, point.phi_y, point.omega_s);
    let mut accs: Vec<Acc> = vec![Acc::default(); windows.len()];
    let mut k_avg = 0usize;
    let mut probe = |s: &SimSample| {
        let Some((cx, cy)) = s.current_reading else {
            return;
        };
        let w = bounds.iter().position(|&b| k_avg < b).unwrap_or(0);
        k_avg += 1;
        let a = &mut accs[w];
        a.n += 1;
        a.fx += s.tilt_reading.0;
        a.fy += s.tilt_reading.1;
        a.ws += s.spin_rate_reading;
        a.ix += cx;
        a.iy += cy;
        a.tfx += zx - s.tilt_error.0;
        a.tfy += zy - s.tilt_error.1;
        a.tws += ws + s.spin_rate_error;
        a.aix += s.i_x;
        a.aiy += s.i_y;
    };
    let means = sim
        .run_with(&profile, &mut probe)
        .map_err(|m| StudyError::solve(format!("closed loop at {point:?}, axis {axis}"), m))?;
    ensure_solve!(
        means.len() == windows.len(),
        format!("closed loop at {point:?}, axis {axis}"),
        "the simulation returned {} windows, expected {}",
        means.len(),
        windows.len()
    );
    Ok(accs
        .iter()
        .map(|a| {
            let inv = 1.0 / a.n as f64;
            Reported {
                samples: a.n,
                phi_x: a.fx * inv,
                phi_y: a.fy * inv,
                omega_s: a.ws * inv,
                i_x: a.ix * inv,
                i_y: a.iy * inv,
                true_phi_x: a.tfx * inv,
                true_phi_y: a.tfy * inv,
                true_omega_s: a.tws * inv,
                applied_i_x: a.aix * inv,
                applied_i_y: a.aiy * inv,
            }
        })
        .collect())
}

/// The unit's true sensor-mode steady state at (φx, φy, ωs) with the table turning
/// about `axis` at `w` rad/s (model.md §6).
fn table_steady(
    unit: &Unit,
    fx: f64,
    fy: f64,
    ws: f64,
    axis: Axis,
    w: f64,
) -> Result<gyrowheel_dynamics::SteadyState> {
    let cond = Condition {
        phi_x: fx,
        phi_y: fy,
        omega_s: ws,
        omega_c: axis.direction() * w,
    };
    // the one envelope rule: only conditions inside the unit's envelope
    cond.check_for(unit)?;
    Ok(steady_state(&unit.truth, &cond)?)
}

/// Eq. (18) with the coefficients fitted by Eq. (20) at exactly this condition from
/// the unit's steady states (its true parameters): the paper's model form free of any
/// network error.
///
/// A single-axis rate's steady currents read back by Eq. (18) with these coefficients,
/// and exactly by [`invert_single`]:
///
/// ```
/// use gyrowheel_dynamics::steady::{steady_state, Condition};
/// use gyrowheel_dynamics::Unit;
/// use gyrowheel_ratetable::{Axis, TableRates};
/// use gyrowheel_studies::kit::telemetry::{exact_coefficients, invert_single, rate_gain};
///
/// let unit = Unit::design();
/// let (fx, fy, ws) = (0.03, 0.02, 157.08);
/// let fit = exact_coefficients(&unit, fx, fy, ws, &TableRates::default().values()).unwrap();
/// let w = 0.021;
/// let c = Condition { phi_x: fx, phi_y: fy, omega_s: ws, omega_c: Axis::X.direction() * w };
/// let st = steady_state(&unit.truth, &c).unwrap();
/// let eq18 = -fit.k_ty * st.i_y - fit.delta_rex;
/// // Eq. (18) is linear in the current: a few ppm of the rate are left here.
/// assert!((eq18 - w).abs() < 1e-5 * w, "{eq18}");
/// let exact = invert_single(&unit, fx, fy, ws, Axis::X, st.i_x, st.i_y, &fit).unwrap();
/// assert!((exact - w).abs() < 1e-14, "{exact}");
/// // Eq. (15)'s rate gain is the slope of Eq. (18) to first order.
/// assert!((rate_gain(&unit, fx, fy, ws) / fit.k_ty.abs() - 1.0).abs() < 0.05);
/// ```
pub fn exact_coefficients(unit: &Unit, fx: f64, fy: f64, ws: f64, rates: &[f64]) -> Result<FitRow> {
    let mut rows = Vec::with_capacity(2 * rates.len());
    for axis in [Axis::X, Axis::Y] {
        for &w in rates {
            let s = table_steady(unit, fx, fy, ws, axis, w)?;
            rows.push(RawRow {
                axis,
                phi_x: fx,
                phi_y: fy,
                omega_s: ws,
                table_rate: w,
                i_x: s.i_x,
                i_y: s.i_y,
            });
        }
    }
    let f = fit_raw(&rows).map_err(|e| StudyError::solve("Eq. (20) fit", e.message))?;
    f.into_iter().next().context("Eq. (20) fit gave no row")
}

/// The unit's own steady-state map inverted for a single-axis rate: the ω about
/// `axis` whose steady-state current on the sensing axis (i_y for x, i_x for y)
/// equals the reading, by Newton steps on the map with the slope of Eq. (18) (`fit`
/// at this condition) as the derivative. An ideal calibration (infinitely many
/// table rates, no model form): what is left is noise and the closed loop.
#[allow(clippy::too_many_arguments)]
pub fn invert_single(
    unit: &Unit,
    fx: f64,
    fy: f64,
    ws: f64,
    axis: Axis,
    ix: f64,
    iy: f64,
    fit: &FitRow,
) -> Result<f64> {
    let (mut w, slope, target) = match axis {
        Axis::X => (-fit.k_ty * iy - fit.delta_rex, -1.0 / fit.k_ty, iy),
        _ => (fit.k_tx * ix - fit.delta_rey, 1.0 / fit.k_tx, ix),
    };
    ensure_condition!(
        slope.is_finite() && slope != 0.0,
        "Eq. (18) slope is zero at ({fx}, {fy}, {ws})"
    );
    for _ in 0..8 {
        let s = table_steady(unit, fx, fy, ws, axis, w)?;
        let i = if axis == Axis::X { s.i_y } else { s.i_x };
        let dw = (i - target) / slope;
        w -= dw;
        if dw.abs() <= 1e-16 * w.abs().max(1e-3) {
            break;
        }
    }
    Ok(w)
}

/// The current-noise floor (docs/noise.md §2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CurrentFloor {
    /// White noise per sample σ_i, A.
    pub sigma_i: f64,
    /// ADC step Δ, A.
    pub lsb: f64,
    /// σ_i ≥ Δ/2: the quantization error is white, uniform and independent of the
    /// signal, and adds Δ²/12 per sample.
    pub dithered: bool,
    /// Δ/√12, A.
    pub sigma_quantization: f64,
    /// σ_eff = √(σ_i² + Δ²/12), A per sample.
    pub sigma_eff: f64,
    /// Samples per window N.
    pub samples: usize,
    /// σ_eff/√N, A: the standard deviation of a window-mean current.
    pub sigma_mean: f64,
}

impl CurrentFloor {
    /// The floor of `m`'s current sensor for windows of `samples` samples.
    ///
    /// ```
    /// use gyrowheel_studies::kit::telemetry::{preset, CurrentFloor};
    /// let f = CurrentFloor::new(&preset(), 100);
    /// // 1 mA of noise dithers the 0.98 mA step: σ_eff = √(σ² + Δ²/12), σ_mean = σ_eff/√N.
    /// assert!(f.dithered);
    /// let d = 4.0 / 4096.0;
    /// assert!((f.sigma_eff - (1e-6 + d * d / 12.0f64).sqrt()).abs() < 1e-18);
    /// assert!((f.sigma_mean - f.sigma_eff / 10.0).abs() < 1e-18);
    /// ```
    pub fn new(m: &SensorModel, samples: usize) -> CurrentFloor {
        let sq = m.current_resolution / 12f64.sqrt();
        let se = (m.current_noise.powi(2) + sq * sq).sqrt();
        CurrentFloor {
            sigma_i: m.current_noise,
            lsb: m.current_resolution,
            dithered: m.current_resolution == 0.0 || m.current_noise >= 0.5 * m.current_resolution,
            sigma_quantization: sq,
            sigma_eff: se,
            samples,
            sigma_mean: se / (samples as f64).sqrt(),
        }
    }
}

/// The rate gain of Eq. (15), k ≈ k_c(φ)/h_s(ωs), (rad/s)/A, design values.
pub fn rate_gain(unit: &Unit, fx: f64, fy: f64, ws: f64) -> f64 {
    unit.design.coil_constant(fx, fy) / unit.design.h_s(ws)
}
