//! The closed-loop episode runner: one trial of one method, in the step
//! order of spec §6.

use bn_control::{ControlInput, Controller};
use bn_estimators::{Estimate, Estimator, Observation};

use crate::agent::SingleIntegrator;
use crate::math::{Vec2, to_f32, to_f64};
use crate::metrics::{StepErrors, TrialAccumulator, TrialSummary};
use crate::rng::{CounterRng, Stream};
use crate::scenario::Scenario;
use crate::sensor::BearingSensor;
use crate::target::Target;

/// Everything that happened in one step, for recorders.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord {
    /// Step index `k`.
    pub step: u32,
    /// Simulated time `k dt` (s).
    pub time: f64,
    /// True target position `p_T(k)`.
    pub target_position: Vec2,
    /// True target velocity `v_T(k)`.
    pub target_velocity: Vec2,
    /// Agent position `p_A(k)`.
    pub agent_position: Vec2,
    /// The command `u(k)` applied over this step.
    pub command: Vec2,
    /// The true bearing `φ(k)` (what the controller sees).
    pub bearing: Vec2,
    /// The estimator's observation (noisy when the scenario adds noise).
    pub observation: Observation,
    /// The estimate that applies at step `k`.
    pub estimate: Estimate,
    /// The estimated target position `p̂_T(k) = p_A(k) + d̂(k)`.
    pub estimate_position: Vec2,
    /// The step's errors.
    pub errors: StepErrors,
}

/// Receives every step of an episode. `()` records nothing and costs nothing.
pub trait StepRecorder {
    /// Called once per step, in order.
    fn record(&mut self, step: &StepRecord);
}

impl StepRecorder for () {
    #[inline(always)]
    fn record(&mut self, _step: &StepRecord) {}
}

impl StepRecorder for Vec<StepRecord> {
    fn record(&mut self, step: &StepRecord) {
        self.push(*step);
    }
}

/// The target of trial `index`, built from the trial's own random stream.
/// Every method of a trial sees the same target trajectory.
pub fn trial_target(scenario: &Scenario, index: usize) -> Target {
    let [tx, ty] = scenario.initial.target_position;
    scenario.target.build(
        index,
        scenario.trials,
        Vec2::new(tx, ty),
        scenario.dt,
        CounterRng::new(scenario.seed, index as u64, Stream::Target),
    )
}

/// Runs trial `index` of `scenario` with one estimator and controller.
///
/// Per step `k` (spec §6): measure `φ(k)` from the true positions; form the
/// observation `O(k) = [φ(k), u(k−1)]` (noisy if asked); update the estimator,
/// which returns the estimate that applies at `k`; log the errors against
/// that estimate (for the classical observers it is the prior `p̂(k)`);
/// compute `u(k)`; step the agent; advance the target.
///
/// The estimator and controller should be freshly built (or reset).
pub fn run_episode<E, C, R>(
    scenario: &Scenario,
    index: usize,
    estimator: &mut E,
    controller: &mut C,
    recorder: &mut R,
) -> TrialSummary
where
    E: Estimator + ?Sized,
    C: Controller + ?Sized,
    R: StepRecorder + ?Sized,
{
    let dt = scenario.dt;
    let d_star = scenario.control.d_star;
    let [ax, ay] = scenario.initial.agent_position;
    let mut target = trial_target(scenario, index);
    let mut agent = SingleIntegrator::new(Vec2::new(ax, ay));
    let mut sensor = BearingSensor::new(
        scenario.noise.input_std,
        CounterRng::new(scenario.seed, index as u64, Stream::SensorNoise),
    );
    let mut acc = TrialAccumulator::new(
        scenario.steps,
        scenario.metric.last_steps,
        scenario.track_loss,
    );
    let mut last_bearing = Vec2::new(1.0, 0.0);

    for k in 0..scenario.steps {
        // (1) measure
        let p_t = target.position();
        let v_t = target.velocity();
        let d = p_t - agent.position;
        let range = d.norm();
        // Where agent and target coincide the bearing is undefined: keep the last one.
        let phi = if range > 1e-9 {
            d / range
        } else {
            last_bearing
        };
        last_bearing = phi;
        let observation = sensor.observe(&phi, &agent.last_velocity, &agent.position);
        // (3)-(4) estimate
        estimator.observe_truth(&Estimate {
            relative_position: to_f32(&d),
            target_velocity: to_f32(&v_t),
        });
        let estimate = estimator.update(&observation);
        // (2) errors of the estimate that applies at step k
        let estimate_position = agent.position + to_f64(&estimate.relative_position);
        let errors = StepErrors {
            control: (range - d_star).abs(),
            estimation: (p_t - estimate_position).norm(),
        };
        acc.push(&errors, range, v_t.norm());
        // (5)-(6) control
        let command = to_f64(&controller.control(&ControlInput {
            step: k as u32,
            bearing: to_f32(&phi),
            estimate,
        }));
        recorder.record(&StepRecord {
            step: k as u32,
            time: k as f64 * dt,
            target_position: p_t,
            target_velocity: v_t,
            agent_position: agent.position,
            command,
            bearing: phi,
            observation,
            estimate,
            estimate_position,
            errors,
        });
        // (7)-(8) move
        agent.step(command, dt);
        target.advance();
    }
    acc.finish()
}
