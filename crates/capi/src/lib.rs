//! C interface to the GyroWheel runtime rate estimators of `gyrowheel-estimator`
//! (Zhao et al., Sensors 2017, 17, 1692): the paper's estimator of Eq. (28),
//! `ω_cx = −k_ty·i_y − δ_rex`, `ω_cy = k_tx·i_x − δ_rey` with the four networks of
//! Eq. (26) (and the physics-shaped baseline under them, as the pipeline's model files
//! have it), and the coupled second-order estimator for both rates at once.
//!
//! The header `include/gyrowheel.h` is generated from this file by cbindgen (the test
//! `tests/header.rs` fails when the committed header differs). See `docs/capi.md`.
//!
//! # Objects
//! Estimators are fixed-size objects in memory the caller owns (`GwPaperEstimator`,
//! `GwCoupledEstimator`: a `static`, a stack variable or `malloc`ed storage, aligned
//! to 64 bytes). They are initialized from a model file (`gw_paper_load`,
//! `gw_coupled_load`; `std` builds) or from arrays compiled into the program
//! (`gw_paper_init`, `gw_coupled_init`; every build), and need no clean-up. An object
//! that no initialization has succeeded on is refused with `GW_ERR_NOT_INITIALIZED`
//! (a zeroed object is never mistaken for an estimator).
//!
//! # Guarantees
//! * No allocation on the estimate path (tested with a counting allocator). Loading a
//!   file allocates while it parses (on a stack segment of its own, mapped for the
//!   call), and frees it all before returning.
//! * No panic crosses the boundary. In `std` builds every exported function runs its
//!   body under `catch_unwind` and returns `GW_ERR_PANIC` if anything panicked (a bug:
//!   no input is known to cause one). `no_std` builds cannot catch: there the code is
//!   panic-free by construction (every pointer, length and overlap is checked before a
//!   slice is made; the estimator core indexes only within its fixed arrays), and the
//!   `panic-handler` feature supplies a handler that parks the core in a loop.
//! * Errors are `int32_t` codes (`GW_OK` = 0); `gw_error_message` names each code, and
//!   initialization writes a detailed message (file, line, column, parameter) into an
//!   optional caller buffer.
//! * Batches give the same bits as one estimate per row, and a `std` build the same
//!   bits as `cargo xtask estimate`.
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

use core::ffi::c_char;
use core::fmt::Write as _;
use core::mem::{align_of, size_of, MaybeUninit};
use core::ptr;

use gyrowheel_estimator::coupled::{
    AuxRates, ChebBasis, CoupledEstimator, CoupledEstimatorF32, ExtendedCoupled, Scaling, N_COEF,
};
use gyrowheel_estimator::{
    EnvelopeFlags, EnvelopeLimits, FinalStep, ModelError, NetId, NetParams, PaperEstimator,
    PaperEstimatorF32, Range, RateEstimate, RateEstimator, Telemetry, N_INPUTS,
};

// ------------------------------------------------------------------ error codes

/// Success.
pub const GW_OK: i32 = 0;
/// A required pointer argument is NULL.
pub const GW_ERR_NULL: i32 = 1;
/// The estimator object is not 64-byte aligned.
pub const GW_ERR_ALIGNMENT: i32 = 2;
/// The estimator object was never successfully initialized.
pub const GW_ERR_NOT_INITIALIZED: i32 = 3;
/// A batch is too long to address (`n` times the element size overflows).
pub const GW_ERR_LENGTH: i32 = 4;
/// An output array overlaps an input array or another output array.
pub const GW_ERR_OVERLAP: i32 = 5;
/// An argument is invalid: a path not valid UTF-8, an unknown option (the last step
/// of `gw_paper_f32_init`), an aux input the model has no terms for.
pub const GW_ERR_ARGUMENT: i32 = 6;
/// The model file cannot be read.
pub const GW_ERR_IO: i32 = 7;
/// The model file is not a valid model file (syntax, truncation, a missing or misnamed
/// network or surface).
pub const GW_ERR_PARSE: i32 = 8;
/// The model file's `format_version` is not supported.
pub const GW_ERR_FORMAT_VERSION: i32 = 9;
/// The model file is of another kind than the function builds (see `gw_model_kind`).
pub const GW_ERR_KIND: i32 = 10;
/// The model's parameters are refused (sizes, non-finite values, ranges, envelope).
pub const GW_ERR_INVALID_MODEL: i32 = 11;
/// The function needs the `std` build (file loading).
pub const GW_ERR_UNSUPPORTED: i32 = 12;
/// A panic was caught at the boundary (a bug in this library; please report).
pub const GW_ERR_PANIC: i32 = 13;

/// Envelope flag: the tilt `sqrt(phi_x^2 + phi_y^2)` is above the trained `tilt_max`.
pub const GW_FLAG_TILT: u8 = 1;
/// Envelope flag: the spin rate omega_s is outside `[spin_min, spin_max]`.
pub const GW_FLAG_SPIN: u8 = 2;
/// Envelope flag: the tilt direction lambda = atan2(phi_y, phi_x) is outside the trained
/// sector.
pub const GW_FLAG_SECTOR: u8 = 4;
/// Envelope flag: a telemetry value is NaN or infinite, or the rates did not come out
/// finite (a spin rate of 0, a coupled model that cannot be inverted); the rates are
/// then NaN (always: NaN rates always carry this flag or `GW_FLAG_RANGE`).
pub const GW_FLAG_NON_FINITE: u8 = 8;
/// Envelope flag: not computed, the rates are NaN: a telemetry value beyond +-1e150 (the
/// bound the command line's reader applies to every number), or a rate beyond the
/// model's largest spin rate (at least 1 rad/s; e.g. from a spin rate of 1e-300).
pub const GW_FLAG_RANGE: u8 = 16;

/// Last step of `gw_paper_f32_init`: the un-mapping, the physics baseline and Eq. (28)
/// in `float`, like the networks (everything single precision).
pub const GW_FINAL_F32: i32 = 0;
/// Last step of `gw_paper_f32_init`: the networks in `float`, the un-mapping, the
/// baseline and Eq. (28) in `double` (about 60 double operations).
pub const GW_FINAL_F64: i32 = 1;

/// `gw_object_size`: `GwPaperEstimator`.
pub const GW_OBJECT_PAPER: i32 = 1;
/// `gw_object_size`: `GwCoupledEstimator`.
pub const GW_OBJECT_COUPLED: i32 = 2;
/// `gw_object_size`: `GwExtendedEstimator`.
pub const GW_OBJECT_EXTENDED: i32 = 3;
/// `gw_object_size`: `GwPaperEstimatorF32`.
pub const GW_OBJECT_PAPER_F32: i32 = 4;
/// `gw_object_size`: `GwCoupledEstimatorF32`.
pub const GW_OBJECT_COUPLED_F32: i32 = 5;

/// Model kind: the paper's Eq. (28) (`kind: "paper-eq28"`).
pub const GW_KIND_PAPER: i32 = 1;
/// Model kind: the coupled second-order model (`kind: "coupled-second-order"`).
pub const GW_KIND_COUPLED: i32 = 2;

const _: () = {
    assert!(EnvelopeFlags::TILT.bits() == GW_FLAG_TILT);
    assert!(EnvelopeFlags::SPIN.bits() == GW_FLAG_SPIN);
    assert!(EnvelopeFlags::SECTOR.bits() == GW_FLAG_SECTOR);
    assert!(EnvelopeFlags::NON_FINITE.bits() == GW_FLAG_NON_FINITE);
    assert!(EnvelopeFlags::RANGE.bits() == GW_FLAG_RANGE);
};

// ------------------------------------------------------------------ plain data

/// One telemetry row: tilt angles phi_x, phi_y (rad), spin rate omega_s (rad/s), torque-coil
/// currents i_x, i_y (A).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GwTelemetry {
    /// Case-frame tilt phi_x, rad.
    pub phi_x: f64,
    /// Case-frame tilt phi_y, rad.
    pub phi_y: f64,
    /// Spin rate omega_s, rad/s.
    pub omega_s: f64,
    /// Torque-coil current i_x, A.
    pub i_x: f64,
    /// Torque-coil current i_y, A.
    pub i_y: f64,
}

/// One estimate: spacecraft rates omega_cx, omega_cy (rad/s), `in_envelope` (1 inside the
/// trained envelope, 0 outside) and the `GW_FLAG_*` bits saying why not.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GwRate {
    /// Spacecraft rate about x_c, omega_cx, rad/s (NaN when it cannot be given).
    pub omega_cx: f64,
    /// Spacecraft rate about y_c, omega_cy, rad/s.
    pub omega_cy: f64,
    /// 1 inside the envelope, 0 outside.
    pub in_envelope: u8,
    /// The `GW_FLAG_*` bits: why the row is outside (0 inside).
    pub flags: u8,
}

/// One telemetry row in single precision (the units of `GwTelemetry`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GwTelemetryF32 {
    /// Case-frame tilt phi_x, rad.
    pub phi_x: f32,
    /// Case-frame tilt phi_y, rad.
    pub phi_y: f32,
    /// Spin rate omega_s, rad/s.
    pub omega_s: f32,
    /// Torque-coil current i_x, A.
    pub i_x: f32,
    /// Torque-coil current i_y, A.
    pub i_y: f32,
}

/// One estimate in single precision (the fields of `GwRate`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GwRateF32 {
    /// Spacecraft rate about x_c, omega_cx, rad/s (NaN when it cannot be given).
    pub omega_cx: f32,
    /// Spacecraft rate about y_c, omega_cy, rad/s.
    pub omega_cy: f32,
    /// 1 inside the envelope, 0 outside.
    pub in_envelope: u8,
    /// The `GW_FLAG_*` bits: why the row is outside (0 inside).
    pub flags: u8,
}

/// Telemetry as columns (structure of arrays), each of the batch's length.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct GwColumnsIn {
    /// Tilt phi_x per row, rad.
    pub phi_x: *const f64,
    /// Tilt phi_y per row, rad.
    pub phi_y: *const f64,
    /// Spin rate omega_s per row, rad/s.
    pub omega_s: *const f64,
    /// Coil current i_x per row, A.
    pub i_x: *const f64,
    /// Coil current i_y per row, A.
    pub i_y: *const f64,
}

/// Output columns of a batch, each of the batch's length; `flags[k] == 0` means row `k`
/// is inside the envelope.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct GwColumnsOut {
    /// Where omega_cx goes, per row, rad/s.
    pub omega_cx: *mut f64,
    /// Where omega_cy goes, per row, rad/s.
    pub omega_cy: *mut f64,
    /// Where the `GW_FLAG_*` bits go, per row.
    pub flags: *mut u8,
}

/// A min-max range of Eq. (23).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GwRange {
    /// The smallest value of the variable over the training data (maps to -1).
    pub xmin: f64,
    /// The largest value (maps to +1).
    pub xmax: f64,
}

/// The trained operating envelope (rad, rad/s; lambda sector in [0, 2 pi]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GwEnvelope {
    /// Largest tilt magnitude phi = sqrt(phi_x^2 + phi_y^2), rad.
    pub tilt_max: f64,
    /// Lowest spin rate, rad/s.
    pub spin_min: f64,
    /// Highest spin rate, rad/s.
    pub spin_max: f64,
    /// Start of the sector of tilt directions lambda = atan2(phi_y, phi_x), rad.
    pub lambda_min: f64,
    /// End of the sector of tilt directions, rad.
    pub lambda_max: f64,
}

/// One network of Eq. (21) (one tansig hidden layer, purelin output), as in the model
/// file: `w1[j*n_inputs + i]` is 1W_{i,j}, `b1[j]` 1b_j, `w2[j]` 2W_{j,1}, `b2` 2b_1;
/// `baseline` the physics-shaped baseline's coefficients (`baseline_len` 0: none, the
/// paper's network exactly). Every `*_len` is the number of elements its pointer
/// points to; a pointer may be NULL only when its length is 0.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct GwNetParams {
    /// Inputs (3: phi_x, phi_y, omega_s, in that order).
    pub n_inputs: usize,
    /// Hidden neurons (the paper: 10).
    pub n_hidden: usize,
    /// The Eq. (23) range of each input.
    pub input_map: *const GwRange,
    /// Elements of `input_map` (`n_inputs`).
    pub input_map_len: usize,
    /// The Eq. (23) range of the target, undone on the output.
    pub target_map: GwRange,
    /// Input weights 1W, hidden-major.
    pub w1: *const f64,
    /// Elements of `w1` (`n_hidden * n_inputs`).
    pub w1_len: usize,
    /// Hidden biases 1b.
    pub b1: *const f64,
    /// Elements of `b1` (`n_hidden`).
    pub b1_len: usize,
    /// Output weights 2W.
    pub w2: *const f64,
    /// Elements of `w2` (`n_hidden`).
    pub w2_len: usize,
    /// Output bias 2b_1.
    pub b2: f64,
    /// The physics-shaped baseline's coefficients (NULL with length 0: none).
    pub baseline: *const f64,
    /// Elements of `baseline`.
    pub baseline_len: usize,
}

/// The paper's model: the four networks in Eq. (26) order (delta_rex, delta_rey, k_tx, k_ty)
/// and the envelope.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct GwPaperParams {
    /// The networks of delta_rex, delta_rey (rad/s), k_tx, k_ty ((rad/s)/A).
    pub nets: [GwNetParams; 4],
    /// The trained envelope.
    pub envelope: GwEnvelope,
}

/// The coupled model: Chebyshev degrees, input scaling, the 12 coefficient surfaces
/// (in the order b_x, b_y, a_xx, a_yx, a_xy, a_yy, q_xxx, q_yxx, q_xyy, q_yyy, q_xxy,
/// q_yxy, each of `surface_len[k]` values in basis order) and the envelope.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct GwCoupledParams {
    /// Largest total degree of the surfaces in the scaled tilt (x, y).
    pub deg_xy: usize,
    /// Largest degree in the scaled spin rate z.
    pub deg_z: usize,
    /// phi_max of the scaling, rad: x = phi_x / phi_max, y = phi_y / phi_max.
    pub tilt_max: f64,
    /// The spin rate at z = 0, rad/s: z = (omega_s - spin_mid) / spin_half.
    pub spin_mid: f64,
    /// Half the spin range, rad/s.
    pub spin_half: f64,
    /// kappa-hat, rad^-2: the surfaces represent c * (1 - kappa (phi_x^2 + phi_y^2)).
    pub kappa: f64,
    /// The 12 surfaces' coefficients, in the order above.
    pub surfaces: [*const f64; 12],
    /// Elements of each surface.
    pub surface_len: [usize; 12],
    /// The calibrated envelope.
    pub envelope: GwEnvelope,
}

// ------------------------------------------------------------------ version

/// Major version of this interface (a change breaks callers).
pub const GW_VERSION_MAJOR: u32 = 0;
/// Minor version (additions).
pub const GW_VERSION_MINOR: u32 = 1;
/// Patch version.
pub const GW_VERSION_PATCH: u32 = 0;

/// The library's ABI does not match the header the caller was compiled with.
pub const GW_ERR_ABI: i32 = 14;

// ------------------------------------------------------------------ objects

/// Bytes of a `GwPaperEstimator`.
pub const GW_PAPER_ESTIMATOR_SIZE: usize = 5376;
/// Bytes of a `GwCoupledEstimator`.
pub const GW_COUPLED_ESTIMATOR_SIZE: usize = 48576;
/// Bytes of a `GwExtendedEstimator`.
pub const GW_EXTENDED_ESTIMATOR_SIZE: usize = 97024;
/// Bytes of a `GwPaperEstimatorF32`.
pub const GW_PAPER_F32_ESTIMATOR_SIZE: usize = 2304;
/// Bytes of a `GwCoupledEstimatorF32`.
pub const GW_COUPLED_F32_ESTIMATOR_SIZE: usize = 27072;
/// Alignment the estimator objects need, bytes.
pub const GW_ESTIMATOR_ALIGN: usize = 64;

/// The paper's estimator (Eq. 28), compiled: a fixed-size object the caller owns
/// (5376 bytes), initialized by `gw_paper_load` or `gw_paper_init`. Opaque.
#[repr(C, align(64))]
pub struct GwPaperEstimator {
    opaque: [u8; GW_PAPER_ESTIMATOR_SIZE],
}

/// The coupled second-order estimator: a fixed-size object the caller owns (48576
/// bytes; a `static` or heap storage rather than the stack), initialized in place by
/// `gw_coupled_load` or `gw_coupled_init`. Opaque.
#[repr(C, align(64))]
pub struct GwCoupledEstimator {
    opaque: [u8; GW_COUPLED_ESTIMATOR_SIZE],
}

/// The coupled estimator extended by its omega_cz and omega-dot terms (a coupled
/// model file with `omega_z_surfaces` and/or `rate_derivative_surfaces`): a
/// fixed-size object the caller owns (97024 bytes), initialized in place by
/// `gw_extended_load`. Opaque.
#[repr(C, align(64))]
pub struct GwExtendedEstimator {
    opaque: [u8; GW_EXTENDED_ESTIMATOR_SIZE],
}

/// The paper's estimator in single precision (networks, and with `GW_FINAL_F32` the
/// last step, in `float`; for FPUs that are single precision only, such as a
/// Cortex-M4F's): a fixed-size object the caller owns (2304 bytes), made from an
/// initialized `GwPaperEstimator` by `gw_paper_f32_init`. Opaque.
#[repr(C, align(64))]
pub struct GwPaperEstimatorF32 {
    opaque: [u8; GW_PAPER_F32_ESTIMATOR_SIZE],
}

/// The coupled estimator with its 12 surfaces in single precision (the basis and the
/// surface sums in `float`; the inversion and the envelope test in `double`): a
/// fixed-size object the caller owns (27072 bytes), made from an initialized
/// `GwCoupledEstimator` by `gw_coupled_f32_init`. Opaque.
#[repr(C, align(64))]
pub struct GwCoupledEstimatorF32 {
    opaque: [u8; GW_COUPLED_F32_ESTIMATOR_SIZE],
}

/// What the extended coupled model is given beyond the telemetry: the rate about the
/// spin axis omega_cz (rad/s) when `has_omega_z` is 1, and the case's angular
/// acceleration (rad/s^2) when `has_omega_dot` is 1 (0: taken as 0, a steady rate).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GwAux {
    /// The rate about the spin axis omega_cz, rad/s.
    pub omega_z: f64,
    /// The case's angular acceleration about x_c, rad/s^2.
    pub omega_dot_x: f64,
    /// The case's angular acceleration about y_c, rad/s^2.
    pub omega_dot_y: f64,
    /// 1: `omega_z` is given; 0: taken as 0.
    pub has_omega_z: u8,
    /// 1: `omega_dot_x`, `omega_dot_y` are given; 0: taken as 0.
    pub has_omega_dot: u8,
}

const MAGIC_EXTENDED: u64 = u64::from_le_bytes(*b"gwextnd1");
const MAGIC_PAPER_F32: u64 = u64::from_le_bytes(*b"gwpapf32");
const MAGIC_COUPLED_F32: u64 = u64::from_le_bytes(*b"gwcouf32");
const MAGIC_PAPER: u64 = u64::from_le_bytes(*b"gwpaper1");
const MAGIC_COUPLED: u64 = u64::from_le_bytes(*b"gwcoupl1");

#[repr(C)]
struct Slot<E> {
    magic: u64,
    est: E,
}

const _: () = {
    assert!(size_of::<Slot<PaperEstimator>>() <= GW_PAPER_ESTIMATOR_SIZE);
    assert!(align_of::<Slot<PaperEstimator>>() <= align_of::<GwPaperEstimator>());
    assert!(size_of::<Slot<CoupledEstimator>>() <= GW_COUPLED_ESTIMATOR_SIZE);
    assert!(align_of::<Slot<CoupledEstimator>>() <= align_of::<GwCoupledEstimator>());
    // the stated sizes are the true ones: the estimator rounded up to the alignment
    assert!(size_of::<Slot<PaperEstimator>>() > GW_PAPER_ESTIMATOR_SIZE - GW_ESTIMATOR_ALIGN);
    assert!(size_of::<Slot<CoupledEstimator>>() > GW_COUPLED_ESTIMATOR_SIZE - GW_ESTIMATOR_ALIGN);
    assert!(size_of::<GwPaperEstimator>() == GW_PAPER_ESTIMATOR_SIZE);
    assert!(size_of::<GwCoupledEstimator>() == GW_COUPLED_ESTIMATOR_SIZE);
    assert!(size_of::<Slot<ExtendedCoupled>>() <= GW_EXTENDED_ESTIMATOR_SIZE);
    assert!(size_of::<Slot<ExtendedCoupled>>() > GW_EXTENDED_ESTIMATOR_SIZE - GW_ESTIMATOR_ALIGN);
    assert!(align_of::<Slot<ExtendedCoupled>>() <= align_of::<GwExtendedEstimator>());
    assert!(size_of::<GwExtendedEstimator>() == GW_EXTENDED_ESTIMATOR_SIZE);
    assert!(size_of::<Slot<PaperEstimatorF32>>() <= GW_PAPER_F32_ESTIMATOR_SIZE);
    assert!(
        size_of::<Slot<PaperEstimatorF32>>() > GW_PAPER_F32_ESTIMATOR_SIZE - GW_ESTIMATOR_ALIGN
    );
    assert!(align_of::<Slot<PaperEstimatorF32>>() <= align_of::<GwPaperEstimatorF32>());
    assert!(size_of::<GwPaperEstimatorF32>() == GW_PAPER_F32_ESTIMATOR_SIZE);
    assert!(size_of::<Slot<CoupledEstimatorF32>>() <= GW_COUPLED_F32_ESTIMATOR_SIZE);
    assert!(
        size_of::<Slot<CoupledEstimatorF32>>() > GW_COUPLED_F32_ESTIMATOR_SIZE - GW_ESTIMATOR_ALIGN
    );
    assert!(align_of::<Slot<CoupledEstimatorF32>>() <= align_of::<GwCoupledEstimatorF32>());
    assert!(size_of::<GwCoupledEstimatorF32>() == GW_COUPLED_F32_ESTIMATOR_SIZE);
    assert!(align_of::<GwPaperEstimator>() == GW_ESTIMATOR_ALIGN);
    assert!(align_of::<GwCoupledEstimator>() == GW_ESTIMATOR_ALIGN);
};

/// Storage of an estimator object of kind `E`.
trait Storage {
    type Est;
    const MAGIC: u64;
}
impl Storage for GwPaperEstimator {
    type Est = PaperEstimator;
    const MAGIC: u64 = MAGIC_PAPER;
}
impl Storage for GwExtendedEstimator {
    type Est = ExtendedCoupled;
    const MAGIC: u64 = MAGIC_EXTENDED;
}
impl Storage for GwCoupledEstimator {
    type Est = CoupledEstimator;
    const MAGIC: u64 = MAGIC_COUPLED;
}
impl Storage for GwPaperEstimatorF32 {
    type Est = PaperEstimatorF32;
    const MAGIC: u64 = MAGIC_PAPER_F32;
}
impl Storage for GwCoupledEstimatorF32 {
    type Est = CoupledEstimatorF32;
    const MAGIC: u64 = MAGIC_COUPLED_F32;
}

/// `p` is a multiple of `align` (a power of two).
fn aligned_to<T>(p: *const T, align: usize) -> bool {
    (p as usize) & (align - 1) == 0
}

fn aligned<T>(p: *const T) -> bool {
    aligned_to(p, GW_ESTIMATOR_ALIGN)
}

/// The initialized estimator in `obj`, or the error code.
///
/// # Safety
/// `obj` is NULL or points to readable storage of `size_of::<S>()` bytes.
unsafe fn estimator<'a, S: Storage>(obj: *const S) -> Result<&'a S::Est, i32> {
    if obj.is_null() {
        return Err(GW_ERR_NULL);
    }
    if !aligned(obj) {
        return Err(GW_ERR_ALIGNMENT);
    }
    let slot = obj.cast::<Slot<S::Est>>();
    // SAFETY: the storage is large and aligned enough for a Slot (asserted above); the
    // magic is written last by a successful initialization, after the estimator.
    if unsafe { ptr::read(ptr::addr_of!((*slot).magic)) } != S::MAGIC {
        return Err(GW_ERR_NOT_INITIALIZED);
    }
    Ok(unsafe { &(*slot).est })
}

/// Marks `obj` uninitialized (before an initialization that may fail).
///
/// # Safety
/// `obj` is non-NULL, aligned, writable storage of `size_of::<S>()` bytes.
unsafe fn invalidate<S: Storage>(obj: *mut S) {
    let slot = obj.cast::<Slot<S::Est>>();
    unsafe { ptr::write(ptr::addr_of_mut!((*slot).magic), 0) };
}

/// The estimator's place in `obj`, for an initialization in place.
///
/// # Safety
/// As `invalidate`; the object is marked uninitialized.
unsafe fn slot_of<'a, S: Storage>(obj: *mut S) -> &'a mut MaybeUninit<S::Est> {
    let slot = obj.cast::<Slot<S::Est>>();
    unsafe { &mut *ptr::addr_of_mut!((*slot).est).cast::<MaybeUninit<S::Est>>() }
}

/// Marks `obj` initialized (its estimator written in place).
///
/// # Safety
/// As `invalidate`, and the estimator in `obj` is initialized.
unsafe fn mark<S: Storage>(obj: *mut S) {
    let slot = obj.cast::<Slot<S::Est>>();
    unsafe { ptr::write(ptr::addr_of_mut!((*slot).magic), S::MAGIC) };
}

// ------------------------------------------------------------------ boundary helpers

/// Runs `f`, turning a panic into `GW_ERR_PANIC` where unwinding can be caught.
#[inline(always)]
fn guard(f: impl FnOnce() -> Result<(), i32>) -> i32 {
    #[cfg(feature = "std")]
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or(Err(GW_ERR_PANIC));
    #[cfg(not(feature = "std"))]
    let r = f();
    match r {
        Ok(()) => GW_OK,
        Err(code) => code,
    }
}

/// A caller's message buffer: NUL-terminated, truncated to fit, never overrun.
struct MsgBuf {
    ptr: *mut u8,
    cap: usize,
    len: usize,
}

impl MsgBuf {
    fn new(ptr: *mut c_char, cap: usize) -> MsgBuf {
        let b = MsgBuf {
            ptr: ptr.cast(),
            cap: if ptr.is_null() { 0 } else { cap },
            len: 0,
        };
        if b.cap > 0 {
            // SAFETY: the caller gave `cap` writable bytes.
            unsafe { b.ptr.write(0) };
        }
        b
    }
}

impl core::fmt::Write for MsgBuf {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        if self.cap == 0 {
            return Ok(());
        }
        let room = self.cap - 1 - self.len;
        let mut n = s.len().min(room);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        // SAFETY: len + n + 1 <= cap bytes, all inside the caller's buffer.
        unsafe {
            ptr::copy_nonoverlapping(s.as_ptr(), self.ptr.add(self.len), n);
            self.len += n;
            self.ptr.add(self.len).write(0);
        }
        Ok(())
    }
}

/// Writes `msg` into the caller's buffer and returns `code`. With the `no-messages`
/// feature the buffer gets the code's static text (`gw_error_message`) instead, so that
/// the formatting of the detailed messages (core's float formatting among it) is left
/// out of the build.
fn fail(err: *mut c_char, err_len: usize, code: i32, msg: impl core::fmt::Display) -> i32 {
    let mut b = MsgBuf::new(err, err_len);
    #[cfg(not(feature = "no-messages"))]
    let _ = write!(b, "{msg}");
    #[cfg(feature = "no-messages")]
    {
        let _ = &msg;
        let _ = b.write_str(message(code));
    }
    code
}

/// The static text of `code` without its NUL.
#[cfg(feature = "no-messages")]
fn message(code: i32) -> &'static str {
    // SAFETY: `gw_error_message` returns a static NUL-terminated ASCII string.
    let c = unsafe { core::ffi::CStr::from_ptr(gw_error_message(code)) };
    c.to_str().unwrap_or("")
}

/// A slice from a C pointer and length (NULL allowed for length 0).
///
/// # Safety
/// A non-NULL `p` points to `n` readable elements valid for `'a`.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Result<&'a [T], i32> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(GW_ERR_NULL);
    }
    if n > isize::MAX as usize / size_of::<T>().max(1) {
        return Err(GW_ERR_LENGTH);
    }
    if !aligned_to(p, align_of::<T>()) {
        return Err(GW_ERR_ALIGNMENT);
    }
    Ok(unsafe { core::slice::from_raw_parts(p, n) })
}

/// Byte range of `n` elements at `p`.
fn span<T>(p: *const T, n: usize) -> (usize, usize) {
    let a = p as usize;
    (a, a.saturating_add(n.saturating_mul(size_of::<T>())))
}

fn overlap(a: (usize, usize), b: (usize, usize)) -> bool {
    a.0 < b.1 && b.0 < a.1
}

fn rate(e: &RateEstimate) -> GwRate {
    GwRate {
        omega_cx: e.omega_cx,
        omega_cy: e.omega_cy,
        in_envelope: u8::from(e.in_envelope),
        flags: e.flags.bits(),
    }
}

fn telemetry(t: &GwTelemetry) -> Telemetry {
    Telemetry {
        phi_x: t.phi_x,
        phi_y: t.phi_y,
        omega_s: t.omega_s,
        i_x: t.i_x,
        i_y: t.i_y,
    }
}

/// Rows processed per step of a batch (stack buffers of this many rows).
const STEP: usize = 32;

/// # Safety
/// `obj`, `t`, `out` are NULL or valid for their types.
unsafe fn estimate_one<S: Storage<Est: RateEstimator>>(
    obj: *const S,
    t: *const GwTelemetry,
    out: *mut GwRate,
) -> i32 {
    guard(|| {
        let est = unsafe { estimator(obj) }?;
        if t.is_null() || out.is_null() {
            return Err(GW_ERR_NULL);
        }
        if !aligned_to(t, align_of::<GwTelemetry>()) || !aligned_to(out, align_of::<GwRate>()) {
            return Err(GW_ERR_ALIGNMENT);
        }
        let e = est.estimate(&telemetry(unsafe { &*t }));
        unsafe { out.write(rate(&e)) };
        Ok(())
    })
}

/// # Safety
/// As the exported row-batch functions.
unsafe fn estimate_rows<S: Storage<Est: RateEstimator>>(
    obj: *const S,
    input: *const GwTelemetry,
    out: *mut GwRate,
    n: usize,
) -> i32 {
    guard(|| {
        let est = unsafe { estimator(obj) }?;
        let input = unsafe { slice(input, n) }?;
        let o = unsafe { slice(out.cast_const(), n) }?;
        if n > 0 && overlap(span(input.as_ptr(), n), span(o.as_ptr(), n)) {
            return Err(GW_ERR_OVERLAP);
        }
        // SAFETY: checked above: non-NULL, aligned, addressable, not overlapping.
        let out = unsafe { core::slice::from_raw_parts_mut(out, n) };
        let mut t = [Telemetry::default(); STEP];
        let mut r = [RateEstimate::default(); STEP];
        for (ib, ob) in input.chunks(STEP).zip(out.chunks_mut(STEP)) {
            let k = ib.len();
            for (d, s) in t.iter_mut().zip(ib) {
                *d = telemetry(s);
            }
            est.estimate_slice(&t[..k], &mut r[..k])
                .map_err(|_| GW_ERR_LENGTH)?;
            for (d, s) in ob.iter_mut().zip(&r[..k]) {
                *d = rate(s);
            }
        }
        Ok(())
    })
}

/// # Safety
/// As the exported column-batch functions.
unsafe fn estimate_columns<S: Storage<Est: RateEstimator>>(
    obj: *const S,
    input: *const GwColumnsIn,
    out: *const GwColumnsOut,
    n: usize,
) -> i32 {
    guard(|| {
        let est = unsafe { estimator(obj) }?;
        if input.is_null() || out.is_null() {
            return Err(GW_ERR_NULL);
        }
        let (ci, co) = unsafe { (*input, *out) };
        let cols: [&[f64]; 5] = [
            unsafe { slice(ci.phi_x, n) }?,
            unsafe { slice(ci.phi_y, n) }?,
            unsafe { slice(ci.omega_s, n) }?,
            unsafe { slice(ci.i_x, n) }?,
            unsafe { slice(ci.i_y, n) }?,
        ];
        unsafe {
            slice(co.omega_cx.cast_const(), n)?;
            slice(co.omega_cy.cast_const(), n)?;
            slice(co.flags.cast_const(), n)?;
        }
        if n == 0 {
            return Ok(());
        }
        let outs = [
            span(co.omega_cx, n),
            span(co.omega_cy, n),
            span(co.flags, n),
        ];
        for (k, o) in outs.iter().enumerate() {
            if cols.iter().any(|c| overlap(span(c.as_ptr(), n), *o))
                || outs[k + 1..].iter().any(|p| overlap(*p, *o))
            {
                return Err(GW_ERR_OVERLAP);
            }
        }
        // SAFETY: checked above: non-NULL, aligned, addressable, pairwise disjoint.
        let (cx, cy, fl) = unsafe {
            (
                core::slice::from_raw_parts_mut(co.omega_cx, n),
                core::slice::from_raw_parts_mut(co.omega_cy, n),
                core::slice::from_raw_parts_mut(co.flags, n),
            )
        };
        let mut flags = [EnvelopeFlags::IN; STEP];
        let mut start = 0;
        while start < n {
            let end = n.min(start + STEP);
            let k = end - start;
            est.estimate_columns(
                gyrowheel_estimator::TelemetryColumns {
                    phi_x: &cols[0][start..end],
                    phi_y: &cols[1][start..end],
                    omega_s: &cols[2][start..end],
                    i_x: &cols[3][start..end],
                    i_y: &cols[4][start..end],
                },
                gyrowheel_estimator::RateColumns {
                    omega_cx: &mut cx[start..end],
                    omega_cy: &mut cy[start..end],
                    flags: &mut flags[..k],
                },
            )
            .map_err(|_| GW_ERR_LENGTH)?;
            for (d, s) in fl.iter_mut().skip(start).zip(&flags[..k]) {
                *d = s.bits();
            }
            start = end;
        }
        Ok(())
    })
}

// ------------------------------------------------------------------ building

fn limits(e: &GwEnvelope) -> EnvelopeLimits {
    EnvelopeLimits {
        tilt_max: e.tilt_max,
        spin_min: e.spin_min,
        spin_max: e.spin_max,
        lambda_min: e.lambda_min,
        lambda_max: e.lambda_max,
    }
}

/// Why building from arrays failed: a code and what to say.
enum BuildError {
    Code(i32, &'static str),
    Model(ModelError),
    Coupled(gyrowheel_estimator::coupled::CoupledError),
}

impl core::fmt::Display for BuildError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            BuildError::Code(_, m) => f.write_str(m),
            BuildError::Model(e) => write!(f, "{e}"),
            BuildError::Coupled(e) => write!(f, "{e}"),
        }
    }
}

impl BuildError {
    fn code(&self) -> i32 {
        match self {
            BuildError::Code(c, _) => *c,
            BuildError::Model(_) | BuildError::Coupled(_) => GW_ERR_INVALID_MODEL,
        }
    }
}

fn null_array(code: i32) -> BuildError {
    BuildError::Code(
        code,
        match code {
            GW_ERR_NULL => "an array pointer is NULL but its length is not 0",
            GW_ERR_ALIGNMENT => "an array pointer is not aligned for its type",
            _ => "an array length is too large",
        },
    )
}

/// # Safety
/// The pointers of `p` are valid for their lengths.
unsafe fn build_paper(
    p: &GwPaperParams,
    slot: &mut MaybeUninit<PaperEstimator>,
) -> Result<(), BuildError> {
    let mut maps = [[Range {
        xmin: 0.0,
        xmax: 0.0,
    }; N_INPUTS]; 4];
    for (m, (net, map)) in p.nets.iter().zip(maps.iter_mut()).enumerate() {
        if net.input_map_len != N_INPUTS {
            return Err(BuildError::Model(ModelError::Length {
                net: NetId::ALL[m],
                field: "input_map",
                found: net.input_map_len,
                expected: N_INPUTS,
            }));
        }
        let src = unsafe { slice(net.input_map, N_INPUTS) }.map_err(null_array)?;
        for (d, s) in map.iter_mut().zip(src) {
            *d = Range {
                xmin: s.xmin,
                xmax: s.xmax,
            };
        }
    }
    let mut params: [Option<NetParams<'_>>; 4] = [None; 4];
    let mut base: [&[f64]; 4] = [&[]; 4];
    for (m, net) in p.nets.iter().enumerate() {
        params[m] = Some(NetParams {
            n_inputs: net.n_inputs,
            n_hidden: net.n_hidden,
            input_map: &maps[m],
            target_map: Range {
                xmin: net.target_map.xmin,
                xmax: net.target_map.xmax,
            },
            w1: unsafe { slice(net.w1, net.w1_len) }.map_err(null_array)?,
            b1: unsafe { slice(net.b1, net.b1_len) }.map_err(null_array)?,
            w2: unsafe { slice(net.w2, net.w2_len) }.map_err(null_array)?,
            b2: net.b2,
        });
        base[m] = unsafe { slice(net.baseline, net.baseline_len) }.map_err(null_array)?;
    }
    let [Some(a), Some(b), Some(c), Some(d)] = params else {
        return Err(BuildError::Code(GW_ERR_PANIC, "internal error"));
    };
    PaperEstimator::init_in_place(slot, [a, b, c, d], limits(&p.envelope), base)
        .map(|_| ())
        .map_err(BuildError::Model)
}

/// # Safety
/// The pointers of `p` are valid for their lengths.
unsafe fn build_coupled(
    p: &GwCoupledParams,
    slot: &mut MaybeUninit<CoupledEstimator>,
) -> Result<(), BuildError> {
    let mut surfaces: [&[f64]; N_COEF] = [&[]; N_COEF];
    for (k, s) in surfaces.iter_mut().enumerate() {
        *s = unsafe { slice(p.surfaces[k], p.surface_len[k]) }.map_err(null_array)?;
    }
    CoupledEstimator::init_in_place(
        slot,
        ChebBasis {
            deg_xy: p.deg_xy,
            deg_z: p.deg_z,
        },
        Scaling {
            tilt_max: p.tilt_max,
            spin_mid: p.spin_mid,
            spin_half: p.spin_half,
            kappa: p.kappa,
        },
        surfaces,
        limits(&p.envelope),
    )
    .map(|_| ())
    .map_err(BuildError::Coupled)
}

/// # Safety
/// As the exported init functions.
unsafe fn init<S: Storage, P>(
    obj: *mut S,
    params: *const P,
    err: *mut c_char,
    err_len: usize,
    build: unsafe fn(&P, &mut MaybeUninit<S::Est>) -> Result<(), BuildError>,
) -> i32 {
    let mut code = GW_OK;
    let r = guard(|| {
        if obj.is_null() || params.is_null() {
            code = fail(
                err,
                err_len,
                GW_ERR_NULL,
                "the object or the parameters are NULL",
            );
            return Err(code);
        }
        if !aligned(obj) {
            code = fail(
                err,
                err_len,
                GW_ERR_ALIGNMENT,
                "the object is not 64-byte aligned",
            );
            return Err(code);
        }
        unsafe { invalidate(obj) };
        // the estimator is built in place, in the caller's object
        match unsafe { build(&*params, slot_of(obj)) } {
            Ok(()) => {
                unsafe { mark(obj) };
                Ok(())
            }
            Err(e) => {
                code = fail(err, err_len, e.code(), &e);
                Err(code)
            }
        }
    });
    if r == GW_ERR_PANIC {
        return fail(err, err_len, r, "internal error: a panic was caught");
    }
    r
}

// ------------------------------------------------------------------ exported: common

/// A static, NUL-terminated English description of an error code (`"unknown error
/// code"` for a code this library does not return). Never NULL.
#[no_mangle]
pub extern "C" fn gw_error_message(code: i32) -> *const c_char {
    let s: &'static [u8] = match code {
        GW_OK => b"success\0",
        GW_ERR_NULL => b"a required pointer argument is NULL\0",
        GW_ERR_ALIGNMENT => {
            b"an object or array is not aligned (estimator objects need 64 bytes)\0"
        }
        GW_ERR_NOT_INITIALIZED => b"the estimator object was never successfully initialized\0",
        GW_ERR_LENGTH => b"the batch is too long to address\0",
        GW_ERR_OVERLAP => b"an output array overlaps an input array or another output array\0",
        GW_ERR_ARGUMENT => b"an argument is invalid (a path not valid UTF-8, an unknown option, an aux input the model has no terms for)\0",
        GW_ERR_IO => b"the model file cannot be read\0",
        GW_ERR_PARSE => b"not a valid model file\0",
        GW_ERR_FORMAT_VERSION => b"the model file's format_version is not supported\0",
        GW_ERR_KIND => b"the model file is of another kind\0",
        GW_ERR_INVALID_MODEL => b"the model's parameters are refused\0",
        GW_ERR_UNSUPPORTED => b"file loading needs the library's std build\0",
        GW_ERR_PANIC => b"internal error: a panic was caught at the boundary\0",
        GW_ERR_ABI => b"the header does not match the library (version or object sizes)\0",
        _ => b"unknown error code\0",
    };
    s.as_ptr().cast()
}

/// The library's version, a static NUL-terminated string such as `"0.1.0"`.
#[no_mangle]
pub extern "C" fn gw_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// Checks that the header the caller was compiled with matches this library: pass
/// `GW_VERSION_MAJOR`, `GW_VERSION_MINOR`, `sizeof(GwPaperEstimator)` and
/// `sizeof(GwCoupledEstimator)`. Returns `GW_OK`, or `GW_ERR_ABI` when the major
/// version differs, the library is older than the header (minor), or a size differs.
#[no_mangle]
pub extern "C" fn gw_abi_check(
    version_major: u32,
    version_minor: u32,
    paper_size: usize,
    coupled_size: usize,
) -> i32 {
    if version_major != GW_VERSION_MAJOR
        || version_minor > GW_VERSION_MINOR
        || paper_size != GW_PAPER_ESTIMATOR_SIZE
        || coupled_size != GW_COUPLED_ESTIMATOR_SIZE
    {
        return GW_ERR_ABI;
    }
    GW_OK
}

/// 1 when this build can load model files (`gw_*_load`, `gw_model_kind`), 0 when it is
/// a no_std build (those functions then return `GW_ERR_UNSUPPORTED`).
#[no_mangle]
pub extern "C" fn gw_has_file_loading() -> i32 {
    i32::from(cfg!(feature = "std"))
}

// ------------------------------------------------------------------ exported: paper

/// Initializes `est` from the paper's model held in arrays (`params`; e.g. the C source
/// `embed_model_c` generates from a model file, for builds without a file system).
/// The arrays are copied: they may be freed afterwards. On error `est` is left
/// uninitialized, and a message naming the network and field is written to `err`
/// (`err_len` bytes, NUL-terminated, truncated; `err` may be NULL). Built in place in
/// `est`. Stack: at most 2 kB (x86-64); on thumbv7em at most 8 kB, its worst path
/// formatting an error message with floats, and 2 kB with the `no-messages` feature
/// (docs/capi.md, "Stack").
///
/// # Safety
/// `est` points to a writable `GwPaperEstimator`; `params` and every array it points to
/// are readable for the lengths it gives; `err` is NULL or writable for `err_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn gw_paper_init(
    est: *mut GwPaperEstimator,
    params: *const GwPaperParams,
    err: *mut c_char,
    err_len: usize,
) -> i32 {
    unsafe { init(est, params, err, err_len, build_paper) }
}

/// Initializes `est` from a model file of kind `paper-eq28` (as `cargo xtask train`
/// writes it), checked whole as `cargo xtask estimate` checks it. On error `est` is left
/// uninitialized and the message (file, line, column) is written to `err`. Stack: at
/// most 2 kB of the caller's (x86-64); the file is parsed on a stack segment of its own
/// (1 MiB mapped for the call, the pages touched backed, unmapped before returning).
///
/// # Safety
/// `est` points to a writable `GwPaperEstimator`; `path` is a NUL-terminated string;
/// `err` is NULL or writable for `err_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn gw_paper_load(
    est: *mut GwPaperEstimator,
    path: *const c_char,
    err: *mut c_char,
    err_len: usize,
) -> i32 {
    unsafe { files::load_paper(est, path, err, err_len) }
}

/// One estimate of Eq. (28) with the envelope flag. Stack: at most 3 kB (x86-64),
/// 2 kB (thumbv7em).
///
/// # Safety
/// `est` points to a `GwPaperEstimator`, `t` to a `GwTelemetry`, `out` to a writable
/// `GwRate` (or any is NULL: `GW_ERR_NULL`).
#[no_mangle]
pub unsafe extern "C" fn gw_paper_estimate(
    est: *const GwPaperEstimator,
    t: *const GwTelemetry,
    out: *mut GwRate,
) -> i32 {
    unsafe { estimate_one(est, t, out) }
}

/// A batch of `n` rows: `out[k]` is the estimate of `input[k]` (the same bits as one
/// `gw_paper_estimate` per row). `out` must not overlap `input`. Stack: at most 8 kB
/// (x86-64 and thumbv7em), whatever `n`.
///
/// # Safety
/// `input` is readable and `out` writable for `n` elements (NULL only when `n` is 0).
#[no_mangle]
pub unsafe extern "C" fn gw_paper_estimate_rows(
    est: *const GwPaperEstimator,
    input: *const GwTelemetry,
    out: *mut GwRate,
    n: usize,
) -> i32 {
    unsafe { estimate_rows(est, input, out, n) }
}

/// A batch of `n` rows as columns (the same bits as one `gw_paper_estimate` per row).
/// No output column may overlap an input column or another output column. Stack: at
/// most 8 kB (x86-64).
///
/// # Safety
/// Every column of `input` is readable and every column of `out` writable for `n`
/// elements.
#[no_mangle]
pub unsafe extern "C" fn gw_paper_estimate_columns(
    est: *const GwPaperEstimator,
    input: *const GwColumnsIn,
    out: *const GwColumnsOut,
    n: usize,
) -> i32 {
    unsafe { estimate_columns(est, input, out, n) }
}

// ------------------------------------------------------------------ exported: coupled

/// Initializes `est` from the coupled model held in arrays; as `gw_paper_init`.
/// Built in place in `est`. Stack: at most 2 kB (x86-64), 4 kB (thumbv7em).
///
/// # Safety
/// As `gw_paper_init`, for a `GwCoupledEstimator` and `GwCoupledParams`.
#[no_mangle]
pub unsafe extern "C" fn gw_coupled_init(
    est: *mut GwCoupledEstimator,
    params: *const GwCoupledParams,
    err: *mut c_char,
    err_len: usize,
) -> i32 {
    unsafe { init(est, params, err, err_len, build_coupled) }
}

/// Initializes `est` from a model file of kind `coupled-second-order` (as
/// `cargo xtask calibrate` writes it); as `gw_paper_load`.
///
/// # Safety
/// As `gw_paper_load`, for a `GwCoupledEstimator`.
#[no_mangle]
pub unsafe extern "C" fn gw_coupled_load(
    est: *mut GwCoupledEstimator,
    path: *const c_char,
    err: *mut c_char,
    err_len: usize,
) -> i32 {
    unsafe { files::load_coupled(est, path, err, err_len) }
}

/// One estimate of the coupled model (both rates at once) with the envelope flag.
/// Stack: at most 6 kB (x86-64), 3 kB (thumbv7em).
///
/// # Safety
/// As `gw_paper_estimate`, for a `GwCoupledEstimator`.
#[no_mangle]
pub unsafe extern "C" fn gw_coupled_estimate(
    est: *const GwCoupledEstimator,
    t: *const GwTelemetry,
    out: *mut GwRate,
) -> i32 {
    unsafe { estimate_one(est, t, out) }
}

/// A batch of `n` rows; as `gw_paper_estimate_rows`. Stack: at most 8 kB (x86-64 and
/// thumbv7em).
///
/// # Safety
/// As `gw_paper_estimate_rows`.
#[no_mangle]
pub unsafe extern "C" fn gw_coupled_estimate_rows(
    est: *const GwCoupledEstimator,
    input: *const GwTelemetry,
    out: *mut GwRate,
    n: usize,
) -> i32 {
    unsafe { estimate_rows(est, input, out, n) }
}

/// A batch of `n` rows as columns; as `gw_paper_estimate_columns`. Stack: at most 8 kB
/// (x86-64).
///
/// # Safety
/// As `gw_paper_estimate_columns`.
#[no_mangle]
pub unsafe extern "C" fn gw_coupled_estimate_columns(
    est: *const GwCoupledEstimator,
    input: *const GwColumnsIn,
    out: *const GwColumnsOut,
    n: usize,
) -> i32 {
    unsafe { estimate_columns(est, input, out, n) }
}

/// The kind of a model file (`GW_KIND_PAPER` or `GW_KIND_COUPLED`) into `*kind`, read
/// from its `format_version` and `kind` fields only, to choose the object to load it
/// into. An unknown kind is `GW_ERR_KIND`.
///
/// # Safety
/// `path` is a NUL-terminated string, `kind` a writable `int32_t`; `err` as in
/// `gw_paper_load`.
#[no_mangle]
pub unsafe extern "C" fn gw_model_kind(
    path: *const c_char,
    kind: *mut i32,
    err: *mut c_char,
    err_len: usize,
) -> i32 {
    unsafe { files::model_kind(path, kind, err, err_len) }
}

// ------------------------------------------------------------------ exported: extended

/// Initializes `est` in place from a coupled model file with extension terms (kind
/// `coupled-second-order`; its `omega_z_surfaces` and/or `rate_derivative_surfaces`;
/// std builds). As `gw_coupled_load`.
///
/// # Safety
/// As `gw_paper_load`, for a `GwExtendedEstimator`.
#[no_mangle]
pub unsafe extern "C" fn gw_extended_load(
    est: *mut GwExtendedEstimator,
    path: *const c_char,
    err: *mut c_char,
    err_len: usize,
) -> i32 {
    unsafe { files::load_extended(est, path, err, err_len) }
}

/// One estimate of the extended coupled model: with no aux input (`aux` NULL or both
/// `has_` fields 0) the coupled estimate bit for bit; with omega_cz the model with
/// its omega_cz terms folded in, with the acceleration the currents less D
/// omega-dot, inverted. `GW_ERR_ARGUMENT` when an aux input is given that the model
/// has no terms for; a non-finite aux value is flagged `GW_FLAG_NON_FINITE`. Stack:
/// at most 6 kB (x86-64, measured without aux input).
///
/// # Safety
/// `est`, `t`, `out` are NULL or valid for their types; `aux` is NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn gw_extended_estimate(
    est: *const GwExtendedEstimator,
    t: *const GwTelemetry,
    aux: *const GwAux,
    out: *mut GwRate,
) -> i32 {
    guard(|| {
        let est = unsafe { estimator(est) }?;
        if t.is_null() || out.is_null() {
            return Err(GW_ERR_NULL);
        }
        if !aligned_to(t, align_of::<GwTelemetry>())
            || !aligned_to(out, align_of::<GwRate>())
            || !aligned_to(aux, align_of::<GwAux>())
        {
            return Err(GW_ERR_ALIGNMENT);
        }
        let a = if aux.is_null() {
            GwAux::default()
        } else {
            unsafe { *aux }
        };
        let aux = AuxRates {
            omega_z: (a.has_omega_z != 0).then_some(a.omega_z),
            omega_dot: (a.has_omega_dot != 0).then_some([a.omega_dot_x, a.omega_dot_y]),
        };
        let e = est
            .estimate_with(&telemetry(unsafe { &*t }), &aux)
            .map_err(|_| GW_ERR_ARGUMENT)?;
        unsafe { out.write(rate(&e)) };
        Ok(())
    })
}

// ------------------------------------------------------------------ exported: f32

/// The library's size in bytes of an object (`GW_OBJECT_*`), 0 for an unknown one:
/// for a start-up check of every object's size beside `gw_abi_check`.
#[no_mangle]
pub extern "C" fn gw_object_size(object: i32) -> usize {
    match object {
        GW_OBJECT_PAPER => GW_PAPER_ESTIMATOR_SIZE,
        GW_OBJECT_COUPLED => GW_COUPLED_ESTIMATOR_SIZE,
        GW_OBJECT_EXTENDED => GW_EXTENDED_ESTIMATOR_SIZE,
        GW_OBJECT_PAPER_F32 => GW_PAPER_F32_ESTIMATOR_SIZE,
        GW_OBJECT_COUPLED_F32 => GW_COUPLED_F32_ESTIMATOR_SIZE,
        _ => 0,
    }
}

/// Builds the single-precision form of an initialized `GwPaperEstimator` in `out`
/// (in place; `src` is only read, and may be discarded afterwards): weights, biases
/// and centres rounded to `float`, the last step as `final_step` says
/// (`GW_FINAL_F32` or `GW_FINAL_F64`). `GW_ERR_NOT_INITIALIZED` for an uninitialized
/// `src`, `GW_ERR_ARGUMENT` for another `final_step`, `GW_ERR_OVERLAP` when the two
/// objects overlap; on error `out` is left uninitialized. Stack: well under 2 kB.
///
/// # Safety
/// `out` points to a writable `GwPaperEstimatorF32`, `src` to a `GwPaperEstimator`
/// (or either is NULL: `GW_ERR_NULL`).
#[no_mangle]
pub unsafe extern "C" fn gw_paper_f32_init(
    out: *mut GwPaperEstimatorF32,
    src: *const GwPaperEstimator,
    final_step: i32,
) -> i32 {
    unsafe {
        init_f32(out, src, |slot, e| {
            let step = final_step_of(final_step).ok_or(GW_ERR_ARGUMENT)?;
            PaperEstimatorF32::init_in_place(slot, e, step);
            Ok(())
        })
    }
}

/// Builds the single-precision form of an initialized `GwCoupledEstimator` in `out`
/// (in place; `src` is only read): the 12 surfaces rounded to `float`. Errors as
/// `gw_paper_f32_init`.
///
/// # Safety
/// `out` points to a writable `GwCoupledEstimatorF32`, `src` to a `GwCoupledEstimator`
/// (or either is NULL).
#[no_mangle]
pub unsafe extern "C" fn gw_coupled_f32_init(
    out: *mut GwCoupledEstimatorF32,
    src: *const GwCoupledEstimator,
) -> i32 {
    unsafe {
        init_f32(out, src, |slot, e| {
            CoupledEstimatorF32::init_in_place(slot, e);
            Ok(())
        })
    }
}

/// Initializes `out` with the single-precision form of the paper model in a file of
/// kind `paper-eq28`: the bits of `gw_paper_load` followed by `gw_paper_f32_init` with
/// the same `final_step`, without a `GwPaperEstimator` of the caller's (the `double`
/// estimator is built on the heap for the call and freed before it returns). Errors as
/// `gw_paper_load`, and `GW_ERR_ARGUMENT` for a `final_step` other than `GW_FINAL_F32`
/// or `GW_FINAL_F64`; on error `out` is left uninitialized. Stack: as `gw_paper_load`
/// (the file is parsed on a stack segment of its own). std builds; `GW_ERR_UNSUPPORTED`
/// without std.
///
/// # Safety
/// `out` points to a writable `GwPaperEstimatorF32`; `path` is a NUL-terminated string;
/// `err` is NULL or writable for `err_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn gw_paper_f32_load(
    out: *mut GwPaperEstimatorF32,
    path: *const c_char,
    final_step: i32,
    err: *mut c_char,
    err_len: usize,
) -> i32 {
    unsafe { files::load_paper_f32(out, path, final_step, err, err_len) }
}

/// Initializes `out` with the single-precision form of the coupled model in a file of
/// kind `coupled-second-order`: the bits of `gw_coupled_load` followed by
/// `gw_coupled_f32_init`, without a `GwCoupledEstimator` of the caller's. As
/// `gw_paper_f32_load`.
///
/// # Safety
/// As `gw_paper_f32_load`, for a `GwCoupledEstimatorF32`.
#[no_mangle]
pub unsafe extern "C" fn gw_coupled_f32_load(
    out: *mut GwCoupledEstimatorF32,
    path: *const c_char,
    err: *mut c_char,
    err_len: usize,
) -> i32 {
    unsafe { files::load_coupled_f32(out, path, err, err_len) }
}

/// The last step of `gw_paper_f32_init` / `gw_paper_f32_load` from its code.
fn final_step_of(code: i32) -> Option<FinalStep> {
    match code {
        GW_FINAL_F32 => Some(FinalStep::F32),
        GW_FINAL_F64 => Some(FinalStep::F64),
        _ => None,
    }
}

/// # Safety
/// As `gw_paper_f32_init`.
unsafe fn init_f32<D: Storage, S: Storage>(
    out: *mut D,
    src: *const S,
    build: impl FnOnce(&mut MaybeUninit<D::Est>, &S::Est) -> Result<(), i32>,
) -> i32 {
    guard(|| {
        if out.is_null() {
            return Err(GW_ERR_NULL);
        }
        if !aligned(out) {
            return Err(GW_ERR_ALIGNMENT);
        }
        if overlap(span(out.cast_const(), 1), span(src, 1)) {
            return Err(GW_ERR_OVERLAP);
        }
        unsafe { invalidate(out) };
        let e = unsafe { estimator(src) }?;
        build(unsafe { slot_of(out) }, e)?;
        unsafe { mark(out) };
        Ok(())
    })
}

fn telemetry_f32(t: &GwTelemetryF32) -> Telemetry {
    Telemetry {
        phi_x: f64::from(t.phi_x),
        phi_y: f64::from(t.phi_y),
        omega_s: f64::from(t.omega_s),
        i_x: f64::from(t.i_x),
        i_y: f64::from(t.i_y),
    }
}

fn rate_f32(e: &RateEstimate) -> GwRateF32 {
    GwRateF32 {
        omega_cx: e.omega_cx as f32,
        omega_cy: e.omega_cy as f32,
        in_envelope: u8::from(e.in_envelope),
        flags: e.flags.bits(),
    }
}

/// An estimator that estimates from `f64` telemetry (the single-precision forms).
trait EstimateOne {
    fn one(&self, t: &Telemetry) -> RateEstimate;
}
impl EstimateOne for PaperEstimatorF32 {
    #[inline(always)]
    fn one(&self, t: &Telemetry) -> RateEstimate {
        self.estimate(t)
    }
}
impl EstimateOne for CoupledEstimatorF32 {
    #[inline(always)]
    fn one(&self, t: &Telemetry) -> RateEstimate {
        self.estimate(t)
    }
}

/// # Safety
/// As the exported f32 row-batch functions (`n` is 1 for the single estimates).
unsafe fn estimate_rows_f32<S: Storage<Est: EstimateOne>>(
    obj: *const S,
    input: *const GwTelemetryF32,
    out: *mut GwRateF32,
    n: usize,
) -> i32 {
    guard(|| {
        let est = unsafe { estimator(obj) }?;
        let input = unsafe { slice(input, n) }?;
        let o = unsafe { slice(out.cast_const(), n) }?;
        if n > 0 && overlap(span(input.as_ptr(), n), span(o.as_ptr(), n)) {
            return Err(GW_ERR_OVERLAP);
        }
        // SAFETY: checked above: non-NULL, aligned, addressable, not overlapping.
        let out = unsafe { core::slice::from_raw_parts_mut(out, n) };
        for (d, s) in out.iter_mut().zip(input) {
            *d = rate_f32(&est.one(&telemetry_f32(s)));
        }
        Ok(())
    })
}

/// One estimate of Eq. (28) with the single-precision networks, from and to `float`:
/// the telemetry widened to `double` exactly, the envelope test (and with
/// `GW_FINAL_F64` the last step) in `double`, the rates rounded to `float` (exact with
/// `GW_FINAL_F32`). The loss against `gw_paper_estimate` is in docs/capi.md. Stack: at
/// most 3 kB (x86-64), 2 kB (thumbv7em).
///
/// # Safety
/// As `gw_paper_estimate`, for a `GwPaperEstimatorF32`, `GwTelemetryF32`, `GwRateF32`.
#[no_mangle]
pub unsafe extern "C" fn gw_paper_f32_estimate(
    est: *const GwPaperEstimatorF32,
    t: *const GwTelemetryF32,
    out: *mut GwRateF32,
) -> i32 {
    unsafe { estimate_rows_f32(est, t, out, 1) }
}

/// A batch of `n` rows in single precision (the same bits as one
/// `gw_paper_f32_estimate` per row). `out` must not overlap `input`. Stack: at most
/// 2 kB (x86-64).
///
/// # Safety
/// `input` is readable and `out` writable for `n` elements (NULL only when `n` is 0).
#[no_mangle]
pub unsafe extern "C" fn gw_paper_f32_estimate_rows(
    est: *const GwPaperEstimatorF32,
    input: *const GwTelemetryF32,
    out: *mut GwRateF32,
    n: usize,
) -> i32 {
    unsafe { estimate_rows_f32(est, input, out, n) }
}

/// One estimate of the coupled model with single-precision surfaces, from and to
/// `float` (as `gw_paper_f32_estimate`; the inversion in `double`). Stack: at most 6 kB
/// (x86-64), 2 kB (thumbv7em).
///
/// # Safety
/// As `gw_paper_f32_estimate`, for a `GwCoupledEstimatorF32`.
#[no_mangle]
pub unsafe extern "C" fn gw_coupled_f32_estimate(
    est: *const GwCoupledEstimatorF32,
    t: *const GwTelemetryF32,
    out: *mut GwRateF32,
) -> i32 {
    unsafe { estimate_rows_f32(est, t, out, 1) }
}

/// A batch of `n` rows; as `gw_paper_f32_estimate_rows`. Stack: at most 4 kB (x86-64).
///
/// # Safety
/// As `gw_paper_f32_estimate_rows`.
#[no_mangle]
pub unsafe extern "C" fn gw_coupled_f32_estimate_rows(
    est: *const GwCoupledEstimatorF32,
    input: *const GwTelemetryF32,
    out: *mut GwRateF32,
    n: usize,
) -> i32 {
    unsafe { estimate_rows_f32(est, input, out, n) }
}

// ------------------------------------------------------------------ file loading

#[cfg(feature = "std")]
mod files {
    use super::*;
    use gyrowheel_estimator::coupled::file::{CoupledLoadError, CoupledModel, KIND_COUPLED};
    use gyrowheel_estimator::model::KIND_PAPER;
    use gyrowheel_estimator::{load, parse_header, LoadError};
    use std::path::PathBuf;

    /// Bytes of the stack segment a file is read and parsed on. The RON parser
    /// recurses (about 22 kB for a pipeline model file on x86-64, and up to its
    /// recursion limit of 128 levels for a hostile one); on a segment of its own, mapped
    /// for the call and unmapped before it returns (only the pages touched are backed),
    /// a load needs only a few kB of the caller's stack (`tests/stack.rs`).
    const PARSE_STACK: usize = 1 << 20;

    /// Runs `f` on a fresh stack segment of `PARSE_STACK` bytes (on the caller's thread;
    /// a panic in `f` continues on the caller's stack, where the boundary catches it).
    fn on_parse_stack<R>(f: impl FnOnce() -> R) -> R {
        stacker::grow(PARSE_STACK, f)
    }

    fn path_of(path: *const c_char) -> Result<PathBuf, (i32, &'static str)> {
        if path.is_null() {
            return Err((GW_ERR_NULL, "the path is NULL"));
        }
        // SAFETY: the caller passes a NUL-terminated string.
        let c = unsafe { core::ffi::CStr::from_ptr(path) };
        c.to_str()
            .map(PathBuf::from)
            .map_err(|_| (GW_ERR_ARGUMENT, "the path is not valid UTF-8"))
    }

    fn paper_code(e: &LoadError) -> i32 {
        match e {
            LoadError::Read { .. } => GW_ERR_IO,
            LoadError::FormatVersion { .. } => GW_ERR_FORMAT_VERSION,
            LoadError::Kind { .. } => GW_ERR_KIND,
            LoadError::Invalid { .. } => GW_ERR_INVALID_MODEL,
            _ => GW_ERR_PARSE,
        }
    }

    fn coupled_code(e: &CoupledLoadError) -> i32 {
        match e {
            CoupledLoadError::Read { .. } => GW_ERR_IO,
            CoupledLoadError::FormatVersion { .. } => GW_ERR_FORMAT_VERSION,
            CoupledLoadError::Kind { .. } => GW_ERR_KIND,
            CoupledLoadError::Invalid { .. } => GW_ERR_INVALID_MODEL,
            _ => GW_ERR_PARSE,
        }
    }

    /// The object checks and the path; on success the object is marked uninitialized.
    unsafe fn prepare<S: Storage>(
        obj: *mut S,
        path: *const c_char,
    ) -> Result<PathBuf, (i32, String)> {
        if obj.is_null() {
            return Err((GW_ERR_NULL, "the estimator object is NULL".into()));
        }
        if !aligned(obj) {
            return Err((GW_ERR_ALIGNMENT, "the object is not 64-byte aligned".into()));
        }
        unsafe { invalidate(obj) };
        path_of(path).map_err(|(c, m)| (c, m.into()))
    }

    fn finish(r: Result<(), (i32, String)>, err: *mut c_char, err_len: usize) -> i32 {
        match r {
            Ok(()) => GW_OK,
            Err((code, msg)) => fail(err, err_len, code, msg),
        }
    }

    fn caught(
        r: Result<Result<(), (i32, String)>, Box<dyn std::any::Any + Send>>,
    ) -> Result<(), (i32, String)> {
        r.unwrap_or_else(|_| Err((GW_ERR_PANIC, "internal error: a panic was caught".into())))
    }

    /// Reads, checks and compiles a paper model file into `slot`.
    fn build_paper<'a>(
        p: &std::path::Path,
        slot: &'a mut MaybeUninit<PaperEstimator>,
    ) -> Result<&'a mut PaperEstimator, (i32, String)> {
        let model = load(p).map_err(|e| (paper_code(&e), e.to_string()))?;
        PaperEstimator::from_model_into(&model, slot).map_err(|source| {
            let e = LoadError::Invalid {
                path: p.to_path_buf(),
                source,
            };
            (paper_code(&e), e.to_string())
        })
    }

    /// Reads, checks and compiles a coupled model file into `slot`.
    fn build_coupled<'a>(
        p: &std::path::Path,
        slot: &'a mut MaybeUninit<CoupledEstimator>,
    ) -> Result<&'a mut CoupledEstimator, (i32, String)> {
        let text =
            gyrowheel_estimator::load::read_text(p).map_err(|e| (paper_code(&e), e.to_string()))?;
        let header = parse_header(p, &text).map_err(|e| (paper_code(&e), e.to_string()))?;
        if header.kind != KIND_COUPLED {
            return Err((
                GW_ERR_KIND,
                format!(
                    "{}: model kind `{}` is not `{KIND_COUPLED}`",
                    p.display(),
                    header.kind
                ),
            ));
        }
        let m = CoupledModel::parse(p, &text).map_err(|e| (coupled_code(&e), e.to_string()))?;
        m.compile_into(p, slot)
            .map_err(|e| (coupled_code(&e), e.to_string()))
    }

    pub(super) unsafe fn load_paper_f32(
        obj: *mut GwPaperEstimatorF32,
        path: *const c_char,
        final_step: i32,
        err: *mut c_char,
        err_len: usize,
    ) -> i32 {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            on_parse_stack(|| {
                let p = unsafe { prepare(obj, path) }?;
                let step = final_step_of(final_step).ok_or_else(|| {
                    (
                        GW_ERR_ARGUMENT,
                        format!(
                            "final_step {final_step} is neither GW_FINAL_F32 ({GW_FINAL_F32}) \
                             nor GW_FINAL_F64 ({GW_FINAL_F64})"
                        ),
                    )
                })?;
                // the double estimator on the heap for the call (a load allocates anyway)
                let mut tmp = Box::<PaperEstimator>::new_uninit();
                let e = build_paper(&p, &mut tmp)?;
                // the single-precision form built in place, in the caller's object
                PaperEstimatorF32::init_in_place(unsafe { slot_of(obj) }, e, step);
                unsafe { mark(obj) };
                Ok(())
            })
        }));
        finish(caught(r), err, err_len)
    }

    pub(super) unsafe fn load_coupled_f32(
        obj: *mut GwCoupledEstimatorF32,
        path: *const c_char,
        err: *mut c_char,
        err_len: usize,
    ) -> i32 {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            on_parse_stack(|| {
                let p = unsafe { prepare(obj, path) }?;
                let mut tmp = Box::<CoupledEstimator>::new_uninit();
                let e = build_coupled(&p, &mut tmp)?;
                CoupledEstimatorF32::init_in_place(unsafe { slot_of(obj) }, e);
                unsafe { mark(obj) };
                Ok(())
            })
        }));
        finish(caught(r), err, err_len)
    }

    pub(super) unsafe fn load_paper(
        obj: *mut GwPaperEstimator,
        path: *const c_char,
        err: *mut c_char,
        err_len: usize,
    ) -> i32 {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            on_parse_stack(|| {
                let p = unsafe { prepare(obj, path) }?;
                // built in place, in the caller's object
                build_paper(&p, unsafe { slot_of(obj) })?;
                unsafe { mark(obj) };
                Ok(())
            })
        }));
        finish(caught(r), err, err_len)
    }

    pub(super) unsafe fn load_coupled(
        obj: *mut GwCoupledEstimator,
        path: *const c_char,
        err: *mut c_char,
        err_len: usize,
    ) -> i32 {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            on_parse_stack(|| {
                let p = unsafe { prepare(obj, path) }?;
                // built in place, in the caller's object
                build_coupled(&p, unsafe { slot_of(obj) })?;
                unsafe { mark(obj) };
                Ok(())
            })
        }));
        finish(caught(r), err, err_len)
    }

    pub(super) unsafe fn load_extended(
        obj: *mut GwExtendedEstimator,
        path: *const c_char,
        err: *mut c_char,
        err_len: usize,
    ) -> i32 {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            on_parse_stack(|| {
                let p = unsafe { prepare(obj, path) }?;
                let text = std::fs::read_to_string(&p).map_err(|e| {
                    (
                        GW_ERR_IO,
                        format!("{}: cannot read the model file: {e}", p.display()),
                    )
                })?;
                let header =
                    parse_header(&p, &text).map_err(|e| (paper_code(&e), e.to_string()))?;
                if header.kind != KIND_COUPLED {
                    return Err((
                        GW_ERR_KIND,
                        format!(
                            "{}: model kind `{}` is not `{KIND_COUPLED}`",
                            p.display(),
                            header.kind
                        ),
                    ));
                }
                let m = CoupledModel::parse(&p, &text)
                    .map_err(|e| (coupled_code(&e), e.to_string()))?;
                // built in place, in the caller's object
                m.compile_extended_into(&p, unsafe { slot_of(obj) })
                    .map_err(|e| (coupled_code(&e), e.to_string()))?;
                unsafe { mark(obj) };
                Ok(())
            })
        }));
        finish(caught(r), err, err_len)
    }

    pub(super) unsafe fn model_kind(
        path: *const c_char,
        kind: *mut i32,
        err: *mut c_char,
        err_len: usize,
    ) -> i32 {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            on_parse_stack(|| {
                if kind.is_null() {
                    return Err((GW_ERR_NULL, "`kind` is NULL".to_string()));
                }
                let p = path_of(path).map_err(|(c, m)| (c, m.to_string()))?;
                let text = gyrowheel_estimator::load::read_text(&p)
                    .map_err(|e| (paper_code(&e), e.to_string()))?;
                let header =
                    parse_header(&p, &text).map_err(|e| (paper_code(&e), e.to_string()))?;
                let k = match header.kind.as_str() {
                KIND_PAPER => GW_KIND_PAPER,
                KIND_COUPLED => GW_KIND_COUPLED,
                other => {
                    return Err((
                        GW_ERR_KIND,
                        format!(
                            "{}: model kind `{other}` is not known (known kinds: {KIND_PAPER}, {KIND_COUPLED})",
                            p.display()
                        ),
                    ))
                }
            };
                // SAFETY: checked non-NULL; the caller gives a writable int32_t.
                unsafe { kind.write(k) };
                Ok(())
            })
        }));
        finish(caught(r), err, err_len)
    }
}

#[cfg(not(feature = "std"))]
mod files {
    use super::*;

    const MSG: &str =
        "file loading needs the library's std build; use gw_*_init with embedded arrays";

    pub(super) unsafe fn load_paper(
        obj: *mut GwPaperEstimator,
        _path: *const c_char,
        err: *mut c_char,
        err_len: usize,
    ) -> i32 {
        if !obj.is_null() && aligned(obj) {
            unsafe { invalidate(obj) };
        }
        fail(err, err_len, GW_ERR_UNSUPPORTED, MSG)
    }

    pub(super) unsafe fn load_coupled(
        obj: *mut GwCoupledEstimator,
        _path: *const c_char,
        err: *mut c_char,
        err_len: usize,
    ) -> i32 {
        if !obj.is_null() && aligned(obj) {
            unsafe { invalidate(obj) };
        }
        fail(err, err_len, GW_ERR_UNSUPPORTED, MSG)
    }

    pub(super) unsafe fn load_paper_f32(
        obj: *mut GwPaperEstimatorF32,
        _path: *const c_char,
        _final_step: i32,
        err: *mut c_char,
        err_len: usize,
    ) -> i32 {
        if !obj.is_null() && aligned(obj) {
            unsafe { invalidate(obj) };
        }
        fail(err, err_len, GW_ERR_UNSUPPORTED, MSG)
    }

    pub(super) unsafe fn load_coupled_f32(
        obj: *mut GwCoupledEstimatorF32,
        _path: *const c_char,
        err: *mut c_char,
        err_len: usize,
    ) -> i32 {
        if !obj.is_null() && aligned(obj) {
            unsafe { invalidate(obj) };
        }
        fail(err, err_len, GW_ERR_UNSUPPORTED, MSG)
    }

    pub(super) unsafe fn load_extended(
        obj: *mut GwExtendedEstimator,
        _path: *const c_char,
        err: *mut c_char,
        err_len: usize,
    ) -> i32 {
        if !obj.is_null() && aligned(obj) {
            unsafe { invalidate(obj) };
        }
        fail(err, err_len, GW_ERR_UNSUPPORTED, MSG)
    }

    pub(super) unsafe fn model_kind(
        _path: *const c_char,
        _kind: *mut i32,
        err: *mut c_char,
        err_len: usize,
    ) -> i32 {
        fail(err, err_len, GW_ERR_UNSUPPORTED, MSG)
    }
}

#[cfg(all(not(feature = "std"), feature = "panic-handler"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    loop {
        core::hint::spin_loop();
    }
}
