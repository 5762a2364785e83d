//! Ground truth as an "estimator", for error floors. It lives in the
//! simulator, not in `bn-estimators`: no vehicle can run it.

use bn_estimators::math::{Vec2, is_finite};
use bn_estimators::{Estimate, EstimatorError};

use crate::estimator::{Measurement, TrialEstimator};

/// Returns the true `[d, v_T]` of each step: the floor that any estimator
/// feeding the same controller can reach.
///
/// To mirror the LSTM method, whose window is not full for the first `l`
/// steps, the oracle can *hold* the initial position estimate `p̂_T(0)` (with
/// `v̂_T = 0`) for its first `hold_steps` steps. With `hold_steps = 0` it is
/// exact from the first step.
#[derive(Debug, Clone, PartialEq)]
pub struct Oracle {
    hold_steps: u32,
    held_position: Vec2,
    steps_seen: u32,
}

impl Oracle {
    /// An oracle that holds `held_position` for its first `hold_steps`
    /// steps, then returns the truth.
    pub fn new(hold_steps: u32, held_position: Vec2) -> Result<Self, EstimatorError> {
        if !is_finite(&held_position) {
            return Err(EstimatorError::NonFiniteInitialState("target position"));
        }
        Ok(Self {
            hold_steps,
            held_position,
            steps_seen: 0,
        })
    }
}

impl TrialEstimator for Oracle {
    #[inline(always)]
    fn estimate(&mut self, m: &Measurement) -> Result<Estimate, EstimatorError> {
        let holding = self.steps_seen < self.hold_steps;
        self.steps_seen = self.steps_seen.saturating_add(1);
        Ok(if holding {
            Estimate::new(
                self.held_position - m.observation.agent_position,
                Vec2::zeros(),
            )
        } else {
            m.truth
        })
    }
}
