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

impl StepErrors {
    /// The errors' only home: from the true range `‖d‖`, the orbit radius
    /// `d*` and the estimate's position error `p_T − p̂_T`.
    #[inline(always)]
    pub fn of(range: f64, d_star: f64, error_x: f64, error_y: f64) -> Self {
        Self {
            control: (range - d_star).abs(),
            estimation: (error_x * error_x + error_y * error_y).sqrt(),
        }
    }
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
    /// Whether the trial was lost (spec §5): the loss-of-track test fired
    /// (see [`TrackLossSpec::for_trial`]), or the range or an error became
    /// non-finite (a diverged loop).
    pub lost: bool,
    /// The step at which it was lost: where the test fired, or the first
    /// step with a non-finite range or error, whichever came first.
    pub lost_at_step: Option<u32>,
    /// Mean target speed `‖v_T‖` over the trial (m/s), for plots against
    /// `‖v_T‖ / k_t`.
    #[serde(with = "non_finite_as_null")]
    pub mean_target_speed: f64,
    /// Mean NEES over the steps whose estimate had a covariance (see
    /// [`nees`]); absent for estimators without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_nees: Option<f64>,
    /// Steps at which the estimator could not take its step (a filter's
    /// numerical failure): the loop then held its last good estimate.
    /// Absent (zero) for most trials.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub failed_steps: u32,
    /// How many times the estimator re-initialised its track (a filter's
    /// divergence recovery, `bn_estimators::filter::recovery`; over every
    /// agent of a team). Absent (zero) for most trials.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub reinitialisations: u32,
    /// A team's own metrics (teams of two or more; absent otherwise). The
    /// fields above are then the means over agents of each agent's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub team: Option<TeamSummary>,
    /// The stand-off metrics (scenarios with `[standoff]`; absent
    /// otherwise); for a team, the means over agents.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub standoff: Option<crate::standoff::StandoffSummary>,
    /// The multi-target metrics (scenarios with scans: several targets,
    /// missed detections or clutter; absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub targets: Option<crate::tracking_metrics::TargetsSummary>,
}

/// The metrics a team adds to a trial's summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TeamSummary {
    /// The team's size `N`.
    pub agents: u32,
    /// The RMS deviation of the angular gaps (about the true target; each
    /// agent's gap to the nearest agent counter-clockwise, in `(0°, 360°]`)
    /// from the spacing rule's target gaps (degrees), over every agent and the
    /// whole trial or its last `metric.last_steps` steps.
    pub spacing_deg: TrialMeans,
    /// The first time (s) the step's RMS gap deviation was below 1°;
    /// absent if it never was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spacing_reached_s: Option<f64>,
    /// The smallest distance between any two agents over the trial (m).
    #[serde(with = "non_finite_as_null")]
    pub min_distance: f64,
    /// (Step, pair)s closer than `team.min_separation`.
    pub separation_violations: u32,
    /// Commanded steps the separation rule changed (per pair and pass).
    pub separation_interventions: u32,
    /// How many agents lost track.
    pub lost_agents: u32,
}

/// The team's trial summary from each agent's (agent order) and the
/// team's own metrics: each error mean is the mean over agents, the trial
/// is lost when any agent is (at the first agent's loss), the NEES is the
/// mean of the agents' that have one, the failed steps add up.
pub fn team_summary(each: &[TrialSummary], team: TeamSummary) -> TrialSummary {
    let n = each.len().max(1) as f64;
    let mean = |f: &dyn Fn(&TrialSummary) -> f64| each.iter().map(f).sum::<f64>() / n;
    let nees: alloc::vec::Vec<f64> = each.iter().filter_map(|s| s.mean_nees).collect();
    let lost_agents = each.iter().filter(|s| s.lost).count() as u32;
    TrialSummary {
        control: TrialMeans {
            whole: mean(&|s| s.control.whole),
            last: mean(&|s| s.control.last),
        },
        estimation: TrialMeans {
            whole: mean(&|s| s.estimation.whole),
            last: mean(&|s| s.estimation.last),
        },
        lost: lost_agents > 0,
        lost_at_step: each.iter().filter_map(|s| s.lost_at_step).min(),
        mean_target_speed: each.first().map_or(f64::NAN, |s| s.mean_target_speed),
        mean_nees: (!nees.is_empty()).then(|| nees.iter().sum::<f64>() / nees.len() as f64),
        failed_steps: each
            .iter()
            .map(|s| s.failed_steps)
            .fold(0, u32::saturating_add),
        reinitialisations: each
            .iter()
            .map(|s| s.reinitialisations)
            .fold(0, u32::saturating_add),
        team: Some(TeamSummary {
            lost_agents,
            ..team
        }),
        standoff: {
            let each: alloc::vec::Vec<_> = each.iter().filter_map(|s| s.standoff).collect();
            crate::standoff::team_standoff(&each)
        },
        targets: {
            let each: alloc::vec::Vec<_> = each.iter().filter_map(|s| s.targets).collect();
            crate::tracking_metrics::team_targets(&each)
        },
    }
}

/// Accumulates a team's spacing and separation over a trial (the team's
/// part of the metrics; each agent's errors go to its own
/// [`TrialAccumulator`]).
#[derive(Debug, Clone)]
pub struct TeamAccumulator {
    agents: usize,
    step: usize,
    last_from: usize,
    dt: f64,
    squares: f64,
    squares_last: f64,
    reached_at: Option<usize>,
    min_distance: f64,
    violations: u32,
    interventions: u32,
}

impl TeamAccumulator {
    /// For a team of `agents` over `steps` steps of `dt`, with a last-N
    /// window of `last_steps`.
    pub fn new(agents: usize, steps: usize, last_steps: usize, dt: f64) -> Self {
        Self {
            agents,
            step: 0,
            last_from: steps.saturating_sub(last_steps),
            dt,
            squares: 0.0,
            squares_last: 0.0,
            reached_at: None,
            min_distance: f64::INFINITY,
            violations: 0,
            interventions: 0,
        }
    }

    /// Adds the next step: the agents' true positions (agent order), the
    /// true target position, the rule's target gaps (rad), the minimum
    /// separation and how many times the separation rule acted.
    pub fn push(
        &mut self,
        positions: &[crate::math::Vec2],
        target: &crate::math::Vec2,
        gaps: &[f64],
        min_separation: f64,
        interventions: u32,
    ) {
        let n = positions.len().min(self.agents);
        let tau = core::f64::consts::TAU;
        let angle = |p: &crate::math::Vec2| (p.y - target.y).atan2(p.x - target.x);
        let mut angles = [0.0; crate::team::MAX_AGENTS];
        for (t, p) in angles.iter_mut().zip(&positions[..n]) {
            *t = angle(p);
        }
        let mut squares = 0.0;
        for a in 0..n {
            // The gap to the nearest agent counter-clockwise.
            let own = angles[a];
            let gap = (0..n)
                .filter(|&b| b != a)
                .map(|b| (angles[b] - own).rem_euclid(tau))
                .filter(|&g| g > 0.0)
                .fold(tau, f64::min);
            let dev = gap - gaps[a];
            squares += dev.to_degrees() * dev.to_degrees();
        }
        self.squares += squares;
        if self.step >= self.last_from {
            self.squares_last += squares;
        }
        if self.reached_at.is_none() && (squares / n.max(1) as f64).sqrt() < 1.0 {
            self.reached_at = Some(self.step);
        }
        for a in 0..n {
            for b in a + 1..n {
                let d = (positions[a] - positions[b]).norm();
                self.min_distance = self.min_distance.min(d);
                self.violations += u32::from(d < min_separation);
            }
        }
        self.interventions = self.interventions.saturating_add(interventions);
        self.step += 1;
    }

    /// The team's metrics (its `lost_agents` are filled in by
    /// [`team_summary`]).
    pub fn finish(&self) -> TeamSummary {
        let n = self.agents.max(1) as f64;
        let steps = self.step.max(1) as f64;
        let last = self.step.saturating_sub(self.last_from).max(1) as f64;
        TeamSummary {
            agents: self.agents as u32,
            spacing_deg: TrialMeans {
                whole: (self.squares / (steps * n)).sqrt(),
                last: (self.squares_last / (last * n)).sqrt(),
            },
            spacing_reached_s: self.reached_at.map(|k| k as f64 * self.dt),
            min_distance: self.min_distance,
            separation_violations: self.violations,
            separation_interventions: self.interventions,
            lost_agents: 0,
        }
    }
}

fn is_zero(n: &u32) -> bool {
    *n == 0
}

/// The normalised estimation error squared of `estimate` against `truth`:
/// `eᵀ P⁻¹ e` with `e = [d̂ − d, v̂_T − v_T]` and `P` the estimate's
/// covariance, in `f64`. For a consistent filter its mean is 4 (the state's
/// dimension). `None` when the estimate has no covariance or `P` is not
/// positive definite.
///
/// ```
/// use bn_sim::metrics::nees;
/// use bn_estimators::{Covariance, Estimate, math::Vec2};
/// let truth = Estimate::new(Vec2::new(10.0, 0.0), Vec2::zeros());
/// let est = Estimate::new(Vec2::new(12.0, 0.0), Vec2::zeros())
///     .with_covariance(Covariance::identity() * 4.0);
/// assert_eq!(nees(&est, &truth), Some(1.0));
/// assert_eq!(nees(&truth, &truth), None);
/// ```
pub fn nees(estimate: &bn_estimators::Estimate, truth: &bn_estimators::Estimate) -> Option<f64> {
    let p = estimate.covariance?.cast::<f64>();
    let d = estimate.relative_position - truth.relative_position;
    let v = estimate.target_velocity - truth.target_velocity;
    let e = nalgebra::Vector4::new(
        f64::from(d.x),
        f64::from(d.y),
        f64::from(v.x),
        f64::from(v.y),
    );
    let chol = p.cholesky()?;
    let value = e.dot(&chol.solve(&e));
    value.is_finite().then_some(value)
}

/// The two-sided 95 % band of the average NEES of a consistent filter over
/// `runs` independent runs, for a state of `dof` components: the average
/// times `runs` is χ²-distributed with `dof · runs` degrees of freedom
/// (Bar-Shalom, Li, Kirubarajan 2001, §5.4.2). Quantiles by the
/// Wilson–Hilferty approximation (relative error below 1e-3 from 20
/// degrees of freedom on).
///
/// ```
/// let (lo, hi) = bn_sim::metrics::nees_band_95(4, 15);
/// assert!((lo - 2.70).abs() < 0.02 && (hi - 5.55).abs() < 0.02);
/// ```
pub fn nees_band_95(dof: usize, runs: usize) -> (f64, f64) {
    const Z: f64 = 1.959_963_984_540_054;
    let n = (dof * runs.max(1)) as f64;
    let quantile = |z: f64| {
        let c = 2.0 / (9.0 * n);
        n * (1.0 - c + z * c.sqrt()).powi(3)
    };
    let runs = runs.max(1) as f64;
    (quantile(-Z) / runs, quantile(Z) / runs)
}

/// Where an average NEES `mean` over `runs` runs (state of `dof`
/// components) lies against [`nees_band_95`]: the band and a verdict,
/// `"inside"`, `"below (conservative)"` or `"above (overconfident)"`.
///
/// ```
/// let ((lo, hi), verdict) = bn_sim::metrics::nees_verdict_95(4, 1000, 2.0);
/// assert!(lo < 4.0 && 4.0 < hi);
/// assert_eq!(verdict, "below (conservative)");
/// ```
pub fn nees_verdict_95(dof: usize, runs: usize, mean: f64) -> ((f64, f64), &'static str) {
    let (lo, hi) = nees_band_95(dof, runs);
    let verdict = if (lo..=hi).contains(&mean) {
        "inside"
    } else if mean < lo {
        "below (conservative)"
    } else {
        "above (overconfident)"
    };
    ((lo, hi), verdict)
}

/// Accumulates per-step errors into a [`TrialSummary`]: one trial, the
/// per-trial runner's view of [`LaneAccumulator`].
#[derive(Debug, Clone)]
pub struct TrialAccumulator {
    lane: LaneAccumulator<1>,
    nees_sum: f64,
    nees_steps: usize,
    failed_steps: u32,
    standoff: Option<crate::standoff::StandoffAccumulator>,
    targets: Option<crate::tracking_metrics::TargetsAccumulator>,
}

impl TrialAccumulator {
    /// For a trial of `steps` steps, with a last-N window of `last_steps`.
    pub fn new(steps: usize, last_steps: usize, loss: TrackLossSpec) -> Self {
        Self {
            lane: LaneAccumulator::new(steps, last_steps, loss),
            nees_sum: 0.0,
            nees_steps: 0,
            failed_steps: 0,
            standoff: None,
            targets: None,
        }
    }

    /// The same, accumulating the multi-target metrics too (see
    /// [`push_targets`](Self::push_targets)).
    pub fn with_targets(self, targets: crate::tracking_metrics::TargetsAccumulator) -> Self {
        Self {
            targets: Some(targets),
            ..self
        }
    }

    /// Adds the step's true target positions, the agent's track positions
    /// and its designated estimate to the multi-target metrics, if the
    /// trial has them.
    ///
    /// `agent` is the agent's position, for the clearance to the true
    /// targets.
    pub fn push_targets(
        &mut self,
        agent: crate::math::Vec2,
        truths: &[crate::math::Vec2],
        tracks: &[crate::math::Vec2],
        designated: Option<crate::math::Vec2>,
    ) {
        if let Some(t) = &mut self.targets {
            t.push_at(agent, truths, tracks, designated);
        }
    }

    /// The same, accumulating the stand-off metrics too (see
    /// [`push_standoff`](Self::push_standoff)).
    pub fn with_standoff(self, standoff: crate::standoff::StandoffAccumulator) -> Self {
        Self {
            standoff: Some(standoff),
            ..self
        }
    }

    /// Adds the step's true agent and target positions, target velocity
    /// and range to the stand-off metrics, if the trial has them.
    #[inline(always)]
    pub fn push_standoff(
        &mut self,
        agent: &crate::math::Vec2,
        target: &crate::math::Vec2,
        target_velocity: &crate::math::Vec2,
        range: f64,
    ) {
        if let Some(s) = &mut self.standoff {
            s.push(agent, target, target_velocity, range);
        }
    }

    /// Counts a step at which the estimator failed.
    #[inline]
    pub fn push_failure(&mut self) {
        self.failed_steps = self.failed_steps.saturating_add(1);
    }

    /// Adds the next step (steps must come in order from 0).
    #[inline]
    pub fn push(&mut self, errors: &StepErrors, range: f64, target_speed: f64) {
        self.lane.push(
            &[errors.control],
            &[errors.estimation],
            &[range],
            &[target_speed],
        );
    }

    /// Adds one step's NEES (for estimates with a covariance).
    #[inline]
    pub fn push_nees(&mut self, nees: f64) {
        self.nees_sum += nees;
        self.nees_steps += 1;
    }

    /// The trial's summary.
    pub fn finish(&self) -> TrialSummary {
        let [mut summary] = self.lane.finish();
        summary.mean_nees = (self.nees_steps > 0).then(|| self.nees_sum / self.nees_steps as f64);
        summary.failed_steps = self.failed_steps;
        summary.standoff = self.standoff.map(|s| s.finish());
        summary.targets = self.targets.as_ref().map(|t| t.finish());
        summary
    }
}

/// The error sums and the loss-of-track test of `N` trials stepped
/// together, the metrics' only home: [`TrialAccumulator`] is `N = 1`, the
/// lane runner `N = 8`. Every lane adds exactly what a single trial would,
/// in the same order, and the loss test is branch-free, so a lane loop
/// vectorises and gives the per-trial bits.
#[derive(Debug, Clone)]
pub struct LaneAccumulator<const N: usize> {
    step: u32,
    last_from: u32,
    loss: TrackLossSpec,
    control: [f64; N],
    estimation: [f64; N],
    control_last: [f64; N],
    estimation_last: [f64; N],
    speed: [f64; N],
    run: [u32; N],
    lost_at: [u32; N],
    failed: [u32; N],
}

/// `lost_at` of a lane that has not lost track.
const NOT_LOST: u32 = u32::MAX;

impl<const N: usize> LaneAccumulator<N> {
    /// For trials of `steps` steps, with a last-N window of `last_steps`,
    /// testing for loss of track with `loss` as a trial of `steps` steps
    /// runs it ([`TrackLossSpec::for_trial`]).
    pub fn new(steps: usize, last_steps: usize, loss: TrackLossSpec) -> Self {
        Self {
            step: 0,
            last_from: u32::try_from(steps.saturating_sub(last_steps)).unwrap_or(u32::MAX),
            loss: loss.for_trial(steps),
            control: [0.0; N],
            estimation: [0.0; N],
            control_last: [0.0; N],
            estimation_last: [0.0; N],
            speed: [0.0; N],
            run: [0; N],
            lost_at: [NOT_LOST; N],
            failed: [0; N],
        }
    }

    /// Counts a failed estimator step in every lane where `failed` is set
    /// (as [`TrialAccumulator::push_failure`] does for one trial).
    #[inline(always)]
    pub fn push_failures(&mut self, failed: &[bool; N]) {
        for (count, &f) in self.failed.iter_mut().zip(failed) {
            *count = count.saturating_add(u32::from(f));
        }
    }

    /// Adds the next step of every lane: its errors, the true range and the
    /// target speed.
    #[inline(always)]
    #[allow(
        clippy::needless_range_loop,
        reason = "lane loops index several arrays in step, which is what vectorises"
    )]
    pub fn push(
        &mut self,
        control: &[f64; N],
        estimation: &[f64; N],
        range: &[f64; N],
        speed: &[f64; N],
    ) {
        let k = self.step;
        for l in 0..N {
            self.control[l] += control[l];
            self.estimation[l] += estimation[l];
            self.speed[l] += speed[l];
        }
        // A non-finite range or error loses the trial at once, at any step
        // (spec §5); branch-free like the range test.
        for l in 0..N {
            let finite =
                range[l].is_finite() && control[l].is_finite() && estimation[l].is_finite();
            let fire = u32::from(!finite && self.lost_at[l] == NOT_LOST).wrapping_neg();
            self.lost_at[l] = (k & fire) | (self.lost_at[l] & !fire);
        }
        if k >= self.last_from {
            for l in 0..N {
                self.control_last[l] += control[l];
                self.estimation_last[l] += estimation[l];
            }
        }
        if k > self.loss.after_step {
            for l in 0..N {
                (self.run[l], self.lost_at[l]) =
                    track_loss_step(&self.loss, k, range[l], self.run[l], self.lost_at[l]);
            }
        }
        self.step += 1;
    }

    /// Every lane's summary.
    pub fn finish(&self) -> [TrialSummary; N] {
        let steps = self.step as usize;
        let n = steps.max(1) as f64;
        let n_last = steps.saturating_sub(self.last_from as usize).max(1) as f64;
        core::array::from_fn(|l| {
            let lost_at = (self.lost_at[l] != NOT_LOST).then_some(self.lost_at[l]);
            TrialSummary {
                control: TrialMeans {
                    whole: self.control[l] / n,
                    last: self.control_last[l] / n_last,
                },
                estimation: TrialMeans {
                    whole: self.estimation[l] / n,
                    last: self.estimation_last[l] / n_last,
                },
                lost: lost_at.is_some(),
                lost_at_step: lost_at,
                mean_target_speed: self.speed[l] / n,
                mean_nees: None,
                failed_steps: self.failed[l],
                reinitialisations: 0,
                team: None,
                standoff: None,
                targets: None,
            }
        })
    }
}

/// The loss-of-track test for one step `k > after_step`, its only home:
/// from the run of out-of-range steps and the step it was lost at
/// ([`NOT_LOST`] while tracked), the new pair. A trial is lost when the
/// true range exceeds `max_range` (or is NaN) for `consecutive_steps`
/// consecutive steps; once lost it stays lost. `spec` is the trial's own
/// test ([`TrackLossSpec::for_trial`]); a non-finite range or error has
/// already lost the trial in [`LaneAccumulator::push`].
#[inline(always)]
fn track_loss_step(spec: &TrackLossSpec, k: u32, range: f64, run: u32, lost_at: u32) -> (u32, u32) {
    let active = lost_at == NOT_LOST;
    let out = range.is_nan() || range > spec.max_range;
    let next = (run + 1) & u32::from(out).wrapping_neg();
    let keep = u32::from(active).wrapping_neg();
    let run = (next & keep) | (run & !keep);
    let lost = u32::from(active && out && next >= spec.consecutive_steps).wrapping_neg();
    (run, (k & lost) | (lost_at & !lost))
}

/// JSON has no NaN or infinity: such a value is written as `null` (as
/// `serde_json` does anyway) and `null` reads back as NaN, so a report with
/// an empty statistic or a diverged trial round-trips.
pub(crate) mod non_finite_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub(crate) fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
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
    /// The statistics of no values (NaN mean and spread, count 0).
    pub fn empty() -> Self {
        Self::of(core::iter::empty())
    }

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
        let mut acc = TrialAccumulator::new(200, 50, spec);
        let errors = StepErrors {
            control: 0.0,
            estimation: 0.0,
        };
        let mut push_range = |range: f64| acc.push(&errors, range, 0.0);
        for _ in 0..=100 {
            push_range(100.0);
        }
        for _ in 101..130 {
            push_range(41.0);
        }
        push_range(39.0);
        for _ in 131..161 {
            push_range(41.0);
        }
        let s = acc.finish();
        assert_eq!(
            s.lost_at_step,
            Some(160),
            "steps up to 100 never count, 29 are not enough"
        );
        // Once lost, a trial stays lost at that step (a NaN range loses it
        // at once: `non_finite_values_lose_the_trial_at_their_first_step`).
        let mut acc2 = TrialAccumulator::new(300, 50, spec);
        for k in 0..300 {
            let range = if k > 100 && k < 140 { 41.0 } else { 5.0 };
            acc2.push(&errors, range, 0.0);
        }
        assert_eq!(acc2.finish().lost_at_step, Some(130));
    }

    /// Pushes `steps` steps of `(control, estimation, range)` from `step`
    /// into a fresh default-spec accumulator and returns `lost_at_step`.
    fn lost_at(steps: usize, step: impl Fn(usize) -> (f64, f64, f64)) -> Option<u32> {
        let mut acc = TrialAccumulator::new(steps, 50, TrackLossSpec::default());
        for k in 0..steps {
            let (control, estimation, range) = step(k);
            acc.push(
                &StepErrors {
                    control,
                    estimation,
                },
                range,
                1.0,
            );
        }
        let s = acc.finish();
        assert_eq!(s.lost, s.lost_at_step.is_some());
        s.lost_at_step
    }

    #[test]
    fn non_finite_values_lose_the_trial_at_their_first_step() {
        // Within the grace period, and in a trial too short for the range
        // test: the old rule (30 steps out of range after step 100) kept
        // both.
        let nan_range = |k: usize| if k >= 5 { f64::NAN } else { 10.0 };
        assert_eq!(lost_at(120, |k| (0.0, 0.0, nan_range(k))), Some(5));
        assert_eq!(lost_at(1000, |k| (0.0, 0.0, nan_range(k))), Some(5));
        // An error alone (the range still finite), infinite or NaN, once.
        let spike = |k: usize, bad: f64| if k == 150 { bad } else { 1.0 };
        assert_eq!(
            lost_at(500, |k| (0.0, spike(k, f64::INFINITY), 10.0)),
            Some(150)
        );
        assert_eq!(lost_at(500, |k| (spike(k, f64::NAN), 0.0, 10.0)), Some(150));
        assert_eq!(lost_at(1, |_| (0.0, f64::NAN, 10.0)), Some(0));
        // The first non-finite step wins over a later range loss, and a
        // range loss stays where it fired.
        let out_then_nan = |k: usize| match k {
            0..=100 => 10.0,
            101..=200 => 50.0,
            _ => f64::NAN,
        };
        assert_eq!(lost_at(500, |k| (0.0, 0.0, out_then_nan(k))), Some(130));
        // Finite values never lose a trial in range.
        assert_eq!(lost_at(500, |_| (1e300, 1e300, 10.0)), None);
    }

    #[test]
    fn short_trials_run_the_loss_test_at_their_end() {
        let spec = TrackLossSpec::default();
        // Long enough for the test (131 > 100 + 30): unchanged, so are
        // the presets (>= 500 steps).
        for steps in [131, 500, 750, 1000] {
            assert_eq!(spec.for_trial(steps), spec, "{steps}");
        }
        let far_from =
            |from: usize| move |k: usize| (0.0, 0.0, if k >= from { 41.0 } else { 10.0 });
        // 131 steps: the test needs steps 101..=130, the last 30.
        assert_eq!(lost_at(131, far_from(101)), Some(130));
        assert_eq!(lost_at(131, far_from(102)), None);
        // 120 steps: the old test could never fire; now the last 30 steps
        // (90..=119) out of range lose it, at its last step.
        assert_eq!(lost_at(120, far_from(0)), Some(119));
        assert_eq!(lost_at(120, far_from(90)), Some(119));
        assert_eq!(lost_at(120, far_from(91)), None, "29 steps are not enough");
        let back_in = |k: usize| (0.0, 0.0, if k == 110 { 10.0 } else { 41.0 });
        assert_eq!(lost_at(120, back_in), None, "the steps must be consecutive");
        // 40 steps: the last 20 (half the trial); 2 steps: the last one.
        assert_eq!(lost_at(40, far_from(20)), Some(39));
        assert_eq!(lost_at(40, far_from(21)), None);
        assert_eq!(lost_at(2, far_from(1)), Some(1));
        // One step: no step after the first, so only a non-finite value.
        assert_eq!(lost_at(1, far_from(0)), None);
        // The lanes run the same test.
        let mut lanes = LaneAccumulator::<2>::new(120, 50, spec);
        for k in 0..120 {
            let r = if k >= 90 { 41.0 } else { 10.0 };
            lanes.push(&[0.0; 2], &[0.0; 2], &[r, 10.0], &[0.0; 2]);
        }
        let [a, b] = lanes.finish();
        assert_eq!((a.lost_at_step, b.lost_at_step), (Some(119), None));
    }

    #[test]
    fn lanes_match_single_trials() {
        let spec = TrackLossSpec::default();
        let mut lanes = LaneAccumulator::<3>::new(400, 100, spec);
        let mut single: [TrialAccumulator; 3] =
            core::array::from_fn(|_| TrialAccumulator::new(400, 100, spec));
        for k in 0..400 {
            let x = k as f64;
            let c = [x.sin().abs(), 0.1 * x, 1.0 / (1.0 + x)];
            let e = [x.cos().abs(), 0.2 * x, 3.0];
            let r = [
                45.0 * (x / 50.0).sin().abs(),
                10.0,
                if k % 7 == 0 { 50.0 } else { 41.0 },
            ];
            let v = [1.0, x, 2.0];
            lanes.push(&c, &e, &r, &v);
            for l in 0..3 {
                single[l].push(
                    &StepErrors {
                        control: c[l],
                        estimation: e[l],
                    },
                    r[l],
                    v[l],
                );
            }
        }
        let got = lanes.finish();
        for l in 0..3 {
            assert_eq!(got[l], single[l].finish(), "lane {l}");
        }
        assert!(got[2].lost && !got[1].lost);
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
