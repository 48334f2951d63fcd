//! The campaign table as the trainer reads it: the inputs and targets of Eq. (26), and
//! the Eq. (20) fits' residuals.
use crate::data::Dataset;
use crate::error::GaannError;

/// Input column names, in network input order.
pub const INPUTS: [&str; 3] = ["phi_x", "phi_y", "omega_s"];
/// Target names in the model's network order (network index 0..3).
pub const TARGETS: [&str; 4] = ["delta_rex", "delta_rey", "k_tx", "k_ty"];

/// A campaign table (`campaign.csv`), SI units.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CampaignData {
    /// Where it came from (path as given), recorded in the model file.
    pub source: String,
    /// Case-frame tilt φx per condition, rad.
    pub phi_x: Vec<f64>,
    /// Case-frame tilt φy per condition, rad.
    pub phi_y: Vec<f64>,
    /// Spin rate ωs per condition, rad/s.
    pub omega_s: Vec<f64>,
    /// Equivalent rate δ_rex of Eq. (20) per condition, rad/s.
    pub delta_rex: Vec<f64>,
    /// Equivalent rate δ_rey per condition, rad/s.
    pub delta_rey: Vec<f64>,
    /// Torque factor k_tx of Eq. (20) per condition, (rad/s)/A.
    pub k_tx: Vec<f64>,
    /// Torque factor k_ty per condition, (rad/s)/A.
    pub k_ty: Vec<f64>,
    /// Per condition, the Eq. (20) fits' residuals (`rms_x`, `rms_y`, `n_x`, `n_y` of
    /// campaign.csv), in row order; empty when not known. The accuracy estimate takes
    /// the campaign's noise from them ([`crate::accuracy::CampaignNoise`]); without them
    /// it assumes none.
    pub residuals: Vec<FitResidual>,
}

/// One condition's Eq. (20) residuals: RMS (rad/s) and number of tests per axis (x_c on
/// the table: δ_rex, k_ty; y_c: δ_rey, k_tx).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FitResidual {
    /// RMS residual of the x-axis fit, rad/s.
    pub rms_x: f64,
    /// RMS residual of the y-axis fit, rad/s.
    pub rms_y: f64,
    /// Number of x-axis tests.
    pub n_x: usize,
    /// Number of y-axis tests.
    pub n_y: usize,
}

impl FitResidual {
    /// The residuals of a campaign table (`rms_x`, `rms_y`, `n_x`, `n_y`, as
    /// `campaign.csv` holds them), empty when the table lacks one of these columns
    /// (the accuracy estimate then assumes a noise-free campaign).
    pub fn from_table(t: &gyrowheel_io::Table) -> Result<Vec<Self>, gyrowheel_io::IoError> {
        let cols = ["rms_x", "rms_y", "n_x", "n_y"];
        if cols.iter().any(|c| t.index_of(c).is_none()) {
            return Ok(Vec::new());
        }
        let [rx, ry, nx, ny] = cols.map(|c| t.f64_column(c));
        let (rx, ry, nx, ny) = (rx?, ry?, nx?, ny?);
        Ok((0..rx.len())
            .map(|r| Self {
                rms_x: rx[r],
                rms_y: ry[r],
                n_x: nx[r].max(0.0) as usize,
                n_y: ny[r].max(0.0) as usize,
            })
            .collect())
    }
}

impl CampaignData {
    /// Conditions (rows of the table).
    pub fn n_rows(&self) -> usize {
        self.phi_x.len()
    }

    /// The dataset of network `k` (0 = δ_rex, 1 = δ_rey, 2 = k_tx, 3 = k_ty).
    pub fn dataset(&self, k: usize) -> Dataset {
        let target = match k {
            0 => &self.delta_rex,
            1 => &self.delta_rey,
            2 => &self.k_tx,
            _ => &self.k_ty,
        };
        Dataset::new(
            &INPUTS,
            vec![self.phi_x.clone(), self.phi_y.clone(), self.omega_s.clone()],
            TARGETS[k.min(3)],
            target.clone(),
        )
    }

    /// Checks lengths, NaN/inf and constant columns of all seven columns.
    pub fn check(&self) -> Result<(), GaannError> {
        for k in 0..4 {
            self.dataset(k).check()?;
        }
        if !self.residuals.is_empty() {
            if self.residuals.len() != self.n_rows() {
                return Err(GaannError::setting(
                    "campaign rms_x, rms_y",
                    format!("{} rows", self.residuals.len()),
                    &format!(
                        "one residual row per condition is needed ({})",
                        self.n_rows()
                    ),
                ));
            }
            let ok = |v: f64| v.is_finite() && v >= 0.0;
            if let Some(r) = self
                .residuals
                .iter()
                .position(|r| !(ok(r.rms_x) && ok(r.rms_y)))
            {
                let f = self.residuals[r];
                return Err(GaannError::setting(
                    &format!("campaign rms_x, rms_y (condition {})", r + 1),
                    format!("{}, {}", f.rms_x, f.rms_y),
                    "a residual RMS must be finite and >= 0",
                ));
            }
        }
        Ok(())
    }
}
