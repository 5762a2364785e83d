//! Evaluation of several methods over all trials of a scenario, and the
//! report's JSON shape.
//!
//! # JSON shape (`format_version` 2)
//!
//! Version 2 (methods as registry pairs): the scenario holds `estimators`
//! and `controllers` parameter tables instead of `deghat` and `sui`;
//! results may carry NEES. Version 1 files do not read back.
//!
//! ```text
//! {
//!   "format_version": 2,
//!   "scenario": { ...the full Scenario, every field... },
//!   "methods": ["deghat", "sui", "oracle+sui-t-pi"],   // names from the registry
//!   "average": "whole" | "last",          // the per-trial average the summary uses
//!   "sweep_label": "speed (m/s)" | null,
//!   "trials": [
//!     { "index": 0, "sweep_value": 1.0 | null,
//!       "results": [                         // one per method, in `methods` order
//!         { "control": {"whole": .., "last": ..},
//!           "estimation": {"whole": .., "last": ..},
//!           "lost": false, "lost_at_step": null, "mean_target_speed": ..,
//!           "mean_nees": ..  } ] } ],          // only for estimators with a covariance
//!   "summary": [                             // one per method, in `methods` order
//!     { "method": "deghat", "lost": 0, "lost_fraction": 0.0,
//!       "control": {"mean": .., "std": .., "count": ..},
//!       "estimation": {..},
//!       "control_common": {..},              // over trials that no method lost
//!       "estimation_common": {..},
//!       "nees": {..} } ],                    // only for estimators with a covariance
//!   "common_trials": 1000
//! }
//! ```
//! Means are in metres; `std` is the population standard deviation of the
//! per-trial averages. A value that is not finite (the statistics of an
//! empty set, a diverged trial) is written as `null` and reads back as NaN. The report holds no timings, so it is bit-identical
//! for any thread count.

use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::method::Method;
use crate::metrics::{Stats, TrialSummary};
use crate::models::Models;
use crate::runner::{check_request, summarize_checked};
use crate::scenario::{Average, Scenario};

/// Version of the report's JSON shape.
pub const FORMAT_VERSION: u32 = 2;

/// The results of one trial for every method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// Trial index.
    pub index: usize,
    /// Value of the swept parameter, if the scenario sweeps one.
    pub sweep_value: Option<f64>,
    /// One summary per method, in the report's method order.
    pub results: Vec<TrialSummary>,
}

impl TrialRecord {
    /// The record of trial `index` of `scenario` with `results` (one per
    /// method).
    pub fn new(scenario: &Scenario, index: usize, results: Vec<TrialSummary>) -> Self {
        Self {
            index,
            sweep_value: scenario.sweep_value(index),
            results,
        }
    }
}

/// Across-trial statistics of one method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodSummary {
    /// The method's name.
    pub method: Method,
    /// Trials this method lost.
    pub lost: usize,
    /// `lost / trials`.
    pub lost_fraction: f64,
    /// Control error over all trials.
    pub control: Stats,
    /// Estimation error over all trials.
    pub estimation: Stats,
    /// Control error over the trials that no method lost.
    pub control_common: Stats,
    /// Estimation error over the trials that no method lost.
    pub estimation_common: Stats,
    /// Mean NEES per trial, over the trials where the estimator reported a
    /// covariance (absent for estimators without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nees: Option<Stats>,
    /// Estimator steps that failed, over all trials (the loop held the last
    /// good estimate); absent when none did.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub failed_steps: u64,
    /// Track re-initialisations (divergence recovery) over all trials;
    /// absent when none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub reinitialisations: u64,
    /// Trials with at least one re-initialisation; absent when none.
    #[serde(default, skip_serializing_if = "is_zero_usize")]
    pub reinitialised_trials: usize,
    /// A team's spacing and separation over all trials (team scenarios
    /// only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub team: Option<TeamStats>,
    /// The stand-off metrics over all trials (scenarios with `[standoff]`
    /// only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub standoff: Option<StandoffStats>,
    /// The multi-target metrics over all trials (scenarios with scans
    /// only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub targets: Option<TargetsStats>,
}

/// Across-trial statistics of the multi-target metrics (see
/// [`TargetsSummary`](crate::tracking_metrics::TargetsSummary)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetsStats {
    /// Each trial's mean GOSPA from `settle_s` on (m).
    pub gospa: Stats,
    /// Each trial's localisation part (m).
    pub localisation: Stats,
    /// Each trial's mean missed targets per step.
    pub missed: Stats,
    /// Each trial's mean false tracks per step.
    pub false_tracks: Stats,
    /// Trials without an identity switch of the designated estimate.
    pub no_switch_trials: usize,
    /// Identity switches over all trials.
    pub switches: u64,
    /// Trials with a step at which the designated estimate was on another
    /// target than target 0.
    pub wrong_target_trials: usize,
    /// Each trial's mean clearance `min_i ‖p_A − p_i‖ − d*` to the true
    /// targets from `settle_s` on (m).
    #[serde(default = "Stats::empty")]
    pub clearance: Stats,
    /// Each trial's smallest clearance (m).
    #[serde(default = "Stats::empty")]
    pub min_clearance: Stats,
    /// Each trial's fraction of steps with a negative clearance.
    #[serde(default = "Stats::empty")]
    pub clearance_violation: Stats,
}

impl TargetsStats {
    /// The statistics of `each` (one per trial).
    pub fn of<'a>(
        each: impl Iterator<Item = &'a crate::tracking_metrics::TargetsSummary> + Clone,
    ) -> Self {
        Self {
            gospa: Stats::of(each.clone().map(|s| s.gospa)),
            localisation: Stats::of(each.clone().map(|s| s.localisation)),
            missed: Stats::of(each.clone().map(|s| s.missed)),
            false_tracks: Stats::of(each.clone().map(|s| s.false_tracks)),
            no_switch_trials: each.clone().filter(|s| s.switches == 0).count(),
            switches: each.clone().map(|s| u64::from(s.switches)).sum(),
            wrong_target_trials: each.clone().filter(|s| s.wrong_target_steps > 0).count(),
            clearance: Stats::of(each.clone().map(|s| s.clearance)),
            min_clearance: Stats::of(each.clone().map(|s| s.min_clearance)),
            clearance_violation: Stats::of(each.map(|s| s.clearance_violation)),
        }
    }
}

/// Across-trial statistics of the stand-off metrics (see
/// [`StandoffSummary`](crate::standoff::StandoffSummary)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StandoffStats {
    /// The fraction of steps inside the sector, per trial.
    pub sector_kept: Stats,
    /// The fraction of steps inside the sector over every trial's
    /// counted steps (pooled).
    #[serde(with = "crate::metrics::non_finite_as_null")]
    pub sector_kept_pooled: f64,
    /// Steps outside the sector, over all trials.
    pub sector_violations: u64,
    /// The RMS range error `|D − d*|` per trial (m).
    pub range_rms: Stats,
    /// Steps outside the range band, over all trials.
    pub band_violations: u64,
    /// The RMS relative-angle error per trial (degrees).
    pub angle_rms_deg: Stats,
}

impl StandoffStats {
    /// The statistics of `each` (one per trial).
    pub fn of<'a>(
        each: impl Iterator<Item = &'a crate::standoff::StandoffSummary> + Clone,
    ) -> Self {
        let violations: u64 = each.clone().map(|s| u64::from(s.sector_violations)).sum();
        let steps: u64 = each.clone().map(|s| u64::from(s.sector_steps)).sum();
        Self {
            sector_kept: Stats::of(each.clone().map(|s| s.sector_kept)),
            sector_kept_pooled: if steps == 0 {
                f64::NAN
            } else {
                1.0 - violations as f64 / steps as f64
            },
            sector_violations: violations,
            range_rms: Stats::of(each.clone().map(|s| s.range_rms)),
            band_violations: each.clone().map(|s| u64::from(s.band_violations)).sum(),
            angle_rms_deg: Stats::of(each.map(|s| s.angle_rms_deg)),
        }
    }
}

/// Across-trial statistics of a team's own metrics (see
/// [`TeamSummary`](crate::metrics::TeamSummary)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TeamStats {
    /// RMS gap deviation (degrees) over the last `metric.last_steps`.
    pub spacing_last_deg: Stats,
    /// RMS gap deviation (degrees) over the whole trial.
    pub spacing_whole_deg: Stats,
    /// Time to an RMS gap deviation below 1° (s), over the trials that
    /// reached it.
    pub spacing_reached_s: Stats,
    /// Trials that never reached 1°.
    pub spacing_never: usize,
    /// The smallest distance between two agents in any trial (m).
    #[serde(with = "crate::metrics::non_finite_as_null")]
    pub min_distance: f64,
    /// (Step, pair)s closer than `team.min_separation`, over all trials.
    pub separation_violations: u64,
    /// Commanded steps the separation rule changed, over all trials.
    pub separation_interventions: u64,
    /// Agents that lost track, over all trials.
    pub lost_agents: u64,
}

impl TeamStats {
    /// The statistics of `teams` (one per trial).
    pub fn of<'a>(teams: impl Iterator<Item = &'a crate::metrics::TeamSummary> + Clone) -> Self {
        Self {
            spacing_last_deg: Stats::of(teams.clone().map(|t| t.spacing_deg.last)),
            spacing_whole_deg: Stats::of(teams.clone().map(|t| t.spacing_deg.whole)),
            spacing_reached_s: Stats::of(teams.clone().filter_map(|t| t.spacing_reached_s)),
            spacing_never: teams
                .clone()
                .filter(|t| t.spacing_reached_s.is_none())
                .count(),
            min_distance: teams
                .clone()
                .map(|t| t.min_distance)
                .fold(f64::INFINITY, f64::min),
            separation_violations: teams
                .clone()
                .map(|t| u64::from(t.separation_violations))
                .sum(),
            separation_interventions: teams
                .clone()
                .map(|t| u64::from(t.separation_interventions))
                .sum(),
            lost_agents: teams.map(|t| u64::from(t.lost_agents)).sum(),
        }
    }
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

fn is_zero_usize(n: &usize) -> bool {
    *n == 0
}

/// Everything an evaluation produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// The scenario as run.
    pub scenario: Scenario,
    /// Methods, in column order.
    pub methods: Vec<Method>,
    /// The per-trial average used by `summary`.
    pub average: Average,
    /// Label of the swept parameter, if any.
    pub sweep_label: Option<String>,
    /// Per-trial results.
    pub trials: Vec<TrialRecord>,
    /// Per-method statistics.
    pub summary: Vec<MethodSummary>,
    /// Number of trials that no method lost.
    pub common_trials: usize,
}

/// The columns of [`EvalReport::to_csv`], in order.
pub const CSV_COLUMNS: [&str; 10] = [
    "trial",
    "sweep_value",
    "method",
    "control_whole",
    "control_last",
    "estimation_whole",
    "estimation_last",
    "lost",
    "lost_at_step",
    "mean_target_speed",
];

/// The columns a team's CSV adds after [`CSV_COLUMNS`]: the trial's
/// [`TeamSummary`](crate::metrics::TeamSummary) (spacing in degrees, the
/// time to reach 1° in seconds, the closest distance in metres).
pub const TEAM_CSV_COLUMNS: [&str; 8] = [
    "agents",
    "spacing_whole_deg",
    "spacing_last_deg",
    "spacing_reached_s",
    "min_distance",
    "separation_violations",
    "separation_interventions",
    "lost_agents",
];

/// The header of a CSV with or without [`TEAM_CSV_COLUMNS`].
fn csv_header(team: bool) -> String {
    let mut header = CSV_COLUMNS.join(",");
    if team {
        header.push(',');
        header.push_str(&TEAM_CSV_COLUMNS.join(","));
    }
    header
}

impl EvalReport {
    /// True when some trial's result has team metrics (a team of two or
    /// more agents).
    pub fn has_team(&self) -> bool {
        self.trials
            .iter()
            .any(|t| t.results.iter().any(|r| r.team.is_some()))
    }

    /// One CSV row per (trial, method) with the columns [`CSV_COLUMNS`]
    /// (a header first), and for a team [`TEAM_CSV_COLUMNS`] after them.
    /// Missing values (no sweep, not lost, 1° never reached) are empty; a
    /// non-finite mean is written as `NaN` or `inf`.
    pub fn to_csv(&self) -> Result<String, SimError> {
        self.csv(self.has_team())
    }

    /// [`to_csv`](Self::to_csv), with the team columns or not (empty where
    /// a row has no team).
    fn csv(&self, team: bool) -> Result<String, SimError> {
        use core::fmt::Write;
        let mut out = csv_header(team);
        out.push('\n');
        for trial in &self.trials {
            if trial.results.len() != self.methods.len() {
                return Err(crate::error::invalid(
                    "report.trials",
                    format!(
                        "trial {} has {} results for {} methods",
                        trial.index,
                        trial.results.len(),
                        self.methods.len()
                    ),
                ));
            }
            for (method, r) in self.methods.iter().zip(&trial.results) {
                let _ = writeln!(
                    out,
                    "{},{},{},{},{},{},{},{},{},{}",
                    trial.index,
                    trial.sweep_value.map(|v| v.to_string()).unwrap_or_default(),
                    method,
                    r.control.whole,
                    r.control.last,
                    r.estimation.whole,
                    r.estimation.last,
                    r.lost,
                    r.lost_at_step.map(|k| k.to_string()).unwrap_or_default(),
                    r.mean_target_speed,
                );
                if team {
                    out.pop();
                    match &r.team {
                        Some(t) => {
                            let _ = writeln!(
                                out,
                                ",{},{},{},{},{},{},{},{}",
                                t.agents,
                                t.spacing_deg.whole,
                                t.spacing_deg.last,
                                t.spacing_reached_s
                                    .map(|v| v.to_string())
                                    .unwrap_or_default(),
                                t.min_distance,
                                t.separation_violations,
                                t.separation_interventions,
                                t.lost_agents,
                            );
                        }
                        None => {
                            out.push_str(&",".repeat(TEAM_CSV_COLUMNS.len()));
                            out.push('\n');
                        }
                    }
                }
            }
        }
        Ok(out)
    }
}

/// Runs one trial for every method.
pub fn run_trial(
    scenario: &Scenario,
    methods: &[Method],
    models: &Models,
    index: usize,
) -> Result<TrialRecord, SimError> {
    let results = methods
        .iter()
        .map(|m| m.run_trial(scenario, models, index, &mut ()))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(TrialRecord::new(scenario, index, results))
}

/// The bytes [`evaluate`] holds for `trials` trials of `methods` methods:
/// the per-method summaries it runs, then the report's per-trial records
/// (`trials × (8 + size_of::<TrialRecord>() + 2 × methods ×
/// size_of::<TrialSummary>())`, the trial indices included). `None` when
/// that overflows `u64`. Check it with
/// [`check_output_bytes`](crate::limits::check_output_bytes) before a large
/// evaluation (`bn-cli eval --trials N`).
pub fn report_bytes(trials: usize, methods: usize) -> Option<u64> {
    let summaries = crate::limits::product(&[2, methods, core::mem::size_of::<TrialSummary>()])?;
    let per_trial = summaries
        .checked_add(core::mem::size_of::<TrialRecord>() as u64)?
        .checked_add(core::mem::size_of::<usize>() as u64)?;
    crate::limits::product(&[trials])?.checked_mul(per_trial)
}

/// Runs every trial of `scenario` for every method and summarises.
///
/// Trials run in parallel on the current rayon pool (feature `parallel`);
/// wrap the call in `ThreadPool::install` to choose the thread count. Each
/// trial depends only on `(seed, index)` and results are gathered in index
/// order, so the report is the same for any thread count.
///
/// Each method runs through [`summarize_trials`](crate::runner::summarize_trials), the runner the wheel
/// uses too: Deghat in lanes, the LSTM trial by trial or in lock step as
/// [`Models::effective_lockstep_batch`] says (see [`crate::runner`]).
///
/// `on_progress(n)` is called from worker threads as `n` more (trial, method)
/// runs finish; they add up to `trials × methods.len()`.
pub fn evaluate(
    scenario: &Scenario,
    methods: &[Method],
    models: &Models,
    on_progress: &(dyn Fn(usize) + Sync),
) -> Result<EvalReport, SimError> {
    scenario.validate()?;
    if methods.is_empty() {
        return Err(SimError::NoMethods);
    }
    let indices: Vec<usize> = (0..scenario.trials).collect();
    // Bad parameters or missing weights fail before any trial runs.
    for &method in methods {
        check_request(scenario, method, models, None, &indices[..0])?;
    }
    let per_method = methods
        .iter()
        .map(|&method| summarize_checked(scenario, method, models, None, &indices, on_progress))
        .collect::<Result<Vec<_>, _>>()?;
    let mut columns: Vec<_> = per_method.into_iter().map(Vec::into_iter).collect();
    let trials = indices
        .iter()
        .map(|&index| {
            let results = columns.iter_mut().filter_map(Iterator::next).collect();
            TrialRecord::new(scenario, index, results)
        })
        .collect();
    Ok(summarise(scenario.clone(), methods.to_vec(), trials))
}

impl EvalReport {
    /// Control and estimation error of method `method` (a column index)
    /// over the trials it did not lose: its error while it keeps the
    /// track, the companion of its loss rate (`count` 0 and NaN means when
    /// it lost every trial, or past the last column).
    pub fn tracked(&self, method: usize) -> (Stats, Stats) {
        let average = self.average;
        let kept = || {
            self.trials
                .iter()
                .filter_map(move |t| t.results.get(method))
                .filter(|r| !r.lost)
        };
        (
            Stats::of(kept().map(|r| r.control.get(average))),
            Stats::of(kept().map(|r| r.estimation.get(average))),
        )
    }
}

/// Everything a [`Grid`](crate::grid::Grid) evaluation produced: one
/// [`EvalReport`] per value of the stepped field, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridReport {
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// The stepped field and its values.
    pub grid: crate::grid::GridSpec,
    /// One report per value (each with its scenario as run).
    pub points: Vec<EvalReport>,
}

impl GridReport {
    /// [`EvalReport::to_csv`] of every point, one header, with a first
    /// column `grid_value` (the stepped field's value of the row).
    /// Team columns ([`TEAM_CSV_COLUMNS`]) come after them where any point
    /// is a team (empty for the points that are not).
    pub fn to_csv(&self) -> Result<String, SimError> {
        let team = self.points.iter().any(EvalReport::has_team);
        let mut out = format!("grid_value,{}\n", csv_header(team));
        for (value, point) in self.grid.values.iter().zip(&self.points) {
            let csv = point.csv(team)?;
            for row in csv.lines().skip(1) {
                out.push_str(&format!("{value},{row}\n"));
            }
        }
        Ok(out)
    }
}

/// Runs [`evaluate`] at every point of a grid, in order; `on_progress` as
/// there, adding up to `points × trials × methods.len()`.
pub fn evaluate_grid(
    grid: &crate::grid::Grid,
    methods: &[Method],
    models: &Models,
    on_progress: &(dyn Fn(usize) + Sync),
) -> Result<GridReport, SimError> {
    let points = grid.points()?;
    // Every point's parameters are checked before the first one runs.
    for scenario in &points {
        scenario.validate()?;
        for &method in methods {
            check_request(scenario, method, models, None, &[])?;
        }
    }
    let points = points
        .iter()
        .map(|scenario| evaluate(scenario, methods, models, on_progress))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(GridReport {
        format_version: FORMAT_VERSION,
        grid: grid.spec.clone(),
        points,
    })
}

/// Builds the report from per-trial records (in index order).
pub fn summarise(scenario: Scenario, methods: Vec<Method>, trials: Vec<TrialRecord>) -> EvalReport {
    let average = scenario.metric.average;
    let common: Vec<bool> = trials
        .iter()
        .map(|t| t.results.iter().all(|r| !r.lost))
        .collect();
    let summary = methods
        .iter()
        .enumerate()
        .map(|(m, &method)| {
            let results = || trials.iter().map(move |t| &t.results[m]);
            let common_results = || {
                trials
                    .iter()
                    .zip(&common)
                    .filter(|(_, c)| **c)
                    .map(move |(t, _)| &t.results[m])
            };
            let lost = results().filter(|r| r.lost).count();
            MethodSummary {
                method,
                lost,
                lost_fraction: lost as f64 / trials.len().max(1) as f64,
                control: Stats::of(results().map(|r| r.control.get(average))),
                estimation: Stats::of(results().map(|r| r.estimation.get(average))),
                control_common: Stats::of(common_results().map(|r| r.control.get(average))),
                estimation_common: Stats::of(common_results().map(|r| r.estimation.get(average))),
                nees: {
                    let with = || results().filter_map(|r| r.mean_nees);
                    with().next().is_some().then(|| Stats::of(with()))
                },
                failed_steps: results().map(|r| u64::from(r.failed_steps)).sum(),
                reinitialisations: results().map(|r| u64::from(r.reinitialisations)).sum(),
                reinitialised_trials: results().filter(|r| r.reinitialisations > 0).count(),
                team: {
                    let teams = || results().filter_map(|r| r.team.as_ref());
                    teams().next().is_some().then(|| TeamStats::of(teams()))
                },
                standoff: {
                    let each = || results().filter_map(|r| r.standoff.as_ref());
                    each().next().is_some().then(|| StandoffStats::of(each()))
                },
                targets: {
                    let each = || results().filter_map(|r| r.targets.as_ref());
                    each().next().is_some().then(|| TargetsStats::of(each()))
                },
            }
        })
        .collect();
    EvalReport {
        format_version: FORMAT_VERSION,
        sweep_label: scenario.sweep_label().map(str::to_string),
        scenario,
        methods,
        average,
        trials,
        summary,
        common_trials: common.iter().filter(|c| **c).count(),
    }
}
