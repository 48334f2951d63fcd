//! The coupled study's section and files: `coupled.json`, `coupled.md` and the
//! coupled model file of each unit.
use crate::{Artifacts, Result};
use gyrowheel_studies::coupled::Study;

/// The study as a markdown section.
pub fn markdown(s: &Study) -> String {
    let mut m = String::new();
    m.push_str("## Beyond the paper: both rates at once, over the whole disc\n\n");
    m.push_str("The paper's Eq. (18) reads ω_cx from i_y alone and ω_cy from i_x alone. With the rotor tilted, each current answers to both rates and to their squares; the steady currents of the ideal loop are *exactly* i = b + A ω + (q_xx ωx² + q_yy ωy² + q_xy ωx ωy) (docs/coupled.md). ");
    m.push_str("The coupled calibration fits that model at every condition of the disc grid (903 conditions) from tests about x_c, y_c and the 45° diagonal, represents each of its 12 coefficients × (1 − κ̂ φ²) by a Chebyshev surface, and inverts the model by Newton's method at run time.\n\n");
    m.push_str(&format!(
        "Evaluation: {} random conditions per cell, φ uniform in [0, 4°], λ uniform in the sector, ωs uniform in the spin range, rates uniform in ±{} rad/s; *single-axis* = one rate at a time (as on the table), *both* = ω_cx and ω_cy drawn together. Error, rad/s: for *single-axis*, |estimated − true| of the axis turned about (as the table test reads it); for *single-axis-cross*, the same tests' reading of the other axis, which should be 0 (the cross-coupling Eq. 18 leaves out); for *both*, the larger of the two axes' errors. `Eq. 18 exact` uses k, δ fitted by Eq. (20) at the evaluation condition itself: the floor of the paper's model form, with no network error. The paper's networks are trained (GA + trainbr, the pipeline's training settings) on the quadrant grid for the quadrant cells and on the disc grid for the disc cells.{}\n\n",
        s.n_eval,
        s.rate_max,
        if s.networks { "" } else { " This run trains no networks of its own (`networks: false`): the quadrant cells of the pipeline's unit use the pipeline's networks; the disc networks and the GA-ANN coefficients (—) are in the full configuration." }
    ));
    m.push_str("| unit | sector | rates | Eq. 14 max | Eq. 18 exact max | paper networks max | paper networks ≤1e-6 | coupled, GA-ANN coefficients max | coupled, Chebyshev max | coupled, Chebyshev p95 | coupled, Chebyshev ≤1e-6 |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    for c in &s.cells {
        m.push_str(&format!(
            "| {} | {} | {} | {:.2e} | {:.2e} | {} | {} | {} | {:.2e} | {:.2e} | {:.1} % |\n",
            c.unit,
            c.sector,
            c.mode,
            c.eq14.max_abs,
            c.eq18_exact.max_abs,
            c.paper_networks
                .as_ref()
                .map_or("—".into(), |p| format!("{:.2e}", p.max_abs)),
            c.paper_networks
                .as_ref()
                .map_or("—".into(), |p| format!("{:.1} %", 100.0 * p.frac_within)),
            c.coupled_ann
                .as_ref()
                .map_or("—".into(), |p| format!("{:.2e}", p.max_abs)),
            c.coupled.max_abs,
            c.coupled.p95_abs,
            100.0 * c.coupled.frac_within
        ));
    }
    m.push_str("\n| unit | conditions | κ true | κ̂ identified | per-condition fit RMS max (A) | surface residual (rel. max) | time (s) |\n|---|---|---|---|---|---|---|\n");
    for u in &s.units {
        m.push_str(&format!(
            "| {} | {} | {} | {:.4} | {:.1e} | {:.1e} | {:.1} |\n",
            u.unit,
            u.conditions,
            u.kappa_true,
            u.kappa_identified,
            u.condition_fit_rms_max,
            u.surface_residual_rel_max,
            u.seconds
        ));
    }
    m.push('\n');
    m
}

/// Writes coupled.json, coupled.md and `model-<unit>.ron` per unit (with sidecars).
pub fn write(s: &Study, out: &mut Artifacts) -> Result<()> {
    out.json("coupled.json", s)?;
    out.text("coupled.md", &markdown(s))?;
    for (name, m) in &s.models {
        out.text(&format!("model-{name}.ron"), &m.to_ron())?;
    }
    Ok(())
}
