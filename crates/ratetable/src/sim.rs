//! The closed-loop simulation platform (Fig. 7, Part 1). Work in progress.
use crate::error::RatetableError;
use crate::grid::GridPoint;
use crate::raw::RawRow;
use crate::settings::CampaignSettings;
use gyrowheel_dynamics::Unit;
use serde::{Deserialize, Serialize};

/// Settings of the closed-loop method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct ClosedLoopSettings {}

impl ClosedLoopSettings {
    pub fn validate(&self) -> Result<(), RatetableError> {
        Ok(())
    }
}

pub fn closed_loop_condition(
    _unit: &Unit,
    point: &GridPoint,
    _settings: &CampaignSettings,
    index: usize,
) -> Result<Vec<RawRow>, RatetableError> {
    Err(RatetableError::Simulation {
        index,
        phi_x: point.phi_x,
        phi_y: point.phi_y,
        omega_s: point.omega_s,
        message: "the closed-loop method is not implemented yet".into(),
    })
}
