//! The GyroWheel as a gyro, in time (docs/gyro.md): bandwidth, group delay, step and
//! slew through the closed loop, the rate estimators run online on the sensor streams
//! through a causal filter. The engine is the kit's ([`crate::kit::gyro`], shared with
//! the datasheet's dynamics rows), re-exported here; the study over an envelope of
//! conditions is [`envelope`].
pub use crate::kit::gyro::*;

/// The dynamic study at every condition of an envelope.
pub mod envelope;

use crate::error::Result;
use crate::kit::progress::Progress;
use crate::kit::study::{Checked, Estimators};
use gyrowheel_dynamics::Unit;

/// What the study reads: the unit and the estimators it runs beside Eq. (18) with the
/// unit's exact coefficients ([`exact_estimator`], always run, as `eq18-exact`): the
/// first set of the paper's networks (as `paper`) and the coupled estimator (as
/// `coupled`), each when given.
pub struct Inputs<'a> {
    /// The unit simulated.
    pub unit: &'a Unit,
    /// The estimators run beside the exact inverse.
    pub estimators: Estimators<'a>,
}

/// The GyroWheel as a gyro in time ([`crate::kit::study::Study`]): [`GyroSettings`]
/// and [`Inputs`] in, [`GyroStudy`] out.
///
/// Settings are checked once, before anything runs (a full run simulates the closed
/// loop for every sine, step and slew test and takes minutes: `cargo xtask gyro`):
///
/// ```
/// use gyrowheel_studies::dynamic::{Dynamic, GyroSettings};
/// use gyrowheel_studies::kit::study::Study;
///
/// let d = GyroSettings::default();
/// assert_eq!(Dynamic::check(d.clone()).unwrap().settings(), &d);
/// // Degrees by mistake are refused, naming the field.
/// let e = Dynamic::check(GyroSettings { tilt: 3.0, ..d }).unwrap_err();
/// assert_eq!(e.setting_field(), Some("tilt"));
/// ```
pub struct Dynamic;

impl crate::kit::study::Study for Dynamic {
    type Settings = GyroSettings;
    type Inputs<'a> = Inputs<'a>;
    type Outcome = GyroStudy;

    fn check(settings: GyroSettings) -> Result<Checked<GyroSettings>> {
        settings.check()
    }

    fn run(
        s: &Checked<GyroSettings>,
        inputs: &Inputs<'_>,
        progress: &dyn Progress,
    ) -> Result<GyroStudy> {
        let ests = labelled(s, inputs.unit, &inputs.estimators)?;
        run_with(s, inputs.unit, &ests, progress)
    }
}

/// The estimators of a run at the settings' condition, labelled: `eq18-exact`, then
/// `paper` and `coupled` when `estimators` has them.
pub(crate) fn labelled<'a>(
    s: &GyroSettings,
    unit: &Unit,
    estimators: &Estimators<'a>,
) -> Result<Vec<(String, Estimator<'a>)>> {
    let mut ests = vec![(
        "eq18-exact".to_string(),
        Estimator::Exact(exact_estimator(s, unit)?),
    )];
    if let Some(n) = estimators.first_paper() {
        ests.push(("paper".to_string(), Estimator::Paper(n.estimator)));
    }
    if let Some(c) = estimators.coupled {
        ests.push(("coupled".to_string(), Estimator::Coupled(c)));
    }
    Ok(ests)
}
