//! The trait every circumnavigation controller implements.

use bn_estimators::Estimate;
use bn_estimators::math::Vec2;

use crate::team::OrbitGap;

/// What a controller sees at step `k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlInput {
    /// The step index `k` (time `k · dt`).
    pub step: u32,
    /// The measured unit bearing `φ(k)` from the agent to the target.
    pub bearing: Vec2,
    /// The estimate that applies at step `k` (see
    /// [`Estimator::step`](bn_estimators::Estimator::step)).
    pub estimate: Estimate,
}

/// A confirmed track as a controller sees it: where it is from the agent
/// and how fast it moves (scenarios with several targets, `docs/targets.md`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackInput {
    /// The track's position relative to the agent, `p̂_i − p_A` (m).
    pub relative_position: Vec2,
    /// The track's estimated velocity (m/s).
    pub velocity: Vec2,
}

/// A circumnavigation controller: bearing and estimate in, velocity out.
///
/// Implementations never allocate and never panic in
/// [`control`](Self::control).
pub trait Controller {
    /// Returns the velocity command `u(k)` for step `k`.
    fn control(&mut self, input: &ControlInput) -> Vec2;

    /// Returns `u(k)` for an agent of a team, which knows its gap to the
    /// agent ahead ([`OrbitGap`]). A law with a spacing rule (the exact
    /// orbit law's slots, Deghat's ring law) regulates the gap; the default
    /// ignores it and is [`control`](Self::control).
    #[inline]
    fn control_in_team(&mut self, input: &ControlInput, gap: &OrbitGap) -> Vec2 {
        let _ = gap;
        self.control(input)
    }

    /// Tells the controller the agent's confirmed tracks of this step (at
    /// most [`MAX_TRACKS`](bn_estimators::tracker::MAX_TRACKS)), before
    /// [`control`](Self::control) of the same step. Called only in
    /// scenarios with scans (several targets, missed detections or
    /// clutter); an estimator without tracks gives an empty slice. A law
    /// about one target ignores them (the default); the enclosing law
    /// ([`EncloseController`](crate::EncloseController)) circles their
    /// centroid.
    #[inline]
    fn observe_tracks(&mut self, tracks: &[TrackInput]) {
        let _ = tracks;
    }

    /// Returns the controller to its initial state (clears integrators).
    fn reset(&mut self);
}
