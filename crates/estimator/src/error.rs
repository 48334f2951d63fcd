//! Errors of the no_std core: building a compiled estimator from network parameters,
//! and calling the batched estimate with inconsistent slices.
use core::fmt;

/// Which of the four networks of Eq. (26).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NetId {
    /// δ_rex, equivalent rate about x (rad/s); network 1 of Eq. (26).
    DeltaRex,
    /// δ_rey, equivalent rate about y (rad/s); network 2 of Eq. (26).
    DeltaRey,
    /// k_tx, torque factor of the x coil ((rad/s)/A); network 3 of Eq. (26).
    KTx,
    /// k_ty, torque factor of the y coil ((rad/s)/A); network 4 of Eq. (26).
    KTy,
}

impl NetId {
    /// The four networks in the paper's order (pre-subscripts 1–4 of Eq. 26).
    pub const ALL: [NetId; 4] = [NetId::DeltaRex, NetId::DeltaRey, NetId::KTx, NetId::KTy];

    /// The name used in model files (`Network::name` and the `PaperModel` field).
    pub const fn name(self) -> &'static str {
        match self {
            NetId::DeltaRex => "delta_rex",
            NetId::DeltaRey => "delta_rey",
            NetId::KTx => "k_tx",
            NetId::KTy => "k_ty",
        }
    }

    /// Position in [`NetId::ALL`].
    pub const fn index(self) -> usize {
        match self {
            NetId::DeltaRex => 0,
            NetId::DeltaRey => 1,
            NetId::KTx => 2,
            NetId::KTy => 3,
        }
    }
}

impl fmt::Display for NetId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A model that cannot be compiled into an estimator: what is wrong, and where.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum ModelError {
    /// `n_inputs` is not 3 (the inputs are φx, φy, ωs).
    Inputs {
        /// The network.
        net: NetId,
        /// Its `n_inputs`.
        n_inputs: usize,
    },
    /// `n_hidden` is 0 or above [`crate::MAX_HIDDEN`].
    Hidden {
        /// The network.
        net: NetId,
        /// Its `n_hidden`.
        n_hidden: usize,
    },
    /// A parameter vector has the wrong length for `n_inputs`/`n_hidden`.
    Length {
        /// The network.
        net: NetId,
        /// The vector (`input_map`, `w1`, `b1`, `w2`, `baseline`).
        field: &'static str,
        /// Its length.
        found: usize,
        /// The length its network's sizes require.
        expected: usize,
    },
    /// A weight or bias is NaN or infinite.
    NonFinite {
        /// The network.
        net: NetId,
        /// The parameter (`w1`, `b1`, `w2`, `b2`, `baseline`).
        field: &'static str,
        /// Its index in that vector, from 0.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// A min-max range (Eq. 23) is NaN, infinite, inverted, or too wide to map.
    /// `input` is the input index (0 = φx, 1 = φy, 2 = ωs), `None` for the target.
    Range {
        /// The network.
        net: NetId,
        /// The input whose range it is; `None`: the target's.
        input: Option<usize>,
        /// The range's lower end, in the variable's unit.
        xmin: f64,
        /// The range's upper end.
        xmax: f64,
    },
    /// The stored network's `name` does not match the slot it is stored in.
    NetworkName {
        /// The slot.
        slot: NetId,
    },
    /// The operating envelope is invalid.
    Envelope {
        /// The envelope's field (`tilt_max`, `spin_min`, …).
        field: &'static str,
        /// Why it is refused.
        reason: &'static str,
    },
    /// A finite weight so large that, scaled by its input's min-max gain (Eq. 23), it
    /// overflows a 64-bit float.
    TooLarge {
        /// The network.
        net: NetId,
        /// The parameter (`w1`).
        field: &'static str,
        /// Its index in that vector, from 0.
        index: usize,
        /// Its value.
        value: f64,
    },
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModelError::Inputs { net, n_inputs } => write!(
                f,
                "network `{net}`: n_inputs = {n_inputs}, expected 3 (phi_x, phi_y, omega_s)"
            ),
            ModelError::Hidden { net, n_hidden } => write!(
                f,
                "network `{net}`: n_hidden = {n_hidden}, expected 1..={}",
                crate::MAX_HIDDEN
            ),
            ModelError::Length {
                net,
                field,
                found,
                expected,
            } => write!(
                f,
                "network `{net}`: `{field}` has {found} values, expected {expected}"
            ),
            ModelError::NonFinite {
                net,
                field,
                index,
                value,
            } => write!(
                f,
                "network `{net}`: `{field}[{index}]` = {value:?} is not finite"
            ),
            ModelError::Range {
                net,
                input,
                xmin,
                xmax,
            } => {
                match input {
                    Some(i) => write!(f, "network `{net}`: `input_map[{i}]`")?,
                    None => write!(f, "network `{net}`: `target_map`")?,
                }
                let why = if !(xmin.is_finite() && xmax.is_finite()) {
                    "not finite"
                } else if xmin > xmax {
                    "inverted (xmin > xmax)"
                } else if !(xmax - xmin).is_finite() {
                    "too wide: xmax − xmin overflows a 64-bit float"
                } else {
                    "too narrow: 2 / (xmax − xmin) overflows a 64-bit float"
                };
                write!(
                    f,
                    " has xmin = {xmin:?}, xmax = {xmax:?}: the range is {why} (a range must be finite, with xmin <= xmax, and mappable)"
                )
            }
            ModelError::NetworkName { slot } => write!(
                f,
                "the network stored as `{slot}` has a different `name` (expected \"{slot}\")"
            ),
            ModelError::Envelope { field, reason } => {
                write!(f, "envelope: `{field}` {reason}")
            }
            ModelError::TooLarge {
                net,
                field,
                index,
                value,
            } => write!(
                f,
                "network `{net}`: `{field}[{index}]` = {value:?} is too large: scaled by its input's range it overflows a 64-bit float; not a weight of a trained network"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ModelError {}

/// The slices given to a batched estimate do not all have the same length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchError {
    /// The offending slice (e.g. `phi_y`, `omega_cx`, `out`).
    pub slice: &'static str,
    /// Its length.
    pub len: usize,
    /// The length of the first input slice.
    pub expected: usize,
}

impl fmt::Display for BatchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "batched estimate: `{}` has {} elements, expected {}",
            self.slice, self.len, self.expected
        )
    }
}

#[cfg(feature = "std")]
impl std::error::Error for BatchError {}
