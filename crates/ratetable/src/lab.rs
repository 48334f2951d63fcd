//! Laboratory errors of a rate-table campaign (`lab` in the campaign settings): what a
//! real table and a real current channel add to the ideal tests of Section 4.2.
//!
//! Off by default (every field zero or `Off`): the campaign is then exactly the ideal
//! one, bit for bit, and the settings' RON text does not even mention `lab`. With
//! errors on, the raw file has exactly the format a lab's would have
//! (`axis, phi_x, phi_y, omega_s, table_rate, i_x, i_y`): the *recorded* table rate is
//! the nominal (indicated) one and the currents are what the unit draws under the
//! *true* table motion, read by a noisy channel.
//!
//! The errors (docs/lab.md derives their effect on the fit of Eq. 20):
//!
//! * **Current noise** of each test's mean, independent on i_x and i_y:
//!   `Sigma(σ)` gives σ (A) directly; `Channel(..)` / `Preset` derive it from the
//!   averaging time (`dwell`) and a current channel read at `samples_per_period`
//!   samples per spin period with white noise σ_i and an ADC step Δ per sample:
//!   σ = √(σ_i² + Δ²/12) / √N, N = ⌊dwell ωs / 2π⌋ · samples_per_period (whole spin
//!   periods; docs/noise.md §2). `Preset` is the noise study's channel (1 mA RMS,
//!   a 12-bit ADC over ±2 A, 512 samples per period): 10 s at 157 rad/s gives 2.9 µA.
//! * **Table-rate scale error** `scale` = s: the table indicates (1 + s) times the
//!   rate it turns at. Since the fit regresses the indicated rate on the currents,
//!   k and δ of Eq. (20) come out multiplied by (1 + s), whatever the condition.
//! * **Rate ripple** `ripple`: the table turns at ω̄ + a sin(2π f t + p), p uniform
//!   per test; over an averaging window of length T the mean rate is off by
//!   a (cos p − cos(2π f T + p)) / (2π f T) (zero for a whole number of ripple
//!   cycles). The currents are taken at that mean rate (their nonlinearity in ω is
//!   second order, docs/coupled.md, and a² ≪ the rate steps).
//! * **Mounting misalignment** `misalignment: (x, y, z)`, rad: the table axis seen in
//!   the case frame F_c is the nominal one rotated by R = R_z(z) R_y(y) R_x(x), the
//!   same fixture error for every mount. A yaw z puts sin z of the rate on the other
//!   case axis: at zero tilt the cross slopes of `campaign.csv` become
//!   d i_x/dω ≈ sin z / k_tx (x on the table) and d i_y/dω ≈ sin z / k_ty; roll and
//!   pitch tilt the table axis towards the spin axis z_c.
//! * **Bias drift** `drift: (x, y)`, A/s: an offset on each current growing linearly
//!   with the campaign's clock, read at the middle of each test's averaging window.
//!   The clock follows the test order of the raw file with the time model of
//!   docs/grid.md: `change` s per new condition, then per test `settle` s before
//!   `dwell` s of averaging.
//!
//! Randomness: one ChaCha8 stream per purpose, seeded with the campaign's master seed
//! (`seed`): [`NOISE_STREAM`] for the current noise, [`RIPPLE_STREAM`] for the ripple
//! phases, drawn serially in test order, so the result does not depend on the number
//! of threads. The streams are distinct from the closed loop's sensor streams.
use crate::error::RatetableError;
use crate::raw::RawRow;
use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Stream of the current noise (ChaCha8 stream id; the closed loop's sensor streams
/// use other ids).
pub const NOISE_STREAM: u64 = 1 << 62 | 1;
/// Stream of the ripple phases.
pub const RIPPLE_STREAM: u64 = 1 << 62 | 2;
/// Stream of the measured rates' errors.
pub const RATE_STREAM: u64 = 1 << 62 | 3;

/// A current channel: white noise and an ADC step per sample, sampled at a fixed
/// number of samples per spin period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentChannel {
    /// White noise per sample, A RMS.
    pub noise: f64,
    /// ADC step, A (0: unquantized).
    pub resolution: f64,
    /// Samples per spin period.
    pub samples_per_period: usize,
}

impl CurrentChannel {
    /// The noise study's current channel (docs/noise.md §1): 1 mA RMS per sample, a
    /// 12-bit converter over ±2 A, 512 samples per spin period.
    pub const PRESET: CurrentChannel = CurrentChannel {
        noise: 1.0e-3,
        resolution: 4.0 / 4096.0,
        samples_per_period: 512,
    };

    /// The effective noise of one sample, √(σ_i² + Δ²/12), A (dithered quantizer).
    pub fn sample_sigma(&self) -> f64 {
        (self.noise * self.noise + self.resolution * self.resolution / 12.0).sqrt()
    }

    /// The noise of a mean over the whole spin periods that fit in `dwell` s at the
    /// spin rate `omega_s`, A. `None` when not even one period fits.
    pub fn mean_sigma(&self, dwell: f64, omega_s: f64) -> Option<f64> {
        let periods = (dwell * omega_s / std::f64::consts::TAU).floor();
        if !(periods >= 1.0) || self.samples_per_period == 0 {
            return None;
        }
        Some(self.sample_sigma() / (periods * self.samples_per_period as f64).sqrt())
    }
}

/// The current noise of each test's mean.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum CurrentNoise {
    /// No noise (default).
    #[default]
    Off,
    /// σ of each test's mean current, A, given directly.
    Sigma(f64),
    /// σ from `dwell` and this channel.
    Channel(CurrentChannel),
    /// σ from `dwell` and [`CurrentChannel::PRESET`].
    Preset,
}

/// A sinusoidal ripple of the table rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Ripple {
    /// Amplitude a, rad/s.
    pub amplitude: f64,
    /// Frequency f, Hz.
    pub frequency: f64,
}

/// Small rotation angles of the mount, rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Misalignment {
    /// About x_c (roll).
    pub x: f64,
    /// About y_c (pitch).
    pub y: f64,
    /// About z_c, the spin axis (yaw).
    pub z: f64,
}

/// A linear drift of the current offsets, A/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Drift {
    /// Drift of the i_x offset, A/s.
    pub x: f64,
    /// Drift of the i_y offset, A/s.
    pub y: f64,
}

/// The lab-error model of a campaign (module documentation). Every field optional;
/// the default is no error at all.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LabErrors {
    /// Current noise of each test's mean.
    pub noise: CurrentNoise,
    /// Averaging time per test, s (the noise from a channel, the ripple's window,
    /// the drift's clock).
    pub dwell: f64,
    /// Settling time per test before averaging, s (the drift's clock).
    pub settle: f64,
    /// Time to change condition (re-tilt, re-spin), s (the drift's clock).
    pub change: f64,
    /// Table-rate scale error s: indicated = (1 + s) × true.
    pub scale: f64,
    /// Table-rate ripple.
    pub ripple: Ripple,
    /// Mounting misalignment.
    pub misalignment: Misalignment,
    /// Drift of the current offsets.
    pub drift: Drift,
    /// The test procedure that reveals the axis tilt (docs/lab.md, "Systematic
    /// errors"): every condition's tests on each axis repeated with the unit turned
    /// 180° about its spin axis on the fixture (the raw file's `turn` column). The
    /// fixture's error stays with the fixture: turned, the misalignment (x, y, z)
    /// acts as (−x, −y, z) in the case frame.
    pub turned: bool,
    /// The table rate measured independently in every test (the raw file's
    /// `measured_rate` column: the table's angle encoder timed by the lab's reference
    /// clock over the averaging window), with this 1σ error, rad/s. `None`: not
    /// measured.
    pub measured_rate: Option<f64>,
}

impl Default for LabErrors {
    fn default() -> Self {
        LabErrors {
            noise: CurrentNoise::Off,
            dwell: 10.0,
            settle: 10.0,
            change: 60.0,
            scale: 0.0,
            ripple: Ripple::default(),
            misalignment: Misalignment::default(),
            drift: Drift::default(),
            turned: false,
            measured_rate: None,
        }
    }
}

fn bad(field: &str, message: impl Into<String>) -> RatetableError {
    RatetableError::Settings {
        field: format!("lab.{field}"),
        message: message.into(),
    }
}

impl LabErrors {
    /// True when no error is on (the timing fields alone change nothing).
    pub fn is_off(&self) -> bool {
        matches!(self.noise, CurrentNoise::Off)
            && self.scale == 0.0
            && self.ripple.amplitude == 0.0
            && self.misalignment == Misalignment::default()
            && self.drift == Drift::default()
    }

    /// True when the test procedure adds tests or columns (turned tests, measured
    /// rates); with the steady method only, like the errors.
    pub fn has_procedure(&self) -> bool {
        self.turned || self.measured_rate.is_some()
    }

    /// True when the settings equal the default (then the settings' RON omits `lab`).
    pub fn is_default(&self) -> bool {
        *self == LabErrors::default()
    }

    /// Checks every value, naming the field.
    pub fn check(&self) -> Result<(), RatetableError> {
        let finite_nonneg = |field: &str, v: f64| {
            if !v.is_finite() || v < 0.0 {
                Err(bad(field, format!("{v} must be a finite value ≥ 0")))
            } else {
                Ok(())
            }
        };
        finite_nonneg("dwell", self.dwell)?;
        finite_nonneg("settle", self.settle)?;
        finite_nonneg("change", self.change)?;
        match self.noise {
            CurrentNoise::Off | CurrentNoise::Preset => {}
            CurrentNoise::Sigma(s) => {
                if !s.is_finite() || s < 0.0 {
                    return Err(bad(
                        "noise",
                        format!("Sigma({s}) must be finite and ≥ 0 (A)"),
                    ));
                }
                if s > 1.0 {
                    return Err(bad(
                        "noise",
                        format!("Sigma({s}) A per test mean is above 1 A: is it in mA or µA by mistake?"),
                    ));
                }
            }
            CurrentNoise::Channel(c) => {
                finite_nonneg("noise.noise", c.noise)?;
                finite_nonneg("noise.resolution", c.resolution)?;
                if c.samples_per_period == 0 || c.samples_per_period > 1 << 20 {
                    return Err(bad(
                        "noise.samples_per_period",
                        format!("{} must be in 1 ..= {}", c.samples_per_period, 1 << 20),
                    ));
                }
            }
        }
        if matches!(self.noise, CurrentNoise::Channel(_) | CurrentNoise::Preset)
            && self.dwell <= 0.0
        {
            return Err(bad(
                "dwell",
                "a noise channel needs an averaging time > 0 s",
            ));
        }
        if !self.scale.is_finite() || self.scale.abs() >= 0.1 {
            return Err(bad(
                "scale",
                format!(
                    "{} must be a finite relative error below 0.1 in magnitude",
                    self.scale
                ),
            ));
        }
        finite_nonneg("ripple.amplitude", self.ripple.amplitude)?;
        finite_nonneg("ripple.frequency", self.ripple.frequency)?;
        if self.ripple.amplitude > 0.0 && !(self.ripple.frequency > 0.0 && self.dwell > 0.0) {
            return Err(bad(
                "ripple.frequency",
                "a ripple needs a frequency > 0 Hz and an averaging time `dwell` > 0 s",
            ));
        }
        for (f, v) in [
            ("misalignment.x", self.misalignment.x),
            ("misalignment.y", self.misalignment.y),
            ("misalignment.z", self.misalignment.z),
        ] {
            if !v.is_finite() || v.abs() > 0.1 {
                return Err(bad(
                    f,
                    format!(
                        "{v} rad must be finite and at most 0.1 rad: is it in degrees by mistake?"
                    ),
                ));
            }
        }
        if let Some(m) = self.measured_rate {
            if !m.is_finite() || !(0.0..=1e-3).contains(&m) {
                return Err(bad(
                    "measured_rate",
                    format!("Some({m}): the 1σ error of the measured rate must be finite, in 0 ..= 1e-3 rad/s"),
                ));
            }
        }
        for (f, v) in [("drift.x", self.drift.x), ("drift.y", self.drift.y)] {
            if !v.is_finite() {
                return Err(bad(f, format!("{v} must be finite (A/s)")));
            }
        }
        Ok(())
    }

    /// σ of each test's mean current at the spin rate `omega_s`, A (0 when off).
    pub fn sigma(&self, omega_s: f64) -> Result<f64, RatetableError> {
        let channel = match self.noise {
            CurrentNoise::Off => return Ok(0.0),
            CurrentNoise::Sigma(s) => return Ok(s),
            CurrentNoise::Channel(c) => c,
            CurrentNoise::Preset => CurrentChannel::PRESET,
        };
        channel.mean_sigma(self.dwell, omega_s).ok_or_else(|| {
            bad(
                "dwell",
                format!(
                    "{} s is shorter than one spin period at {omega_s} rad/s",
                    self.dwell
                ),
            )
        })
    }

    /// The rotation of the table axis into the case frame, R = R_z R_y R_x.
    pub fn mount(&self) -> Rotation3<f64> {
        let m = self.misalignment;
        Rotation3::from_axis_angle(&Vector3::z_axis(), m.z)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), m.y)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), m.x)
    }

    /// The true case-frame rate vector of a test whose indicated table rate is `rate`
    /// about the nominal `direction`, with the mean ripple offset `ripple` (rad/s).
    pub fn true_rate(&self, direction: Vector3<f64>, rate: f64, ripple: f64) -> Vector3<f64> {
        if self.is_off() {
            return direction * rate;
        }
        self.mount() * direction * self.true_table_rate(rate, ripple)
    }

    /// The rate the table truly turns at (about the nominal case axis, with the sign
    /// of `rate`): rate / (1 + s) + ripple.
    pub fn true_table_rate(&self, rate: f64, ripple: f64) -> f64 {
        rate / (1.0 + self.scale) + ripple
    }

    /// The mount of a test with the unit turned 180° about its spin axis: the
    /// fixture's error (x, y, z) seen in the turned case frame, R_z(π)ᵀ R R_z(π) =
    /// R_z(z) R_y(−y) R_x(−x).
    pub fn mount_turned(&self) -> Rotation3<f64> {
        let m = self.misalignment;
        Rotation3::from_axis_angle(&Vector3::z_axis(), m.z)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), -m.y)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), -m.x)
    }

    /// [`LabErrors::true_rate`] of an upright (`turned` false) or turned test.
    pub fn true_rate_as(
        &self,
        direction: Vector3<f64>,
        rate: f64,
        ripple: f64,
        turned: bool,
    ) -> Vector3<f64> {
        if !turned {
            return self.true_rate(direction, rate, ripple);
        }
        self.mount_turned() * direction * self.true_table_rate(rate, ripple)
    }

    /// The measured rates of the tests (`None` when not measured): each test's true
    /// table rate ([`LabErrors::true_table_rate`] with its ripple offset) plus the
    /// measurement's error, drawn in test order from [`RATE_STREAM`].
    pub fn measured_rates(&self, seed: u64, rows: &[RawRow]) -> Option<Vec<f64>> {
        let sd = self.measured_rate?;
        let mut rng = lab_rng(seed, RATE_STREAM);
        let normal = Normal::new(0.0, 1.0).expect("unit normal");
        Some(
            rows.iter()
                .enumerate()
                .map(|(t, r)| {
                    let e = if sd > 0.0 {
                        sd * normal.sample(&mut rng)
                    } else {
                        0.0
                    };
                    self.true_table_rate(r.table_rate, self.ripple_offset(seed, t)) + e
                })
                .collect(),
        )
    }

    /// The mean ripple offset of test number `test` (its index in the raw file's order),
    /// rad/s: the `test`-th draw of the ripple stream of `seed` (the generator is
    /// positioned on it, so tests may be computed in any order). Zero without a ripple.
    pub fn ripple_offset(&self, seed: u64, test: usize) -> f64 {
        let (a, f, t) = (self.ripple.amplitude, self.ripple.frequency, self.dwell);
        if a == 0.0 {
            return 0.0;
        }
        let mut rng = lab_rng(seed, RIPPLE_STREAM);
        // One f64 = one u64 = two 32-bit words of the ChaCha stream.
        rng.set_word_pos(2 * test as u128);
        let p = rng.random::<f64>() * std::f64::consts::TAU;
        let x = std::f64::consts::TAU * f * t;
        a * (p.cos() - (x + p).cos()) / x
    }

    /// Adds the current noise and the drift to the tests, in test order (the raw
    /// file's order). The rows' currents must be those of the true table motion.
    pub fn apply_to_currents(&self, seed: u64, rows: &mut [RawRow]) -> Result<(), RatetableError> {
        let mut rng = lab_rng(seed, NOISE_STREAM);
        let normal = Normal::new(0.0, 1.0).expect("unit normal");
        let noisy = !matches!(self.noise, CurrentNoise::Off);
        let drifting = self.drift != Drift::default();
        let mut clock = 0.0;
        let mut last: Option<[u64; 3]> = None;
        for r in rows.iter_mut() {
            let key = [
                (r.phi_x + 0.0).to_bits(),
                (r.phi_y + 0.0).to_bits(),
                (r.omega_s + 0.0).to_bits(),
            ];
            if last != Some(key) {
                clock += self.change;
                last = Some(key);
            }
            clock += self.settle;
            let mid = clock + 0.5 * self.dwell;
            clock += self.dwell;
            if noisy {
                let s = self.sigma(r.omega_s)?;
                r.i_x += s * normal.sample(&mut rng);
                r.i_y += s * normal.sample(&mut rng);
            }
            if drifting {
                r.i_x += self.drift.x * mid;
                r.i_y += self.drift.y * mid;
            }
        }
        Ok(())
    }
}

/// The generator of one lab-error purpose: ChaCha8 seeded with the master seed, on
/// its own stream.
pub fn lab_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}
