//! The compiled, allocation-free form of the four networks of Eq. (26) and the rate
//! estimate of Eq. (28).
//!
//! # Layout
//!
//! The hidden neurons of the four networks are packed one after the other into
//! *lanes* (δ_rex first, then δ_rey, k_tx, k_ty; at most [`MAX_HIDDEN`] each), in
//! chunks of [`CHUNK`] lanes, structure-of-arrays. Lane `l`, hidden neuron `j` of
//! network `m`, holds
//!
//! * `c[i][l]`: the centre of input `i`'s range, so that Eq. (23) is
//!   `x̄_i = g_i (x_i − c_i)` (for a constant range `g_i = 1`, `c_i = xmin + 1`:
//!   mapminmax's gain-1 mapping, `x_min ↦ −1`),
//! * `w[i][l] = ¹W_{i,j} · g_i`: the input weight with the gain folded in,
//! * `b[l] = ¹b_j`, `v[l] = ²W_{j,1}`.
//!
//! So the pre-activation of a lane is `n = ((b + w₀(φx − c₀)) + w₁(φy − c₁)) + w₂(ωs − c₂)`
//! (each `+ w·(…)` one fused multiply-add with the `fma` feature, see [`crate::tanh::madd`]),
//! the same for every lane whatever network it belongs to: one estimate is a
//! vectorizable loop over all lanes followed by four short sums. Unused lanes of
//! the last chunk are zero. Each network's head holds `²b₁` and the un-mapping of
//! its target, `y = h·ȳ + c` with `h = (ymax − ymin)/2`, `c = ymin + h`.
//!
//! # Evaluation order (so that one sample and a batch give the same bits)
//!
//! For network `m` with `n_h` neurons, `p_j = v_j · tansig(n_j)` (Eq. 27), partial sums
//! `s_q = Σ_{j ≡ q mod 4} p_j` in increasing `j`, `ȳ = ²b₁ + ((s₀ + s₁) + (s₂ + s₃))`
//! (purelin), `y = h·ȳ + c`. Then Eq. (28)/(18):
//! `ω_cx = −(k_ty·i_y) − δ_rex`, `ω_cy = k_tx·i_x − δ_rey`. The single-sample path
//! vectorizes across lanes, the batched path across samples; both perform exactly
//! these IEEE operations, so their results are identical bit for bit.
use crate::baseline::{self, BaselineKind, N_BASE};
use crate::envelope::{EnvelopeCheck, EnvelopeFlags, EnvelopeLimits};
use crate::error::{BatchError, ModelError, NetId};
use crate::tanh::{madd, FastTanh, LibmTanh, Tansig};

/// Number of network inputs (φx, φy, ωs).
pub const N_INPUTS: usize = 3;
/// Largest number of hidden neurons per network in the compiled form.
pub const MAX_HIDDEN: usize = 16;
/// Lanes per chunk of the packed layout.
pub const CHUNK: usize = 8;
const MAX_LANES: usize = 4 * MAX_HIDDEN;
const MAX_CHUNKS: usize = MAX_LANES / CHUNK;
/// Samples per block of the batched path.
pub const BLOCK: usize = 16;

/// A min-max range of Eq. (23) (no_std twin of `model::MinMax`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// The smallest value of the variable over the training data (maps to −1).
    pub xmin: f64,
    /// The largest value (maps to +1).
    pub xmax: f64,
}

/// The parameters of one trained network, borrowed (Eq. 21 with one hidden layer).
///
/// `w1` is hidden-major: `w1[j * n_inputs + i]` is ¹W_{i,j}; `b1[j]` is ¹b_j, `w2[j]`
/// is ²W_{j,1}, `b2` is ²b₁ (the model-file convention).
#[derive(Debug, Clone, Copy)]
pub struct NetParams<'a> {
    /// Inputs of the network (3: φx, φy, ωs, in that order).
    pub n_inputs: usize,
    /// Hidden neurons (the paper: 10; at most [`MAX_HIDDEN`]).
    pub n_hidden: usize,
    /// The Eq. (23) range of each input, `n_inputs` of them.
    pub input_map: &'a [Range],
    /// The Eq. (23) range of the target, undone on the output.
    pub target_map: Range,
    /// Input weights ¹W, hidden-major, `n_hidden × n_inputs`.
    pub w1: &'a [f64],
    /// Hidden biases ¹b, `n_hidden`.
    pub b1: &'a [f64],
    /// Output weights ²W, `n_hidden`.
    pub w2: &'a [f64],
    /// Output bias ²b₁.
    pub b2: f64,
}

/// One row of telemetry: tilt angles φx, φy (rad), spin rate ωs (rad/s), torque-coil
/// currents i_x, i_y (A).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Telemetry {
    /// Case-frame tilt φx, rad (model.md §4).
    pub phi_x: f64,
    /// Case-frame tilt φy, rad.
    pub phi_y: f64,
    /// Spin rate ωs = θ̇z, rad/s.
    pub omega_s: f64,
    /// Torque-coil current i_x, A.
    pub i_x: f64,
    /// Torque-coil current i_y, A.
    pub i_y: f64,
}

/// The estimated spacecraft rates ω_cx, ω_cy (rad/s, Eq. 28) and the envelope flag.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RateEstimate {
    /// The spacecraft rate about x_c, ω_cx, rad/s (NaN when it cannot be given).
    pub omega_cx: f64,
    /// The spacecraft rate about y_c, ω_cy, rad/s.
    pub omega_cy: f64,
    /// The row is inside the trained envelope (`flags.in_envelope()`).
    pub in_envelope: bool,
    /// Why it is not, if it is not.
    pub flags: EnvelopeFlags,
}

/// The four network outputs of Eq. (26) at one operating point, SI.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Coefficients {
    /// δ_rex, rad/s
    pub delta_rex: f64,
    /// δ_rey, rad/s
    pub delta_rey: f64,
    /// k_tx, (rad/s)/A
    pub k_tx: f64,
    /// k_ty, (rad/s)/A
    pub k_ty: f64,
}

/// Telemetry as columns (structure of arrays), all of the same length.
#[derive(Debug, Clone, Copy)]
pub struct TelemetryColumns<'a> {
    /// Tilt φx per row, rad.
    pub phi_x: &'a [f64],
    /// Tilt φy per row, rad.
    pub phi_y: &'a [f64],
    /// Spin rate ωs per row, rad/s.
    pub omega_s: &'a [f64],
    /// Coil current i_x per row, A.
    pub i_x: &'a [f64],
    /// Coil current i_y per row, A.
    pub i_y: &'a [f64],
}

/// Output columns of a batched estimate, of the input's length.
#[derive(Debug)]
pub struct RateColumns<'a> {
    /// Where ω_cx goes, per row, rad/s.
    pub omega_cx: &'a mut [f64],
    /// Where ω_cy goes, per row, rad/s.
    pub omega_cy: &'a mut [f64],
    /// Per row; `flags[k].in_envelope()` is the `in_envelope` flag.
    pub flags: &'a mut [EnvelopeFlags],
}

/// The rate estimate from telemetry (φx, φy, ωs, i_x, i_y → ω_cx, ω_cy), whatever the
/// model behind it: the paper's [`PaperEstimator`] (the four networks of Eq. 26 in
/// Eq. 28) and the coupled second-order model's
/// [`CoupledEstimator`](crate::coupled::CoupledEstimator) both implement it, so that a
/// caller holding a `&dyn RateEstimator` serves either model file. The extended coupled
/// model ([`ExtendedCoupled`](crate::coupled::ExtendedCoupled)) does not: it takes the
/// aux inputs ω_cz and ω̇_c as well, and without them is its base estimator.
///
/// Every method is allocation-free and `no_std`; each runs the fastest instruction
/// set the CPU offers (chosen at run time). Every estimate carries the envelope check
/// of its row ([`RateEstimate::flags`]): a row outside the envelope is estimated all
/// the same, and flagged; a row with a non-finite or out-of-range input, or whose
/// rates the model cannot give, gets NaN rates and says why
/// ([`crate::envelope::settle`], the one rule for every estimator).
pub trait RateEstimator {
    /// One estimate.
    fn estimate(&self, t: &Telemetry) -> RateEstimate;
    /// A batch, rows of structs. `out.len()` must equal `input.len()`.
    fn estimate_slice(
        &self,
        input: &[Telemetry],
        out: &mut [RateEstimate],
    ) -> Result<(), BatchError>;
    /// A batch, columns. All slices must have the same length.
    fn estimate_columns(
        &self,
        input: TelemetryColumns<'_>,
        out: RateColumns<'_>,
    ) -> Result<(), BatchError>;
    /// The envelope the model was trained (paper kind) or calibrated (coupled kind)
    /// over, against which each row is checked.
    fn envelope(&self) -> &EnvelopeCheck;
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C, align(64))]
struct Chunk {
    c: [[f64; CHUNK]; N_INPUTS],
    w: [[f64; CHUNK]; N_INPUTS],
    b: [f64; CHUNK],
    v: [f64; CHUNK],
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Head {
    n: usize,
    /// Centres of the network's input ranges (every lane of the network holds them).
    c_in: [f64; N_INPUTS],
}

/// The heads' `²b₁` and un-mapping `y = h·ȳ + c` by network (Eq. 26 order), side by
/// side so that the last step of one estimate is 4-lane operations.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct HeadVectors {
    b2: [f64; 4],
    h: [f64; 4],
    c: [f64; 4],
}

/// The paper's estimator (Eq. 28) compiled from four networks: fixed-size arrays,
/// no allocation, `no_std`.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperEstimator {
    chunks: [Chunk; MAX_CHUNKS],
    n_chunks: usize,
    heads: [Head; 4],
    head_v: HeadVectors,
    envelope: EnvelopeCheck,
    /// Physics-shaped baseline coefficients per network (all 0: none, the paper's
    /// networks exactly); see [`crate::baseline`].
    baseline: [[f64; N_BASE]; 4],
    /// The same, network-minor (`base_t[j][m]`), for the four-at-once evaluation.
    base_t: [[f64; 4]; N_BASE],
    has_baseline: bool,
}

/// One lane of the compiled layout (lane `4j + m`).
pub(crate) struct LaneParts {
    pub w: [f64; N_INPUTS],
    pub b: f64,
    pub v: f64,
}

/// The compiled values by network (without the lanes, see [`PaperEstimator::lane`]).
pub(crate) struct Heads {
    pub c_in: [[f64; N_INPUTS]; 4],
    pub b2: [f64; 4],
    pub h: [f64; 4],
    pub c: [f64; 4],
    pub base_t: [[f64; 4]; N_BASE],
    pub has_baseline: bool,
}

/// Lanes of the compiled form (every chunk's, padding included).
pub(crate) const N_LANES: usize = MAX_LANES;

/// The lane of hidden neuron `j` of network `m` (Eq. 26 order): neuron-major, so that
/// the four networks' partial sums are vertical additions.
#[inline(always)]
const fn lane_of(m: usize, j: usize) -> usize {
    4 * j + m
}

/// Gain and centre of Eq. (23): `x̄ = g (x − c)`; inverse `x = h x̄ + c`, `h = 1/g`.
fn map_params(r: Range) -> (f64, f64, f64) {
    if r.xmax == r.xmin {
        (1.0, 1.0, r.xmin + 1.0)
    } else {
        let h = 0.5 * (r.xmax - r.xmin);
        (1.0 / h, h, r.xmin + h)
    }
}

fn check_range(net: NetId, input: Option<usize>, r: Range) -> Result<(), ModelError> {
    let ok = r.xmin.is_finite()
        && r.xmax.is_finite()
        && r.xmin <= r.xmax
        && (r.xmax - r.xmin).is_finite()
        && (r.xmax == r.xmin || (2.0 / (r.xmax - r.xmin)).is_finite());
    if ok {
        Ok(())
    } else {
        Err(ModelError::Range {
            net,
            input,
            xmin: r.xmin,
            xmax: r.xmax,
        })
    }
}

fn check_net(net: NetId, p: &NetParams<'_>) -> Result<(), ModelError> {
    if p.n_inputs != N_INPUTS {
        return Err(ModelError::Inputs {
            net,
            n_inputs: p.n_inputs,
        });
    }
    if p.n_hidden == 0 || p.n_hidden > MAX_HIDDEN {
        return Err(ModelError::Hidden {
            net,
            n_hidden: p.n_hidden,
        });
    }
    let nh = p.n_hidden;
    for (field, found, expected) in [
        ("input_map", p.input_map.len(), N_INPUTS),
        ("w1", p.w1.len(), nh * N_INPUTS),
        ("b1", p.b1.len(), nh),
        ("w2", p.w2.len(), nh),
    ] {
        if found != expected {
            return Err(ModelError::Length {
                net,
                field,
                found,
                expected,
            });
        }
    }
    for (field, vals) in [("w1", p.w1), ("b1", p.b1), ("w2", p.w2)] {
        if let Some((index, &value)) = vals.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ModelError::NonFinite {
                net,
                field,
                index,
                value,
            });
        }
    }
    if !p.b2.is_finite() {
        return Err(ModelError::NonFinite {
            net,
            field: "b2",
            index: 0,
            value: p.b2,
        });
    }
    for (i, r) in p.input_map.iter().enumerate() {
        check_range(net, Some(i), *r)?;
    }
    check_range(net, None, p.target_map)?;
    // the folded weights must stay finite too
    for j in 0..nh {
        for (i, r) in p.input_map.iter().enumerate() {
            let (g, _, _) = map_params(*r);
            let w = p.w1[j * N_INPUTS + i] * g;
            if !w.is_finite() {
                return Err(ModelError::TooLarge {
                    net,
                    field: "w1",
                    index: j * N_INPUTS + i,
                    value: p.w1[j * N_INPUTS + i],
                });
            }
        }
    }
    Ok(())
}

/// The checks of [`PaperEstimator::with_baseline`].
fn check_baseline(coef: &[&[f64]; 4]) -> Result<(), ModelError> {
    for (m, c) in coef.iter().enumerate() {
        if c.is_empty() {
            continue;
        }
        let kind = BaselineKind::of_slot(m);
        let net = NetId::ALL[m];
        if c.len() != kind.len() {
            return Err(ModelError::Length {
                net,
                field: "baseline",
                found: c.len(),
                expected: kind.len(),
            });
        }
        if let Some((index, &value)) = c.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ModelError::NonFinite {
                net,
                field: "baseline",
                index,
                value,
            });
        }
    }
    Ok(())
}

impl PaperEstimator {
    /// Compiles the four networks `[δ_rex, δ_rey, k_tx, k_ty]` (Eq. 26 order) and the
    /// envelope, after checking them: `n_inputs = 3`, `1 ≤ n_hidden ≤ MAX_HIDDEN`,
    /// lengths `w1 = 3·n_h`, `b1 = w2 = n_h`, `input_map = 3`, all weights finite,
    /// ranges finite and not inverted, envelope valid.
    pub fn new(nets: [NetParams<'_>; 4], envelope: EnvelopeLimits) -> Result<Self, ModelError> {
        let mut slot = core::mem::MaybeUninit::uninit();
        Self::init_in_place(&mut slot, nets, envelope, [&[]; 4])?;
        // SAFETY: `init_in_place` returned Ok: the object is initialized.
        Ok(unsafe { slot.assume_init() })
    }

    /// [`PaperEstimator::new`] followed by [`PaperEstimator::with_baseline`], built in
    /// the caller's storage (a `static`, a `Box::new_uninit`, a C caller's object):
    /// every argument is checked first, then the object is written in place, so the
    /// stack holds no copy of it. On error nothing is written.
    pub fn init_in_place<'a>(
        slot: &'a mut core::mem::MaybeUninit<Self>,
        nets: [NetParams<'_>; 4],
        envelope: EnvelopeLimits,
        baseline: [&[f64]; 4],
    ) -> Result<&'a mut Self, ModelError> {
        for (id, p) in NetId::ALL.iter().zip(nets.iter()) {
            check_net(*id, p)?;
        }
        let envelope = EnvelopeCheck::new(envelope)?;
        check_baseline(&baseline)?;
        let p = slot.as_mut_ptr();
        // SAFETY: `p` is valid for writes of a `PaperEstimator`; every field of it is
        // plain data (f64, usize, bool arrays and structs of them) for which zero bytes
        // are a valid value (0.0, 0, false), so after the fill it is initialized.
        let e = unsafe {
            p.write_bytes(0, 1);
            &mut *p
        };
        e.envelope = envelope;
        e.fill(&nets);
        e.set_baseline(&baseline);
        Ok(e)
    }

    /// Writes the compiled networks into a zeroed object (checked arguments).
    fn fill(&mut self, nets: &[NetParams<'_>; 4]) {
        let mut n_lanes = 0usize;
        for (m, p) in nets.iter().enumerate() {
            let maps: [(f64, f64, f64); N_INPUTS] =
                core::array::from_fn(|i| map_params(p.input_map[i]));
            for j in 0..p.n_hidden.min(MAX_HIDDEN) {
                // neuron-major, network-minor: lane 4j + m
                let lane = lane_of(m, j);
                n_lanes = n_lanes.max(lane + 1);
                let ch = &mut self.chunks[(lane / CHUNK) % MAX_CHUNKS];
                let k = lane % CHUNK;
                for (i, &(g, _, c)) in maps.iter().enumerate() {
                    ch.c[i][k] = c;
                    ch.w[i][k] = p.w1[j * N_INPUTS + i] * g;
                }
                ch.b[k] = p.b1[j];
                ch.v[k] = p.w2[j];
            }
            let (_, h, c) = map_params(p.target_map);
            self.heads[m] = Head {
                n: p.n_hidden,
                c_in: core::array::from_fn(|i| maps[i].2),
            };
            self.head_v.b2[m] = p.b2;
            self.head_v.h[m] = h;
            self.head_v.c[m] = c;
        }
        // every lane, padding included, holds its network's centres (lane 4j + m), so
        // that x − c is the same vector for every chunk; padding lanes have zero weights
        for (l, ch) in (0..MAX_LANES).map(|l| (l, l / CHUNK)) {
            for i in 0..N_INPUTS {
                self.chunks[ch].c[i][l % CHUNK] = self.heads[l % 4].c_in[i];
            }
        }
        self.n_chunks = n_lanes.div_ceil(CHUNK);
    }

    /// Adds the physics-shaped baselines of [`crate::baseline`] under the networks, in
    /// Eq. (26) order; an empty slice leaves that network without one. Each non-empty
    /// slice must have the length of its kind and finite values.
    pub fn with_baseline(mut self, coef: [&[f64]; 4]) -> Result<Self, ModelError> {
        check_baseline(&coef)?;
        self.set_baseline(&coef);
        Ok(self)
    }

    /// Stores checked baselines.
    fn set_baseline(&mut self, coef: &[&[f64]; 4]) {
        for (m, c) in coef.iter().enumerate() {
            if c.is_empty() {
                continue;
            }
            let n = c.len().min(N_BASE);
            self.baseline[m][..n].copy_from_slice(&c[..n]);
            for (j, v) in c.iter().take(N_BASE).enumerate() {
                self.base_t[j][m] = *v;
            }
            self.has_baseline = true;
        }
    }

    /// The baselines at x (0 where a network has none): the features once, the four
    /// sums side by side (the same bits as one [`baseline::eval`] per network).
    #[inline(always)]
    fn baseline_at(&self, x: [f64; 3]) -> [f64; 4] {
        if !self.has_baseline {
            return [0.0; 4];
        }
        baseline::eval_all(&self.base_t, &baseline::features_all(x))
    }

    /// The baselines of a block of samples added to `y` (vectorized across samples;
    /// the same expressions and order as [`baseline::features`] and [`baseline::eval`]).
    #[inline(always)]
    fn baseline_block(&self, x: &[[f64; BLOCK]; 3], y: &mut [[f64; BLOCK]; 4]) {
        if !self.has_baseline {
            return;
        }
        use baseline::{OMEGA_REF, PHI2_REF};
        let cd = &self.baseline;
        for i in 0..BLOCK {
            let (x0, x1) = (x[0][i], x[1][i]);
            let w = x[2][i] * (1.0 / OMEGA_REF);
            let iw = 1.0 / w;
            let p = (x0 * x0 + x1 * x1) * (1.0 / PHI2_REF);
            for (m, c) in cd.iter().enumerate().take(2) {
                let mut s = 0.0f64;
                let mut n = 0;
                for a in [x0, x1] {
                    for g in [iw, w] {
                        let ag = a * g;
                        s += c[n] * ag;
                        s += c[n + 1] * (ag * p);
                        s += c[n + 2] * (ag * p * p);
                        n += 3;
                    }
                }
                s += c[12] * 1.0;
                y[m][i] += s;
            }
            let q = x0 * x0 * (1.0 / PHI2_REF);
            let f = [iw, p * iw, p * p * iw, 1.0, w, q * iw, q * w, p * w];
            for (m, c) in cd.iter().enumerate().skip(2) {
                let mut s = 0.0f64;
                for j in 0..8 {
                    s += c[j] * f[j];
                }
                y[m][i] += s;
            }
        }
    }

    /// The compiled values of lane `l < N_LANES` (for the `f32` form of
    /// [`crate::single`]).
    pub(crate) fn lane(&self, l: usize) -> LaneParts {
        let (ch, k) = (&self.chunks[(l / CHUNK) % MAX_CHUNKS], l % CHUNK);
        LaneParts {
            w: [ch.w[0][k], ch.w[1][k], ch.w[2][k]],
            b: ch.b[k],
            v: ch.v[k],
        }
    }

    /// The compiled values by network (for the `f32` form of [`crate::single`]).
    pub(crate) fn heads(&self) -> Heads {
        Heads {
            c_in: core::array::from_fn(|m| self.heads[m].c_in),
            b2: self.head_v.b2,
            h: self.head_v.h,
            c: self.head_v.c,
            base_t: self.base_t,
            has_baseline: self.has_baseline,
        }
    }

    /// Hidden neurons of each network, in Eq. (26) order.
    pub fn n_hidden(&self) -> [usize; 4] {
        core::array::from_fn(|m| self.heads[m].n)
    }

    /// The envelope check.
    pub fn envelope_check(&self) -> &EnvelopeCheck {
        &self.envelope
    }

    // ---------------------------------------------------------------- single

    /// `p_l = v_l · tansig(n_l)` for the lanes of one chunk (vectorized across lanes);
    /// `d[i][k] = x_i − c_i` of lane `k` (the same for every chunk).
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // index form keeps the lanes in step (SLP-vectorized)
    fn chunk_out<T: Tansig>(ch: &Chunk, d: &[[f64; CHUNK]; 3]) -> [f64; CHUNK] {
        let mut out = [0.0f64; CHUNK];
        for k in 0..CHUNK {
            let f = T::FUSED;
            let pre = madd(f, ch.w[0][k], d[0][k], ch.b[k]);
            let pre = madd(f, ch.w[1][k], d[1][k], pre);
            let pre = madd(f, ch.w[2][k], d[2][k], pre);
            out[k] = ch.v[k] * T::tansig(pre);
        }
        out
    }

    /// The sums of the even and of the odd chunks' lane outputs, each in increasing
    /// chunk order from `0.0`, for the first `N` chunks.
    #[inline(always)]
    fn chunk_sums<T: Tansig, const N: usize>(
        &self,
        d: &[[f64; CHUNK]; 3],
    ) -> ([f64; CHUNK], [f64; CHUNK]) {
        let mut acc = [[0.0f64; CHUNK]; 2];
        macro_rules! chunk {
            ($($c:literal)*) => {$(
                if $c < N {
                    let p = Self::chunk_out::<T>(&self.chunks[$c], d);
                    for k in 0..CHUNK {
                        acc[$c & 1][k] += p[k];
                    }
                }
            )*};
        }
        const _: () = assert!(MAX_CHUNKS == 8);
        chunk!(0 1 2 3 4 5 6 7);
        (acc[0], acc[1])
    }

    /// The four network outputs at x: partial sums `s_q = Σ_{j ≡ q mod 4} p_j` in
    /// increasing `j`, side by side for the four networks. Lane `4j + m` is neuron `j`
    /// of network `m`, so an even chunk `2c` holds neurons `4c, 4c + 1` (to `s₀, s₁`) and
    /// the odd chunk `2c + 1` neurons `4c + 2, 4c + 3` (to `s₂, s₃`) of all four
    /// networks: vertical additions in registers, no horizontal sums. Then
    /// `ȳ = ²b₁ + ((s₀ + s₁) + (s₂ + s₃))`, `y = h ȳ + c`. Lanes past a network's `n_h`
    /// hold zero weights and add exact zeros.
    #[inline(always)]
    fn heads_at<T: Tansig>(&self, x: [f64; 3]) -> [f64; 4] {
        let n = self.n_chunks.min(MAX_CHUNKS);
        let c0 = &self.chunks[0];
        let d: [[f64; CHUNK]; 3] =
            core::array::from_fn(|i| core::array::from_fn(|k| x[i] - c0.c[i][k]));
        // One straight-line form per chunk count (the shipped model has 5): constant
        // indices keep the two accumulators in vector registers and let the chunks'
        // tanh chains overlap.
        let (even, odd) = match n {
            0 => ([0.0; CHUNK], [0.0; CHUNK]),
            1 => self.chunk_sums::<T, 1>(&d),
            2 => self.chunk_sums::<T, 2>(&d),
            3 => self.chunk_sums::<T, 3>(&d),
            4 => self.chunk_sums::<T, 4>(&d),
            5 => self.chunk_sums::<T, 5>(&d),
            6 => self.chunk_sums::<T, 6>(&d),
            7 => self.chunk_sums::<T, 7>(&d),
            _ => self.chunk_sums::<T, 8>(&d),
        };
        // ȳ = ²b₁ + ((s₀ + s₁) + (s₂ + s₃)) for the four networks as 4-lane operations
        let e: [f64; 4] = core::array::from_fn(|m| even[m] + even[4 + m]);
        let o: [f64; 4] = core::array::from_fn(|m| odd[m] + odd[4 + m]);
        let hv = &self.head_v;
        core::array::from_fn(|m| {
            let ybar = hv.b2[m] + (e[m] + o[m]);
            hv.h[m] * ybar + hv.c[m]
        })
    }

    #[inline(always)]
    fn coefficients_with<T: Tansig>(&self, x: [f64; 3]) -> Coefficients {
        let y = self.heads_at::<T>(x);
        let b = self.baseline_at(x);
        Coefficients {
            delta_rex: y[0] + b[0],
            delta_rey: y[1] + b[1],
            k_tx: y[2] + b[2],
            k_ty: y[3] + b[3],
        }
    }

    #[inline(always)]
    fn finish(&self, t: &Telemetry, c: &Coefficients) -> RateEstimate {
        let flags = self.envelope.check(t.phi_x, t.phi_y, t.omega_s);
        self.finish_with(flags, t, [c.delta_rex, c.delta_rey, c.k_tx, c.k_ty])
    }

    /// Eq. (28) from the four network outputs `y` (Eq. 26 order) and the envelope flags
    /// of (φx, φy, ωs), through the one rule of [`crate::envelope::settle`] (NaN rates
    /// flagged for non-finite or absurd inputs or results).
    #[inline(always)]
    fn finish_with(&self, flags: EnvelopeFlags, t: &Telemetry, y: [f64; 4]) -> RateEstimate {
        let (omega_cx, omega_cy, flags) = crate::envelope::settle(
            flags,
            &[t.phi_x, t.phi_y, t.omega_s, t.i_x, t.i_y],
            -(y[3] * t.i_y) - y[0],
            y[2] * t.i_x - y[1],
            self.envelope.rate_max(),
        );
        RateEstimate {
            omega_cx,
            omega_cy,
            in_envelope: flags.in_envelope(),
            flags,
        }
    }

    #[inline(always)]
    fn estimate_generic<T: Tansig>(&self, t: &Telemetry) -> RateEstimate {
        let c = self.coefficients_with::<T>([t.phi_x, t.phi_y, t.omega_s]);
        self.finish(t, &c)
    }

    // ---------------------------------------------------------------- batch

    /// ȳ-then-y of the four networks for one block of samples (vectorized across
    /// samples). `x[i][s]` is input `i` of sample `s`; `y[m][s]` the output of net `m`.
    #[inline(always)]
    fn block<T: Tansig>(&self, x: &[[f64; BLOCK]; 3], y: &mut [[f64; BLOCK]; 4]) {
        for (m, (head, ym)) in self.heads.iter().zip(y.iter_mut()).enumerate() {
            let mut s = [[0.0f64; BLOCK]; 4];
            // x_i − c_i once per network (every lane of it has the same centres)
            let d: [[f64; BLOCK]; 3] =
                core::array::from_fn(|i| core::array::from_fn(|s| x[i][s] - head.c_in[i]));
            for j in 0..head.n {
                let l = lane_of(m, j);
                let ch = &self.chunks[(l / CHUNK) % MAX_CHUNKS];
                let k = l % CHUNK;
                let (w0, w1, w2) = (ch.w[0][k], ch.w[1][k], ch.w[2][k]);
                let (b, v) = (ch.b[k], ch.v[k]);
                let sq = &mut s[j & 3];
                for i in 0..BLOCK {
                    let f = T::FUSED;
                    let pre = madd(f, w0, d[0][i], b);
                    let pre = madd(f, w1, d[1][i], pre);
                    let pre = madd(f, w2, d[2][i], pre);
                    sq[i] += v * T::tansig(pre);
                }
            }
            let (b2, h, c) = (self.head_v.b2[m], self.head_v.h[m], self.head_v.c[m]);
            for i in 0..BLOCK {
                let ybar = b2 + ((s[0][i] + s[1][i]) + (s[2][i] + s[3][i]));
                ym[i] = h * ybar + c;
            }
        }
        self.baseline_block(x, y);
    }

    #[inline(always)]
    fn columns_generic<T: Tansig>(&self, input: &TelemetryColumns<'_>, out: &mut RateColumns<'_>) {
        let n = input.phi_x.len();
        let mut start = 0;
        while start < n {
            let len = BLOCK.min(n - start);
            let mut x = [[0.0f64; BLOCK]; 3];
            x[0][..len].copy_from_slice(&input.phi_x[start..start + len]);
            x[1][..len].copy_from_slice(&input.phi_y[start..start + len]);
            x[2][..len].copy_from_slice(&input.omega_s[start..start + len]);
            let mut y = [[0.0f64; BLOCK]; 4];
            self.block::<T>(&x, &mut y);
            let flags = self.envelope.check_many(&x[0], &x[1], &x[2]);
            for i in 0..len {
                let r = start + i;
                let t = Telemetry {
                    phi_x: x[0][i],
                    phi_y: x[1][i],
                    omega_s: x[2][i],
                    i_x: input.i_x[r],
                    i_y: input.i_y[r],
                };
                let e = self.finish_with(flags[i], &t, [y[0][i], y[1][i], y[2][i], y[3][i]]);
                out.omega_cx[r] = e.omega_cx;
                out.omega_cy[r] = e.omega_cy;
                out.flags[r] = e.flags;
            }
            start += len;
        }
    }

    #[inline(always)]
    fn slice_generic<T: Tansig>(&self, input: &[Telemetry], out: &mut [RateEstimate]) {
        for (ib, ob) in input.chunks(BLOCK).zip(out.chunks_mut(BLOCK)) {
            let mut x = [[0.0f64; BLOCK]; 3];
            for (i, t) in ib.iter().enumerate() {
                x[0][i] = t.phi_x;
                x[1][i] = t.phi_y;
                x[2][i] = t.omega_s;
            }
            let mut y = [[0.0f64; BLOCK]; 4];
            self.block::<T>(&x, &mut y);
            let flags = self.envelope.check_many(&x[0], &x[1], &x[2]);
            for (i, (t, o)) in ib.iter().zip(ob.iter_mut()).enumerate() {
                *o = self.finish_with(flags[i], t, [y[0][i], y[1][i], y[2][i], y[3][i]]);
            }
        }
    }

    /// One estimate with an explicit tanh/arithmetic, baseline ISA (for tests).
    #[doc(hidden)]
    pub fn estimate_with<T: Tansig>(&self, t: &Telemetry) -> RateEstimate {
        self.estimate_generic::<T>(t)
    }

    /// A batch with an explicit tanh/arithmetic, baseline ISA (for tests).
    #[doc(hidden)]
    pub fn estimate_slice_with<T: Tansig>(
        &self,
        input: &[Telemetry],
        out: &mut [RateEstimate],
    ) -> Result<(), BatchError> {
        check_len("out", out.len(), input.len())?;
        self.slice_generic::<T>(input, out);
        Ok(())
    }

    /// A batch with `libm::tanh` (the baseline of the benches).
    pub fn estimate_slice_libm(
        &self,
        input: &[Telemetry],
        out: &mut [RateEstimate],
    ) -> Result<(), BatchError> {
        check_len("out", out.len(), input.len())?;
        self.slice_libm(input, out);
        Ok(())
    }
}

fn check_len(slice: &'static str, len: usize, expected: usize) -> Result<(), BatchError> {
    if len == expected {
        Ok(())
    } else {
        Err(BatchError {
            slice,
            len,
            expected,
        })
    }
}

/// Instruction-set variants of the hot loops (each with FMA). The run-time choice needs `std`
/// (CPU feature detection); without `std` only [`Isa::Baseline`] exists, compiled
/// for the build's target features (e.g. `-C target-cpu=...` in flight code). All
/// variants perform the same IEEE operations in the same order (Rust never
/// contracts `a*b + c` into an FMA), so they return the same bits.
#[doc(hidden)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    Baseline,
    Avx2,
    Avx512,
}

impl Isa {
    /// The best variant this CPU runs.
    pub fn best() -> Isa {
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        {
            if Isa::Avx512.available() {
                return Isa::Avx512;
            }
            if Isa::Avx2.available() {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }

    /// True when this CPU can run the variant.
    pub fn available(self) -> bool {
        match self {
            Isa::Baseline => true,
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            Isa::Avx2 => {
                std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
            }
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            Isa::Avx512 => {
                std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("fma")
            }
            #[allow(unreachable_patterns)]
            _ => false,
        }
    }
}

/// Generates `$name(&self, args)` (best variant) and `$isa_name(&self, isa, args)`,
/// each calling the `#[inline(always)]` generic `$inner::<$T>` compiled per variant.
macro_rules! multiversion {
    ($(#[$m:meta])* $vis:vis fn $name:ident / $isa_name:ident (&self $(, $a:ident : $t:ty)*) -> $ret:ty => $inner:ident::<$T:ty>) => {
        $(#[$m])*
        #[inline]
        $vis fn $name(&self $(, $a: $t)*) -> $ret {
            self.$isa_name(best_isa() $(, $a)*)
        }

        #[doc(hidden)]
        #[inline]
        $vis fn $isa_name(&self, isa: Isa $(, $a: $t)*) -> $ret {
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            {
                #[target_feature(enable = "avx512f,fma")]
                fn v512(e: &PaperEstimator $(, $a: $t)*) -> $ret {
                    e.$inner::<$T>($($a),*)
                }
                #[target_feature(enable = "avx2,fma")]
                fn v256(e: &PaperEstimator $(, $a: $t)*) -> $ret {
                    e.$inner::<$T>($($a),*)
                }
                match isa {
                    // SAFETY: the variant is only called when the CPU has the feature.
                    Isa::Avx512 if Isa::Avx512.available() => return unsafe { v512(self $(, $a)*) },
                    Isa::Avx2 if Isa::Avx2.available() => return unsafe { v256(self $(, $a)*) },
                    _ => {}
                }
            }
            let _ = isa;
            self.$inner::<$T>($($a),*)
        }
    };
}

#[inline]
pub(crate) fn best_isa() -> Isa {
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    {
        use std::sync::atomic::{AtomicU8, Ordering};
        static BEST: AtomicU8 = AtomicU8::new(0);
        match BEST.load(Ordering::Relaxed) {
            1 => Isa::Baseline,
            2 => Isa::Avx2,
            3 => Isa::Avx512,
            _ => {
                let b = Isa::best();
                let code = match b {
                    Isa::Baseline => 1,
                    Isa::Avx2 => 2,
                    Isa::Avx512 => 3,
                };
                BEST.store(code, Ordering::Relaxed);
                b
            }
        }
    }
    #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
    {
        Isa::Baseline
    }
}

impl PaperEstimator {
    multiversion! {
        /// One estimate of Eq. (28): ω_cx = −k_ty·i_y − δ_rex, ω_cy = k_tx·i_x − δ_rey,
        /// with the four networks of Eq. (26) at (φx, φy, ωs), and the envelope flag.
        /// Allocation-free; non-finite telemetry gives a flagged (NaN) result.
        pub fn estimate / estimate_isa(&self, t: &Telemetry) -> RateEstimate => estimate_generic::<FastTanh>
    }

    multiversion! {
        /// The four network outputs of Eq. (26) at (φx, φy, ωs): δ_rex, δ_rey (rad/s),
        /// k_tx, k_ty ((rad/s)/A). No envelope check.
        pub fn coefficients / coefficients_isa(&self, x: [f64; 3]) -> Coefficients => coefficients_with::<FastTanh>
    }

    multiversion! {
        fn columns_best / columns_isa_inner(&self, input: &TelemetryColumns<'_>, out: &mut RateColumns<'_>) -> () => columns_generic::<FastTanh>
    }

    multiversion! {
        /// One estimate of Eq. (28) with `libm::tanh` instead of the crate's tanh: the
        /// reference/baseline. Same layout and order; results differ by the tanh only.
        pub fn estimate_libm / estimate_libm_isa(&self, t: &Telemetry) -> RateEstimate => estimate_generic::<LibmTanh>
    }

    multiversion! {
        fn slice_libm / slice_libm_isa(&self, input: &[Telemetry], out: &mut [RateEstimate]) -> () => slice_generic::<LibmTanh>
    }

    multiversion! {
        fn slice_best / slice_isa_inner(&self, input: &[Telemetry], out: &mut [RateEstimate]) -> () => slice_generic::<FastTanh>
    }

    /// A batch of rows (Eq. 28 per row), vectorized across samples in blocks of
    /// [`BLOCK`]; bit-identical to [`PaperEstimator::estimate`] row by row.
    pub fn estimate_slice(
        &self,
        input: &[Telemetry],
        out: &mut [RateEstimate],
    ) -> Result<(), BatchError> {
        check_len("out", out.len(), input.len())?;
        self.slice_best(input, out);
        Ok(())
    }

    #[doc(hidden)]
    pub fn estimate_slice_isa(
        &self,
        isa: Isa,
        input: &[Telemetry],
        out: &mut [RateEstimate],
    ) -> Result<(), BatchError> {
        check_len("out", out.len(), input.len())?;
        self.slice_isa_inner(isa, input, out);
        Ok(())
    }

    /// A batch of columns (structure of arrays); see [`PaperEstimator::estimate_slice`].
    pub fn estimate_columns(
        &self,
        input: TelemetryColumns<'_>,
        mut out: RateColumns<'_>,
    ) -> Result<(), BatchError> {
        let n = input.phi_x.len();
        check_len("phi_y", input.phi_y.len(), n)?;
        check_len("omega_s", input.omega_s.len(), n)?;
        check_len("i_x", input.i_x.len(), n)?;
        check_len("i_y", input.i_y.len(), n)?;
        check_len("omega_cx", out.omega_cx.len(), n)?;
        check_len("omega_cy", out.omega_cy.len(), n)?;
        check_len("flags", out.flags.len(), n)?;
        self.columns_best(&input, &mut out);
        Ok(())
    }
}

impl RateEstimator for PaperEstimator {
    fn estimate(&self, t: &Telemetry) -> RateEstimate {
        PaperEstimator::estimate(self, t)
    }
    fn estimate_slice(
        &self,
        input: &[Telemetry],
        out: &mut [RateEstimate],
    ) -> Result<(), BatchError> {
        PaperEstimator::estimate_slice(self, input, out)
    }
    fn estimate_columns(
        &self,
        input: TelemetryColumns<'_>,
        out: RateColumns<'_>,
    ) -> Result<(), BatchError> {
        PaperEstimator::estimate_columns(self, input, out)
    }
    fn envelope(&self) -> &EnvelopeCheck {
        &self.envelope
    }
}
