//! Per-step errors, per-trial summaries, the loss-of-track test and
//! across-trial statistics (spec §5).

use serde::{Deserialize, Serialize};

use crate::scenario::{Average, TrackLossSpec};

/// The control error `| ‖d‖ − d* |` and the estimation error `‖p_T − p̂_T‖`
/// of one step, from the state before that step's update.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepErrors {
    /// Control error (m).
    pub control: f64,
    /// Estimation error (m).
    pub estimation: f64,
}

/// A per-trial average of one error, over the whole trial and over its last
/// N steps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrialMeans {
    /// Mean over all steps.
    #[serde(with = "non_finite_as_null")]
    pub whole: f64,
    /// Mean over the last `last_steps` steps.
    #[serde(with = "non_finite_as_null")]
    pub last: f64,
}

impl TrialMeans {
    /// The average selected by `average`.
    pub fn get(&self, average: Average) -> f64 {
        match average {
            Average::Whole => self.whole,
            Average::Last => self.last,
        }
    }
}

/// The summary of one trial for one method.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrialSummary {
    /// Control error means (m).
    pub control: TrialMeans,
    /// Estimation error means (m).
    pub estimation: TrialMeans,
    /// Whether the loss-of-track test fired.
    pub lost: bool,
    /// The step at which it fired.
    pub lost_at_step: Option<u32>,
    /// Mean target speed `‖v_T‖` over the trial (m/s), for plots against
    /// `‖v_T‖ / k_t`.
    #[serde(with = "non_finite_as_null")]
    pub mean_target_speed: f64,
}

/// Accumulates per-step errors into a [`TrialSummary`].
#[derive(Debug, Clone)]
pub struct TrialAccumulator {
    steps: usize,
    last_from: usize,
    sum: [f64; 2],
    sum_last: [f64; 2],
    sum_speed: f64,
    loss: TrackLossDetector,
}

impl TrialAccumulator {
    /// For a trial of `steps` steps, with a last-N window of `last_steps`.
    pub fn new(steps: usize, last_steps: usize, loss: TrackLossSpec) -> Self {
        Self {
            steps: 0,
            last_from: steps.saturating_sub(last_steps),
            sum: [0.0; 2],
            sum_last: [0.0; 2],
            sum_speed: 0.0,
            loss: TrackLossDetector::new(loss),
        }
    }

    /// Adds step `k` (steps must come in order from 0).
    #[inline]
    pub fn push(&mut self, errors: &StepErrors, range: f64, target_speed: f64) {
        let k = self.steps;
        self.sum[0] += errors.control;
        self.sum[1] += errors.estimation;
        if k >= self.last_from {
            self.sum_last[0] += errors.control;
            self.sum_last[1] += errors.estimation;
        }
        self.sum_speed += target_speed;
        self.loss.push(k as u32, range);
        self.steps += 1;
    }

    /// The trial's summary.
    pub fn finish(&self) -> TrialSummary {
        let n = self.steps.max(1) as f64;
        let n_last = self.steps.saturating_sub(self.last_from).max(1) as f64;
        TrialSummary {
            control: TrialMeans {
                whole: self.sum[0] / n,
                last: self.sum_last[0] / n_last,
            },
            estimation: TrialMeans {
                whole: self.sum[1] / n,
                last: self.sum_last[1] / n_last,
            },
            lost: self.loss.lost_at().is_some(),
            lost_at_step: self.loss.lost_at(),
            mean_target_speed: self.sum_speed / n,
        }
    }
}

/// The loss-of-track test: the true range exceeds `max_range` for
/// `consecutive_steps` consecutive steps `k > after_step`.
#[derive(Debug, Clone, Copy)]
pub struct TrackLossDetector {
    spec: TrackLossSpec,
    run: u32,
    lost_at: Option<u32>,
}

impl TrackLossDetector {
    /// A detector that has seen nothing yet.
    pub fn new(spec: TrackLossSpec) -> Self {
        Self {
            spec,
            run: 0,
            lost_at: None,
        }
    }

    /// Feeds the true range of step `k`.
    #[inline]
    pub fn push(&mut self, k: u32, range: f64) {
        if k <= self.spec.after_step || self.lost_at.is_some() {
            return;
        }
        // A non-finite range (a diverged loop) counts as out of range.
        if range.is_nan() || range > self.spec.max_range {
            self.run += 1;
            if self.run >= self.spec.consecutive_steps {
                self.lost_at = Some(k);
            }
        } else {
            self.run = 0;
        }
    }

    /// The step at which the trial was declared lost, if it was.
    pub fn lost_at(&self) -> Option<u32> {
        self.lost_at
    }
}

/// JSON has no NaN or infinity: such a value is written as `null` (as
/// `serde_json` does anyway) and `null` reads back as NaN, so a report with
/// an empty statistic or a diverged trial round-trips.
mod non_finite_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub(super) fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// Mean and population standard deviation of per-trial values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Mean (NaN when `count` is 0; `null` in JSON).
    #[serde(with = "non_finite_as_null")]
    pub mean: f64,
    /// Population standard deviation (NaN when `count` is 0; `null` in JSON).
    #[serde(with = "non_finite_as_null")]
    pub std: f64,
    /// Number of values.
    pub count: usize,
}

impl Stats {
    /// Statistics of `values`, summed in order (so the result is
    /// deterministic).
    pub fn of(values: impl IntoIterator<Item = f64> + Clone) -> Self {
        let (mut n, mut sum) = (0usize, 0.0);
        for v in values.clone() {
            n += 1;
            sum += v;
        }
        if n == 0 {
            return Self {
                mean: f64::NAN,
                std: f64::NAN,
                count: 0,
            };
        }
        let mean = sum / n as f64;
        let var = values
            .into_iter()
            .map(|v| (v - mean) * (v - mean))
            .sum::<f64>()
            / n as f64;
        Self {
            mean,
            std: var.sqrt(),
            count: n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_stats_and_diverged_trials_round_trip_through_json() {
        let empty = Stats::of(core::iter::empty());
        let text = serde_json::to_string(&empty).unwrap();
        assert_eq!(text, r#"{"mean":null,"std":null,"count":0}"#);
        let back: Stats = serde_json::from_str(&text).unwrap();
        assert!(back.mean.is_nan() && back.std.is_nan() && back.count == 0);
        let diverged = TrialMeans {
            whole: f64::INFINITY,
            last: 1.5,
        };
        let back: TrialMeans =
            serde_json::from_str(&serde_json::to_string(&diverged).unwrap()).unwrap();
        assert!(back.whole.is_nan());
        assert_eq!(back.last, 1.5);
    }

    #[test]
    fn loss_needs_consecutive_steps_after_the_grace_period() {
        let spec = TrackLossSpec::default();
        let mut d = TrackLossDetector::new(spec);
        for k in 0..=100 {
            d.push(k, 100.0);
        }
        assert_eq!(d.lost_at(), None, "steps up to 100 never count");
        for k in 101..130 {
            d.push(k, 41.0);
        }
        assert_eq!(d.lost_at(), None, "29 steps are not enough");
        d.push(130, 39.0);
        for k in 131..161 {
            d.push(k, 41.0);
        }
        assert_eq!(d.lost_at(), Some(160));
    }

    #[test]
    fn accumulator_windows() {
        let mut acc = TrialAccumulator::new(4, 2, TrackLossSpec::default());
        for (i, e) in [1.0, 2.0, 3.0, 5.0].into_iter().enumerate() {
            acc.push(
                &StepErrors {
                    control: e,
                    estimation: 2.0 * e,
                },
                10.0,
                i as f64,
            );
        }
        let s = acc.finish();
        assert_eq!(s.control.whole, 2.75);
        assert_eq!(s.control.last, 4.0);
        assert_eq!(s.estimation.last, 8.0);
        assert_eq!(s.mean_target_speed, 1.5);
        assert!(!s.lost);
    }

    #[test]
    fn stats_are_population_stats() {
        let s = Stats::of([1.0, 3.0]);
        assert_eq!((s.mean, s.std, s.count), (2.0, 1.0, 2));
        assert!(Stats::of(core::iter::empty::<f64>()).mean.is_nan());
    }
}
