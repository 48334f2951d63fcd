//! No allocation on the estimate path: every estimate function of the C interface,
//! both kinds, under a counting global allocator (its own test binary, one test, so
//! nothing else allocates meanwhile).
mod common;

use common::*;
use gyrowheel_capi::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::ptr;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn estimates_do_not_allocate() {
    let d = dir("no-alloc");
    let paper = Obj::<GwPaperEstimator>::new();
    let coupled = Obj::<GwCoupledEstimator>::new();
    let (pp, cp) = (write_paper(&d, &paper_model()), write_coupled(&d));
    let before = ALLOCS.load(Ordering::SeqCst);
    assert_eq!(
        unsafe { gw_paper_load(paper.mut_ptr(), cstr(&pp).as_ptr(), ptr::null_mut(), 0) },
        GW_OK
    );
    assert_eq!(
        unsafe { gw_coupled_load(coupled.mut_ptr(), cstr(&cp).as_ptr(), ptr::null_mut(), 0) },
        GW_OK
    );
    assert!(
        ALLOCS.load(Ordering::SeqCst) > before,
        "the counter counts (loading allocates)"
    );

    let t = telemetry(100);
    let mut r = vec![GwRate::default(); t.len()];
    let col = |f: fn(&GwTelemetry) -> f64| t.iter().map(f).collect::<Vec<f64>>();
    let c = [
        col(|t| t.phi_x),
        col(|t| t.phi_y),
        col(|t| t.omega_s),
        col(|t| t.i_x),
        col(|t| t.i_y),
    ];
    let (mut cx, mut cy, mut fl) = (vec![0.0; t.len()], vec![0.0; t.len()], vec![0u8; t.len()]);
    let input = GwColumnsIn {
        phi_x: c[0].as_ptr(),
        phi_y: c[1].as_ptr(),
        omega_s: c[2].as_ptr(),
        i_x: c[3].as_ptr(),
        i_y: c[4].as_ptr(),
    };
    let out = GwColumnsOut {
        omega_cx: cx.as_mut_ptr(),
        omega_cy: cy.as_mut_ptr(),
        flags: fl.as_mut_ptr(),
    };
    let p32 = Obj::<GwPaperEstimatorF32>::new();
    let c32 = Obj::<GwCoupledEstimatorF32>::new();
    let t32: Vec<GwTelemetryF32> = t
        .iter()
        .map(|t| GwTelemetryF32 {
            phi_x: t.phi_x as f32,
            phi_y: t.phi_y as f32,
            omega_s: t.omega_s as f32,
            i_x: t.i_x as f32,
            i_y: t.i_y as f32,
        })
        .collect();
    let mut r32 = vec![GwRateF32::default(); t.len()];
    // warm-up (one-time CPU feature detection), then count
    unsafe { gw_paper_estimate(paper.ptr(), &t[0], &mut r[0]) };
    unsafe { gw_coupled_f32_init(c32.mut_ptr(), coupled.ptr()) };
    unsafe { gw_coupled_f32_estimate(c32.ptr(), &t32[0], &mut r32[0]) };
    let before = ALLOCS.load(Ordering::SeqCst);
    unsafe {
        // the single-precision forms: made and used without allocating
        assert_eq!(
            gw_paper_f32_init(p32.mut_ptr(), paper.ptr(), GW_FINAL_F32),
            GW_OK
        );
        assert_eq!(gw_coupled_f32_init(c32.mut_ptr(), coupled.ptr()), GW_OK);
        for k in 0..t.len() {
            assert_eq!(
                gw_paper_f32_estimate(p32.ptr(), &t32[k], &mut r32[k]),
                GW_OK
            );
            assert_eq!(
                gw_coupled_f32_estimate(c32.ptr(), &t32[k], &mut r32[k]),
                GW_OK
            );
        }
        assert_eq!(
            gw_paper_f32_estimate_rows(p32.ptr(), t32.as_ptr(), r32.as_mut_ptr(), t.len()),
            GW_OK
        );
        assert_eq!(
            gw_coupled_f32_estimate_rows(c32.ptr(), t32.as_ptr(), r32.as_mut_ptr(), t.len()),
            GW_OK
        );
        for k in 0..t.len() {
            assert_eq!(gw_paper_estimate(paper.ptr(), &t[k], &mut r[k]), GW_OK);
            assert_eq!(gw_coupled_estimate(coupled.ptr(), &t[k], &mut r[k]), GW_OK);
        }
        assert_eq!(
            gw_paper_estimate_rows(paper.ptr(), t.as_ptr(), r.as_mut_ptr(), t.len()),
            GW_OK
        );
        assert_eq!(
            gw_coupled_estimate_rows(coupled.ptr(), t.as_ptr(), r.as_mut_ptr(), t.len()),
            GW_OK
        );
        assert_eq!(
            gw_paper_estimate_columns(paper.ptr(), &input, &out, t.len()),
            GW_OK
        );
        assert_eq!(
            gw_coupled_estimate_columns(coupled.ptr(), &input, &out, t.len()),
            GW_OK
        );
        // the error paths do not allocate either
        assert_eq!(
            gw_paper_estimate(ptr::null(), &t[0], &mut r[0]),
            GW_ERR_NULL
        );
    }
    assert_eq!(
        ALLOCS.load(Ordering::SeqCst) - before,
        0,
        "allocations on the estimate path"
    );
    let _ = std::fs::remove_dir_all(&d);
}
