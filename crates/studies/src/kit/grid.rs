//! The reduced disc grid of the coupled calibrations (closed-loop calibration and the
//! ramp tests).
use crate::error::{ensure_setting, Result};
use gyrowheel_ratetable::coupled::SurfaceSettings;

pub use gyrowheel_ratetable::grid::DiscGrid;

/// Checks `grid` against the surfaces `s` it must resolve; errors name `grid.<field>`.
///
/// ```
/// use gyrowheel_ratetable::coupled::SurfaceSettings;
/// use gyrowheel_studies::kit::grid::{check, DiscGrid};
///
/// let s = SurfaceSettings::default();
/// assert!(check(&DiscGrid::default(), &s).is_ok());
/// let few = DiscGrid { directions: 1, ..DiscGrid::default() };
/// let e = check(&few, &s).unwrap_err().to_string();
/// assert!(e.contains("grid.directions"), "{e}");
/// ```
pub fn check(grid: &DiscGrid, s: &SurfaceSettings) -> Result<()> {
    grid.check_against(s)
}

trait CheckAgainst {
    fn check_against(&self, s: &SurfaceSettings) -> Result<()>;
}

impl CheckAgainst for DiscGrid {
    fn check_against(&self, s: &SurfaceSettings) -> Result<()> {
        ensure_setting!(
            self.tilts_deg
                .iter()
                .all(|t| t.is_finite() && (0.0..=10.0).contains(t)),
            "grid.tilts_deg",
            "`grid.tilts_deg`: every tilt must be in [0, 10]°"
        );
        let nonzero = self.tilts_deg.iter().filter(|&&t| t > 0.0).count();
        ensure_setting!(
            nonzero > s.deg_xy / 2,
            "grid.tilts_deg", "`grid.tilts_deg`: {nonzero} non-zero tilts resolve no surface of total degree {} in (φx, φy) (at least {} needed)",
            s.deg_xy,
            1 + s.deg_xy / 2
        );
        ensure_setting!(
            self.directions > s.deg_xy,
            "grid.directions", "`grid.directions` = {}: must exceed `surfaces.deg_xy` = {} (angular harmonics up to deg_xy)",
            self.directions,
            s.deg_xy
        );
        ensure_setting!(
            self.spin_rates.iter().all(|w| w.is_finite() && *w > 0.0),
            "grid.spin_rates",
            "`grid.spin_rates`: every spin rate must be positive (rad/s)"
        );
        let mut w = self.spin_rates.clone();
        w.sort_by(f64::total_cmp);
        w.dedup();
        ensure_setting!(
            w.len() > s.deg_z,
            "grid.spin_rates",
            "`grid.spin_rates`: {} distinct spin rates resolve no degree {} in ωs",
            w.len(),
            s.deg_z
        );
        Ok(())
    }
}
