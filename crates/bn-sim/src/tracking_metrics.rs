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
        }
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
        }
    }
}

/// A team's summary: the mean over agents of each agent's means, the
/// switches and wrong steps summed.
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
