//! Deghat's method over [`LANES`] trials in lock step, as a structure of
//! arrays, for bulk summaries (`bn-cli eval`, the wheel's `summarize`).
//!
//! The per-trial runner ([`run_episode`](crate::episode::run_episode))
//! does about 100 dependent floating-point operations per step; with two
//! hardware threads on one core it is bound by the instruction count, not
//! by latency. Here the world steps as [`EpisodeLanes`] (the episode loop
//! over a lane count: sensor, agents, errors, loss of track, targets) and
//! Deghat's estimator and controller run lane by lane between its
//! `measure` and `act`, in straight-line loops that the compiler
//! vectorises; each lane's target (its own random stream and trigonometry)
//! and input noise stay the scalar code. Every law comes from its one home
//! ([`position_step`], [`command_law`], `agent::integrate`,
//! `sensor::bearing_or_last`, `metrics::LaneAccumulator`).
//!
//! Every lane performs exactly the IEEE operations of the per-trial
//! runner, in the same order (no fused multiply-add, no reassociation),
//! so the summaries are bit-identical to [`Method::run_trial`]'s; the tests
//! check it on every target model, with noise, random starts and lost
//! trials.
//!
//! [`Method::run_trial`]: crate::Method::run_trial

#![allow(
    clippy::needless_range_loop,
    reason = "lane loops index several arrays in step, which is what vectorises"
)]

use alloc::vec::Vec;

use bn_control::deghat::command as command_law;
use bn_estimators::deghat::position_step;

use crate::episode::{EpisodeLanes, LaneCommands, LaneEstimates};
use crate::error::SimError;
use crate::method::Setup;
use crate::method::builtin::{DEGHAT, DeghatParams};
use crate::metrics::TrialSummary;
use crate::models::Models;
use crate::scenario::Scenario;

/// Trials per lock-step group.
pub const LANES: usize = 8;

/// Runs trials `indices` of `scenario` with [`Method::DEGHAT`](crate::Method::DEGHAT)
/// and returns their summaries, in order. The scenario must be valid; the
/// estimator's gain comes from `[estimators.deghat]`.
pub fn deghat_summaries(
    scenario: &Scenario,
    indices: &[usize],
) -> Result<Vec<TrialSummary>, SimError> {
    // Deghat's estimator computes `gain * dt` in f32 at every step.
    let gain_dt =
        DeghatParams::gain_dt(&Setup::for_estimator(scenario, &Models::default(), &DEGHAT))?;
    #[cfg(target_arch = "x86_64")]
    if let Some(out) = dispatch::deghat_summaries(scenario, gain_dt, indices) {
        return Ok(out);
    }
    Ok(deghat_summaries_portable(scenario, gain_dt, indices))
}

/// The lane loops compiled for wider vectors. Only plain IEEE operations
/// are enabled (no FMA), so every instruction set gives the same bits.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod dispatch {
    use super::{Scenario, TrialSummary, Vec};

    #[target_feature(enable = "avx2")]
    fn avx2(scenario: &Scenario, gain_dt: f32, indices: &[usize]) -> Vec<TrialSummary> {
        super::deghat_summaries_portable(scenario, gain_dt, indices)
    }

    #[target_feature(enable = "avx512f,avx2")]
    fn avx512(scenario: &Scenario, gain_dt: f32, indices: &[usize]) -> Vec<TrialSummary> {
        super::deghat_summaries_portable(scenario, gain_dt, indices)
    }

    /// `None` when the CPU has neither AVX2 nor AVX-512F.
    pub(super) fn deghat_summaries(
        scenario: &Scenario,
        gain_dt: f32,
        indices: &[usize],
    ) -> Option<Vec<TrialSummary>> {
        if std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx2") {
            // SAFETY: `avx512` needs AVX-512F and AVX2, just checked.
            Some(unsafe { avx512(scenario, gain_dt, indices) })
        } else if std::is_x86_feature_detected!("avx2") {
            // SAFETY: `avx2` needs AVX2, just checked.
            Some(unsafe { avx2(scenario, gain_dt, indices) })
        } else {
            None
        }
    }
}

/// [`deghat_summaries`] for any CPU (inlined into the dispatch variants).
#[inline(always)]
fn deghat_summaries_portable(
    scenario: &Scenario,
    gain_dt: f32,
    indices: &[usize],
) -> Vec<TrialSummary> {
    let mut out = Vec::with_capacity(indices.len());
    for chunk in indices.chunks(LANES) {
        let mut lanes = [0usize; LANES];
        for (i, lane) in lanes.iter_mut().enumerate() {
            // Short groups repeat their last trial; the copies are dropped.
            *lane = chunk[i.min(chunk.len() - 1)];
        }
        let summaries = Group::new(scenario, gain_dt, &lanes).run();
        out.extend_from_slice(&summaries[..chunk.len()]);
    }
    out
}

type F32s = [f32; LANES];

/// One group of lanes: the world ([`EpisodeLanes`]) and Deghat's estimate.
struct Group<'s> {
    world: EpisodeLanes<'s, LANES>,
    // Deghat's `k dt` (f32).
    gain_dt: f32,
    // Deghat's estimate p̂_T (f32, the estimator).
    px: F32s,
    py: F32s,
}

impl<'s> Group<'s> {
    #[inline(always)]
    fn new(scenario: &'s Scenario, gain_dt: f32, lanes: &[usize; LANES]) -> Self {
        let p0 = scenario.initial_estimate();
        Self {
            world: EpisodeLanes::new(scenario, lanes),
            gain_dt,
            px: [p0.x; LANES],
            py: [p0.y; LANES],
        }
    }

    #[inline(always)]
    fn run(mut self) -> [TrialSummary; LANES] {
        let gains = self.world.scenario().gains();
        let g = self.gain_dt;
        let mut estimate = LaneEstimates::default();
        let mut command = LaneCommands::default();
        while !self.world.is_done() {
            let m = self.world.measure();
            // Deghat's update, its estimate and its controller (which sees
            // the true bearing in f32): each law from its one home.
            let mut failed = [false; LANES];
            for l in 0..LANES {
                let (prx, pry) = (self.px[l], self.py[l]);
                let (ox, oy, ax, ay) = (m.bearing_x[l], m.bearing_y[l], m.agent_x[l], m.agent_y[l]);
                // `Deghat::step` fails the step for a non-finite agent
                // position (a diverged trial); the per-trial loop counts it.
                failed[l] = !(ax.is_finite() && ay.is_finite());
                (self.px[l], self.py[l]) = position_step(prx, pry, ox, oy, ax, ay, g);
                // The estimate that applies at k: d̂ = p̂(k) − p_A.
                let (rx, ry) = (prx - ax, pry - ay);
                estimate.x[l] = rx;
                estimate.y[l] = ry;
                (command.x[l], command.y[l]) = command_law(
                    m.true_bearing_x[l] as f32,
                    m.true_bearing_y[l] as f32,
                    rx,
                    ry,
                    &gains,
                );
            }
            self.world.push_failures(&failed);
            self.world.act(&estimate, &command);
        }
        self.world.summaries()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Method;
    use crate::episode::trial_target;
    use crate::target::TargetLanes;

    fn per_trial(s: &Scenario, indices: &[usize]) -> Vec<TrialSummary> {
        indices
            .iter()
            .map(|&i| {
                Method::DEGHAT
                    .run_trial(s, &Models::default(), i, &mut ())
                    .unwrap()
            })
            .collect()
    }

    fn check(s: &Scenario, indices: &[usize]) {
        s.validate().unwrap();
        let batched = deghat_summaries(s, indices).unwrap();
        // The dispatched (vector) and portable builds give the same bits.
        assert_eq!(batched, deghat_summaries_portable(s, 12.0 * 0.02, indices));
        let single = per_trial(s, indices);
        assert_eq!(batched.len(), indices.len());
        for (k, (b, p)) in batched.iter().zip(&single).enumerate() {
            // Bit-identical, NaN included.
            let bits = |t: &TrialSummary| {
                [
                    t.control.whole,
                    t.control.last,
                    t.estimation.whole,
                    t.estimation.last,
                    t.mean_target_speed,
                ]
                .map(f64::to_bits)
            };
            assert_eq!(bits(b), bits(p), "{}: trial {}", s.name, indices[k]);
            assert_eq!((b.lost, b.lost_at_step), (p.lost, p.lost_at_step));
        }
    }

    fn preset(name: &str, trials: usize, steps: usize) -> Scenario {
        let mut s = Scenario::preset(name).unwrap();
        s.trials = trials;
        s.steps = steps;
        s
    }

    #[test]
    fn every_target_model_matches_the_per_trial_runner_bit_for_bit() {
        let all: Vec<usize> = (0..13).collect();
        for name in crate::scenario::PRESETS {
            check(&preset(name, 13, 400), &all);
        }
        // Any subset, in any order, with a short last group.
        check(
            &preset("nonholonomic", 40, 300),
            &[33, 2, 17, 5, 39, 0, 21, 8, 30],
        );
    }

    #[test]
    fn nonholonomic_lanes_take_the_structure_of_arrays() {
        let s = preset("nonholonomic", 8, 10);
        let each = core::array::from_fn(|i| trial_target(&s, i));
        assert!(matches!(
            TargetLanes::<LANES>::new(each),
            TargetLanes::Nonholonomic(_)
        ));
        let c = preset("circle", 8, 10);
        let each = core::array::from_fn(|i| trial_target(&c, i));
        assert!(matches!(
            TargetLanes::<LANES>::new(each),
            TargetLanes::Each(_)
        ));
    }

    #[test]
    fn noise_random_starts_and_lost_trials_match() {
        let mut noisy = preset("nonholonomic", 16, 300);
        noisy.noise.input_std = 0.2;
        check(&noisy, &(0..16).collect::<Vec<_>>());

        let mut polar = preset("circle", 10, 300);
        polar.initial.agent_polar = Some(crate::scenario::PolarStart {
            range: crate::param::Param::uniform(8.0, 25.0),
            angle: crate::param::Param::uniform(-3.0, 3.0),
        });
        check(&polar, &(0..10).collect::<Vec<_>>());

        // Deghat loses the fastest fast-target trials.
        let fast = preset("fast-constant-velocity", 15, 500);
        let summaries = deghat_summaries(&fast, &(0..15).collect::<Vec<_>>()).unwrap();
        assert!(summaries.iter().any(|t| t.lost), "no lost trial to compare");
        check(&fast, &(0..15).collect::<Vec<_>>());
    }
}
