//! The simulator's view of an estimator: what one step of a trial hands it.

use bn_estimators::{Estimate, Estimator, EstimatorError, Observation};

use crate::math::Vec2;

/// What [`Episode::measure`](crate::episode::Episode::measure) saw at the current step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// The bearing the controller sees: the true `φ(k)`, or with `[sensor]`
    /// faults the measured one (the last reported one through a dropout).
    pub bearing: Vec2,
    /// The estimator's observation `O(k) = [φ(k), u(k−1)]` (noisy if asked)
    /// with the agent position.
    pub observation: Observation,
    /// The true `d(k)` and `v_T(k)`, for oracles and training targets.
    pub truth: Estimate,
    /// The true target position `p_T(k)`.
    pub target_position: Vec2,
    /// The true target velocity `v_T(k)`.
    pub target_velocity: Vec2,
    /// The true range `‖d(k)‖`.
    pub range: f64,
}

/// An estimator as a closed-loop trial runs it. It sees the whole
/// [`Measurement`] of a step, ground truth included, so that floors such as
/// [`Oracle`](crate::truth::Oracle) fit beside real estimators.
///
/// Every vehicle-side [`Estimator`] of `bn-estimators` is one: it reads only
/// the measurement's [`Observation`].
pub trait TrialEstimator {
    /// The estimate that applies at the measured step.
    fn estimate(&mut self, m: &Measurement) -> Result<Estimate, EstimatorError>;

    /// How many times the estimator re-initialised its track in this trial
    /// ([`Estimator::reinitialisations`]).
    #[inline]
    fn reinitialisations(&self) -> u32 {
        0
    }
}

impl<E: Estimator + ?Sized> TrialEstimator for E {
    #[inline(always)]
    fn estimate(&mut self, m: &Measurement) -> Result<Estimate, EstimatorError> {
        self.step(&m.observation)
    }

    #[inline]
    fn reinitialisations(&self) -> u32 {
        Estimator::reinitialisations(self)
    }
}
