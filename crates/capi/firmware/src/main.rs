//! Bare-metal test image of the C interface (`gyrowheel-capi`, no_std, `fma`) for a
//! Cortex-M4F: initializes the estimators from the shipped models embedded as arrays
//! (`gw_paper_init`, `gw_coupled_init`, and with `f32` their single-precision forms),
//! estimates a fixed set of rows, and with `check` compares every rate with the host's
//! bit for bit and reports through semihosting (QEMU `-semihosting`): one line per
//! path, the SysTick ticks it took, and the exit status (0: every bit equal). A panic
//! (none is reachable) parks the core in the C interface's handler: run.sh's timeout.
#![no_std]
#![no_main]
// which paths are linked depends on the features: unused items are expected
#![allow(dead_code)]

use core::arch::{asm, global_asm};
use core::mem::MaybeUninit;
use gyrowheel_capi::*;

include!(concat!(env!("OUT_DIR"), "/data.rs"));

// The vector table and the reset handler: the FPU enabled (CP10, CP11 full access)
// before any Rust code runs, then `start`.
global_asm!(
    ".section .vector_table, \"a\"",
    ".word _stack_top",
    ".word Reset",
    ".rept 14",
    ".word Fault",
    ".endr",
    ".section .text.Reset, \"ax\"",
    ".global Reset",
    ".type Reset, %function",
    ".thumb_func",
    "Reset:",
    "ldr r0, =0xE000ED88",
    "ldr r1, [r0]",
    "orr r1, r1, #0xF00000",
    "str r1, [r0]",
    "dsb",
    "isb",
    "bl start",
    "b .",
    ".global Fault",
    ".type Fault, %function",
    ".thumb_func",
    "Fault:",
    "movs r0, #0x18",
    "ldr r1, =0x20023",
    "bkpt #0xab",
    "b .",
);

extern "C" {
    static mut _sbss: u32;
    static mut _ebss: u32;
    static mut _sdata: u32;
    static mut _edata: u32;
    static _sidata: u32;
}

#[no_mangle]
unsafe extern "C" fn start() -> ! {
    // .bss zeroed, .data copied from its load address
    unsafe {
        let mut p = &raw mut _sbss;
        while p < &raw mut _ebss {
            p.write_volatile(0);
            p = p.add(1);
        }
        let (mut d, mut s) = (&raw mut _sdata, &raw const _sidata);
        while d < &raw mut _edata {
            d.write_volatile(s.read());
            d = d.add(1);
            s = s.add(1);
        }
    }
    let ok = run();
    exit(ok)
}

/// A semihosting call (`bkpt 0xab`).
fn semihost(op: u32, arg: usize) -> u32 {
    let r: u32;
    // SAFETY: the semihosting convention: r0 the operation, r1 its argument.
    unsafe { asm!("bkpt #0xab", inout("r0") op => r, in("r1") arg, options(nostack)) };
    r
}

fn exit(ok: bool) -> ! {
    // SYS_EXIT with ADP_Stopped_ApplicationExit (status 0) or RunTimeErrorUnknown (1)
    semihost(0x18, if ok { 0x20026 } else { 0x20023 });
    loop {}
}

/// Text out through SYS_WRITE0 (NUL-terminated), in pieces of a small buffer.
struct Out {
    buf: [u8; 96],
    n: usize,
}

impl Out {
    const fn new() -> Out {
        Out { buf: [0; 96], n: 0 }
    }
    fn str(&mut self, s: &str) -> &mut Self {
        for &b in s.as_bytes() {
            if self.n == self.buf.len() - 1 {
                self.flush();
            }
            self.buf[self.n] = b;
            self.n += 1;
        }
        self
    }
    fn dec(&mut self, mut v: u32) -> &mut Self {
        let mut d = [0u8; 10];
        let mut k = d.len();
        loop {
            k -= 1;
            d[k] = b'0' + (v % 10) as u8;
            v /= 10;
            if v == 0 {
                break;
            }
        }
        for &c in &d[k..] {
            self.str(core::str::from_utf8(&[c]).unwrap_or("?"));
        }
        self
    }
    fn flush(&mut self) {
        self.buf[self.n] = 0;
        semihost(0x04, self.buf.as_ptr() as usize);
        self.n = 0;
    }
}

/// SysTick as a free-running 24-bit down-counter on the core clock.
fn systick_start() {
    // SAFETY: the SysTick registers of every Cortex-M.
    unsafe {
        (0xE000_E014 as *mut u32).write_volatile(0x00FF_FFFF);
        (0xE000_E018 as *mut u32).write_volatile(0);
        (0xE000_E010 as *mut u32).write_volatile(0b101);
    }
}

fn systick() -> u32 {
    // SAFETY: as above.
    unsafe { (0xE000_E018 as *const u32).read_volatile() }
}

fn ticks_since(t0: u32) -> u32 {
    t0.wrapping_sub(systick()) & 0x00FF_FFFF
}

fn telemetry(r: &[f64; 5]) -> GwTelemetry {
    GwTelemetry {
        phi_x: r[0],
        phi_y: r[1],
        omega_s: r[2],
        i_x: r[3],
        i_y: r[4],
    }
}

#[allow(dead_code)]
fn telemetry_f32(r: &[f64; 5]) -> GwTelemetryF32 {
    GwTelemetryF32 {
        phi_x: r[0] as f32,
        phi_y: r[1] as f32,
        omega_s: r[2] as f32,
        i_x: r[3] as f32,
        i_y: r[4] as f32,
    }
}

/// Rates of every row in `out`; returns the SysTick ticks of the estimates alone.
fn estimate_all<T, R: Default + Copy>(
    input: &[[f64; 5]],
    out: &mut [R],
    conv: impl Fn(&[f64; 5]) -> T,
    f: impl Fn(&T, &mut R) -> i32,
) -> (u32, bool) {
    let mut ok = true;
    let mut ticks = 0;
    for (r, o) in input.iter().zip(out.iter_mut()) {
        let t = conv(r);
        let t0 = systick();
        ok &= f(core::hint::black_box(&t), o) == GW_OK;
        ticks += ticks_since(t0);
    }
    (ticks, ok)
}

/// Reports one path (with `check`); without it the rates only go to a volatile sink,
/// so that the image links the estimator paths and no comparison or text.
#[allow(unused_variables, unused_mut, dead_code)]
fn report<R>(
    o: &mut Out,
    name: &str,
    init: i32,
    ok: bool,
    out: &[R],
    same: impl Fn(&R, usize) -> bool,
    ticks: u32,
) -> bool {
    #[cfg(feature = "check")]
    {
        let n = out.len();
        let equal = (0..n).filter(|&k| same(&out[k], k)).count();
        o.str(name)
            .str(": init ")
            .dec(init as u32)
            .str(", ")
            .dec(equal as u32)
            .str("/")
            .dec(n as u32);
        o.str(" rows bit-identical to the host, ")
            .dec(ticks)
            .str(" SysTick ticks\n")
            .flush();
        init == GW_OK && ok && equal == n
    }
    #[cfg(not(feature = "check"))]
    {
        // SAFETY: a read of initialized memory, kept so the estimates are not removed.
        unsafe { core::ptr::read_volatile(&out[0]) };
        init == GW_OK && ok
    }
}

/// Every entry point kept as a function of its own in the image (with `check`), for the
/// stack analysis of run.sh (stack.py) beside the inlined copies `run` calls.
#[cfg(feature = "check")]
struct Entries([*const (); 10]);
// SAFETY: addresses only, never called through.
#[cfg(feature = "check")]
unsafe impl Sync for Entries {}
#[cfg(feature = "check")]
#[used]
static ENTRIES: Entries = Entries([
    gw_paper_init as *const (),
    gw_coupled_init as *const (),
    gw_paper_estimate as *const (),
    gw_coupled_estimate as *const (),
    gw_paper_estimate_rows as *const (),
    gw_coupled_estimate_rows as *const (),
    gw_paper_f32_init as *const (),
    gw_coupled_f32_init as *const (),
    gw_paper_f32_estimate as *const (),
    gw_coupled_f32_estimate as *const (),
]);

static mut PAPER: MaybeUninit<GwPaperEstimator> = MaybeUninit::uninit();
static mut COUPLED: MaybeUninit<GwCoupledEstimator> = MaybeUninit::uninit();
#[cfg(feature = "f32")]
static mut PAPER_F32: MaybeUninit<GwPaperEstimatorF32> = MaybeUninit::uninit();
#[cfg(feature = "f32")]
static mut COUPLED_F32: MaybeUninit<GwCoupledEstimatorF32> = MaybeUninit::uninit();

#[allow(unused_mut, unused_variables)]
fn run() -> bool {
    systick_start();
    let mut o = Out::new();
    let mut all = true;
    let mut err = [0 as core::ffi::c_char; 128];
    #[cfg(feature = "check")]
    {
        // the ticks of a known instruction count (under QEMU's -icount, time is
        // instructions): 2 instructions per turn
        let t0 = systick();
        let n: u32 = 400_000;
        // SAFETY: a register count-down loop.
        unsafe {
            asm!("2:", "subs {0}, {0}, #1", "bne 2b", inout(reg) n => _, options(nomem, nostack))
        };
        let t = ticks_since(t0);
        o.str("calibration: 800000 instructions, ")
            .dec(t)
            .str(" SysTick ticks\n")
            .flush();
    }
    #[cfg(feature = "paper")]
    {
        let est = (&raw mut PAPER).cast::<GwPaperEstimator>();
        let p = paper_params();
        let rc = unsafe { gw_paper_init(est, &p, err.as_mut_ptr(), err.len()) };
        let mut out = [GwRate::default(); PAPER_IN.len()];
        let (ticks, ok) = estimate_all(&PAPER_IN, &mut out, telemetry, |t, r| unsafe {
            gw_paper_estimate(est, t, r)
        });
        all &= report(
            &mut o,
            "paper",
            rc,
            ok,
            &out,
            |r, k| {
                let e = PAPER_EXPECT[k];
                r.omega_cx.to_bits() == e.0 && r.omega_cy.to_bits() == e.1 && r.flags == e.2
            },
            ticks,
        );
        #[cfg(feature = "f32")]
        {
            let e32 = (&raw mut PAPER_F32).cast::<GwPaperEstimatorF32>();
            let rc = unsafe { gw_paper_f32_init(e32, est, GW_FINAL_F32) };
            let mut out = [GwRateF32::default(); PAPER_IN.len()];
            let (ticks, ok) = estimate_all(&PAPER_IN, &mut out, telemetry_f32, |t, r| unsafe {
                gw_paper_f32_estimate(e32, t, r)
            });
            all &= report(
                &mut o,
                "paper f32",
                rc,
                ok,
                &out,
                |r, k| {
                    let e = PAPER_F32_EXPECT[k];
                    u64::from(r.omega_cx.to_bits()) == e.0
                        && u64::from(r.omega_cy.to_bits()) == e.1
                        && r.flags == e.2
                },
                ticks,
            );
        }
    }
    #[cfg(feature = "coupled")]
    {
        let est = (&raw mut COUPLED).cast::<GwCoupledEstimator>();
        let p = coupled_params();
        let rc = unsafe { gw_coupled_init(est, &p, err.as_mut_ptr(), err.len()) };
        let mut out = [GwRate::default(); COUPLED_IN.len()];
        let (ticks, ok) = estimate_all(&COUPLED_IN, &mut out, telemetry, |t, r| unsafe {
            gw_coupled_estimate(est, t, r)
        });
        all &= report(
            &mut o,
            "coupled",
            rc,
            ok,
            &out,
            |r, k| {
                let e = COUPLED_EXPECT[k];
                r.omega_cx.to_bits() == e.0 && r.omega_cy.to_bits() == e.1 && r.flags == e.2
            },
            ticks,
        );
        #[cfg(feature = "f32")]
        {
            let e32 = (&raw mut COUPLED_F32).cast::<GwCoupledEstimatorF32>();
            let rc = unsafe { gw_coupled_f32_init(e32, est) };
            let mut out = [GwRateF32::default(); COUPLED_IN.len()];
            let (ticks, ok) = estimate_all(&COUPLED_IN, &mut out, telemetry_f32, |t, r| unsafe {
                gw_coupled_f32_estimate(e32, t, r)
            });
            all &= report(
                &mut o,
                "coupled f32",
                rc,
                ok,
                &out,
                |r, k| {
                    let e = COUPLED_F32_EXPECT[k];
                    u64::from(r.omega_cx.to_bits()) == e.0
                        && u64::from(r.omega_cy.to_bits()) == e.1
                        && r.flags == e.2
                },
                ticks,
            );
        }
    }
    all
}
