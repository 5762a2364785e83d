//! What a [`Tracker`](super::Tracker) is configured with.

use crate::error::{EstimatorError, check_dt};
use crate::math::{Real, Vec2, is_finite};

/// How a [`Tracker`](super::Tracker) associates a scan's bearings with its
/// tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Association {
    /// Global nearest neighbour: the one best assignment
    /// ([`gnn`](super::gnn)).
    #[default]
    Gnn,
    /// Joint probabilistic data association: every feasible assignment,
    /// weighed ([`jpda`](super::jpda)).
    Jpda,
}

/// The tracker's parameters: its filters' noise, the sensor model it
/// assumes (detection probability, clutter), the gate, the range bank that
/// starts a track, and M-of-N track management.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerParams {
    /// Control period (s).
    pub dt: Real,
    /// How bearings are associated with tracks.
    pub association: Association,
    /// Every track's acceleration density `q` (m²/s³), as
    /// [`FilterConfig::accel_psd`](crate::filter::FilterConfig::accel_psd).
    pub accel_psd: Real,
    /// Bearing noise the filters assume (rad).
    pub bearing_std: Real,
    /// The probability `P_D` that a target is detected in a scan, in
    /// `(0, 1]` (the cost of a missed detection uses `min(P_D, 0.999)`).
    pub detection_probability: Real,
    /// The mean number of false bearings per scan the tracker allows for
    /// (their density is this over 2π per radian); positive.
    pub clutter_rate: Real,
    /// The gate on a component's normalised innovation `ν²/S`: a bearing
    /// outside every component's gate cannot be assigned to the track.
    pub gate: Real,
    /// The nearest range the bank that starts a track covers (m).
    pub min_range: Real,
    /// The farthest range the bank covers (m).
    pub max_range: Real,
    /// Components in the bank, in `1..=`[`MAX_COMPONENTS`](super::MAX_COMPONENTS).
    pub components: usize,
    /// A new track's velocity spread (m/s, each axis).
    pub velocity_std: Real,
    /// A component whose weight falls below this is dropped.
    pub prune_weight: Real,
    /// M of M-of-N: a tentative track is confirmed once `confirm_hits` of
    /// its last `confirm_window` steps had a bearing.
    pub confirm_hits: u32,
    /// N of M-of-N (steps, at most 32).
    pub confirm_window: u32,
    /// A tentative track is deleted after this many steps in a row without
    /// a bearing.
    pub tentative_misses: u32,
    /// A confirmed track is deleted after this many steps in a row without
    /// a bearing.
    pub confirmed_misses: u32,
    /// A tentative track needs at least this log-likelihood ratio score to
    /// be confirmed, beside its M of N (a few well-predicted bearings; a
    /// track on clutter seldom gets there).
    pub confirm_score: Real,
    /// A track is deleted once its log-likelihood ratio score falls this
    /// far below its peak (positive; see
    /// [`Track::score`](super::Track::score)).
    pub score_drop: Real,
    /// Two tracks (one of them confirmed) whose states are within this
    /// squared Mahalanobis distance of each other are one target: one is
    /// deleted (13.28 is the 99 % point of χ² with 4 degrees of freedom).
    /// 0 turns merging off.
    pub merge_gate: Real,
    /// A track is deleted once the standard deviation of its position,
    /// `√tr P_pos`, exceeds this (m).
    pub max_position_std: Real,
    /// Where the designated target is believed to be at the start (the
    /// single-target estimators' prior `p̂_T(0)`): the track that best
    /// explains it is designated once confirmed.
    pub cue: Vec2,
    /// The cue's spread (m, each axis), positive.
    pub cue_std: Real,
}

impl TrackerParams {
    /// The defaults for period `dt` and cue `cue`.
    pub const fn new(dt: Real, cue: Vec2) -> Self {
        Self {
            dt,
            association: Association::Gnn,
            accel_psd: 2.0,
            bearing_std: 0.01,
            detection_probability: 0.9,
            clutter_rate: 1.0,
            gate: 16.0,
            min_range: 3.0,
            max_range: 120.0,
            components: 6,
            velocity_std: 3.0,
            prune_weight: 1e-3,
            confirm_hits: 3,
            confirm_window: 5,
            tentative_misses: 3,
            confirmed_misses: 50,
            confirm_score: 10.0,
            score_drop: 15.0,
            merge_gate: 13.28,
            max_position_std: 200.0,
            cue,
            cue_std: 5.0,
        }
    }

    /// The parameters if every one is in range, or an error naming the
    /// first that is not.
    pub fn validated(self) -> Result<Self, EstimatorError> {
        check_dt(self.dt)?;
        let bad = |name: &'static str, value: Real| Err(EstimatorError::BadGain { name, value });
        if !(self.accel_psd.is_finite() && self.accel_psd >= 0.0) {
            return bad("accel_psd", self.accel_psd);
        }
        let positive = [
            ("bearing_std", self.bearing_std),
            ("clutter_rate", self.clutter_rate),
            ("gate", self.gate),
            ("min_range", self.min_range),
            ("velocity_std", self.velocity_std),
            ("max_position_std", self.max_position_std),
            ("score_drop", self.score_drop),
            ("cue_std", self.cue_std),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return bad(name, value);
            }
        }
        let pd = self.detection_probability;
        if !(pd > 0.0 && pd <= 1.0) {
            return bad("detection_probability", pd);
        }
        if !(self.max_range.is_finite() && self.max_range > self.min_range) {
            return bad("max_range", self.max_range);
        }
        if !(1..=super::MAX_COMPONENTS).contains(&self.components) {
            return bad("components", self.components as Real);
        }
        if !(self.merge_gate.is_finite() && self.merge_gate >= 0.0) {
            return bad("merge_gate", self.merge_gate);
        }
        if !self.confirm_score.is_finite() {
            return bad("confirm_score", self.confirm_score);
        }
        if !(self.prune_weight >= 0.0 && self.prune_weight < 1.0) {
            return bad("prune_weight", self.prune_weight);
        }
        if !(1..=32).contains(&self.confirm_window) {
            return bad("confirm_window", self.confirm_window as Real);
        }
        if !(1..=self.confirm_window).contains(&self.confirm_hits) {
            return bad("confirm_hits", self.confirm_hits as Real);
        }
        if self.tentative_misses == 0 {
            return bad("tentative_misses", 0.0);
        }
        if self.confirmed_misses == 0 {
            return bad("confirmed_misses", 0.0);
        }
        if !is_finite(&self.cue) {
            return Err(EstimatorError::NonFiniteInitialState("cue"));
        }
        Ok(self)
    }
}
