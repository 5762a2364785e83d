//! The multi-target metrics of one agent in one trial: GOSPA between the
//! true targets and the agent's confirmed tracks, and the identity of the
//! designated target.
//!
//! * **GOSPA** (c, p from `[targets]`, α = 2; [`gospa`](crate::gospa)) at
//!   every step, averaged over the steps from `[targets] settle_s` on,
//!   with its localisation, missed and false parts. A single-target
//!   estimator counts as one track at its estimate.
//! * **Identity switches**: the designated estimate is labelled with the
//!   nearest true target within `c`, and keeps its label while it stays
//!   within `c/2` of that target (two targets passing close by are not a
//!   switch); a switch is a change from one target's label to another's.
//!   Target 0 is the designated target, so the steps labelled with
//!   another target are counted too.
//! * **Clearance** (the enclosing metric of issue 32): at every step from
//!   `settle_s` on, the smallest distance from the agent to any *true*
//!   target minus `d*` (`[control] d_star`), `min_i ‖p_A − p_i‖ − d*`;
//!   its mean, its smallest value and the fraction of those steps where it
//!   is negative. It is measured for every method; a law that encloses the
//!   group keeps it at or above 0, one that circles target 0 at `d*` sits
//!   near 0 with the other targets free to come closer.

use serde::{Deserialize, Serialize};

use crate::gospa::{GospaParams, gospa};
use crate::math::Vec2;

/// One agent's multi-target metrics over a trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TargetsSummary {
    /// Mean GOSPA over the steps from `settle_s` on (m).
    #[serde(with = "crate::metrics::non_finite_as_null")]
    pub gospa: f64,
    /// Its mean localisation part (the p-th root of the per-step mean of
    /// the part, m).
    #[serde(with = "crate::metrics::non_finite_as_null")]
    pub localisation: f64,
    /// Mean number of true targets without a track within `c` per step.
    #[serde(with = "crate::metrics::non_finite_as_null")]
    pub missed: f64,
    /// Mean number of tracks on no target per step.
    #[serde(with = "crate::metrics::non_finite_as_null")]
    pub false_tracks: f64,
    /// Changes of the designated estimate's target label.
    pub switches: u32,
    /// Steps at which the designated estimate was nearest another target
    /// than target 0 (within `c`).
    pub wrong_target_steps: u32,
    /// Mean over the steps from `settle_s` on of the clearance
    /// `min_i ‖p_A − p_i‖ − d*` to the true targets (m).
    #[serde(default = "nan", with = "crate::metrics::non_finite_as_null")]
    pub clearance: f64,
    /// The smallest clearance of those steps (m).
    #[serde(default = "nan", with = "crate::metrics::non_finite_as_null")]
    pub min_clearance: f64,
    /// The fraction of those steps whose clearance is negative (a target
    /// closer than `d*`).
    #[serde(default = "nan", with = "crate::metrics::non_finite_as_null")]
    pub clearance_violation: f64,
}

fn nan() -> f64 {
    f64::NAN
}

/// Accumulates [`TargetsSummary`] step by step.
#[derive(Debug, Clone)]
pub struct TargetsAccumulator {
    params: GospaParams,
    settle_step: usize,
    step: usize,
    sum: f64,
    localisation: f64,
    missed: f64,
    false_tracks: f64,
    counted: usize,
    label: Option<usize>,
    switches: u32,
    wrong: u32,
    d_star: f64,
    clearance: f64,
    min_clearance: f64,
    violations: usize,
    clearance_steps: usize,
}

impl TargetsAccumulator {
    /// With GOSPA parameters `params`, counting GOSPA from `settle_step`.
    pub fn new(params: GospaParams, settle_step: usize) -> Self {
        Self {
            params,
            settle_step,
            step: 0,
            sum: 0.0,
            localisation: 0.0,
            missed: 0.0,
            false_tracks: 0.0,
            counted: 0,
            label: None,
            switches: 0,
            wrong: 0,
            d_star: f64::NAN,
            clearance: 0.0,
            min_clearance: f64::INFINITY,
            violations: 0,
            clearance_steps: 0,
        }
    }

    /// The same, measuring the clearance against `d_star` (see
    /// [`push_at`](Self::push_at)).
    pub fn with_clearance(self, d_star: f64) -> Self {
        Self { d_star, ..self }
    }

    /// [`push`](Self::push), with the agent's position `agent` for the
    /// clearance `min_i ‖p_A − p_i‖ − d*` (counted from the settle step,
    /// once [`with_clearance`](Self::with_clearance) set `d*`).
    pub fn push_at(
        &mut self,
        agent: Vec2,
        truths: &[Vec2],
        tracks: &[Vec2],
        designated: Option<Vec2>,
    ) {
        if self.step >= self.settle_step && self.d_star.is_finite() {
            let nearest = truths
                .iter()
                .map(|t| (t - agent).norm())
                .fold(f64::INFINITY, f64::min);
            let c = nearest - self.d_star;
            if c.is_finite() {
                self.clearance += c;
                self.min_clearance = self.min_clearance.min(c);
                self.violations += usize::from(c < 0.0);
                self.clearance_steps += 1;
            }
        }
        self.push(truths, tracks, designated);
    }

    /// Adds one step: the true positions (target 0 first), the track
    /// positions and the designated estimate's position (if any).
    pub fn push(&mut self, truths: &[Vec2], tracks: &[Vec2], designated: Option<Vec2>) {
        let c = self.params.c;
        if self.step >= self.settle_step
            && let Ok(g) = gospa(truths, tracks, &self.params)
        {
            self.sum += g.distance;
            self.localisation += g.localisation;
            self.missed += g.missed_count as f64;
            self.false_tracks += g.false_count as f64;
            self.counted += 1;
        }
        if let Some(at) = designated.filter(|p| p.x.is_finite() && p.y.is_finite()) {
            let nearest = truths
                .iter()
                .enumerate()
                .map(|(i, t)| (i, (t - at).norm()))
                .filter(|&(_, d)| d < c)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(i, _)| i);
            // Hysteresis: the label stays while the estimate is within
            // c/2 of its target, so that two targets passing close by do
            // not count as a switch of an estimate that stays on its own.
            let keep = self
                .label
                .and_then(|l| truths.get(l))
                .is_some_and(|t| (t - at).norm() < 0.5 * c);
            if let (false, Some(i)) = (keep, nearest) {
                if self.label.is_some_and(|l| l != i) {
                    self.switches = self.switches.saturating_add(1);
                }
                self.label = Some(i);
            }
            if self.label.is_some_and(|l| l != 0) {
                self.wrong = self.wrong.saturating_add(1);
            }
        }
        self.step += 1;
    }

    /// The trial's summary.
    pub fn finish(&self) -> TargetsSummary {
        let n = self.counted as f64;
        let mean = |v: f64| if self.counted == 0 { f64::NAN } else { v / n };
        TargetsSummary {
            gospa: mean(self.sum),
            localisation: mean(self.localisation).powf(1.0 / self.params.p),
            missed: mean(self.missed),
            false_tracks: mean(self.false_tracks),
            switches: self.switches,
            wrong_target_steps: self.wrong,
            clearance: self.clearance_mean(self.clearance),
            min_clearance: if self.clearance_steps == 0 {
                f64::NAN
            } else {
                self.min_clearance
            },
            clearance_violation: self.clearance_mean(self.violations as f64),
        }
    }

    fn clearance_mean(&self, v: f64) -> f64 {
        if self.clearance_steps == 0 {
            f64::NAN
        } else {
            v / self.clearance_steps as f64
        }
    }
}

/// A team's summary: the mean over agents of each agent's means, the
/// switches and wrong steps summed, the smallest clearance of any agent.
pub fn team_targets(each: &[TargetsSummary]) -> Option<TargetsSummary> {
    if each.is_empty() {
        return None;
    }
    let n = each.len() as f64;
    let mean = |f: &dyn Fn(&TargetsSummary) -> f64| each.iter().map(f).sum::<f64>() / n;
    Some(TargetsSummary {
        gospa: mean(&|s| s.gospa),
        localisation: mean(&|s| s.localisation),
        missed: mean(&|s| s.missed),
        false_tracks: mean(&|s| s.false_tracks),
        switches: each.iter().map(|s| s.switches).fold(0, u32::saturating_add),
        wrong_target_steps: each
            .iter()
            .map(|s| s.wrong_target_steps)
            .fold(0, u32::saturating_add),
        clearance: mean(&|s| s.clearance),
        min_clearance: each
            .iter()
            .map(|s| s.min_clearance)
            .fold(f64::NAN, f64::min),
        clearance_violation: mean(&|s| s.clearance_violation),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn acc() -> TargetsAccumulator {
        TargetsAccumulator::new(GospaParams { c: 10.0, p: 2.0 }, 0)
    }

    #[test]
    fn crossing_targets_are_not_a_switch_but_following_another_is() {
        let mut a = acc();
        // The estimate stays on target 0 while target 1 passes through it.
        for k in 0..20 {
            let t1 = Vec2::new(-5.0 + 0.5 * k as f64, 0.0);
            let truths = [Vec2::zeros(), t1];
            let at = Vec2::new(0.1, 0.0);
            a.push(&truths, &[at], Some(at));
        }
        assert_eq!(a.finish().switches, 0);
        // Now it leaves target 0 with target 1.
        for k in 0..20 {
            let t1 = Vec2::new(0.5 * k as f64, 0.0);
            let truths = [Vec2::zeros(), t1];
            a.push(&truths, &[t1], Some(t1));
        }
        let s = a.finish();
        assert_eq!(s.switches, 1);
        assert!(s.wrong_target_steps > 0 && s.wrong_target_steps < 20);
    }

    #[test]
    fn clearance_is_the_nearest_true_target_less_d_star_from_the_settle_step() {
        let mut a =
            TargetsAccumulator::new(GospaParams { c: 10.0, p: 2.0 }, 1).with_clearance(10.0);
        let truths = [Vec2::new(12.0, 0.0), Vec2::new(0.0, 9.0)];
        // Step 0 is before the settle step: not counted.
        a.push_at(Vec2::new(0.0, 100.0), &truths, &[], None);
        // Nearest 9 m (clearance −1), then 12 m from target 0 and 11 m
        // from target 1 (clearance 1).
        a.push_at(Vec2::zeros(), &truths, &[], None);
        a.push_at(Vec2::new(0.0, -2.0), &truths, &[], None);
        let s = a.finish();
        assert!((s.clearance - 0.0).abs() < 1e-12, "{s:?}");
        assert!((s.min_clearance + 1.0).abs() < 1e-12);
        assert_eq!(s.clearance_violation, 0.5);
        // Without a d*, no clearance.
        assert!(acc().finish().clearance.is_nan());
    }

    #[test]
    fn gospa_is_averaged_from_the_settle_step() {
        let mut a = TargetsAccumulator::new(GospaParams { c: 10.0, p: 2.0 }, 2);
        let truths = [Vec2::zeros()];
        // Steps 0 and 1 (not counted): no track at all.
        a.push(&truths, &[], None);
        a.push(&truths, &[], None);
        // Steps 2 and 3: a track 3 m off, then 1 m off.
        a.push(&truths, &[Vec2::new(3.0, 0.0)], None);
        a.push(&truths, &[Vec2::new(1.0, 0.0)], None);
        let s = a.finish();
        assert!((s.gospa - 2.0).abs() < 1e-12, "{s:?}");
        assert!((s.localisation - 5.0f64.sqrt()).abs() < 1e-12);
        assert_eq!(s.missed, 0.0);
        assert_eq!(s.false_tracks, 0.0);
    }
}
