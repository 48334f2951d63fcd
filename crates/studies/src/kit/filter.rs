//! Causal filters on the sensor streams (the moving averages of the dynamic study:
//! docs/dynamic.md), shared by the dynamic and coupled-loop studies.
use crate::error::{ensure_setting, Result};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// A filter's own response as curve segments of (f Hz, gain dB, phase °)
/// ([`Filter::response_curve`]).
pub type ResponseCurve = Vec<Vec<(f64, f64, f64)>>;

/// A causal filter on the sensor streams (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Filter {
    /// No filter.
    Raw,
    /// Boxcar over one spin period of samples.
    MovingAverage,
    /// Two spin-period boxcars in cascade.
    TwoStage,
    /// Two first-order stages with their pole at `corner` Hz.
    CriticallyDamped {
        /// The stages' corner frequency, Hz.
        corner: f64,
    },
}

impl Filter {
    /// A short name for tables and files.
    pub fn name(&self) -> String {
        match self {
            Filter::Raw => "raw".into(),
            Filter::MovingAverage => "MA(T)".into(),
            Filter::TwoStage => "MA(T)²".into(),
            Filter::CriticallyDamped { corner } => format!("CD2({corner} Hz)"),
        }
    }

    /// A key for file and column names (`raw`, `ma`, `ma2`, `cd2`).
    pub fn key(&self) -> &'static str {
        match self {
            Filter::Raw => "raw",
            Filter::MovingAverage => "ma",
            Filter::TwoStage => "ma2",
            Filter::CriticallyDamped { .. } => "cd2",
        }
    }

    /// Checks the parameters.
    pub fn check(&self) -> Result<()> {
        if let Filter::CriticallyDamped { corner } = self {
            ensure_setting!(
                corner.is_finite() && *corner > 0.0 && *corner <= 1e4,
                "corner",
                "filter CriticallyDamped: `corner` = {corner} Hz: expected 0 < corner ≤ 1e4"
            );
        }
        Ok(())
    }

    /// The exact discrete transfer function H(e^{iωh}) at frequency `f` (Hz) for the
    /// sample step `h` (s) and `n` samples per spin period.
    pub fn response(&self, f: f64, h: f64, n: usize) -> (f64, f64) {
        let w = TAU * f * h; // rad per sample
        let boxcar = || {
            let nf = n as f64;
            let mag = if w.abs() < 1e-12 {
                1.0
            } else {
                (nf * w / 2.0).sin() / (nf * (w / 2.0).sin())
            };
            // Complex value: e^{−iw(n−1)/2} · mag (mag may be negative past a zero).
            let ph = -w * (nf - 1.0) / 2.0;
            (mag * ph.cos(), mag * ph.sin())
        };
        let mul = |a: (f64, f64), b: (f64, f64)| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
        match *self {
            Filter::Raw => (1.0, 0.0),
            Filter::MovingAverage => boxcar(),
            Filter::TwoStage => {
                let b = boxcar();
                mul(b, b)
            }
            Filter::CriticallyDamped { corner } => {
                let alpha = 1.0 - (-TAU * corner * h).exp();
                // α / (1 − (1−α) e^{−iw})
                let (c, s) = (w.cos(), w.sin());
                let den = (1.0 - (1.0 - alpha) * c, (1.0 - alpha) * s);
                let d2 = den.0 * den.0 + den.1 * den.1;
                let one = (alpha * den.0 / d2, -alpha * den.1 / d2);
                mul(one, one)
            }
        }
    }

    /// The filter's own response H(e^{iωh}) at `points` + 1 frequencies spaced evenly
    /// in ln f from `f0` to `f1` Hz, as curve segments of (f Hz, gain dB, phase °,
    /// unwrapped along f). A segment ends where the response passes a zero (|H| <
    /// 1e−6, where the gain in dB has no value) or the phase jumps by more than 90°
    /// (the sinc's change of sign), so that neither is drawn as a spike; segments of
    /// one point are dropped.
    ///
    /// ```
    /// use gyrowheel_studies::kit::filter::Filter;
    /// // 100 samples per period of 10 ms: the moving average's first zero is at 100 Hz.
    /// let (h, n) = (1e-4, 100);
    /// let segs = Filter::MovingAverage.response_curve(h, n, 1.0, 1000.0, 300);
    /// assert!(segs.len() >= 2, "split at the zeros");
    /// let (f, db, ph) = segs[0][0];
    /// assert_eq!(f, 1.0);
    /// // At 1 Hz: |H| = sin(πfnh)/(n sin(πfh)) ≈ 1 − (πf)²((nh)² − h²)/6, a loss of
    /// // 1.4e-3 dB, and the phase is the delay (n − 1)h/2 = 4.95 ms.
    /// assert!((db + 1.43e-3).abs() < 1e-5, "{db}");
    /// assert!((ph + 360.0 * f * 4.95e-3).abs() < 1e-9);
    /// // The first segment ends below the first zero.
    /// assert!(segs[0].last().unwrap().0 < 100.0);
    /// assert_eq!(Filter::Raw.response_curve(h, n, 1.0, 10.0, 4).concat().len(), 5);
    /// ```
    pub fn response_curve(
        &self,
        h: f64,
        n: usize,
        f0: f64,
        f1: f64,
        points: usize,
    ) -> ResponseCurve {
        let mut segs: ResponseCurve = vec![Vec::new()];
        let mut prev: Option<f64> = None;
        let m = points.max(1) as f64;
        for i in 0..=points.max(1) {
            let fq = f0 * (f1 / f0).powf(i as f64 / m);
            let (re, im) = self.response(fq, h, n);
            let mag = re.hypot(im);
            let raw = im.atan2(re).to_degrees();
            let ph = match prev {
                None => raw,
                Some(p) => p + (raw - p + 180.0).rem_euclid(360.0) - 180.0,
            };
            let jump = prev.is_some_and(|p| (ph - p).abs() > 90.0);
            if mag < 1e-6 || jump {
                if segs.last().is_some_and(|s| !s.is_empty()) {
                    segs.push(Vec::new());
                }
                if mag < 1e-6 {
                    prev = None;
                    continue;
                }
            }
            prev = Some(ph);
            if let Some(s) = segs.last_mut() {
                s.push((fq, 20.0 * mag.log10(), ph));
            }
        }
        segs.retain(|s| s.len() > 1);
        segs
    }

    /// The DC group delay of the exact discrete filter, s.
    pub fn delay(&self, h: f64, n: usize) -> f64 {
        match *self {
            Filter::Raw => 0.0,
            Filter::MovingAverage => (n as f64 - 1.0) / 2.0 * h,
            Filter::TwoStage => (n as f64 - 1.0) * h,
            Filter::CriticallyDamped { corner } => {
                let alpha = 1.0 - (-TAU * corner * h).exp();
                2.0 * (1.0 - alpha) / alpha * h
            }
        }
    }
}

/// The running state of a [`Filter`] on `C` channels.
#[derive(Debug, Clone)]
///
/// ```
/// use gyrowheel_studies::kit::filter::{Filter, FilterState};
/// let (h, n) = (1e-4, 8);
/// // A constant passes every filter unchanged (unit gain at DC, initialized on the
/// // first input).
/// for f in [Filter::Raw, Filter::MovingAverage, Filter::TwoStage,
///           Filter::CriticallyDamped { corner: 5.0 }] {
///     let mut st = FilterState::<2>::new(f, h, n);
///     for _ in 0..50 {
///         let y = st.push([1.5, -2.0]);
///         assert!((y[0] - 1.5).abs() < 1e-12 && (y[1] + 2.0).abs() < 1e-12);
///     }
///     assert_eq!(f.response(0.0, h, n), (1.0, 0.0));
/// }
/// // The moving average of a ramp lags it by its delay (n − 1)h/2.
/// let mut ma = FilterState::<1>::new(Filter::MovingAverage, h, n);
/// let mut y = [0.0];
/// for k in 0..100 {
///     y = ma.push([k as f64 * h]);
/// }
/// assert!((99.0 * h - y[0] - Filter::MovingAverage.delay(h, n)).abs() < 1e-15);
/// ```
pub struct FilterState<const C: usize> {
    filter: Filter,
    n: usize,
    alpha: f64,
    /// Boxcar rings (one per stage) and their running sums.
    rings: Vec<Vec<[f64; C]>>,
    sums: Vec<[f64; C]>,
    pos: usize,
    /// First-order stages' outputs.
    stages: [[f64; C]; 2],
    started: bool,
}

impl<const C: usize> FilterState<C> {
    /// A filter at sample step `h` (s) with `n` samples per spin period (n ≥ 1).
    pub fn new(filter: Filter, h: f64, n: usize) -> Self {
        let n = n.max(1);
        let stages = match filter {
            Filter::MovingAverage => 1,
            Filter::TwoStage => 2,
            _ => 0,
        };
        let alpha = match filter {
            Filter::CriticallyDamped { corner } => 1.0 - (-TAU * corner * h).exp(),
            _ => 1.0,
        };
        FilterState {
            filter,
            n,
            alpha,
            rings: vec![vec![[0.0; C]; n]; stages],
            sums: vec![[0.0; C]; stages],
            pos: 0,
            stages: [[0.0; C]; 2],
            started: false,
        }
    }

    /// Takes one sample; returns the filter's output at this sample.
    pub fn push(&mut self, x: [f64; C]) -> [f64; C] {
        if !self.started {
            self.started = true;
            for (r, s) in self.rings.iter_mut().zip(self.sums.iter_mut()) {
                r.fill(x);
                for c in 0..C {
                    s[c] = x[c] * self.n as f64;
                }
            }
            self.stages = [x, x];
        }
        match self.filter {
            Filter::Raw => x,
            Filter::CriticallyDamped { .. } => {
                let a = self.alpha;
                let [s0, s1] = &mut self.stages;
                for ((y0, y1), xc) in s0.iter_mut().zip(s1.iter_mut()).zip(x) {
                    *y0 += a * (xc - *y0);
                    *y1 += a * (*y0 - *y1);
                }
                self.stages[1]
            }
            Filter::MovingAverage | Filter::TwoStage => {
                let inv = 1.0 / self.n as f64;
                let mut v = x;
                let wrap = self.pos + 1 == self.n;
                for (ring, sum) in self.rings.iter_mut().zip(self.sums.iter_mut()) {
                    let old = ring[self.pos];
                    ring[self.pos] = v;
                    for c in 0..C {
                        sum[c] += v[c] - old[c];
                    }
                    if wrap {
                        // Re-sum once per period: no drift of the running sum.
                        let mut s = [0.0; C];
                        for r in ring.iter() {
                            for c in 0..C {
                                s[c] += r[c];
                            }
                        }
                        *sum = s;
                    }
                    for c in 0..C {
                        v[c] = sum[c] * inv;
                    }
                }
                self.pos = if wrap { 0 } else { self.pos + 1 };
                v
            }
        }
    }
}
