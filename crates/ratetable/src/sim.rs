//! The closed-loop simulation platform of Fig. 7 (Part 1): a unit on a rate table.
//!
//! * **Plant**: the exact nonlinear 3-body model of gyrowheel-dynamics
//!   ([`gyrowheel_dynamics::forward_dynamics`]) with the unit's *true* parameters, the coil mapping of
//!   model.md §3 ([`gyrowheel_dynamics::generalized_torques`]), the case turning with the table:
//!   ω_c(t) = ω(t)·a, ω̇_c(t) = ω̇(t)·a, a the table axis in F_c ([`Axis::direction`]).
//! * **Spin loop**: the motor torque T_m locks the spin angle to θ_ref = ωs t (PD on
//!   the angle with the measured spin rate, integral action, and resonant terms at
//!   the spin harmonics n ωs), so that the mean spin rate is exactly ωs and its ripple
//!   is driven to zero.
//! * **Rebalance (tilt) loop**: holds the commanded case-frame tilt z_c = φx_c + i φy_c
//!   through the coil currents. Written with complex signals z = φx + i φy,
//!   u = T_cx + i T_cy, the linearized case-frame plant is isotropic,
//!
//!   J z̈ − i H ż + K_d z = u − H (i ω_cx − ω_cy) + …,  P(s) = 1 / (J s² − i H s + K_d),
//!
//!   (H = h_s of Eq. 13, J ≈ I_rt + I_gt/2, K_d of Eq. 13), and the controller is
//!
//!   C(s) = −i H k_p + c s ω_f/(s + ω_f) + g_0/s + Σ_{n = ±1…±N} g_n/(s − i n ωs):
//!
//!   a precession-rate term (−i H k_p: the torque that makes ż = k_p e), a direct
//!   damping of the nutation (c, on the pick-off rate signal, or with
//!   `derivative_filter` > 0 on a filtered derivative of the measured tilt), an
//!   integrator (mean tilt error → 0) and resonant (internal-model) terms at the spin
//!   harmonics, positive and negative frequency, which drive the periodic part of the
//!   tilt error to zero at those harmonics. The resonant gains are placed from the
//!   nominal (design) model: g_n = r_n (1/P(i n ωs) + C_0(i n ωs)), which moves each
//!   resonator's open-loop pole from i n ωs to i n ωs − r_n (first order in r_n).
//!   Nothing in the controller uses the unit's true parameters.
//! * **Sensors** ([`SensorModel`]): tilt pick-offs, spin rate, coil current; white
//!   noise and quantization, ideal by default, a documented [`SensorModel::realistic`]
//!   preset, seeded with one ChaCha RNG per run.
//! * **Integrator**: classical fixed-step RK4 on plant and controller together, with
//!   the step a whole fraction of the spin period, h = (2π/ωs)/N_step, so that every
//!   averaging window is a whole number of spin periods and the discrete mean is the
//!   periodic trapezoidal rule. The default N_step = 512 resolves the fastest dynamics
//!   (nutation ≈ 1.85 ωs, the 2ωs ripple, the resonators up to 4 ωs): the largest
//!   |λ h| is about 0.05, far inside RK4's stability region; the step is set by the
//!   accuracy of the mean currents (O(h⁴): 4e-8 A at 4°), and the step-halving test
//!   shows the result converged.
//! * **Start**: by default each (axis, rate) test starts on the exact periodic steady
//!   state of model.md §6 with the controller states consistent with it
//!   ([`Simulation::at_steady_state`]), each next rate of an axis also with the
//!   departure the previous one settled to ([`simulate_axis_from_steady`]), so that
//!   a test settles in a few spin periods; [`Start::Rest`] runs the Section 4.2
//!   procedure from rest ([`test_profile`]).
use crate::error::RatetableError;
use crate::grid::GridPoint;
pub use crate::profile::{SensorSample, TableProfile};
use crate::raw::Axis;
use gyrowheel_dynamics::eom::{
    forward_dynamics_reference, forward_dynamics_sc, generalized_torques, CaseMotion, Inputs,
    SinCos, State,
};
use gyrowheel_dynamics::kinematics::tilt_from_gimbal;
use gyrowheel_dynamics::steady::{sample_at, sensor_motion, Condition};
use gyrowheel_dynamics::{Params, Unit};
use nalgebra::{Complex, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

type C64 = Complex<f64>;
const I: C64 = Complex { re: 0.0, im: 1.0 };

/// The largest number of spin harmonics of the resonant terms.
pub const MAX_HARMONICS: usize = 8;

/// Gains of the spin and rebalance loops, normalized by the spin rate so that one set
/// serves the whole spin range (the plant's time scales all scale with ωs, except K_d).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LoopGains {
    /// Precession-rate gain k_p / ωs (the loop crossover of the tilt loop).
    pub precession: f64,
    /// Direct nutation damping c / H (the nutation decays at ≈ c/J).
    pub nutation_damping: f64,
    /// Derivative filter ω_f / Ω_n, with Ω_n = H/J the nutation frequency; 0 (default)
    /// = use the pick-off rate signal ([`tilt_rate`]) instead of differentiating.
    pub derivative_filter: f64,
    /// Integral rate r_0 / ωs of the tilt loop.
    pub integral: f64,
    /// The spin harmonics n (signed: +n and −n are distinct circular components of
    /// the case-frame tilt) with a resonant term in the tilt loop; |n| ≤ 8. The spin
    /// loop gets one resonant term at each distinct |n|.
    pub harmonics: Vec<i32>,
    /// Resonant rate r_n / ωs of the tilt loop (each harmonic).
    pub resonant: f64,
    /// Spin-loop bandwidth ω_z / ωs (PD on the spin angle).
    pub spin_bandwidth: f64,
    /// Spin-loop damping ratio ζ_z.
    pub spin_damping: f64,
    /// Spin-loop integral rate / ωs.
    pub spin_integral: f64,
    /// Spin-loop resonant rate / ωs (harmonics 1 … N).
    pub spin_resonant: f64,
}

impl Default for LoopGains {
    fn default() -> Self {
        LoopGains {
            precession: 0.3,
            nutation_damping: 0.35,
            derivative_filter: 0.0,
            integral: 0.1,
            harmonics: vec![2, -2, 4],
            resonant: 0.08,
            spin_bandwidth: 0.5,
            spin_damping: 0.7,
            spin_integral: 0.1,
            spin_resonant: 0.05,
        }
    }
}

/// Sensor models: white noise (standard deviation per sample, held over one step) and
/// quantization (resolution; 0 = none). The loops see the tilt and spin-rate sensors;
/// the recorded (averaged) currents are those of the current sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct SensorModel {
    /// Tilt pick-off noise, rad (each of φx, φy).
    pub tilt_noise: f64,
    /// Tilt pick-off resolution, rad.
    pub tilt_resolution: f64,
    /// Tilt-rate signal noise, rad/s (the rate used for nutation damping).
    pub tilt_rate_noise: f64,
    /// Spin-rate sensor noise, rad/s.
    pub spin_rate_noise: f64,
    /// Spin-angle (encoder) resolution, rad.
    pub spin_angle_resolution: f64,
    /// Coil-current sensor noise, A.
    pub current_noise: f64,
    /// Coil-current ADC resolution, A.
    pub current_resolution: f64,
}

impl SensorModel {
    /// Ideal sensors (the reproduction of the paper).
    pub const IDEAL: SensorModel = SensorModel {
        tilt_noise: 0.0,
        tilt_resolution: 0.0,
        tilt_rate_noise: 0.0,
        spin_rate_noise: 0.0,
        spin_angle_resolution: 0.0,
        current_noise: 0.0,
        current_resolution: 0.0,
    };

    /// A realistic preset (docs/ratetable.md gives the reasoning; the paper gives no
    /// sensor data): tilt pick-offs of a 16-bit conversion over ±5° (resolution
    /// 2.7 µrad) with 2 µrad RMS noise per sample, tilt-rate signal noise 1e-4 rad/s;
    /// spin-rate noise 1e-3 rad/s and an interpolated (unquantized) spin angle; coil
    /// currents read by a 16-bit ADC over ±2 A (61 µA) with 20 µA RMS noise.
    ///
    /// The spin angle is left unquantized on purpose: with the step locked to the spin
    /// period, an encoder's quantization error repeats synchronously and, through the
    /// angle-locked spin loop, biases the means (measured at 4°, 180.64 rad/s: 2¹⁶
    /// counts per turn, |Δδ| = 1.8e-5 rad/s and relative Δk = 3e-3; 2²⁰ counts,
    /// 4e-6 rad/s). Set `spin_angle_resolution` to study it.
    pub fn realistic() -> SensorModel {
        SensorModel {
            tilt_noise: 2.0e-6,
            tilt_resolution: 2.0 * 5f64.to_radians() / 65536.0,
            tilt_rate_noise: 1.0e-4,
            spin_rate_noise: 1.0e-3,
            spin_angle_resolution: 0.0,
            current_noise: 20.0e-6,
            current_resolution: 4.0 / 65536.0,
        }
    }

    fn check(&self) -> Result<(), RatetableError> {
        for (n, v) in [
            ("tilt_noise", self.tilt_noise),
            ("tilt_resolution", self.tilt_resolution),
            ("tilt_rate_noise", self.tilt_rate_noise),
            ("spin_rate_noise", self.spin_rate_noise),
            ("spin_angle_resolution", self.spin_angle_resolution),
            ("current_noise", self.current_noise),
            ("current_resolution", self.current_resolution),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(bad(
                    &format!("closed_loop.sensors.{n}"),
                    "must be finite and non-negative",
                ));
            }
        }
        Ok(())
    }
}

/// Which sensors the closed loop uses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum Sensors {
    /// Noise-free, unquantized (default; the reproduction).
    #[default]
    Ideal,
    /// [`SensorModel::realistic`].
    Realistic,
    /// Explicit values.
    Custom(SensorModel),
}

impl Sensors {
    /// The model in use.
    pub fn model(&self) -> SensorModel {
        match self {
            Sensors::Ideal => SensorModel::IDEAL,
            Sensors::Realistic => SensorModel::realistic(),
            Sensors::Custom(m) => *m,
        }
    }
}

/// How each closed-loop test begins.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Start {
    /// Every (axis, rate) test is a run of its own, started on the exact periodic
    /// steady state of model.md §6 with the controller states consistent with it
    /// ([`Simulation::at_steady_state`]), plus, after the first rate of an axis, the
    /// departure from it the previous rate's run settled to
    /// ([`simulate_axis_from_steady`]); the default.
    #[default]
    Steady,
    /// The Section 4.2 procedure as a lab runs it: per axis one run from rest
    /// ([`Simulation::new`]), `settle_periods` at the first rate, then ramps and
    /// `rate_settle_periods` between rates ([`test_profile`]).
    Rest,
}

/// Settings of the closed-loop method: step, the test timing (in whole spin periods)
/// and the loops.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClosedLoopSettings {
    /// RK4 steps per spin period, N_step: h = (2π/ωs)/N_step.
    pub steps_per_period: usize,
    /// How each test begins ([`Start::Steady`] by default).
    pub start: Start,
    /// With [`Start::Steady`]: settling of the first table rate of each axis, spin
    /// periods.
    pub steady_settle_periods: usize,
    /// With [`Start::Steady`]: settling of each next rate (started with the previous
    /// rate's departure), spin periods.
    pub steady_rate_settle_periods: usize,
    /// Settling at the first table rate of each axis, spin periods.
    pub settle_periods: usize,
    /// Table ramp from one rate to the next, spin periods.
    pub ramp_periods: usize,
    /// Settling after each ramp, spin periods.
    pub rate_settle_periods: usize,
    /// Averaging window of i_x, i_y, spin periods.
    pub average_periods: usize,
    /// Loop gains.
    pub gains: LoopGains,
    /// Sensors.
    pub sensors: Sensors,
}

impl Default for ClosedLoopSettings {
    fn default() -> Self {
        ClosedLoopSettings {
            steps_per_period: 512,
            start: Start::Steady,
            steady_settle_periods: 24,
            steady_rate_settle_periods: 4,
            settle_periods: 120,
            ramp_periods: 2,
            rate_settle_periods: 60,
            average_periods: 4,
            gains: LoopGains::default(),
            sensors: Sensors::Ideal,
        }
    }
}

fn bad(field: &str, message: &str) -> RatetableError {
    RatetableError::Settings {
        field: field.to_string(),
        message: message.to_string(),
    }
}

impl ClosedLoopSettings {
    /// Checks the values.
    pub fn check(&self) -> Result<(), RatetableError> {
        if self.steps_per_period < 32 {
            return Err(bad(
                "closed_loop.steps_per_period",
                "must be at least 32 (the nutation and the 2ωs ripple must be resolved)",
            ));
        }
        if self.average_periods == 0 {
            return Err(bad("closed_loop.average_periods", "must be at least 1"));
        }
        let g = &self.gains;
        for (i, &n) in g.harmonics.iter().enumerate() {
            if n == 0 || n.unsigned_abs() as usize > MAX_HARMONICS {
                return Err(bad(
                    "closed_loop.gains.harmonics",
                    "each harmonic must be non-zero with |n| ≤ 8 (the integrator is n = 0)",
                ));
            }
            if g.harmonics[..i].contains(&n) {
                return Err(bad(
                    "closed_loop.gains.harmonics",
                    "a harmonic is given twice",
                ));
            }
        }
        for (n, v) in [
            ("precession", g.precession),
            ("nutation_damping", g.nutation_damping),
            ("spin_bandwidth", g.spin_bandwidth),
            ("spin_damping", g.spin_damping),
        ] {
            if !v.is_finite() || v <= 0.0 {
                return Err(bad(
                    &format!("closed_loop.gains.{n}"),
                    "must be positive and finite",
                ));
            }
        }
        for (n, v) in [
            ("derivative_filter", g.derivative_filter),
            ("integral", g.integral),
            ("resonant", g.resonant),
            ("spin_integral", g.spin_integral),
            ("spin_resonant", g.spin_resonant),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(bad(
                    &format!("closed_loop.gains.{n}"),
                    "must be finite and non-negative",
                ));
            }
        }
        self.sensors.model().check()
    }
}

/// One piece of a rate-table profile: ω(t) about the table axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    /// Hold `rate` for `periods` spin periods; `average` marks the averaging window.
    Hold {
        /// The table rate, rad/s.
        rate: f64,
        /// Its length, spin periods.
        periods: usize,
        /// Whether the currents are averaged over it.
        average: bool,
    },
    /// Ramp linearly from `from` to `to` over `periods` spin periods (ω̇ constant).
    Ramp {
        /// The rate at the start, rad/s.
        from: f64,
        /// The rate at the end, rad/s.
        to: f64,
        /// Its length, spin periods.
        periods: usize,
    },
}

impl Segment {
    fn periods(&self) -> usize {
        match *self {
            Segment::Hold { periods, .. } | Segment::Ramp { periods, .. } => periods,
        }
    }
    /// (ω, ω̇) at fraction `x` ∈ [0, 1] of the segment of duration `dur`.
    fn rate(&self, x: f64, dur: f64) -> (f64, f64) {
        match *self {
            Segment::Hold { rate, .. } => (rate, 0.0),
            Segment::Ramp { from, to, .. } => {
                if dur > 0.0 {
                    (from + (to - from) * x, (to - from) / dur)
                } else {
                    (to, 0.0)
                }
            }
        }
    }
}

/// The Section 4.2 profile of one axis: settle at the first rate, average; then for
/// each next rate, ramp, settle, average.
pub fn test_profile(rates: &[f64], s: &ClosedLoopSettings) -> Vec<Segment> {
    let mut v = Vec::new();
    for (k, &r) in rates.iter().enumerate() {
        if k == 0 {
            v.push(Segment::Hold {
                rate: r,
                periods: s.settle_periods,
                average: false,
            });
        } else {
            v.push(Segment::Ramp {
                from: rates[k - 1],
                to: r,
                periods: s.ramp_periods,
            });
            v.push(Segment::Hold {
                rate: r,
                periods: s.rate_settle_periods,
                average: false,
            });
        }
        v.push(Segment::Hold {
            rate: r,
            periods: s.average_periods,
            average: true,
        });
    }
    v
}

/// The result of one averaging window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowMean {
    /// The table rate, rad/s.
    pub table_rate: f64,
    /// Mean recorded coil current i_x over the window, A.
    pub i_x: f64,
    /// Mean recorded coil current i_y over the window, A.
    pub i_y: f64,
    /// Mean of the true tilt error (φ_c − φ), rad.
    pub tilt_error_mean: (f64, f64),
    /// RMS over the window of the true tilt error magnitude |φ_c − φ|, rad.
    pub tilt_error_rms: f64,
    /// RMS over the window of the spin-rate error θ̇z − ωs, rad/s.
    pub spin_rate_error_rms: f64,
}

/// The simulation at one step point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Applied coil current i_x, A.
    pub i_x: f64,
    /// Applied coil current i_y, A.
    pub i_y: f64,
    /// True tilt error φ_c − φ, rad.
    pub tilt_error: (f64, f64),
    /// Spin-rate error θ̇z − ωs, rad/s.
    pub spin_rate_error: f64,
    /// Spin-angle error θz − ωs t, rad.
    pub spin_angle_error: f64,
    /// Inside an averaging window.
    pub averaging: bool,
    /// The tilt pick-offs' reading (noise and resolution), rad: what the loop sees.
    pub tilt_reading: (f64, f64),
    /// The spin-rate sensor's reading, rad/s.
    pub spin_rate_reading: f64,
    /// The current sensor's reading of the applied currents (noise and ADC), A; it is
    /// sampled inside averaging windows only.
    pub current_reading: Option<(f64, f64)>,
}

/// The gains in absolute units at one spin rate, from the design (nominal) model.
#[derive(Debug, Clone)]
pub struct Controller {
    /// Nominal angular momentum H = h_s of Eq. (13), N·m·s.
    pub h: f64,
    /// Nominal transverse inertia J = I_rt + I_gt/2, kg·m².
    pub j: f64,
    /// Nominal dynamic stiffness K_d of Eq. (13), N·m/rad.
    pub k_d: f64,
    /// Nominal spin inertia M_z = I_rs + I_gs + I_mz, kg·m².
    pub m_z: f64,
    /// The spin rate ωs the loops are designed for, rad/s.
    pub omega_s: f64,
    /// Tilt loop: precession gain k_p (the torque −i H k_p e makes ż = k_p e), 1/s.
    pub k_p: f64,
    /// Tilt loop: nutation damping c, N·m/(rad/s).
    pub c: f64,
    /// Tilt loop: corner of the derivative filter ω_f, rad/s.
    pub omega_f: f64,
    /// Tilt loop: integrator gain g_0 (complex), N·m/(rad·s).
    pub g0: C64,
    /// Tilt loop: resonant gains g_n at n ωs for n = +1, −1, +2, −2, … (complex).
    pub g: Vec<(i32, C64)>,
    /// Spin loop: proportional gain on the spin-angle error, N·m/rad.
    pub kz_p: f64,
    /// Spin loop: derivative gain, N·m/(rad/s).
    pub kz_d: f64,
    /// Spin loop: integrator gain, N·m/(rad·s).
    pub gz0: f64,
    /// Spin loop: resonant gains at n ωs for n = 1 … N (complex).
    pub gz: Vec<(i32, C64)>,
    /// Design coil constant at the commanded tilt (the loop's own k_c).
    pub k_c: f64,
}

impl Controller {
    /// Inverse nominal tilt plant 1/P(s) = J s² − i H s + K_d.
    pub fn plant_inv(&self, s: C64) -> C64 {
        s * s * self.j - I * self.h * s + self.k_d
    }
    /// The base tilt controller C_0(s) = −i H k_p + c s ω_f/(s + ω_f).
    pub fn c0(&self, s: C64) -> C64 {
        let d = if self.omega_f > 0.0 {
            s * self.omega_f / (s + self.omega_f)
        } else {
            s
        };
        -I * self.h * self.k_p + d * self.c
    }
    /// The whole tilt controller C(s).
    pub fn c_full(&self, s: C64) -> C64 {
        let mut c = self.c0(s) + self.g0 / s;
        for &(n, g) in &self.g {
            c += g / (s - I * (n as f64 * self.omega_s));
        }
        c
    }

    /// Designs the loops for a unit's *design* values at spin rate ωs and commanded tilt.
    pub fn design(design: &Params, omega_s: f64, phi_x: f64, phi_y: f64, g: &LoopGains) -> Self {
        let h = design.h_s(omega_s);
        let j = design.i_rt + 0.5 * design.i_gt;
        let k_d = gyrowheel_dynamics::linear::k_d(design, omega_s);
        let m_z = design.i_rs + design.i_gs + design.i_mz;
        let omega_n = h / j;
        let mut c = Controller {
            h,
            j,
            k_d,
            m_z,
            omega_s,
            k_p: g.precession * omega_s,
            c: g.nutation_damping * h,
            omega_f: g.derivative_filter * omega_n,
            g0: Complex::new(0.0, 0.0),
            g: Vec::new(),
            kz_p: 0.0,
            kz_d: 0.0,
            gz0: 0.0,
            gz: Vec::new(),
            k_c: design.coil_constant(phi_x, phi_y),
        };
        // Each added pole at s_n moves to s_n − r_n: g_n = r_n / (S_0 P)(s_n) = r_n (1/P + C_0).
        let s0p_inv = |c: &Controller, s: C64| c.plant_inv(s) + c.c0(s);
        c.g0 = s0p_inv(&c, Complex::new(0.0, 0.0)) * (g.integral * omega_s);
        // Sequentially: each resonator is placed against the loop with the integrator
        // and the resonators placed before it (1/P + C_{k−1} at its own frequency).
        for &n in &g.harmonics {
            let s = I * (n as f64 * omega_s);
            let gn = (c.plant_inv(s) + c.c_full(s)) * (g.resonant * omega_s);
            c.g.push((n, gn));
        }
        // Spin loop: P_z = 1/(M_z s²), C_0z = M_z (ω_z² + 2 ζ ω_z s).
        let wz = g.spin_bandwidth * omega_s;
        c.kz_p = m_z * wz * wz;
        c.kz_d = 2.0 * g.spin_damping * wz * m_z;
        c.gz0 = g.spin_integral * omega_s * c.kz_p;
        let mut spin_h: Vec<i32> = g.harmonics.iter().map(|n| n.abs()).collect();
        spin_h.sort_unstable();
        spin_h.dedup();
        c.gz = spin_h
            .into_iter()
            .map(|n| {
                let s = I * (n as f64 * omega_s);
                let inv = s * s * m_z + c.kz_p + s * c.kz_d;
                (n, inv * (g.spin_resonant * omega_s))
            })
            .collect();
        c
    }

    /// The state matrix of the linearized tilt loop (complex model, written as a real
    /// matrix), with the plant of `plant` (J, H, K_d) and this controller: its
    /// eigenvalues are the closed-loop poles. States: z, ż, w (derivative filter),
    /// ξ_0, ξ_n.
    pub fn linear_closed_loop(
        &self,
        plant_j: f64,
        plant_h: f64,
        plant_kd: f64,
    ) -> nalgebra::DMatrix<f64> {
        let nr = self.g.len();
        let n = 4 + nr;
        let mut a = nalgebra::DMatrix::<C64>::zeros(n, n);
        let zero = Complex::new(0.0, 0.0);
        let one = Complex::new(1.0, 0.0);
        // u = C e with e = −z: u = i H k_p z − c ω_f (z − w) + g0 ξ0 + Σ g_n ξ_n.
        let mut u_row = vec![zero; n];
        if self.omega_f > 0.0 {
            u_row[0] = I * self.h * self.k_p - self.c * self.omega_f;
            u_row[2] = one * (self.c * self.omega_f);
        } else {
            u_row[0] = I * self.h * self.k_p;
            u_row[1] = -one * self.c;
        }
        u_row[3] = self.g0;
        for (k, &(_, g)) in self.g.iter().enumerate() {
            u_row[4 + k] = g;
        }
        // ż
        a[(0, 1)] = one;
        // z̈ = (u − K_d z + i H ż)/J
        for col in 0..n {
            a[(1, col)] = u_row[col] / plant_j;
        }
        a[(1, 0)] -= one * (plant_kd / plant_j);
        a[(1, 1)] += I * (plant_h / plant_j);
        // ẇ = ω_f (z − w) (unused with the exact rate: a decoupled stable state)
        if self.omega_f > 0.0 {
            a[(2, 0)] = one * self.omega_f;
            a[(2, 2)] = -one * self.omega_f;
        } else {
            a[(2, 2)] = -one * (10.0 * self.omega_s);
        }
        // ξ̇0 = −z
        a[(3, 0)] = -one;
        for (k, &(nh, _)) in self.g.iter().enumerate() {
            a[(4 + k, 0)] = -one;
            a[(4 + k, 4 + k)] = I * (nh as f64 * self.omega_s);
        }
        let mut r = nalgebra::DMatrix::<f64>::zeros(2 * n, 2 * n);
        for i in 0..n {
            for j in 0..n {
                let v = a[(i, j)];
                r[(i, j)] = v.re;
                r[(i, j + n)] = -v.im;
                r[(i + n, j)] = v.im;
                r[(i + n, j + n)] = v.re;
            }
        }
        r
    }
}

/// Steady samples per spin period from which [`Simulation::at_steady_state`] takes
/// the harmonics of the steady currents and motor torque.
pub const STEADY_START_POINTS: usize = 128;

// State layout of the simulation (real components).
const Q: usize = 0; // q (3), qd (3)
const XI0: usize = 6; // tilt integrator (complex)
const W: usize = 8; // derivative filter (complex)
const ZI: usize = 10; // spin integrator
const RES: usize = 11; // tilt resonators (2N complex), then spin resonators (N complex)
const LEN: usize = RES + 6 * MAX_HARMONICS;

type X = [f64; LEN];

/// The case-frame tilt rates (φ̇x, φ̇y): the time derivative of model.md §4's
/// φx = atan2(−n_y, n_z), φy = atan2(n_x, n_z), with ṅ = ω_rel × n and the rotor's
/// angular velocity relative to the case ω_rel = θ̇z e_z + θ̇x Rz(θz) e_x +
/// θ̇y Rz(θz) Rx(θx) e_y (model.md §3).
pub fn tilt_rate(q: &Vector3<f64>, qd: &Vector3<f64>) -> (f64, f64) {
    let n = gyrowheel_dynamics::kinematics::spin_axis(q);
    let (sz, cz) = q.z.sin_cos();
    let (sx, cx) = q.x.sin_cos();
    let a = Vector3::new(cz, sz, 0.0);
    let b = Vector3::new(-sz * cx, cz * cx, sx);
    let w = Vector3::z() * qd.z + a * qd.x + b * qd.y;
    let nd = w.cross(&n);
    let fx = (-nd.y * n.z + n.y * nd.z) / (n.y * n.y + n.z * n.z);
    let fy = (nd.x * n.z - n.x * nd.z) / (n.x * n.x + n.z * n.z);
    (fx, fy)
}

/// [`tilt_rate`] with the sines and cosines of q and the spin axis n given (what
/// the simulation uses).
#[inline]
pub(crate) fn tilt_rate_sc(t: &SinCos, n: &[f64; 3], qd: &Vector3<f64>) -> (f64, f64) {
    // ω_rel = θ̇z e_z + θ̇x a + θ̇y b, a = (cz, sz, 0), b = (−sz cx, cz cx, sx).
    let w = [
        qd.x * t.cz - qd.y * t.sz * t.cx,
        qd.x * t.sz + qd.y * t.cz * t.cx,
        qd.z + qd.y * t.sx,
    ];
    let nd = [
        w[1] * n[2] - w[2] * n[1],
        w[2] * n[0] - w[0] * n[2],
        w[0] * n[1] - w[1] * n[0],
    ];
    let fx = (-nd[1] * n[2] + n[1] * nd[2]) / (n[1] * n[1] + n[2] * n[2]);
    let fy = (nd[0] * n[2] - n[0] * nd[2]) / (n[0] * n[0] + n[2] * n[2]);
    (fx, fy)
}

/// Per-step sensor errors (held over the step).
#[derive(Debug, Clone, Copy, Default)]
struct Noise {
    tilt: (f64, f64),
    tilt_rate: (f64, f64),
    spin_rate: f64,
}

fn quantize(v: f64, q: f64) -> f64 {
    if q > 0.0 {
        (v / q).round() * q
    } else {
        v
    }
}

/// A unit on a rate table at one condition and axis, with its loops.
pub struct Simulation<'a> {
    /// Why the condition is refused (outside the unit's envelope): every run fails so.
    refused: Option<String>,
    truth: &'a Params,
    ctl: Controller,
    z_c: C64,
    axis: Vector3<f64>,
    sensors: SensorModel,
    /// Number of tilt and spin resonators.
    nt: usize,
    nz: usize,
    /// Step, s.
    pub h: f64,
    steps_per_period: usize,
    x: X,
    /// Evaluate the plant by the general routes (the baseline of the benches).
    reference_plant: bool,
    /// The state the run started on (for [`Simulation::departure`]).
    x_start: X,
    /// Steps taken.
    pub step: u64,
    rng: ChaCha8Rng,
}

/// The departure of a run from its start state ([`Simulation::departure`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Departure([f64; LEN]);

/// Outputs at a step point.
#[derive(Debug, Clone, Copy)]
struct Out {
    i_x: f64,
    i_y: f64,
    tilt_err: C64,
    spin_rate_err: f64,
    spin_angle_err: f64,
    /// What the loops read: tilt pick-off, tilt-rate signal, spin angle and rate.
    tilt_m: C64,
    tilt_rate_m: C64,
    spin_angle_m: f64,
    spin_rate_m: f64,
}

impl<'a> Simulation<'a> {
    /// A unit spinning at ωs with its rotor at the commanded tilt (the sensor-mode
    /// kinematics of model.md §6 at θz = 0, no case rate), the loops at rest.
    /// `rng` feeds the sensor noise (unused with ideal sensors).
    pub fn new(
        unit: &'a Unit,
        point: &GridPoint,
        axis: Axis,
        settings: &ClosedLoopSettings,
        rng: ChaCha8Rng,
    ) -> Self {
        Self::new_about(unit, point, axis.direction(), settings, rng)
    }

    /// [`Simulation::new`] with the table axis a general direction `a` in F_c (a
    /// unit vector, or zero; not checked): the case turns as ω_c(t) = ω(t)·a.
    pub fn new_about(
        unit: &'a Unit,
        point: &GridPoint,
        direction: Vector3<f64>,
        settings: &ClosedLoopSettings,
        rng: ChaCha8Rng,
    ) -> Self {
        let ctl = Controller::design(
            &unit.design,
            point.omega_s,
            point.phi_x,
            point.phi_y,
            &settings.gains,
        );
        let (st, _) = sensor_motion(point.phi_x, point.phi_y, point.omega_s, 0.0);
        let mut x = [0.0; LEN];
        for k in 0..3 {
            x[Q + k] = st.q[k];
            x[Q + 3 + k] = st.qd[k];
        }
        let nz = ctl.gz.len();
        // the one envelope rule: a condition outside the unit's envelope is refused by
        // every run of this simulation
        let refused = crate::grid::check_point(unit, point).err().map(|e| {
            format!(
                "condition (phi_x = {}, phi_y = {}, omega_s = {}): {e}; the unit {} cannot be simulated there",
                point.phi_x, point.phi_y, point.omega_s, unit.name
            )
        });
        Simulation {
            refused,
            truth: &unit.truth,
            ctl,
            z_c: Complex::new(point.phi_x, point.phi_y),
            axis: direction,
            sensors: settings.sensors.model(),
            nt: settings.gains.harmonics.len(),
            nz,
            h: TAU / point.omega_s / settings.steps_per_period as f64,
            steps_per_period: settings.steps_per_period,
            x,
            x_start: x,
            reference_plant: false,
            step: 0,
            rng,
        }
    }

    /// A unit on the table turning at the constant `rate` about `axis`, started on the
    /// exact periodic steady state of model.md §6 (the ideal loop of the true
    /// parameters), with the controller states consistent with it: the plant at the
    /// sensor-mode kinematics at θz = 0 (as [`Simulation::new`]); the tilt integrator
    /// and each tilt resonator holding the mean and that harmonic of the steady coil
    /// currents (with the tilt error zero, the controller's output is
    /// u = g_0 ξ_0 + Σ g_n ξ_n(t), ξ_n(t) = ξ_n(0) e^{i n ωs t}, and u / k_c must be the
    /// steady currents); the spin integrator and resonators likewise for the steady
    /// motor torque; the derivative filter at the commanded tilt. The harmonics
    /// without a resonator (−4, ±6, …) are left to the loop: they set the remaining
    /// transient, together with the O(h⁴) difference between the exact orbit and the
    /// RK4 one. The harmonics come from `STEADY_START_POINTS` equispaced steady
    /// samples per spin period (periodic trapezoidal rule, converged to round-off).
    pub fn at_steady_state(
        unit: &'a Unit,
        point: &GridPoint,
        axis: Axis,
        rate: f64,
        settings: &ClosedLoopSettings,
        rng: ChaCha8Rng,
    ) -> Result<Self, String> {
        Self::at_steady_state_about(unit, point, axis.direction(), rate, settings, rng)
    }

    /// [`Simulation::at_steady_state`] about a general table axis `direction` in F_c
    /// (a unit vector, e.g. (cos β, sin β, 0) for a rate vector (ω_cx, ω_cy) = ω (cos β,
    /// sin β) in the case's x–y plane; ω_cz ≠ 0 is allowed, the steady state of
    /// model.md §6 takes any ω_c): the case turns at ω_c = `rate` · `direction`.
    /// With `direction` = [`Axis::direction`] it is the same run bit for bit.
    pub fn at_steady_state_about(
        unit: &'a Unit,
        point: &GridPoint,
        direction: Vector3<f64>,
        rate: f64,
        settings: &ClosedLoopSettings,
        rng: ChaCha8Rng,
    ) -> Result<Self, String> {
        if !direction.iter().all(|v| v.is_finite()) || (direction.norm() - 1.0).abs() > 1e-9 {
            return Err(format!(
                "table axis {direction:?}: must be a unit vector in F_c"
            ));
        }
        let mut sim = Self::new_about(unit, point, direction, settings, rng);
        if let Some(m) = &sim.refused {
            return Err(m.clone());
        }
        let cond = Condition {
            phi_x: point.phi_x,
            phi_y: point.phi_y,
            omega_s: point.omega_s,
            omega_c: direction * rate,
        };
        cond.check().map_err(|e| e.to_string())?;
        let ctl = &sim.ctl;
        let n = STEADY_START_POINTS;
        let zero = Complex::new(0.0, 0.0);
        let (mut i0, mut t0) = (zero, 0.0);
        let mut ih = vec![zero; ctl.g.len()];
        let mut th = vec![zero; ctl.gz.len()];
        for j in 0..n {
            let a = TAU * j as f64 / n as f64; // ωs t_j
            let smp = sample_at(&unit.truth, &cond, a).map_err(|e| e.to_string())?;
            let i = Complex::new(smp.i_x, smp.i_y);
            i0 += i;
            t0 += smp.t_m;
            for (k, &(nh, _)) in ctl.g.iter().enumerate() {
                ih[k] += i * Complex::from_polar(1.0, -(nh as f64) * a);
            }
            for (k, &(nh, _)) in ctl.gz.iter().enumerate() {
                th[k] += Complex::from_polar(smp.t_m, -(nh as f64) * a);
            }
        }
        let inv = 1.0 / n as f64;
        let set = |x: &mut X, k: usize, v: C64| {
            x[k] = v.re;
            x[k + 1] = v.im;
        };
        let div = |a: C64, g: C64| if g.norm() > 0.0 { a / g } else { zero };
        let mut x = sim.x;
        set(&mut x, XI0, div(i0 * (ctl.k_c * inv), ctl.g0));
        for (k, &(_, g)) in ctl.g.iter().enumerate() {
            set(&mut x, RES + 2 * k, div(ih[k] * (ctl.k_c * inv), g));
        }
        set(&mut x, W, sim.z_c);
        if ctl.gz0 != 0.0 {
            x[ZI] = t0 * inv / ctl.gz0;
        }
        let zr = RES + 2 * sim.nt;
        for (k, &(_, g)) in ctl.gz.iter().enumerate() {
            set(&mut x, zr + 2 * k, div(th[k] * inv, g));
        }
        sim.x = x;
        sim.x_start = x;
        Ok(sim)
    }

    /// How far the run has moved from the state it started on, at the end of a whole
    /// number of spin periods (the spin angle taken modulo those periods). For a run
    /// started by [`Simulation::at_steady_state`] and settled, this is the difference
    /// between the closed loop's periodic orbit (its RK4 discretization, and the
    /// harmonics the resonators do not hold) and the ideal steady state.
    pub fn departure(&self) -> Departure {
        let mut d = [0.0; LEN];
        for (k, v) in d.iter_mut().enumerate() {
            *v = self.x[k] - self.x_start[k];
        }
        let periods = self.step / self.steps_per_period as u64;
        d[Q + 2] -= TAU * periods as f64;
        Departure(d)
    }

    /// Adds a [`Departure`] measured on another run of the same condition and axis to
    /// the start state (typically the settled departure of the previous table rate,
    /// which varies slowly with the rate), so that a test started on the steady state
    /// starts closer to the closed loop's own periodic orbit.
    pub fn add_departure(&mut self, d: &Departure) {
        for k in 0..LEN {
            self.x[k] += d.0[k];
        }
    }

    /// Evaluates the plant by the general routes it was first written with
    /// (`tilt_from_gimbal`, [`tilt_rate`], `generalized_torques`,
    /// `forward_dynamics_reference`: a sin_cos per angle in each, nalgebra matrices
    /// and a Cholesky solve) instead of the fused evaluation; the same equations, for
    /// the benches' baseline and the check that the two agree.
    pub fn use_reference_plant(&mut self, on: bool) {
        self.reference_plant = on;
    }

    /// The loop design in use.
    pub fn controller(&self) -> &Controller {
        &self.ctl
    }

    /// The plant state (θx, θy, θz and rates).
    pub fn state(&self) -> State {
        State {
            q: Vector3::new(self.x[Q], self.x[Q + 1], self.x[Q + 2]),
            qd: Vector3::new(self.x[Q + 3], self.x[Q + 4], self.x[Q + 5]),
        }
    }

    fn c(x: &X, k: usize) -> C64 {
        Complex::new(x[k], x[k + 1])
    }

    /// The controller outputs and the state derivative at time t.
    fn eval(&self, t: f64, x: &X, case: &CaseMotion, nz: &Noise, dx: &mut X) -> Option<Out> {
        let ctl = &self.ctl;
        let ws = ctl.omega_s;
        let q = Vector3::new(x[Q], x[Q + 1], x[Q + 2]);
        let qd = Vector3::new(x[Q + 3], x[Q + 4], x[Q + 5]);
        // One sin_cos per gimbal angle, shared by the tilt, its rate, the coil mapping
        // and the forward dynamics (or, as a baseline, the general route of each).
        let fast = (!self.reference_plant).then(|| {
            let sc = SinCos::of(&q);
            (sc, sc.spin_axis())
        });
        // Sensors: the case-frame tilt (model.md §4), φx = atan2(−n_y, n_z), φy = atan2(n_x, n_z).
        let (fx, fy) = match &fast {
            Some((_, n)) => ((-n[1]).atan2(n[2]), n[0].atan2(n[2])),
            None => tilt_from_gimbal(&q),
        };
        let sm = &self.sensors;
        let z_true = Complex::new(fx, fy);
        let z_m = Complex::new(
            quantize(fx + nz.tilt.0, sm.tilt_resolution),
            quantize(fy + nz.tilt.1, sm.tilt_resolution),
        );
        let thz_m = quantize(q.z, sm.spin_angle_resolution);
        let thzd_m = qd.z + nz.spin_rate;
        // Tilt loop.
        let e = self.z_c - z_m;
        let w = Self::c(x, W);
        let d = if ctl.omega_f > 0.0 {
            (z_m - w) * ctl.omega_f // ż estimate: filtered derivative of the pick-off
        } else {
            let (rx, ry) = match &fast {
                Some((sc, n)) => tilt_rate_sc(sc, n, &qd),
                None => tilt_rate(&q, &qd),
            };
            Complex::new(rx + nz.tilt_rate.0, ry + nz.tilt_rate.1)
        };
        let mut u = -I * ctl.h * ctl.k_p * e - d * ctl.c + ctl.g0 * Self::c(x, XI0);
        for k in 0..self.nt {
            u += ctl.g[k].1 * Self::c(x, RES + 2 * k);
        }
        let i_cmd = u / ctl.k_c;
        // Spin loop: lock θz to ωs t.
        let ez = ws * t - thz_m;
        let ezd = ws - thzd_m;
        let mut t_m = ctl.kz_p * ez + ctl.kz_d * ezd + ctl.gz0 * x[ZI];
        let zr = RES + 2 * self.nt;
        for k in 0..self.nz {
            t_m += 2.0 * (ctl.gz[k].1 * Self::c(x, zr + 2 * k)).re;
        }
        // Plant: the coil mapping of model.md §3 (τ_c = k_c(φ) [i_x, i_y, 0] in F_c on
        // the θx and θy axes a = Rz e_x, b = Rz Rx e_y; as `generalized_torques`), then
        // the forward dynamics.
        let state = State { q, qd };
        let qdd = match &fast {
            Some((sc, _)) => {
                let kc = self.truth.coil_constant(fx, fy);
                let (tx, ty) = (kc * i_cmd.re, kc * i_cmd.im);
                let tg = Vector3::new(
                    tx * sc.cz + ty * sc.sz,
                    tx * (-sc.sz * sc.cx) + ty * (sc.cz * sc.cx),
                    t_m,
                );
                forward_dynamics_sc(self.truth, sc, &state, case, &tg)?
            }
            None => {
                let inputs = Inputs {
                    i_x: i_cmd.re,
                    i_y: i_cmd.im,
                    t_m,
                };
                let tg = generalized_torques(self.truth, &q, &inputs);
                forward_dynamics_reference(self.truth, &state, case, &tg)?
            }
        };
        for k in 0..3 {
            dx[Q + k] = qd[k];
            dx[Q + 3 + k] = qdd[k];
        }
        dx[XI0] = e.re;
        dx[XI0 + 1] = e.im;
        dx[W] = d.re;
        dx[W + 1] = d.im;
        dx[ZI] = ez;
        for k in 0..self.nt {
            let xi = Self::c(x, RES + 2 * k);
            let v = I * (ctl.g[k].0 as f64 * ws) * xi + e;
            dx[RES + 2 * k] = v.re;
            dx[RES + 2 * k + 1] = v.im;
        }
        for k in 0..self.nz {
            let zeta = Self::c(x, zr + 2 * k);
            let v = I * (ctl.gz[k].0 as f64 * ws) * zeta + ez;
            dx[zr + 2 * k] = v.re;
            dx[zr + 2 * k + 1] = v.im;
        }
        Some(Out {
            i_x: i_cmd.re,
            i_y: i_cmd.im,
            tilt_err: self.z_c - z_true,
            spin_rate_err: qd.z - ws,
            spin_angle_err: q.z - ws * t,
            tilt_m: z_m,
            tilt_rate_m: d,
            spin_angle_m: thz_m,
            spin_rate_m: thzd_m,
        })
    }

    fn draw_noise(&mut self) -> Noise {
        let sm = self.sensors;
        if sm.tilt_noise == 0.0 && sm.spin_rate_noise == 0.0 && sm.tilt_rate_noise == 0.0 {
            return Noise::default();
        }
        let mut n = || -> f64 { StandardNormal.sample(&mut self.rng) };
        Noise {
            tilt: (sm.tilt_noise * n(), sm.tilt_noise * n()),
            tilt_rate: (sm.tilt_rate_noise * n(), sm.tilt_rate_noise * n()),
            spin_rate: sm.spin_rate_noise * n(),
        }
    }

    /// The recorded currents: the current sensor's reading of the applied currents.
    fn record(&mut self, i_x: f64, i_y: f64) -> (f64, f64) {
        let sm = self.sensors;
        let (mut a, mut b) = (i_x, i_y);
        if sm.current_noise > 0.0 {
            let na: f64 = StandardNormal.sample(&mut self.rng);
            let nb: f64 = StandardNormal.sample(&mut self.rng);
            a += sm.current_noise * na;
            b += sm.current_noise * nb;
        }
        (
            quantize(a, sm.current_resolution),
            quantize(b, sm.current_resolution),
        )
    }

    /// One RK4 step with the case motion given by `rate(t) → (ω, ω̇)`; returns the
    /// outputs at the start of the step.
    fn rk4(&mut self, case: &dyn Fn(f64) -> CaseMotion) -> Result<Out, String> {
        let h = self.h;
        let t = self.step as f64 * h;
        let nz = self.draw_noise();
        let fail = || "singular mass matrix (the state left the physical range)".to_string();
        // Only the states in use (plant, integrators, filter, resonators) are advanced.
        let na = RES + 2 * (self.nt + self.nz);
        let x0 = self.x;
        let mut k1 = [0.0; LEN];
        let mut k2 = [0.0; LEN];
        let mut k3 = [0.0; LEN];
        let mut k4 = [0.0; LEN];
        let out = self.eval(t, &x0, &case(t), &nz, &mut k1).ok_or_else(fail)?;
        let mut xt = [0.0; LEN];
        for i in 0..na {
            xt[i] = x0[i] + 0.5 * h * k1[i];
        }
        self.eval(t + 0.5 * h, &xt, &case(t + 0.5 * h), &nz, &mut k2)
            .ok_or_else(fail)?;
        for i in 0..na {
            xt[i] = x0[i] + 0.5 * h * k2[i];
        }
        self.eval(t + 0.5 * h, &xt, &case(t + 0.5 * h), &nz, &mut k3)
            .ok_or_else(fail)?;
        for i in 0..na {
            xt[i] = x0[i] + h * k3[i];
        }
        self.eval(t + h, &xt, &case(t + h), &nz, &mut k4)
            .ok_or_else(fail)?;
        for i in 0..na {
            self.x[i] = x0[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        self.step += 1;
        if !self.x.iter().all(|v| v.is_finite())
            || self.x[Q].abs() > 0.5
            || self.x[Q + 1].abs() > 0.5
        {
            return Err(format!(
                "the loop diverged at t = {:.4} s (gimbal angles {:.3e}, {:.3e} rad)",
                t + h,
                self.x[Q],
                self.x[Q + 1]
            ));
        }
        Ok(out)
    }

    /// Runs a profile; returns one [`WindowMean`] per averaging segment. Each segment
    /// lasts a whole number of spin periods; averages use the left-point (periodic
    /// trapezoidal) rule over the window's steps.
    pub fn run(&mut self, profile: &[Segment]) -> Result<Vec<WindowMean>, String> {
        self.run_with(profile, &mut |_| {})
    }

    /// [`Simulation::run`], calling `probe` at every step point (time series, for
    /// diagnostics and long runs).
    pub fn run_with(
        &mut self,
        profile: &[Segment],
        probe: &mut dyn FnMut(&Sample),
    ) -> Result<Vec<WindowMean>, String> {
        if let Some(m) = &self.refused {
            return Err(m.clone());
        }
        let mut means = Vec::new();
        for seg in profile {
            let n = seg.periods() * self.steps_per_period;
            let t0 = self.step as f64 * self.h;
            let dur = n as f64 * self.h;
            let seg = *seg;
            let axis = self.axis;
            let case = move |t: f64| {
                let x = if dur > 0.0 {
                    ((t - t0) / dur).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let (w, wd) = seg.rate(x, dur);
                CaseMotion {
                    omega: axis * w,
                    omega_dot: axis * wd,
                }
            };
            let average = matches!(seg, Segment::Hold { average: true, .. });
            let (mut sx, mut sy, mut ex, mut ey, mut e2, mut s2) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            for _ in 0..n {
                let t = self.step as f64 * self.h;
                let o = self.rk4(&case)?;
                let current = if average {
                    Some(self.record(o.i_x, o.i_y))
                } else {
                    None
                };
                probe(&Sample {
                    t,
                    i_x: o.i_x,
                    i_y: o.i_y,
                    tilt_error: (o.tilt_err.re, o.tilt_err.im),
                    spin_rate_error: o.spin_rate_err,
                    spin_angle_error: o.spin_angle_err,
                    averaging: average,
                    tilt_reading: (o.tilt_m.re, o.tilt_m.im),
                    spin_rate_reading: o.spin_rate_m,
                    current_reading: current,
                });
                if let Some((a, b)) = current {
                    sx += a;
                    sy += b;
                    ex += o.tilt_err.re;
                    ey += o.tilt_err.im;
                    e2 += o.tilt_err.norm_sqr();
                    s2 += o.spin_rate_err * o.spin_rate_err;
                }
            }
            if let (true, Segment::Hold { rate, .. }) = (average, seg) {
                let inv = 1.0 / n as f64;
                means.push(WindowMean {
                    table_rate: rate,
                    i_x: sx * inv,
                    i_y: sy * inv,
                    tilt_error_mean: (ex * inv, ey * inv),
                    tilt_error_rms: (e2 * inv).sqrt(),
                    spin_rate_error_rms: (s2 * inv).sqrt(),
                });
            }
        }
        Ok(means)
    }
}

impl Simulation<'_> {
    /// Runs a time-varying table motion about x_c and y_c at once
    /// ([`TableProfile`]) for `duration` seconds (rounded up to whole steps),
    /// calling `record` at every step point with what the sensors read
    /// ([`SensorSample`]). The table axis given at construction is not used here; the
    /// current sensor is read (and its noise drawn) at every sample. Time continues
    /// from the steps already taken, and the profile's time origin is where this run
    /// starts.
    pub fn run_table_profile(
        &mut self,
        profile: &TableProfile,
        duration: f64,
        record: &mut dyn FnMut(&SensorSample),
    ) -> Result<(), String> {
        if let Some(m) = &self.refused {
            return Err(m.clone());
        }
        profile.check()?;
        if !duration.is_finite() || duration < 0.0 {
            return Err(format!(
                "duration = {duration}: must be finite and non-negative (s)"
            ));
        }
        let n = (duration / self.h).ceil() as u64;
        let t0 = self.step as f64 * self.h;
        let case = |t: f64| profile.motion(t - t0);
        for _ in 0..n {
            let t = self.step as f64 * self.h;
            let o = self.rk4(&case)?;
            let (i_x, i_y) = self.record(o.i_x, o.i_y);
            let m = profile.motion(t - t0);
            record(&SensorSample {
                t: t - t0,
                table_rate: (m.omega.x, m.omega.y),
                table_acceleration: (m.omega_dot.x, m.omega_dot.y),
                tilt: (o.tilt_m.re, o.tilt_m.im),
                tilt_rate: (o.tilt_rate_m.re, o.tilt_rate_m.im),
                spin_angle: o.spin_angle_m,
                spin_rate: o.spin_rate_m,
                i_x,
                i_y,
                tilt_error: (o.tilt_err.re, o.tilt_err.im),
            });
        }
        Ok(())
    }
}

/// The noise RNG of one run: ChaCha8 seeded with the master seed, on a stream
/// derived from the condition index and the axis, so that every run has its own
/// reproducible sequence whatever the thread that runs it.
pub fn run_rng(seed: u64, condition: usize, axis: Axis) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let a = match axis {
        Axis::X => 0,
        Axis::Y => 1,
        Axis::XY => 2,
    };
    rng.set_stream(condition as u64 * 4 + a);
    // Touch the generator so that an unused one is still well defined.
    let _ = rng.random::<u32>();
    rng
}

/// The noise RNG of one table rate's run started on the steady state ([`Start::Steady`]):
/// ChaCha8 seeded with the master seed, on a stream given by the condition index,
/// the axis and the index of the table rate (top bit set, so that these streams are
/// apart from those of [`run_rng`]); independent of the thread that runs the test.
pub fn test_rng(seed: u64, condition: usize, axis: Axis, rate_index: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let a = match axis {
        Axis::X => 0,
        Axis::Y => 1,
        Axis::XY => 2,
    };
    rng.set_stream(1 << 63 | (condition as u64 * 4 + a) << 20 | rate_index as u64);
    let _ = rng.random::<u32>();
    rng
}

/// The closed-loop tests of one axis at one condition started on the steady state
/// ([`Start::Steady`]), one run per table rate, in the order of `rates`: the first
/// run starts on the exact steady state ([`Simulation::at_steady_state`]) and settles
/// `steady_settle_periods`; each next one starts on its own rate's steady state plus
/// the departure the previous run had settled to ([`Simulation::departure`]) and
/// settles `steady_rate_settle_periods`; each then averages over `average_periods`.
/// `rng(k)` is the noise generator of the k-th rate's run.
pub fn simulate_axis_from_steady(
    unit: &Unit,
    point: &GridPoint,
    axis: Axis,
    rates: &[f64],
    settings: &ClosedLoopSettings,
    rng: &dyn Fn(usize) -> ChaCha8Rng,
) -> Result<Vec<WindowMean>, String> {
    let mut dep: Option<Departure> = None;
    let mut out = Vec::with_capacity(rates.len());
    for (k, &w) in rates.iter().enumerate() {
        let mut sim = Simulation::at_steady_state(unit, point, axis, w, settings, rng(k))?;
        let settle = match &dep {
            Some(d) => {
                sim.add_departure(d);
                settings.steady_rate_settle_periods
            }
            None => settings.steady_settle_periods,
        };
        let m = sim.run(&[
            Segment::Hold {
                rate: w,
                periods: settle,
                average: false,
            },
            Segment::Hold {
                rate: w,
                periods: settings.average_periods,
                average: true,
            },
        ])?;
        dep = Some(sim.departure());
        out.push(m[0]);
    }
    Ok(out)
}

/// The closed-loop test of one axis at one condition: the Section 4.2 profile
/// ([`test_profile`]) over `rates`; one window mean per rate.
pub fn simulate_axis(
    unit: &Unit,
    point: &GridPoint,
    axis: Axis,
    rates: &[f64],
    settings: &ClosedLoopSettings,
    rng: ChaCha8Rng,
) -> Result<Vec<WindowMean>, String> {
    let mut sim = Simulation::new(unit, point, axis, settings, rng);
    sim.run(&test_profile(rates, settings))
}
