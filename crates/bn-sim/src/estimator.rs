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

    /// The estimate from this step's unlabelled `scan` (scenarios with
    /// scans, [`Scenario::has_scans`](crate::Scenario::has_scans)). A
    /// tracker reads the scan; every single-target estimator reads target
    /// 0's labelled bearing in `m` instead (the default).
    #[inline]
    fn estimate_scan(
        &mut self,
        m: &Measurement,
        scan: &bn_estimators::tracker::Scan,
    ) -> Result<Estimate, EstimatorError> {
        let _ = scan;
        self.estimate(m)
    }

    /// Writes the estimator's confirmed tracks of this step into `out` and
    /// returns true (a tracker); false for a single-target estimator, whose
    /// one track is its estimate.
    #[inline]
    fn tracks(&self, out: &mut alloc::vec::Vec<TrackView>) -> bool {
        let _ = out;
        false
    }
}

/// One confirmed track as the metrics and recorders see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackView {
    /// The track's identity.
    pub id: u32,
    /// Its estimated target position `p̂_T` (world frame).
    pub position: Vec2,
    /// Its estimated target velocity.
    pub velocity: Vec2,
    /// The covariance of its position (m²), row-major `[xx, xy, yx, yy]`.
    pub position_covariance: [f64; 4],
    /// True for the designated track.
    pub designated: bool,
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
