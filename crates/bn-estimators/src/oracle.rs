//! A ground-truth "estimator", for error floors.

use crate::error::EstimatorError;
use crate::estimator::Estimator;
use crate::math::{Vec2, is_finite};
use crate::observation::{Estimate, Observation};

/// Returns the true state handed in by the simulator through
/// [`Estimator::observe_truth`]: the floor that any estimator feeding the same
/// controller can reach.
///
/// To mirror the LSTM method, whose window is not full for the first `l`
/// steps, the oracle can *hold* the initial position estimate `p̂_T(0)` (with
/// `v̂_T = 0`) for its first `hold_steps` updates. With `hold_steps = 0` it is
/// exact from the first step.
///
/// ```
/// use bn_estimators::{Oracle, Estimator, Estimate, Observation, math::Vec2};
/// let mut oracle = Oracle::new(0, Vec2::new(5.0, 0.0))?;
/// let truth = Estimate {
///     relative_position: Vec2::new(-15.0, 0.0),
///     target_velocity: Vec2::new(1.0, 0.0),
/// };
/// oracle.observe_truth(&truth);
/// let obs = Observation {
///     bearing: Vec2::new(-1.0, 0.0),
///     agent_velocity: Vec2::zeros(),
///     agent_position: Vec2::new(15.0, 0.0),
/// };
/// assert_eq!(oracle.update(&obs), truth);
/// # Ok::<(), bn_estimators::EstimatorError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Oracle {
    hold_steps: u32,
    held_position: Vec2,
    steps_seen: u32,
    truth: Estimate,
}

impl Oracle {
    /// Builds an oracle that holds `held_position` for its first `hold_steps`
    /// updates, then returns the truth.
    pub fn new(hold_steps: u32, held_position: Vec2) -> Result<Self, EstimatorError> {
        if !is_finite(&held_position) {
            return Err(EstimatorError::NonFiniteInitialState("target position"));
        }
        Ok(Self {
            hold_steps,
            held_position,
            steps_seen: 0,
            truth: Estimate {
                relative_position: Vec2::zeros(),
                target_velocity: Vec2::zeros(),
            },
        })
    }
}

impl Estimator for Oracle {
    #[inline]
    fn update(&mut self, obs: &Observation) -> Estimate {
        let holding = self.steps_seen < self.hold_steps;
        self.steps_seen = self.steps_seen.saturating_add(1);
        if holding {
            Estimate {
                relative_position: self.held_position - obs.agent_position,
                target_velocity: Vec2::zeros(),
            }
        } else {
            self.truth
        }
    }

    fn reset(&mut self) {
        self.steps_seen = 0;
    }

    #[inline]
    fn observe_truth(&mut self, truth: &Estimate) {
        self.truth = *truth;
    }
}
