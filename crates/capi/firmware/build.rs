//! Embeds the shipped models (`crates/estimator/benches/data`) as static arrays, a
//! fixed set of telemetry rows, and the rates the host's estimators give for them
//! (the `std` build of `gyrowheel-estimator`, run here on the build machine): the
//! image compares its own rates with these bit for bit.
use gyrowheel_estimator::coupled::file::CoupledModel;
use gyrowheel_estimator::coupled::CoupledEstimatorF32;
use gyrowheel_estimator::{
    load, load_estimator, FinalStep, PaperEstimatorF32, RateEstimate, RateEstimator, Telemetry,
};
use std::fmt::Write as _;
use std::path::PathBuf;

/// Rows of telemetry per model.
const ROWS: usize = 64;

fn arr(out: &mut String, name: &str, v: &[f64]) {
    let _ = write!(out, "static {name}: [f64; {}] = [", v.len());
    for x in v {
        let _ = write!(out, "f64::from_bits({:#x}), ", x.to_bits());
    }
    out.push_str("];\n");
}

fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn rows(out: &mut String, name: &str, t: &[Telemetry]) {
    let _ = writeln!(out, "static {name}: [[f64; 5]; {}] = [", t.len());
    for r in t {
        let v = [r.phi_x, r.phi_y, r.omega_s, r.i_x, r.i_y];
        out.push_str("    [");
        for x in v {
            let _ = write!(out, "f64::from_bits({:#x}), ", x.to_bits());
        }
        out.push_str("],\n");
    }
    out.push_str("];\n");
}

fn expect(out: &mut String, name: &str, e: &[RateEstimate], single: bool) {
    let _ = writeln!(out, "static {name}: [(u64, u64, u8); {}] = [", e.len());
    for r in e {
        let (a, b) = if single {
            (
                u64::from((r.omega_cx as f32).to_bits()),
                u64::from((r.omega_cy as f32).to_bits()),
            )
        } else {
            (r.omega_cx.to_bits(), r.omega_cy.to_bits())
        };
        let _ = writeln!(out, "    ({a:#x}, {b:#x}, {}),", r.flags.bits());
    }
    out.push_str("];\n");
}

fn main() {
    let dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    println!("cargo:rustc-link-search={}", dir.display());
    println!("cargo:rerun-if-changed=memory.x");
    let data = dir.join("../../estimator/benches/data");
    let (paper_path, coupled_path) = (data.join("model.ron"), data.join("coupled.ron"));
    println!("cargo:rerun-if-changed={}", paper_path.display());
    println!("cargo:rerun-if-changed={}", coupled_path.display());
    let mut out = String::new();

    // the paper's model
    let m = load(&paper_path).expect("the shipped paper model");
    let nets = m.networks();
    for (k, n) in nets.iter().enumerate() {
        arr(&mut out, &format!("P{k}_W1"), &n.w1);
        arr(&mut out, &format!("P{k}_B1"), &n.b1);
        arr(&mut out, &format!("P{k}_W2"), &n.w2);
        arr(&mut out, &format!("P{k}_BASE"), &n.baseline);
        let map: Vec<String> = n
            .input_map
            .iter()
            .map(|r| {
                format!(
                    "GwRange {{ xmin: f64::from_bits({:#x}), xmax: f64::from_bits({:#x}) }}",
                    r.xmin.to_bits(),
                    r.xmax.to_bits()
                )
            })
            .collect();
        let _ = writeln!(out, "static P{k}_MAP: [GwRange; 3] = [{}];", map.join(", "));
    }
    out.push_str("#[allow(dead_code)]\nfn paper_params() -> GwPaperParams {\n    GwPaperParams {\n        nets: [\n");
    for (k, n) in nets.iter().enumerate() {
        let _ = writeln!(
            out,
            "            GwNetParams {{ n_inputs: {}, n_hidden: {}, input_map: P{k}_MAP.as_ptr(), input_map_len: 3, \
             target_map: GwRange {{ xmin: f64::from_bits({:#x}), xmax: f64::from_bits({:#x}) }}, \
             w1: P{k}_W1.as_ptr(), w1_len: {}, b1: P{k}_B1.as_ptr(), b1_len: {}, w2: P{k}_W2.as_ptr(), w2_len: {}, \
             b2: f64::from_bits({:#x}), baseline: P{k}_BASE.as_ptr(), baseline_len: {} }},",
            n.n_inputs, n.n_hidden, n.target_map.xmin.to_bits(), n.target_map.xmax.to_bits(),
            n.w1.len(), n.b1.len(), n.w2.len(), n.b2.to_bits(), n.baseline.len()
        );
    }
    let e = m.envelope;
    let env = format!(
        "GwEnvelope {{ tilt_max: f64::from_bits({:#x}), spin_min: f64::from_bits({:#x}), spin_max: f64::from_bits({:#x}), lambda_min: f64::from_bits({:#x}), lambda_max: f64::from_bits({:#x}) }}",
        e.tilt_max.to_bits(), e.spin_min.to_bits(), e.spin_max.to_bits(), e.lambda_min.to_bits(), e.lambda_max.to_bits()
    );
    let _ = writeln!(out, "        ],\n        envelope: {env},\n    }}\n}}");

    // the coupled model
    let (cm, _) = CoupledModel::load(&coupled_path).expect("the shipped coupled model");
    for (k, s) in cm.surfaces.iter().enumerate() {
        arr(&mut out, &format!("C{k}"), &s.coef);
    }
    let e = cm.envelope;
    let env = format!(
        "GwEnvelope {{ tilt_max: f64::from_bits({:#x}), spin_min: f64::from_bits({:#x}), spin_max: f64::from_bits({:#x}), lambda_min: f64::from_bits({:#x}), lambda_max: f64::from_bits({:#x}) }}",
        e.tilt_max.to_bits(), e.spin_min.to_bits(), e.spin_max.to_bits(), e.lambda_min.to_bits(), e.lambda_max.to_bits()
    );
    let surf: Vec<String> = (0..12).map(|k| format!("C{k}.as_ptr()")).collect();
    let lens: Vec<String> = cm
        .surfaces
        .iter()
        .map(|s| s.coef.len().to_string())
        .collect();
    let _ = writeln!(
        out,
        "#[allow(dead_code)]\nfn coupled_params() -> GwCoupledParams {{\n    GwCoupledParams {{ deg_xy: {}, deg_z: {}, tilt_max: f64::from_bits({:#x}), spin_mid: f64::from_bits({:#x}), spin_half: f64::from_bits({:#x}), kappa: f64::from_bits({:#x}), surfaces: [{}], surface_len: [{}], envelope: {env} }}\n}}",
        cm.deg_xy, cm.deg_z, cm.tilt_max.to_bits(), cm.spin_mid.to_bits(), cm.spin_half.to_bits(), cm.kappa.to_bits(),
        surf.join(", "), lens.join(", ")
    );

    // telemetry: in and a little beyond each envelope; the expected rates
    let paper = load_estimator(&paper_path).expect("paper").estimator;
    let coupled = cm.compile(&coupled_path).expect("coupled");
    let mut u = uniform(2017);
    let mut pt = Vec::new();
    let mut ct = Vec::new();
    for _ in 0..ROWS {
        let phi = 0.075 * u().sqrt();
        let lam = 1.8 * u() - 0.1;
        let ws = 130.0 + 54.0 * u();
        let (px, py) = (phi * lam.cos(), phi * lam.sin());
        let c = paper.coefficients([px, py, ws]);
        let w = [0.1 * (u() - 0.5), 0.1 * (u() - 0.5)];
        pt.push(Telemetry {
            phi_x: px,
            phi_y: py,
            omega_s: ws,
            i_x: (w[1] + c.delta_rey) / c.k_tx,
            i_y: -(w[0] + c.delta_rex) / c.k_ty,
        });
        let lam = 6.3 * u();
        let (px, py) = (phi * lam.cos(), phi * lam.sin());
        let i = coupled.coefficients(px, py, ws).currents(w);
        ct.push(Telemetry {
            phi_x: px,
            phi_y: py,
            omega_s: ws,
            i_x: i[0],
            i_y: i[1],
        });
    }
    rows(&mut out, "PAPER_IN", &pt);
    rows(&mut out, "COUPLED_IN", &ct);
    let round = |t: &Telemetry| Telemetry {
        phi_x: (t.phi_x as f32).into(),
        phi_y: (t.phi_y as f32).into(),
        omega_s: (t.omega_s as f32).into(),
        i_x: (t.i_x as f32).into(),
        i_y: (t.i_y as f32).into(),
    };
    let p: Vec<RateEstimate> = pt.iter().map(|t| paper.estimate(t)).collect();
    let c: Vec<RateEstimate> = ct
        .iter()
        .map(|t| RateEstimator::estimate(&*coupled, t))
        .collect();
    let p32 = PaperEstimatorF32::new(&paper, FinalStep::F32);
    let pf: Vec<RateEstimate> = pt.iter().map(|t| p32.estimate(&round(t))).collect();
    let c32 = CoupledEstimatorF32::new(&coupled);
    let cf: Vec<RateEstimate> = ct.iter().map(|t| c32.estimate(&round(t))).collect();
    expect(&mut out, "PAPER_EXPECT", &p, false);
    expect(&mut out, "COUPLED_EXPECT", &c, false);
    expect(&mut out, "PAPER_F32_EXPECT", &pf, true);
    expect(&mut out, "COUPLED_F32_EXPECT", &cf, true);
    let path = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("data.rs");
    std::fs::write(path, out).unwrap();
}
