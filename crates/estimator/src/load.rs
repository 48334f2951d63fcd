//! Loading and checking a model file (`std` feature).
//!
//! [`load`] reads a RON model file of kind [`KIND_PAPER`] and checks it whole:
//! format version, kind, the four networks present and named as their slots, sizes
//! (`n_inputs = 3`, `w1 = n_h·3`, `b1 = w2 = n_h`, `input_map = 3`,
//! `1 ≤ n_h ≤ MAX_HIDDEN`), finite weights, finite non-inverted ranges, a valid
//! envelope. Every error names the file; syntax errors also the line and column.
//! Nothing here panics on a hand-edited or truncated file.
use crate::compiled::{NetParams, PaperEstimator, Range};
use crate::envelope::EnvelopeLimits;
use crate::error::{ModelError, NetId};
use crate::model::{Envelope, MinMax, Network, PaperModel, FORMAT_VERSION, KIND_PAPER};
use std::path::{Path, PathBuf};

/// Model kinds this build can load.
pub const KNOWN_KINDS: &[&str] = &[KIND_PAPER];

/// Why a model file was refused. Every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoadError {
    /// The file could not be read.
    #[error("{path}: cannot read the model file: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The text is not a model file's RON (or not UTF-8).
    #[error("{path}:{line}:{column}: not a valid model file: {message}")]
    Syntax {
        /// The file.
        path: PathBuf,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// What is wrong there.
        message: String,
    },
    /// A format version this build does not read.
    #[error(
        "{path}: format_version {found} is not supported (this build reads version {expected})"
    )]
    FormatVersion {
        /// The file.
        path: PathBuf,
        /// The version the file gives.
        found: u64,
        /// The version this build reads.
        expected: u32,
    },
    #[error("{path}: model kind `{found}` is not supported (known kinds: {})", KNOWN_KINDS.join(", "))]
    /// A kind of model this build does not load.
    Kind {
        /// The file.
        path: PathBuf,
        /// The kind the file gives.
        found: String,
    },
    /// One of the four networks is not in the file.
    #[error("{path}:{line}:{column}: network `{name}` is missing (a model of kind `{KIND_PAPER}` has delta_rex, delta_rey, k_tx, k_ty)")]
    MissingNetwork {
        /// The file.
        path: PathBuf,
        /// The missing network's name.
        name: String,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
    },
    /// A network stored under another network's field.
    #[error("{path}: the network stored as `{slot}` is named `{found}`")]
    NetworkName {
        /// The file.
        path: PathBuf,
        /// The field it is stored in.
        slot: NetId,
        /// The name it gives.
        found: String,
    },
    /// Valid numbers, but not a trained network of this model (an output bound
    /// beyond any physical value, an absurd envelope).
    #[error("{path}: {what} = {value:e}: {reason}")]
    Implausible {
        /// The file.
        path: PathBuf,
        /// What the value is, as the file spells it.
        what: String,
        /// The value.
        value: f64,
        /// Why it is refused.
        reason: String,
    },
    /// The networks do not make an estimator ([`ModelError`]).
    #[error("{path}: {source}")]
    Invalid {
        /// The file.
        path: PathBuf,
        #[source]
        /// The underlying error.
        source: ModelError,
    },
}

/// A loaded, checked model file with its compiled estimator.
#[derive(Debug, Clone)]
pub struct LoadedModel {
    /// The file it was read from.
    pub path: PathBuf,
    /// The file's contents, as read.
    pub model: PaperModel,
    /// The estimator of Eq. (28) compiled from its four networks.
    pub estimator: PaperEstimator,
}

/// Reads and checks a model file of kind [`KIND_PAPER`].
pub fn load(path: impl AsRef<Path>) -> Result<PaperModel, LoadError> {
    let path = path.as_ref();
    parse(path, &read_text(path)?)
}

/// The text of a model file of any kind: a leading byte-order mark left out, bytes
/// that are not UTF-8 refused at their line and column.
pub fn read_text(path: impl AsRef<Path>) -> Result<String, LoadError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| LoadError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    match crate::text::decode(&bytes) {
        Ok(t) => Ok(t.to_string()),
        Err(e) => Err(LoadError::Syntax {
            path: path.to_path_buf(),
            line: e.line,
            column: e.column,
            message: e.to_string(),
        }),
    }
}

/// Reads, checks and compiles a model file.
pub fn load_estimator(path: impl AsRef<Path>) -> Result<LoadedModel, LoadError> {
    let path = path.as_ref();
    let model = load(path)?;
    let estimator = PaperEstimator::from_model(&model).map_err(|source| LoadError::Invalid {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(LoadedModel {
        path: path.to_path_buf(),
        model,
        estimator,
    })
}

/// The first fields of any model file, read before the kind-specific body.
#[derive(serde::Deserialize)]
#[serde(rename = "PaperModel")]
struct Header {
    format_version: u64,
    kind: String,
}

/// `format_version` and `kind` of a model file of any kind (to dispatch on the kind).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelHeader {
    /// The file format's version ([`crate::model::FORMAT_VERSION`]).
    pub format_version: u64,
    /// What the file holds (`paper-eq28` or `coupled-second-order`).
    pub kind: String,
}

/// Reads `format_version` and `kind` from model-file text of any kind, ignoring the
/// other fields, a leading byte-order mark and struct name; `path` names it in errors.
pub fn parse_header(path: impl AsRef<Path>, text: &str) -> Result<ModelHeader, LoadError> {
    let path = path.as_ref();
    let text = crate::text::strip_bom(text);
    // blank out a leading struct name (`CoupledModel(…`), keeping every position
    let trimmed = text.trim_start();
    let lead = text.len() - trimmed.len();
    let ident = trimmed
        .char_indices()
        .take_while(|(_, c)| c.is_ascii_alphanumeric() || *c == '_')
        .last()
        .map_or(0, |(i, c)| i + c.len_utf8());
    let blanked;
    let text = if ident > 0 && trimmed[ident..].trim_start().starts_with('(') {
        blanked = format!(
            "{}{}{}",
            &text[..lead],
            " ".repeat(ident),
            &trimmed[ident..]
        );
        blanked.as_str()
    } else {
        text
    };
    let h: Header = ron::from_str(text).map_err(|e| syntax(path, text, e))?;
    Ok(ModelHeader {
        format_version: h.format_version,
        kind: h.kind,
    })
}

/// A RON error of model-file text, at its line and column, in the file's terms.
pub(crate) fn syntax(path: &Path, text: &str, e: ron::error::SpannedError) -> LoadError {
    let pos = e.span.start;
    if let ron::Error::MissingStructField { field, .. } = &e.code {
        if NetId::ALL.iter().any(|n| n.name() == *field) {
            return LoadError::MissingNetwork {
                path: path.to_path_buf(),
                name: field.to_string(),
                line: pos.line,
                column: pos.col,
            };
        }
    }
    LoadError::Syntax {
        path: path.to_path_buf(),
        line: pos.line,
        column: pos.col,
        message: crate::text::explain_syntax(text, pos.line, pos.col, &e.code.to_string()),
    }
}

/// Parses and checks model-file text (a leading byte-order mark accepted); `path` names
/// it in errors.
pub fn parse(path: impl AsRef<Path>, text: &str) -> Result<PaperModel, LoadError> {
    let path = path.as_ref();
    let text = crate::text::strip_bom(text);
    let header = parse_header(path, text)?;
    if header.format_version != u64::from(FORMAT_VERSION) {
        return Err(LoadError::FormatVersion {
            path: path.to_path_buf(),
            found: header.format_version,
            expected: FORMAT_VERSION,
        });
    }
    if header.kind != KIND_PAPER {
        return Err(LoadError::Kind {
            path: path.to_path_buf(),
            found: header.kind,
        });
    }
    let model: PaperModel = ron::from_str(text).map_err(|e| syntax(path, text, e))?;
    for (id, net) in NetId::ALL.iter().zip(model.networks()) {
        if net.name != id.name() {
            return Err(LoadError::NetworkName {
                path: path.to_path_buf(),
                slot: *id,
                found: net.name.clone(),
            });
        }
    }
    check_model(&model).map_err(|source| LoadError::Invalid {
        path: path.to_path_buf(),
        source,
    })?;
    plausible(&model).map_err(|(what, value, reason)| LoadError::Implausible {
        path: path.to_path_buf(),
        what,
        value,
        reason: reason.into(),
    })?;
    Ok(model)
}

/// Largest spin rate a model's envelope may name, rad/s (about 95 000 rpm).
pub const SPIN_LIMIT: f64 = 1e4;
/// Largest magnitude any network output may reach in physical units (a bound from
/// the weights, tanh being at most 1 in magnitude).
pub const OUTPUT_LIMIT: f64 = 1e6;

/// Checks that an envelope and weights that are valid numbers are also plausible:
/// the envelope no wider than the physics allows (a tilt below 45°, a spin range in
/// (0, [`SPIN_LIMIT`]], a sector of at most 2π), and every network's output bounded
/// by [`OUTPUT_LIMIT`]: |y| ≤ |x_min| + (|b2| + Σ|w2| + 1)/2 · (x_max − x_min) after
/// mapminmax's inverse (Eq. 23). Returns (what, value, why) of the first failure.
pub fn plausible(model: &PaperModel) -> Result<(), (String, f64, &'static str)> {
    plausible_envelope(&model.envelope)?;
    for net in model.networks() {
        let n: f64 = net.b2.abs() + net.w2.iter().map(|w| w.abs()).sum::<f64>();
        let t = net.target_map;
        let bound = t.xmin.abs() + (n + 1.0) / 2.0 * (t.xmax - t.xmin).abs();
        if bound.is_nan() || bound > OUTPUT_LIMIT {
            return Err((
                format!("network `{}`: bound of the output", net.name),
                bound,
                "the weights can make outputs beyond 1e6 in physical units: not a trained network of this model",
            ));
        }
        if let Some(c) = net
            .baseline
            .iter()
            .find(|c| !c.is_finite() || c.abs() > OUTPUT_LIMIT)
        {
            return Err((
                format!("network `{}`: baseline coefficient", net.name),
                *c,
                "a baseline coefficient beyond 1e6 (or not finite): not a fit of this model's targets",
            ));
        }
    }
    Ok(())
}

/// The envelope part of [`plausible`], shared by every model kind.
pub fn plausible_envelope(e: &Envelope) -> Result<(), (String, f64, &'static str)> {
    let fail = |what: &str, v: f64, why: &'static str| Err((what.to_string(), v, why));
    let in_range = |v: f64, lo: f64, hi: f64| v > lo && v < hi;
    if !in_range(e.tilt_max, 0.0, core::f64::consts::FRAC_PI_4) {
        return fail(
            "envelope.tilt_max",
            e.tilt_max,
            "the tilt envelope must be in (0, π/4) rad (below 45°); is it in degrees, or absurdly wide?",
        );
    }
    if !in_range(e.spin_min, 0.0, SPIN_LIMIT) {
        return fail(
            "envelope.spin_min",
            e.spin_min,
            "the spin envelope must satisfy 0 < spin_min < spin_max ≤ 1e4 rad/s",
        );
    }
    if !in_range(e.spin_max, e.spin_min, SPIN_LIMIT * (1.0 + f64::EPSILON)) {
        return fail(
            "envelope.spin_max",
            e.spin_max,
            "the spin envelope must satisfy 0 < spin_min < spin_max ≤ 1e4 rad/s",
        );
    }
    let tau = 2.0 * core::f64::consts::PI;
    let width = e.lambda_max - e.lambda_min;
    if !(in_range(width, -1.0, tau * (1.0 + 1e-9))
        && in_range(e.lambda_min, -tau * (1.0 + 1e-9), f64::INFINITY)
        && in_range(e.lambda_max, f64::NEG_INFINITY, 2.0 * tau * (1.0 + 1e-9)))
    {
        return fail(
            "envelope.lambda_max",
            e.lambda_max,
            "the direction sector must be at most 2π wide, within [-2π, 4π]",
        );
    }
    Ok(())
}

/// Checks an in-memory model (everything [`load`] checks after parsing, except the
/// format version and kind fields): e.g. for the trainer before it writes a file.
pub fn check_model(model: &PaperModel) -> Result<(), ModelError> {
    // compiled on the heap: the check costs no stack for the object
    let mut slot = Box::<PaperEstimator>::new_uninit();
    PaperEstimator::from_model_into(model, &mut slot).map(|_| ())
}

impl From<MinMax> for Range {
    fn from(m: MinMax) -> Range {
        Range {
            xmin: m.xmin,
            xmax: m.xmax,
        }
    }
}

impl From<Envelope> for EnvelopeLimits {
    fn from(e: Envelope) -> EnvelopeLimits {
        EnvelopeLimits {
            tilt_max: e.tilt_max,
            spin_min: e.spin_min,
            spin_max: e.spin_max,
            lambda_min: e.lambda_min,
            lambda_max: e.lambda_max,
        }
    }
}

impl PaperModel {
    /// The four networks in Eq. (26) order: δ_rex, δ_rey, k_tx, k_ty.
    pub fn networks(&self) -> [&Network; 4] {
        [&self.delta_rex, &self.delta_rey, &self.k_tx, &self.k_ty]
    }
}

impl PaperEstimator {
    /// Checks and compiles an in-memory model (see [`PaperEstimator::new`]; also
    /// checks that each network's `name` matches its slot).
    pub fn from_model(model: &PaperModel) -> Result<PaperEstimator, ModelError> {
        let mut slot = core::mem::MaybeUninit::uninit();
        Self::from_model_into(model, &mut slot)?;
        // SAFETY: `from_model_into` returned Ok: the object is initialized.
        Ok(unsafe { slot.assume_init() })
    }

    /// As [`PaperEstimator::from_model`], built in the caller's storage (see
    /// [`PaperEstimator::init_in_place`]); on error nothing is written.
    pub fn from_model_into<'a>(
        model: &PaperModel,
        slot: &'a mut core::mem::MaybeUninit<PaperEstimator>,
    ) -> Result<&'a mut PaperEstimator, ModelError> {
        let nets = model.networks();
        for (id, net) in NetId::ALL.iter().zip(nets) {
            if net.name != id.name() {
                return Err(ModelError::NetworkName { slot: *id });
            }
        }
        let maps: [Vec<Range>; 4] =
            core::array::from_fn(|m| nets[m].input_map.iter().map(|&r| r.into()).collect());
        let params: [NetParams<'_>; 4] = core::array::from_fn(|m| {
            let n = nets[m];
            NetParams {
                n_inputs: n.n_inputs,
                n_hidden: n.n_hidden,
                input_map: &maps[m],
                target_map: n.target_map.into(),
                w1: &n.w1,
                b1: &n.b1,
                w2: &n.w2,
                b2: n.b2,
            }
        });
        PaperEstimator::init_in_place(
            slot,
            params,
            model.envelope.into(),
            core::array::from_fn(|m| nets[m].baseline.as_slice()),
        )
    }
}

#[cfg(test)]
mod plausibility_tests {
    use super::*;
    use crate::synthetic::synthetic_model;

    fn load_text(m: &PaperModel) -> Result<PaperModel, LoadError> {
        parse("m.ron", &ron::ser::to_string(m).unwrap())
    }

    #[test]
    fn absurd_envelopes_and_weights_are_refused_on_load() {
        let good = synthetic_model(3, 10);
        load_text(&good).unwrap();
        let mut m = good.clone();
        m.envelope.tilt_max = 1e300;
        let e = load_text(&m).unwrap_err().to_string();
        assert!(e.starts_with("m.ron: envelope.tilt_max"), "{e}");
        let mut m = good.clone();
        m.envelope.spin_max = 1e300;
        assert!(load_text(&m).unwrap_err().to_string().contains("spin"));
        let mut m = good.clone();
        m.envelope.lambda_min = -1e300;
        assert!(load_text(&m)
            .unwrap_err()
            .to_string()
            .starts_with("m.ron: "));
        let mut m = good.clone();
        m.k_tx.w2[0] = 1e305;
        let e = load_text(&m).unwrap_err().to_string();
        assert!(e.contains("`k_tx`") && e.contains("1e6"), "{e}");
        let mut m = good.clone();
        m.delta_rex.target_map.xmax = 1e300;
        assert!(load_text(&m).is_err());
    }
}
