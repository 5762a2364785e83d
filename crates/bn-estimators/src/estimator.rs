//! The trait every target estimator implements.

use crate::error::EstimatorError;
use crate::observation::{Estimate, Observation};

/// A recursive target estimator, stepped once per control period.
///
/// Implementations never allocate and never panic in [`step`](Self::step).
/// An implementation is what runs on the vehicle: it sees only the
/// [`Observation`] (ground truth for error floors lives in the simulator,
/// `bn_sim::truth`).
///
/// # Timing convention
/// `step` is called at step `k` with the observation of step `k` and
/// returns the estimate the controller uses at step `k`. For the classical
/// observers this follows the discretisation order of the code lineage
/// (spec §6): the returned position is the prior `p̂(k)` (before this step's
/// Euler update) and the returned velocity is the posterior `v̂(k+1)`.
///
/// # Errors
/// [`step`](Self::step) fails only where the estimator cannot go on (a
/// filter whose covariance lost positive definiteness, say) or where its
/// estimate, relative to the agent, would not be finite because the agent
/// position is not (below); the deterministic observers and the LSTM fail
/// for nothing else. A missing bearing (non-finite) is not an error: the
/// estimator predicts without correcting. No estimator returns a
/// non-finite estimate from `Ok`.
///
/// A non-finite agent position or velocity never leaves an estimator's
/// state non-finite: the next step with finite ones carries on.
/// * Deghat and Sui treat a non-finite agent position as a missing bearing
///   (the bearing's origin is unknown) and fail that step with
///   [`EstimatorError::NonFiniteObservation`]`("agent position")`, as
///   `p̂_T − p_A` is not finite. They do not use the agent velocity.
/// * The LSTM holds the last finite agent velocity, as it holds the last
///   finite bearing; its agent position enters only the estimate held while
///   its window fills, which then fails the same way.
/// * A filter predicts without correcting, keeps the prediction and fails
///   that step with
///   [`EstimatorError::NonFiniteObservation`]`("agent position")`: its
///   estimate is relative to the agent, and it never returns a NaN one.
pub trait Estimator {
    /// Consumes the observation of step `k` and returns the estimate that
    /// applies at step `k`, or why there is none.
    fn step(&mut self, observation: &Observation) -> Result<Estimate, EstimatorError>;

    /// [`step`](Self::step) for callers that do not handle errors: a failed
    /// step gives [`Estimate::UNAVAILABLE`] (NaN), which a closed loop
    /// carries into a lost trial rather than a panic.
    #[inline]
    fn update(&mut self, observation: &Observation) -> Estimate {
        self.step(observation).unwrap_or(Estimate::UNAVAILABLE)
    }

    /// Returns the estimator to its initial state (as built).
    fn reset(&mut self);

    /// How many times the estimator re-initialised its track since it was
    /// built or reset (a filter behind
    /// [`Recovering`](crate::filter::Recovering), the nonholonomic EKF's
    /// gate patience); 0 for estimators that never do.
    #[inline]
    fn reinitialisations(&self) -> u32 {
        0
    }
}
