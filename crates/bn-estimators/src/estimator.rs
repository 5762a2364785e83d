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
/// filter whose covariance lost positive definiteness, say); the
/// deterministic observers and the LSTM never fail. A missing bearing
/// (non-finite) is not an error: the estimator predicts without correcting.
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
}
