//! The registry's multi-target trackers
//! ([`Tracker`]) over range-parameterised
//! constant-velocity EKFs: `gnn-ekf` (global nearest neighbour) and
//! `jpda-ekf` (joint probabilistic data association).
//!
//! Their `[estimators.gnn-ekf]` and `[estimators.jpda-ekf]` tables:
//!
//! | field | default | meaning |
//! |---|---|---|
//! | `accel_psd` | 2 | each track's acceleration density (m²/s³) |
//! | `bearing_std` | the sensor's `bearing_std`, or 0.01 rad | bearing noise the filters assume |
//! | `detection_probability` | the sensor's | `P_D` in the association costs |
//! | `clutter_rate` | the sensor's, at least 0.1 | false bearings per scan the costs allow for |
//! | `gate` | 16 | gate on `ν²/S` per component |
//! | `min_range`, `max_range` | 3, 120 m | the range bank that starts a track |
//! | `components` | 6 | components in the bank (1..=8) |
//! | `velocity_std` | 3 m/s | a new track's velocity spread |
//! | `confirm_hits`, `confirm_window` | 3, 5 | M-of-N confirmation |
//! | `tentative_misses`, `confirmed_misses` | 3, 50 | steps without a bearing before deletion |
//! | `confirm_score` | 10 | the log-likelihood ratio score a tentative track needs to be confirmed |
//! | `score_drop` | 15 | a track whose log-likelihood ratio score falls this far below its peak is deleted |
//! | `max_position_std` | 200 m | a track spread wider is deleted |
//! | `merge_gate` | 13.28 | two tracks closer than this (squared Mahalanobis, position and velocity) are merged; 0: off |
//! | `cue_std` | 5 m | the spread of the cue `p̂_T(0)` that picks the designated track |

use bn_estimators::tracker::{Association, Tracker, TrackerParams};
use serde::{Deserialize, Serialize};

use super::built::BuiltEstimator;
use super::entry::{EstimatorEntry, Rgb, Setup};
use crate::error::SimError;
use crate::tracker::TrackerEstimator;

/// `[estimators.gnn-ekf]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerTable {
    /// See [`TrackerParams::accel_psd`].
    pub accel_psd: f64,
    /// See [`TrackerParams::bearing_std`]; `None`: the sensor's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bearing_std: Option<f64>,
    /// See [`TrackerParams::detection_probability`]; `None`: the sensor's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detection_probability: Option<f64>,
    /// See [`TrackerParams::clutter_rate`]; `None`: the sensor's, at least
    /// 0.1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clutter_rate: Option<f64>,
    /// See [`TrackerParams::gate`].
    pub gate: f64,
    /// See [`TrackerParams::min_range`].
    pub min_range: f64,
    /// See [`TrackerParams::max_range`].
    pub max_range: f64,
    /// See [`TrackerParams::components`].
    pub components: usize,
    /// See [`TrackerParams::velocity_std`].
    pub velocity_std: f64,
    /// See [`TrackerParams::confirm_hits`].
    pub confirm_hits: u32,
    /// See [`TrackerParams::confirm_window`].
    pub confirm_window: u32,
    /// See [`TrackerParams::tentative_misses`].
    pub tentative_misses: u32,
    /// See [`TrackerParams::confirmed_misses`].
    pub confirmed_misses: u32,
    /// See [`TrackerParams::max_position_std`].
    pub max_position_std: f64,
    /// See [`TrackerParams::confirm_score`].
    pub confirm_score: f64,
    /// See [`TrackerParams::score_drop`].
    pub score_drop: f64,
    /// See [`TrackerParams::cue_std`].
    pub cue_std: f64,
    /// See [`TrackerParams::merge_gate`].
    pub merge_gate: f64,
}

impl Default for TrackerTable {
    fn default() -> Self {
        let p = TrackerParams::new(0.02, bn_estimators::math::Vec2::zeros());
        Self {
            accel_psd: f64::from(p.accel_psd),
            bearing_std: None,
            detection_probability: None,
            clutter_rate: None,
            gate: f64::from(p.gate),
            min_range: f64::from(p.min_range),
            max_range: f64::from(p.max_range),
            components: p.components,
            velocity_std: f64::from(p.velocity_std),
            confirm_hits: p.confirm_hits,
            confirm_window: p.confirm_window,
            tentative_misses: p.tentative_misses,
            confirmed_misses: p.confirmed_misses,
            max_position_std: f64::from(p.max_position_std),
            confirm_score: f64::from(p.confirm_score),
            score_drop: f64::from(p.score_drop),
            cue_std: f64::from(p.cue_std),
            merge_gate: f64::from(p.merge_gate),
        }
    }
}

impl TrackerTable {
    /// The tracker's parameters for `setup`'s scenario, each field checked
    /// and named in errors (`estimators.gnn-ekf.gate`).
    pub fn params(&self, setup: &Setup<'_>) -> Result<TrackerParams, SimError> {
        let sensor = &setup.scenario.sensor;
        let bearing_std = self.bearing_std.unwrap_or(if sensor.bearing_std > 0.0 {
            sensor.bearing_std
        } else {
            f64::from(bn_estimators::filter::FilterConfig::DEFAULT_BEARING_STD)
        });
        let pd = self
            .detection_probability
            .unwrap_or(sensor.detection_probability);
        if !(pd > 0.0 && pd <= 1.0) {
            return Err(crate::error::invalid(
                alloc::format!("{}.detection_probability", setup.table_path()),
                alloc::format!("must be in (0, 1], got {pd}"),
            ));
        }
        let params = TrackerParams {
            dt: setup.dt(),
            association: Association::Gnn,
            accel_psd: setup.non_negative("accel_psd", self.accel_psd)?,
            bearing_std: setup.positive("bearing_std", bearing_std)?,
            detection_probability: pd as f32,
            clutter_rate: setup.positive(
                "clutter_rate",
                self.clutter_rate.unwrap_or(sensor.clutter_rate.max(0.1)),
            )?,
            gate: setup.positive("gate", self.gate)?,
            min_range: setup.positive("min_range", self.min_range)?,
            max_range: setup.positive("max_range", self.max_range)?,
            components: self.components,
            velocity_std: setup.positive("velocity_std", self.velocity_std)?,
            prune_weight: 1e-3,
            confirm_hits: self.confirm_hits,
            confirm_window: self.confirm_window,
            tentative_misses: self.tentative_misses,
            confirmed_misses: self.confirmed_misses,
            max_position_std: setup.positive("max_position_std", self.max_position_std)?,
            confirm_score: self.confirm_score as f32,
            score_drop: setup.positive("score_drop", self.score_drop)?,
            merge_gate: setup.non_negative("merge_gate", self.merge_gate)?,
            cue: setup.initial_estimate(),
            cue_std: setup.positive("cue_std", self.cue_std)?,
        };
        params.validated().map_err(|e| {
            let field = match e {
                bn_estimators::EstimatorError::BadGain { name, .. } => name,
                _ => "cue",
            };
            crate::error::invalid(
                alloc::format!("{}.{field}", setup.table_path()),
                alloc::string::ToString::to_string(&e),
            )
        })
    }
}

/// The tracker of `setup`'s table with `association`.
fn build_tracker<'a>(
    setup: &Setup<'a>,
    association: Association,
) -> Result<BuiltEstimator<'a>, SimError> {
    let t: TrackerTable = setup.documented_params()?;
    let params = TrackerParams {
        association,
        ..t.params(setup)?
    };
    let tracker = Tracker::new(params)?;
    Ok(BuiltEstimator::Tracker(alloc::boxed::Box::new(
        TrackerEstimator(tracker),
    )))
}

fn build_gnn_ekf<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    build_tracker(setup, Association::Gnn)
}

fn build_jpda_ekf<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
    build_tracker(setup, Association::Jpda)
}

/// Global nearest neighbour multi-target tracking.
pub static GNN_EKF: EstimatorEntry = EstimatorEntry {
    name: "gnn-ekf",
    label: "GNN tracker (RP-EKF)",
    about: "multi-target tracker: global nearest neighbour, range-parameterised CV EKFs, M-of-N",
    colour: Rgb(170, 90, 20),
    needs_weights: false,
    controller: "exact-orbit",
    build: build_gnn_ekf,
};

/// Joint probabilistic data association multi-target tracking.
pub static JPDA_EKF: EstimatorEntry = EstimatorEntry {
    name: "jpda-ekf",
    label: "JPDA tracker (RP-EKF)",
    about: "multi-target tracker: JPDA, range-parameterised CV EKFs, M-of-N",
    colour: Rgb(120, 60, 160),
    needs_weights: false,
    controller: "exact-orbit",
    build: build_jpda_ekf,
};
