//! Single precision for flight processors whose FPU is `f32` only or `f32` first
//! (Cortex-M4F/M7 class): [`PaperEstimatorF32`], the four networks of Eq. (26) with
//! weights cast to `f32`, an `f32` tanh ([`tanh_f32`]) and two choices for the last
//! step ([`FinalStep`]):
//!
//! * [`FinalStep::F32`]: everything in `f32` (network, un-mapping, physics baseline,
//!   Eq. 28).
//! * [`FinalStep::F64`]: the hidden layers and the output sum ȳ in `f32` (the 40 tanh,
//!   nearly all the work); the un-mapping `y = h ȳ + c`, the baseline and Eq. (28) in
//!   `f64` (about 60 operations, software double on an M4F).
//!
//! The layout is that of the `f64` form (lane `4j + m`, partial sums `s_{j mod 4}` in
//! increasing `j`), with 16 lanes per chunk. The envelope test is the `f64` one.
//! docs/estimator.md gives the accuracy of both against `f64` over the operating range.
use crate::baseline::{N_BASE, OMEGA_REF, PHI2_REF};
use crate::compiled::{PaperEstimator, RateEstimate, Telemetry};
use crate::envelope::EnvelopeCheck;

/// Lanes per chunk of the `f32` layout.
pub const CHUNK_F32: usize = 16;
const MAX_CHUNKS_F32: usize = 4 * crate::compiled::MAX_HIDDEN / CHUNK_F32;

/// `a·b + c` in `f32`: fused (one rounding) with the `fma` feature, else a product and
/// a sum.
#[inline(always)]
pub(crate) fn madd32(a: f32, b: f32, c: f32) -> f32 {
    #[cfg(feature = "std")]
    {
        a.mul_add(b, c)
    }
    #[cfg(all(
        not(feature = "std"),
        feature = "fma",
        not(all(feature = "arm-vfma", target_arch = "arm"))
    ))]
    {
        libm::fmaf(a, b, c)
    }
    #[cfg(all(
        not(feature = "std"),
        feature = "fma",
        feature = "arm-vfma",
        target_arch = "arm"
    ))]
    {
        // the FPU's fused multiply-add (VFPv4 and later: Cortex-M4F, M7, M33): one
        // rounding, the bits of `fmaf`
        // (the operands pass through core registers: the `sreg` class needs a target
        // feature that would also allow double-precision instructions)
        let d: u32;
        // SAFETY: register-only FPU instructions; the s registers used are declared.
        unsafe {
            core::arch::asm!(
                "vmov s14, r1",
                "vmov s15, r2",
                "vmov s13, r0",
                "vfma.f32 s13, s14, s15",
                "vmov r0, s13",
                in("r1") a.to_bits(),
                in("r2") b.to_bits(),
                inout("r0") c.to_bits() => d,
                out("s13") _,
                out("s14") _,
                out("s15") _,
                options(pure, nomem, nostack)
            )
        };
        f32::from_bits(d)
    }
    #[cfg(all(not(feature = "std"), not(feature = "fma")))]
    {
        a * b + c
    }
}

/// `tanh(x)` in `f32`, branch-free and vectorizable: the algorithm of
/// [`crate::tanh::tanh`] (`e = expm1(2|x|)` by Cody–Waite reduction, `tanh = e/(e + 2)`)
/// with fdlibm's `f32` split of ln 2 and `expm1(s) = s + s²(½ + s g(s))`, `g` the
/// degree-4 Taylor polynomial of `(eˢ − 1 − s − s²/2)/s³` (truncation 1.3e−8 relative at
/// |s| = ln2/2, below half an `f32` ulp); `|x| > 10` gives ±1 (tanh rounds to 1 in
/// `f32` above 9.01); NaN stays NaN.
#[inline(always)]
pub fn tanh_f32(x: f32) -> f32 {
    const LN2_HI: f32 = 0.693_145_75; // 0x3f317200: k·LN2_HI exact for k < 2^9
    const LN2_LO: f32 = 1.428_606_8e-6;
    const INV_LN2: f32 = core::f32::consts::LOG2_E;
    const MAGIC: f32 = 12_582_912.0; // 1.5·2^23
    let sign = x.to_bits() & 0x8000_0000;
    let z = f32::from_bits(x.to_bits() & 0x7fff_ffff);
    let kt = madd32(z, 2.0 * INV_LN2, MAGIC);
    let k = kt - MAGIC;
    // s = 2z − k ln2, |s| ≤ ln2/2
    let s = madd32(-k, LN2_LO, madd32(-k, LN2_HI, z + z));
    let g = madd32(
        madd32(
            madd32(madd32(1.0 / 5040.0, s, 1.0 / 720.0), s, 1.0 / 120.0),
            s,
            1.0 / 24.0,
        ),
        s,
        1.0 / 6.0,
    );
    let h = madd32(s, g, 0.5);
    let p = madd32(s * s, h, s);
    let two_k = f32::from_bits((kt.to_bits() << 23).wrapping_add(127 << 23));
    let e = madd32(two_k, p, two_k - 1.0);
    let t = e / (e + 2.0);
    let t = if z > 10.0 { 1.0 } else { t };
    f32::from_bits(t.to_bits() | sign)
}

/// How the last step (un-mapping, baseline, Eq. 28) is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FinalStep {
    /// In `f32`, like the networks.
    F32,
    /// In `f64`: the networks' ȳ in `f32`, the rest in `f64`.
    F64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C, align(64))]
struct ChunkF32 {
    w: [[f32; CHUNK_F32]; 3],
    b: [f32; CHUNK_F32],
    v: [f32; CHUNK_F32],
}

/// The paper's estimator (Eq. 28) with `f32` networks; built from the `f64` one.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperEstimatorF32 {
    chunks: [ChunkF32; MAX_CHUNKS_F32],
    n_chunks: usize,
    /// Input centres per network (lane m of every group of 4).
    c_in: [[f32; 4]; 3],
    b2: [f32; 4],
    /// y = h ȳ + c, both precisions.
    h: [f64; 4],
    c: [f64; 4],
    base_t: [[f64; 4]; N_BASE],
    /// The same rounded to f32, and h, c rounded to f32 (the all-f32 last step).
    base_t32: [[f32; 4]; N_BASE],
    h32: [f32; 4],
    c32: [f32; 4],
    has_baseline: bool,
    final_step: FinalStep,
    envelope: EnvelopeCheck,
}

impl PaperEstimatorF32 {
    /// The `f32` form of a compiled estimator: weights, biases and centres rounded to
    /// `f32` (the input gains stay folded into the weights, as in `f64`).
    pub fn new(e: &PaperEstimator, final_step: FinalStep) -> PaperEstimatorF32 {
        let mut slot = core::mem::MaybeUninit::uninit();
        Self::init_in_place(&mut slot, e, final_step);
        // SAFETY: `init_in_place` initialized it.
        unsafe { slot.assume_init() }
    }

    /// As [`PaperEstimatorF32::new`], built in the caller's storage (no copy of the
    /// object on the stack: for a flight processor's small stacks).
    pub fn init_in_place<'a>(
        slot: &'a mut core::mem::MaybeUninit<PaperEstimatorF32>,
        e: &PaperEstimator,
        final_step: FinalStep,
    ) -> &'a mut PaperEstimatorF32 {
        let p = slot.as_mut_ptr();
        let hd = e.heads();
        // SAFETY: every field is written before the reference is made; the chunks with
        // zero bytes first (+0.0 in every f32), then lane by lane.
        let o = unsafe {
            core::ptr::addr_of_mut!((*p).chunks).write_bytes(0, 1);
            core::ptr::addr_of_mut!((*p).n_chunks).write(0);
            core::ptr::addr_of_mut!((*p).c_in).write(core::array::from_fn(|i| {
                core::array::from_fn(|m| hd.c_in[m][i] as f32)
            }));
            core::ptr::addr_of_mut!((*p).b2).write(core::array::from_fn(|m| hd.b2[m] as f32));
            core::ptr::addr_of_mut!((*p).h).write(hd.h);
            core::ptr::addr_of_mut!((*p).c).write(hd.c);
            core::ptr::addr_of_mut!((*p).base_t).write(hd.base_t);
            core::ptr::addr_of_mut!((*p).base_t32).write(core::array::from_fn(|j| {
                core::array::from_fn(|m| hd.base_t[j][m] as f32)
            }));
            core::ptr::addr_of_mut!((*p).h32).write(core::array::from_fn(|m| hd.h[m] as f32));
            core::ptr::addr_of_mut!((*p).c32).write(core::array::from_fn(|m| hd.c[m] as f32));
            core::ptr::addr_of_mut!((*p).has_baseline).write(hd.has_baseline);
            core::ptr::addr_of_mut!((*p).final_step).write(final_step);
            core::ptr::addr_of_mut!((*p).envelope).write(*e.envelope_check());
            &mut *p
        };
        let mut n_lanes = 0;
        for l in 0..crate::compiled::N_LANES.min(MAX_CHUNKS_F32 * CHUNK_F32) {
            let lane = e.lane(l);
            let ch = &mut o.chunks[l / CHUNK_F32];
            let k = l % CHUNK_F32;
            for i in 0..3 {
                ch.w[i][k] = lane.w[i] as f32;
            }
            ch.b[k] = lane.b as f32;
            ch.v[k] = lane.v as f32;
            if lane.v != 0.0 || lane.w != [0.0; 3] || lane.b != 0.0 {
                n_lanes = l + 1;
            }
        }
        o.n_chunks = n_lanes.div_ceil(CHUNK_F32);
        o
    }

    /// ȳ of the four networks (purelin output before un-mapping), in `f32`.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // index form keeps the lanes in step
    fn ybar(&self, x: [f32; 3]) -> [f32; 4] {
        let d: [[f32; CHUNK_F32]; 3] =
            core::array::from_fn(|i| core::array::from_fn(|k| x[i] - self.c_in[i][k % 4]));
        let mut acc = [0.0f32; CHUNK_F32];
        for ch in &self.chunks[..self.n_chunks.min(MAX_CHUNKS_F32)] {
            for k in 0..CHUNK_F32 {
                let pre = madd32(ch.w[0][k], d[0][k], ch.b[k]);
                let pre = madd32(ch.w[1][k], d[1][k], pre);
                let pre = madd32(ch.w[2][k], d[2][k], pre);
                acc[k] += ch.v[k] * tanh_f32(pre);
            }
        }
        // lane 4q + m of the accumulator is s_q of network m
        core::array::from_fn(|m| self.b2[m] + ((acc[m] + acc[4 + m]) + (acc[8 + m] + acc[12 + m])))
    }

    /// The four coefficients δ_rex, δ_rey, k_tx, k_ty (SI) in `f64`, from the `f32`
    /// networks and the chosen last step.
    #[inline(always)]
    pub fn coefficients(&self, x: [f64; 3]) -> [f64; 4] {
        let xf = [x[0] as f32, x[1] as f32, x[2] as f32];
        let yb = self.ybar(xf);
        match self.final_step {
            FinalStep::F64 => {
                let b = if self.has_baseline {
                    crate::baseline::eval_all(&self.base_t, &crate::baseline::features_all(x))
                } else {
                    [0.0; 4]
                };
                core::array::from_fn(|m| (self.h[m] * yb[m] as f64 + self.c[m]) + b[m])
            }
            FinalStep::F32 => {
                let b = if self.has_baseline {
                    baseline_f32(&self.base_t32, xf)
                } else {
                    [0.0; 4]
                };
                let y: [f32; 4] =
                    core::array::from_fn(|m| (self.h32[m] * yb[m] + self.c32[m]) + b[m]);
                core::array::from_fn(|m| y[m] as f64)
            }
        }
    }

    /// One estimate of Eq. (28) with the `f32` networks. The telemetry is read as
    /// `f64` and rounded to `f32` where the networks take it (what an `f32` sensor
    /// path delivers); the result is returned as `f64` (exactly the `f32` value with
    /// [`FinalStep::F32`]).
    #[inline]
    pub fn estimate(&self, t: &Telemetry) -> RateEstimate {
        let x = [t.phi_x, t.phi_y, t.omega_s];
        let c = self.coefficients(x);
        let (wx, wy) = match self.final_step {
            FinalStep::F64 => (-(c[3] * t.i_y) - c[0], c[2] * t.i_x - c[1]),
            FinalStep::F32 => {
                let c: [f32; 4] = core::array::from_fn(|m| c[m] as f32);
                let (ix, iy) = (t.i_x as f32, t.i_y as f32);
                ((-(c[3] * iy) - c[0]) as f64, (c[2] * ix - c[1]) as f64)
            }
        };
        let (omega_cx, omega_cy, flags) = crate::envelope::settle(
            self.envelope.check(t.phi_x, t.phi_y, t.omega_s),
            &[t.phi_x, t.phi_y, t.omega_s, t.i_x, t.i_y],
            wx,
            wy,
            self.envelope.rate_max(),
        );
        RateEstimate {
            omega_cx,
            omega_cy,
            in_envelope: flags.in_envelope(),
            flags,
        }
    }

    /// The last step in use.
    pub fn final_step(&self) -> FinalStep {
        self.final_step
    }
}

/// The physics baseline in `f32` (features and sums as [`crate::baseline::eval`]).
#[inline(always)]
fn baseline_f32(coef: &[[f32; 4]; N_BASE], x: [f32; 3]) -> [f32; 4] {
    let w = x[2] * (1.0 / OMEGA_REF as f32);
    let iw = 1.0 / w;
    let p = (x[0] * x[0] + x[1] * x[1]) * (1.0 / PHI2_REF as f32);
    let q = x[0] * x[0] * (1.0 / PHI2_REF as f32);
    let mut fd = [0.0f32; N_BASE];
    let mut n = 0;
    for a in [x[0], x[1]] {
        for g in [iw, w] {
            let ag = a * g;
            fd[n] = ag;
            fd[n + 1] = ag * p;
            fd[n + 2] = ag * p * p;
            n += 3;
        }
    }
    fd[12] = 1.0;
    let ft = [iw, p * iw, p * p * iw, 1.0, w, q * iw, q * w, p * w];
    // features network-minor (zeros past a kind's length), the four sums side by side
    let f: [[f32; 4]; N_BASE] = core::array::from_fn(|j| {
        let t = if j < 8 { ft[j] } else { 0.0 };
        [fd[j], fd[j], t, t]
    });
    let mut s = [0.0f32; 4];
    for (c, f) in coef.iter().zip(&f) {
        for m in 0..4 {
            s[m] += c[m] * f[m];
        }
    }
    s
}
