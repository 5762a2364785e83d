//! Deghat's method over [`LANES`] trials in lock step, as a structure of
//! arrays, for bulk summaries (`bn-cli eval`, the wheel's `summarize`).
//!
//! The per-trial runner ([`run_episode`](crate::episode::run_episode))
//! does about 100 dependent floating-point operations per step; with two
//! hardware threads on one core it is bound by the instruction count, not
//! by latency. Here the sensor, Deghat's estimator and controller, the
//! agent and the error sums run lane by lane in straight-line loops that
//! the compiler vectorises, while each lane's target (its own random
//! stream and trigonometry) and input noise stay the scalar code.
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

use bn_control::deghat::command;
use bn_estimators::deghat::position_step;

use crate::agent::integrate;
use crate::episode::trial_target;
use crate::error::SimError;
use crate::math::Vec2;
use crate::method::Setup;
use crate::method::builtin::{DEGHAT, DeghatParams};
use crate::metrics::{LaneAccumulator, StepErrors, TrialSummary};
use crate::models::Models;
use crate::rng::{CounterRng, Stream};
use crate::scenario::Scenario;
use crate::sensor::{BearingSensor, bearing_or_last};
use crate::target::{Nonholonomic, NonholonomicLanes, Target};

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

type F64s = [f64; LANES];
type F32s = [f32; LANES];

/// One group of lanes.
struct Group<'s> {
    scenario: &'s Scenario,
    // Deghat's `k dt` (f32).
    gain_dt: f32,
    targets: Targets,
    sensors: Option<[BearingSensor; LANES]>,
    sums: LaneAccumulator<LANES>,
    // Agent position and last velocity (f64, the world).
    ax: F64s,
    ay: F64s,
    vx: F64s,
    vy: F64s,
    // The last valid bearing.
    bx: F64s,
    by: F64s,
    // Deghat's estimate p̂_T (f32, the estimator).
    px: F32s,
    py: F32s,
}

impl<'s> Group<'s> {
    #[inline(always)]
    fn new(scenario: &'s Scenario, gain_dt: f32, lanes: &[usize; LANES]) -> Self {
        let each = lanes.map(|i| trial_target(scenario, i));
        let mut ax = [0.0; LANES];
        let mut ay = [0.0; LANES];
        for l in 0..LANES {
            let start = scenario.initial.agent_start(
                scenario.seed,
                lanes[l],
                scenario.trials,
                each[l].position(),
            );
            ax[l] = start.x;
            ay[l] = start.y;
        }
        let sensors = (scenario.noise.input_std > 0.0).then(|| {
            lanes.map(|i| {
                BearingSensor::new(
                    scenario.noise.input_std,
                    CounterRng::new(scenario.seed, i as u64, Stream::SensorNoise),
                )
            })
        });
        let p0 = scenario.initial_estimate();
        Self {
            scenario,
            gain_dt,
            targets: Targets::new(each),
            sensors,
            sums: LaneAccumulator::new(
                scenario.steps,
                scenario.metric.last_steps,
                scenario.track_loss,
            ),
            ax,
            ay,
            vx: [0.0; LANES],
            vy: [0.0; LANES],
            bx: [1.0; LANES],
            by: [0.0; LANES],
            px: [p0.x; LANES],
            py: [p0.y; LANES],
        }
    }

    #[inline(always)]
    fn run(mut self) -> [TrialSummary; LANES] {
        let s = self.scenario;
        let dt = s.dt;
        let d_star = s.control.d_star;
        let gains = s.gains();
        let g = self.gain_dt;
        let mut tx = [0.0; LANES];
        let mut ty = [0.0; LANES];
        let mut tvx = [0.0; LANES];
        let mut tvy = [0.0; LANES];
        let mut range = [0.0; LANES];
        // The estimator's observation (f32): bearing and agent position.
        let mut ox = [0.0f32; LANES];
        let mut oy = [0.0f32; LANES];
        let mut oax = [0.0f32; LANES];
        let mut oay = [0.0f32; LANES];
        let mut control = [0.0; LANES];
        let mut estimation = [0.0; LANES];
        let mut speed = [0.0; LANES];
        self.targets.state(&mut tx, &mut ty, &mut tvx, &mut tvy);
        for _ in 0..s.steps {
            // (1) Measure φ(k); keep the last bearing where the range is 0.
            for l in 0..LANES {
                let (bx, by, r) = bearing_or_last(
                    tx[l] - self.ax[l],
                    ty[l] - self.ay[l],
                    self.bx[l],
                    self.by[l],
                );
                self.bx[l] = bx;
                self.by[l] = by;
                range[l] = r;
            }
            match &mut self.sensors {
                None => {
                    for l in 0..LANES {
                        ox[l] = self.bx[l] as f32;
                        oy[l] = self.by[l] as f32;
                        oax[l] = self.ax[l] as f32;
                        oay[l] = self.ay[l] as f32;
                    }
                }
                Some(sensors) => {
                    for l in 0..LANES {
                        let o = sensors[l].observe(
                            &Vec2::new(self.bx[l], self.by[l]),
                            &Vec2::new(self.vx[l], self.vy[l]),
                            &Vec2::new(self.ax[l], self.ay[l]),
                        );
                        ox[l] = o.bearing.x;
                        oy[l] = o.bearing.y;
                        oax[l] = o.agent_position.x;
                        oay[l] = o.agent_position.y;
                    }
                }
            }
            // Deghat's update, its estimate, the errors, the controller and
            // the agent: each law from its one home, lane by lane.
            for l in 0..LANES {
                let (prx, pry) = (self.px[l], self.py[l]);
                (self.px[l], self.py[l]) = position_step(prx, pry, ox[l], oy[l], oax[l], oay[l], g);
                // The estimate that applies at k: d̂ = p̂(k) − p_A.
                let rx = prx - oax[l];
                let ry = pry - oay[l];
                let errors = StepErrors::of(
                    range[l],
                    d_star,
                    tx[l] - (self.ax[l] + f64::from(rx)),
                    ty[l] - (self.ay[l] + f64::from(ry)),
                );
                control[l] = errors.control;
                estimation[l] = errors.estimation;
                speed[l] = (tvx[l] * tvx[l] + tvy[l] * tvy[l]).sqrt();
                // Deghat's controller sees the true bearing in f32.
                let (ux, uy) = command(self.bx[l] as f32, self.by[l] as f32, rx, ry, &gains);
                let (ux, uy) = (f64::from(ux), f64::from(uy));
                self.ax[l] = integrate(self.ax[l], ux, dt);
                self.ay[l] = integrate(self.ay[l], uy, dt);
                self.vx[l] = ux;
                self.vy[l] = uy;
            }
            self.sums.push(&control, &estimation, &range, &speed);
            self.targets.advance();
            self.targets.state(&mut tx, &mut ty, &mut tvx, &mut tvy);
        }
        self.sums.finish()
    }
}

/// The lanes' targets: nonholonomic ones as a structure of arrays, any
/// other model one by one.
#[allow(
    clippy::large_enum_variant,
    reason = "one per lane group, on the stack; boxing would add a load to every step"
)]
enum Targets {
    Nonholonomic(NonholonomicLanes<LANES>),
    Each([Target; LANES]),
}

impl Targets {
    fn new(each: [Target; LANES]) -> Self {
        let nonholonomic: Vec<&Nonholonomic> = each
            .iter()
            .filter_map(|t| match t {
                Target::Nonholonomic(n) => Some(n),
                _ => None,
            })
            .collect();
        // All lanes nonholonomic (a scenario has one target model).
        let soa = <[&Nonholonomic; LANES]>::try_from(nonholonomic)
            .ok()
            .and_then(NonholonomicLanes::new);
        match soa {
            Some(soa) => Self::Nonholonomic(soa),
            None => Self::Each(each),
        }
    }

    /// Positions and velocities at the current step.
    #[inline(always)]
    fn state(&self, tx: &mut F64s, ty: &mut F64s, tvx: &mut F64s, tvy: &mut F64s) {
        match self {
            Self::Nonholonomic(soa) => soa.state(tx, ty, tvx, tvy),
            Self::Each(targets) => {
                for l in 0..LANES {
                    let p = targets[l].position();
                    let v = targets[l].velocity();
                    tx[l] = p.x;
                    ty[l] = p.y;
                    tvx[l] = v.x;
                    tvy[l] = v.y;
                }
            }
        }
    }

    #[inline(always)]
    fn advance(&mut self) {
        match self {
            Self::Nonholonomic(soa) => soa.advance(),
            Self::Each(targets) => {
                for t in targets {
                    t.advance();
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Method;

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
        assert!(matches!(Targets::new(each), Targets::Nonholonomic(_)));
        let c = preset("circle", 8, 10);
        let each = core::array::from_fn(|i| trial_target(&c, i));
        assert!(matches!(Targets::new(each), Targets::Each(_)));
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
