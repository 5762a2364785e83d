//! The trait every target estimator implements.

use crate::observation::{Estimate, Observation};

/// A recursive target estimator, stepped once per control period.
///
/// Implementations never allocate and never panic in [`update`](Self::update).
///
/// # Timing convention
/// `update` is called at step `k` with the observation of step `k` and
/// returns the estimate the controller uses at step `k`. For the classical
/// observers this follows the discretisation order of the code lineage
/// (spec §6): the returned position is the prior `p̂(k)` (before this step's
/// Euler update) and the returned velocity is the posterior `v̂(k+1)`.
pub trait Estimator {
    /// Consumes the observation of step `k` and returns the estimate that
    /// applies at step `k`.
    fn update(&mut self, observation: &Observation) -> Estimate;

    /// Returns the estimator to its initial state (as built).
    fn reset(&mut self);

    /// Simulation only: hands the true state of step `k` to the estimator,
    /// just before [`update`](Self::update). Real estimators ignore it (the
    /// default); [`Oracle`](crate::Oracle) returns it, to give error floors.
    #[inline]
    fn observe_truth(&mut self, _truth: &Estimate) {}
}
