//! The extended coupled model through C: `gw_extended_load` builds what
//! `CoupledModel::compile_extended` builds, and `gw_extended_estimate` gives the bits of
//! `ExtendedCoupled::estimate_with` for every combination of aux inputs.
mod common;

use common::*;
use gyrowheel_capi::*;
use gyrowheel_estimator::coupled::file::{CoupledModel, Surface};
use gyrowheel_estimator::coupled::{AuxRates, EXT_NAMES, N_ZCOEF};
use gyrowheel_estimator::Telemetry;
use std::path::Path;

fn surfaces(names: &[&str], n: usize, scale: f64) -> Vec<Surface> {
    names
        .iter()
        .enumerate()
        .map(|(k, name)| Surface {
            name: name.to_string(),
            coef: (0..n)
                .map(|t| scale * (1.0 + 0.1 * ((t * 3 + k) % 7) as f64) / (1 + t) as f64)
                .collect(),
            residual_max: 0.0,
            value_max: 1.0,
        })
        .collect()
}

fn same(a: &GwRate, b: &gyrowheel_estimator::RateEstimate) -> bool {
    a.omega_cx.to_bits() == b.omega_cx.to_bits()
        && a.omega_cy.to_bits() == b.omega_cy.to_bits()
        && a.flags == b.flags.bits()
}

#[test]
fn extended_estimates_through_c_equal_the_rust_ones_bit_for_bit() {
    let d = dir("extended");
    let p = Path::new("coupled.ron");
    let mut m = CoupledModel::parse(p, &coupled_text()).unwrap();
    let n = (m.deg_xy + 1) * (m.deg_xy + 2) / 2 * (m.deg_z + 1);
    m.omega_z_surfaces = surfaces(&EXT_NAMES[..N_ZCOEF], n, 0.02);
    m.rate_derivative_surfaces = surfaces(&EXT_NAMES[N_ZCOEF..], n, 0.07);
    let path = d.join("extended.ron");
    std::fs::write(&path, m.to_ron()).unwrap();
    let rust = m.compile_extended(&path).unwrap();

    let obj = Obj::<GwExtendedEstimator>::new();
    let mut err = [0 as std::ffi::c_char; 256];
    let c = cstr(&path);
    let rc = unsafe { gw_extended_load(obj.mut_ptr(), c.as_ptr(), err.as_mut_ptr(), err.len()) };
    assert_eq!(rc, GW_OK);
    let mut u = 0.37f64;
    let mut next = move || {
        u = (u * 997.0 + 0.123).fract();
        u - 0.5
    };
    for t in telemetry(400) {
        let rt = Telemetry {
            phi_x: t.phi_x,
            phi_y: t.phi_y,
            omega_s: t.omega_s,
            i_x: t.i_x,
            i_y: t.i_y,
        };
        let a = GwAux {
            omega_z: 0.1 * next(),
            omega_dot_x: next(),
            omega_dot_y: next(),
            has_omega_z: (next() > 0.0) as u8,
            has_omega_dot: (next() > 0.0) as u8,
        };
        let aux = AuxRates {
            omega_z: (a.has_omega_z != 0).then_some(a.omega_z),
            omega_dot: (a.has_omega_dot != 0).then_some([a.omega_dot_x, a.omega_dot_y]),
        };
        let mut out = GwRate::default();
        assert_eq!(
            unsafe { gw_extended_estimate(obj.ptr(), &t, &a, &mut out) },
            GW_OK
        );
        assert!(
            same(&out, &rust.estimate_with(&rt, &aux).unwrap()),
            "{t:?} {a:?}"
        );
        // no aux: the base estimate
        assert_eq!(
            unsafe { gw_extended_estimate(obj.ptr(), &t, std::ptr::null(), &mut out) },
            GW_OK
        );
        assert!(same(
            &out,
            &rust.estimate_with(&rt, &AuxRates::default()).unwrap()
        ));
    }

    // a model without the omega-dot term refuses an acceleration
    m.rate_derivative_surfaces.clear();
    let path2 = d.join("z_only.ron");
    std::fs::write(&path2, m.to_ron()).unwrap();
    let c2 = cstr(&path2);
    let rc = unsafe { gw_extended_load(obj.mut_ptr(), c2.as_ptr(), err.as_mut_ptr(), err.len()) };
    assert_eq!(rc, GW_OK);
    let t = telemetry(1)[0];
    let a = GwAux {
        has_omega_dot: 1,
        ..GwAux::default()
    };
    let mut out = GwRate::default();
    assert_eq!(
        unsafe { gw_extended_estimate(obj.ptr(), &t, &a, &mut out) },
        GW_ERR_ARGUMENT
    );
    // a zeroed object is refused
    let fresh = Obj::<GwExtendedEstimator>::new();
    assert_eq!(
        unsafe { gw_extended_estimate(fresh.ptr(), &t, &a, &mut out) },
        GW_ERR_NOT_INITIALIZED
    );
}
