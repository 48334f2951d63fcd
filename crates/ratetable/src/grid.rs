//! Campaign grids: the paper's 287 conditions (Section 4.3.2), the full disc of tilt
//! directions, or a CSV of conditions.
use crate::error::RatetableError;
use gyrowheel_io::{IoError, Table};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The seven spin rates of Section 4.3.2, rad/s.
pub const PAPER_SPIN_RATES: [f64; 7] = [133.52, 141.37, 149.23, 157.08, 164.93, 172.79, 180.64];

/// Tilt magnitudes of Section 4.3.2 in degrees: 0, 0.5, …, 4.
pub fn paper_tilts_deg() -> Vec<f64> {
    (0..=8).map(|k| 0.5 * k as f64).collect()
}

/// An operating condition of the campaign.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GridPoint {
    /// Commanded case-frame tilt φx, rad.
    pub phi_x: f64,
    /// Commanded case-frame tilt φy, rad.
    pub phi_y: f64,
    /// Spin rate ωs, rad/s.
    pub omega_s: f64,
}

/// A grid of operating conditions.
#[derive(Debug, Clone, PartialEq)]
pub enum Grid {
    /// Section 4.3.2: φ ∈ {0, 0.5, …, 4}°, λ ∈ {0, 22.5, 45, 67.5, 90}° (φ = 0 once)
    /// = 41 tilt conditions × 7 spin rates = 287.
    Paper,
    /// The same magnitudes and spin rates over the full disc: λ every 22.5° over
    /// 360° (φ = 0 once) = 129 tilt conditions × 7 = 903.
    Disc,
    /// Explicit conditions.
    Points(Vec<GridPoint>),
}

/// φx = φ cos λ, φy = φ sin λ (Section 4.3.2, Step 1), with λ in multiples of 22.5°;
/// on the axes (λ a multiple of 90°) the zero component is exactly 0, not cos 90° ≈ 6e-17.
fn tilt(phi_deg: f64, lambda_deg: f64) -> (f64, f64) {
    let phi = phi_deg.to_radians();
    let q = lambda_deg / 90.0;
    if q.fract() == 0.0 {
        let (c, s) = match (q as i64).rem_euclid(4) {
            0 => (1.0, 0.0),
            1 => (0.0, 1.0),
            2 => (-1.0, 0.0),
            _ => (0.0, -1.0),
        };
        return (phi * c, phi * s);
    }
    let l = lambda_deg.to_radians();
    (phi * l.cos(), phi * l.sin())
}

fn tilt_grid(lambdas: &[f64]) -> Vec<(f64, f64)> {
    let mut v = vec![(0.0, 0.0)];
    for &phi in paper_tilts_deg().iter().skip(1) {
        for &l in lambdas {
            v.push(tilt(phi, l));
        }
    }
    v
}

impl Grid {
    /// The conditions, tilt-major: for each tilt (φ = 0 first, then φ ascending and
    /// λ ascending), each spin rate ascending.
    pub fn points(&self) -> Vec<GridPoint> {
        let tilts = match self {
            Grid::Paper => tilt_grid(&[0.0, 22.5, 45.0, 67.5, 90.0]),
            Grid::Disc => tilt_grid(&(0..16).map(|k| 22.5 * k as f64).collect::<Vec<_>>()),
            Grid::Points(p) => return p.clone(),
        };
        tilts
            .iter()
            .flat_map(|&(phi_x, phi_y)| {
                PAPER_SPIN_RATES.iter().map(move |&omega_s| GridPoint {
                    phi_x,
                    phi_y,
                    omega_s,
                })
            })
            .collect()
    }

    /// Every `n`-th condition of the paper grid from the first (a reduced grid that
    /// keeps its spread: with n = 41, seven conditions, one per spin rate, tilts from
    /// 0 to 3.5° in all five directions); `n` = 0 is taken as 1.
    pub fn paper_every(n: usize) -> Grid {
        Grid::Points(Grid::Paper.points().into_iter().step_by(n.max(1)).collect())
    }

    /// A short name for provenance.
    pub fn name(&self) -> String {
        match self {
            Grid::Paper => "paper".into(),
            Grid::Disc => "disc".into(),
            Grid::Points(p) => format!("{} conditions", p.len()),
        }
    }

    /// Reads a CSV of conditions (`phi_x, phi_y, omega_s`, rad and rad/s; extra columns
    /// ignored). Values must be finite, tilts below 45°, spin rates positive.
    pub fn read_csv(path: impl AsRef<Path>) -> Result<Grid, RatetableError> {
        let t = Table::read(path)?;
        Self::from_table(&t)
    }

    /// [`Grid::read_csv`] from a parsed table.
    pub fn from_table(t: &Table) -> Result<Grid, RatetableError> {
        t.require_rows()?;
        let cols = ["phi_x", "phi_y", "omega_s"];
        let idx: Vec<usize> = cols
            .iter()
            .map(|c| t.require(c))
            .collect::<Result<_, _>>()?;
        let mut pts = Vec::with_capacity(t.len());
        for r in 0..t.len() {
            let v: Vec<f64> = idx
                .iter()
                .map(|&c| t.f64_at(r, c))
                .collect::<Result<_, _>>()?;
            for (name, val) in [("phi_x", v[0]), ("phi_y", v[1])] {
                if val.abs() >= std::f64::consts::FRAC_PI_4 {
                    return Err(IoError::bad_value(
                        t,
                        r,
                        name,
                        "tilt must be below 45° (0.785 rad); is it in degrees by mistake?",
                    )
                    .into());
                }
            }
            if v[2] <= 0.0 {
                return Err(IoError::bad_value(
                    t,
                    r,
                    "omega_s",
                    "spin rate must be positive (rad/s)",
                )
                .into());
            }
            let g = GridPoint {
                phi_x: v[0],
                phi_y: v[1],
                omega_s: v[2],
            };
            if let Some(j) = pts.iter().position(|p| *p == g) {
                return Err(RatetableError::Row {
                    path: t.path.clone(),
                    line: t.line(r),
                    message: format!(
                        "the condition (phi_x, phi_y, omega_s) of line {} appears twice",
                        t.line(j)
                    ),
                });
            }
            pts.push(g);
        }
        Ok(Grid::Points(pts))
    }
}

/// The paper's tilt magnitudes and spin rates with the tilt directions λ = 0 … 90° in
/// `n` equal steps (exact zeros on the axes, as the paper grid); `sector(4)` is the
/// paper grid. A denser direction grid for labs that want more margin off the grid's
/// directions.
pub fn sector(n: usize) -> Grid {
    let n = n.max(1);
    let mut tilts = vec![(0.0, 0.0)];
    for &phi in paper_tilts_deg().iter().skip(1) {
        let p = phi.to_radians();
        for k in 0..=n {
            tilts.push(if k == 0 {
                (p, 0.0)
            } else if k == n {
                (0.0, p)
            } else {
                let l = (90.0 * k as f64 / n as f64).to_radians();
                (p * l.cos(), p * l.sin())
            });
        }
    }
    Grid::Points(
        tilts
            .iter()
            .flat_map(|&(phi_x, phi_y)| {
                PAPER_SPIN_RATES.iter().map(move |&omega_s| GridPoint {
                    phi_x,
                    phi_y,
                    omega_s,
                })
            })
            .collect(),
    )
}

/// The one envelope rule of the simulations: a condition a unit is simulated at must
/// pass [`Condition::check_for`](gyrowheel_dynamics::steady::Condition::check_for)
/// (finite; the tilt at most the unit's `tilt_max_deg`, the spin rate in its
/// [`spin_min`, `spin_max`]; k_c(φ) positive with margin). Every simulation entry point
/// of this crate (the campaign by either method, the closed-loop [`crate::sim::Simulation`])
/// refuses a condition that does not, so every study and interface built on them does.
pub fn check_point(
    unit: &gyrowheel_dynamics::Unit,
    p: &GridPoint,
) -> Result<(), gyrowheel_dynamics::SteadyError> {
    gyrowheel_dynamics::steady::Condition {
        phi_x: p.phi_x,
        phi_y: p.phi_y,
        omega_s: p.omega_s,
        omega_c: nalgebra::Vector3::zeros(),
    }
    .check_for(unit)
}

#[cfg(test)]
mod sector_tests {
    use super::*;

    #[test]
    fn sector_4_is_the_paper_grid() {
        let a = sector(4).points();
        let b = Grid::Paper.points();
        assert_eq!(a.len(), 287);
        assert_eq!(a.len(), b.len());
        for (p, q) in a.iter().zip(&b) {
            assert!(
                (p.phi_x - q.phi_x).abs() < 1e-15
                    && (p.phi_y - q.phi_y).abs() < 1e-15
                    && p.omega_s == q.omega_s
            );
        }
        assert_eq!(sector(8).points().len(), (1 + 8 * 9) * 7);
    }
}

/// The reduced disc grid of the coupled calibrations (the closed-loop calibration and
/// the ramp tests of [`crate::ramp`]): every tilt magnitude φ of `tilts_deg` (0 once)
/// in `directions` equispaced directions λ = 360° k/`directions`, at every spin rate
/// ωs of `spin_rates`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DiscGrid {
    /// Tilt magnitudes φ, degrees, ascending (0 first for the zero-tilt condition).
    pub tilts_deg: Vec<f64>,
    /// Directions λ over 360°.
    pub directions: usize,
    /// Spin rates ωs, rad/s.
    pub spin_rates: Vec<f64>,
}

impl Default for DiscGrid {
    fn default() -> Self {
        DiscGrid {
            tilts_deg: vec![0.0, 1.0, 2.0, 3.0, 4.0],
            directions: 16,
            spin_rates: vec![133.52, 149.23, 164.93, 180.64],
        }
    }
}

impl DiscGrid {
    /// The conditions (φx = φ cos λ, φy = φ sin λ in rad, ωs), tilt-major then spin
    /// rate.
    pub fn points(&self) -> Vec<GridPoint> {
        let mut tilts = Vec::new();
        for &p in &self.tilts_deg {
            if p == 0.0 {
                tilts.push((0.0, 0.0));
                continue;
            }
            for k in 0..self.directions {
                let l = std::f64::consts::TAU * k as f64 / self.directions as f64;
                let phi = p.to_radians();
                tilts.push((phi * l.cos(), phi * l.sin()));
            }
        }
        let mut v = Vec::with_capacity(tilts.len() * self.spin_rates.len());
        for &(phi_x, phi_y) in &tilts {
            for &omega_s in &self.spin_rates {
                v.push(GridPoint {
                    phi_x,
                    phi_y,
                    omega_s,
                });
            }
        }
        v
    }
}
