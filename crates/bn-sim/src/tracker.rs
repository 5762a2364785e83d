//! The multi-target tracker in the closed loop: an agent's own tracker on
//! its scans (`alone`), or one tracker fed every agent's scan (`central`).
//!
//! Both return the designated track's estimate
//! ([`Tracker`]), which any controller
//! circles, and report the confirmed tracks for the multi-target metrics
//! ([`tracking_metrics`](crate::tracking_metrics)). In a scenario without
//! scans the tracker sees the single target's bearing as a scan of one.

use alloc::vec::Vec;

use bn_estimators::tracker::{Scan, TrackStatus, Tracker};
use bn_estimators::{Estimate, Estimator, EstimatorError};

use crate::estimator::{Measurement, TrackView, TrialEstimator};
use crate::fusion::TeamEstimator;
use crate::math::to_f64;
use crate::network::Network;

/// One agent's tracker on its own scans.
#[derive(Debug, Clone)]
pub struct TrackerEstimator(pub Tracker);

impl TrialEstimator for TrackerEstimator {
    fn estimate(&mut self, m: &Measurement) -> Result<Estimate, EstimatorError> {
        self.0.step(&m.observation)
    }

    fn estimate_scan(&mut self, m: &Measurement, scan: &Scan) -> Result<Estimate, EstimatorError> {
        self.0
            .step_scans(core::slice::from_ref(scan), &m.observation.agent_position)
    }

    fn tracks(&self, out: &mut Vec<TrackView>) -> bool {
        views(&self.0, out);
        true
    }
}

/// Writes `tracker`'s confirmed tracks into `out`.
pub fn views(tracker: &Tracker, out: &mut Vec<TrackView>) {
    out.clear();
    let designated = tracker.designated_id();
    for t in tracker
        .tracks()
        .iter()
        .filter(|t| t.status() == TrackStatus::Confirmed)
    {
        let (x, p) = t.state();
        out.push(TrackView {
            id: t.id(),
            position: to_f64(&bn_estimators::math::Vec2::new(x[0], x[1])),
            velocity: to_f64(&bn_estimators::math::Vec2::new(x[2], x[3])),
            position_covariance: [
                f64::from(p[(0, 0)]),
                f64::from(p[(0, 1)]),
                f64::from(p[(1, 0)]),
                f64::from(p[(1, 1)]),
            ],
            designated: designated == Some(t.id()),
        });
    }
}

/// The `central` rule for a tracker: one tracker fed every agent's scan of
/// each step, in agent order (the bound for a perfect network); every
/// agent acts on the one designated track, seen from where it is.
#[derive(Debug, Clone)]
pub struct CentralTracker(pub Tracker);

impl TeamEstimator for CentralTracker {
    fn estimate_one(&mut self, m: &Measurement) -> Result<Estimate, EstimatorError> {
        self.0.step(&m.observation)
    }

    fn estimate_team(
        &mut self,
        ms: &[Measurement],
        _network: Option<&Network>,
        _k: usize,
        out: &mut [Result<Estimate, EstimatorError>],
    ) {
        let mut scans =
            [Scan::new(Default::default(), Default::default()); crate::team::MAX_AGENTS];
        for (s, m) in scans.iter_mut().zip(ms) {
            *s = Scan::of_observation(&m.observation);
        }
        self.central(ms, &scans[..ms.len()], out);
    }

    fn estimate_scans(
        &mut self,
        ms: &[Measurement],
        scans: &[Scan],
        _network: Option<&Network>,
        _k: usize,
        out: &mut [Result<Estimate, EstimatorError>],
    ) {
        self.central(ms, scans, out);
    }

    fn tracks(&self, _agent: usize, out: &mut Vec<TrackView>) -> bool {
        views(&self.0, out);
        true
    }
}

impl CentralTracker {
    fn central(
        &mut self,
        ms: &[Measurement],
        scans: &[Scan],
        out: &mut [Result<Estimate, EstimatorError>],
    ) {
        let own = ms[0].observation.agent_position;
        let first = self.0.step_scans(scans, &own);
        for (a, (o, m)) in out.iter_mut().zip(ms).enumerate() {
            let at = m.observation.agent_position;
            *o = match (&first, a) {
                (Err(e), 0) => Err(*e),
                _ if !bn_estimators::math::is_finite(&at) => {
                    Err(EstimatorError::NonFiniteObservation("agent position"))
                }
                _ => Ok(self.0.estimate_from(&at)),
            };
        }
    }
}
