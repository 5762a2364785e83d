//! The closed-loop episode runner: one trial of one method, in the step
//! order of spec §6.

use bn_control::{ControlInput, Controller};
use bn_estimators::{Estimate, Observation};

use crate::agent::SingleIntegrator;
use crate::error::SimError;
pub use crate::estimator::Measurement;
use crate::estimator::TrialEstimator;
pub use crate::fusion::{One, TeamControllers, TeamEstimator};
use crate::math::{Vec2, to_f32, to_f64};
use crate::metrics::{StepErrors, TeamAccumulator, TrialAccumulator, TrialSummary};
use crate::network::{Message, Network};
use crate::rng::{CounterRng, Stream};
use crate::scenario::Scenario;
use crate::sensor::{BearingSensor, SensorFaults, bearing_or_last};
use crate::target::Target;
use crate::team::MAX_AGENTS;
use alloc::vec::Vec;
use bn_control::OrbitGap;
use bn_estimators::tracker::MAX_TRACKS;

/// Everything that happened in one step, for recorders.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord {
    /// Step index `k`.
    pub step: u32,
    /// The agent (0 for the single agent; `0..N` in a team, recorded in
    /// agent order at each step).
    pub agent: u32,
    /// Simulated time `k dt` (s).
    pub time: f64,
    /// True target position `p_T(k)`.
    pub target_position: Vec2,
    /// True target velocity `v_T(k)`.
    pub target_velocity: Vec2,
    /// This agent's position `p_A(k)`.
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
    /// True when the controller acted on the ground truth instead of
    /// `estimate` (the training schedule's mixing, [`run_episode_mixed`]).
    pub truth_used: bool,
}

/// One agent's scan of one step and what its tracker made of it, for
/// recorders of scenarios with scans ([`Scenario::has_scans`]).
#[derive(Debug, Clone, Copy)]
pub struct ScanRecord<'a> {
    /// Step index `k`.
    pub step: u32,
    /// The agent whose scan it is.
    pub agent: u32,
    /// The scan, as the estimator received it (unlabelled, shuffled).
    pub scan: &'a bn_estimators::tracker::Scan,
    /// Where each of the scan's bearings came from, in its order: the
    /// target's index, or [`CLUTTER`](crate::scan::CLUTTER). Truth the
    /// estimator never sees.
    pub origins: &'a [i8],
    /// The agent's estimator's confirmed tracks after this step, or `None`
    /// for a single-target estimator (whose one track is its estimate).
    pub tracks: Option<&'a [crate::estimator::TrackView]>,
    /// The true position of every target at step `k`, target 0 first.
    pub targets: &'a [Vec2],
}

/// Receives every step of an episode. `()` records nothing and costs nothing.
pub trait StepRecorder {
    /// Called once per step, in order.
    fn record(&mut self, step: &StepRecord);

    /// In a scenario with scans, called once per agent per step, in agent
    /// order, after the step's estimates and before its
    /// [`record`](Self::record) calls. Ignored by default.
    #[inline(always)]
    fn record_scan(&mut self, _scan: &ScanRecord<'_>) {}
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

/// One agent's part of a trial's world: the agent, its sensor and its
/// metrics.
#[derive(Debug, Clone)]
struct Member {
    agent: SingleIntegrator,
    sensor: BearingSensor,
    acc: TrialAccumulator,
    last_bearing: Vec2,
    faults: Option<SensorFaults>,
    /// The last bearing the sensor reported (what the controller holds
    /// through a dropout); at first the direction to `p̂_T(0)`.
    held_bearing: Vec2,
    /// The scan sensor (several targets, missed detections or clutter).
    scanner: Option<crate::scan::ScanSensor>,
}

impl Member {
    /// Agent `a` of trial `index`, starting at `start`, on its own streams
    /// (agent 0's are the single agent's).
    fn new(scenario: &Scenario, index: usize, a: usize, start: Vec2) -> Self {
        Self {
            agent: SingleIntegrator::new(start),
            sensor: BearingSensor::new(
                scenario.noise.input_std,
                CounterRng::for_agent(scenario.seed, index as u64, Stream::SensorNoise, a),
            ),
            acc: {
                let acc = TrialAccumulator::new(
                    scenario.steps,
                    scenario.metric.last_steps,
                    scenario.track_loss,
                );
                let acc = match &scenario.standoff {
                    None => acc,
                    Some(s) => acc.with_standoff(crate::standoff::StandoffAccumulator::new(
                        s,
                        scenario.control.d_star,
                        scenario.dt,
                    )),
                };
                if scenario.has_scans() {
                    acc.with_targets(
                        crate::tracking_metrics::TargetsAccumulator::new(
                            crate::gospa::GospaParams {
                                c: scenario.targets.gospa_c,
                                p: scenario.targets.gospa_p,
                            },
                            scenario.targets.settle_step(scenario.dt),
                        )
                        .with_clearance(scenario.control.d_star),
                    )
                } else {
                    acc
                }
            },
            last_bearing: Vec2::new(1.0, 0.0),
            faults: SensorFaults::of_agent(scenario, index, a),
            scanner: crate::scan::ScanSensor::of_agent(scenario, index, a),
            held_bearing: {
                let e = crate::math::to_f64(&scenario.initial_estimate()) - start;
                let n = e.norm();
                if n > 0.0 && n.is_finite() {
                    e / n
                } else {
                    Vec2::new(1.0, 0.0)
                }
            },
        }
    }
}

/// A team's part of a trial's world (teams of two or more): the network,
/// the spacing rule's target gaps and the team's metrics.
#[derive(Debug, Clone)]
struct TeamWorld {
    network: Network,
    gaps: Vec<f64>,
    min_separation: f64,
    acc: TeamAccumulator,
    commands: Vec<Vec2>,
}

/// One trial's closed loop, one step at a time, for runners that interleave
/// several trials (the lock-step LSTM runner) or wrap the estimator
/// differently. [`run_episode`] is the usual entry point.
///
/// The world holds the scenario's team (`[team] agents`, one by default).
/// For a team of one each step is [`measure`](Self::measure), an estimate
/// computed from the returned observation, then [`act`](Self::act). A
/// larger team steps by [`measure_team`](Self::measure_team), every
/// agent's estimate, then [`act_team`](Self::act_team); agent 0 of a team
/// is the single agent, on the same streams and laws.
#[derive(Debug, Clone)]
pub struct Episode<'s> {
    scenario: &'s Scenario,
    target: Target,
    /// Targets `1..M` (several targets).
    others: Vec<Target>,
    /// Each agent's scan of this step (empty without a scan sensor).
    scans: Vec<bn_estimators::tracker::Scan>,
    /// Agent 0, held inline (the single agent's loop reads it directly).
    first: Member,
    /// Agents `1..N`.
    rest: Vec<Member>,
    team: Option<TeamWorld>,
    step: usize,
}

impl<'s> Episode<'s> {
    /// The start of trial `index` of `scenario`.
    pub fn new(scenario: &'s Scenario, index: usize) -> Self {
        let target = trial_target(scenario, index);
        let agent_start =
            scenario
                .initial
                .agent_start(scenario.seed, index, scenario.trials, target.position());
        let spec = &scenario.team;
        let n = spec.agents.max(1);
        let member = |a: usize| {
            let start = spec.start(a, agent_start, target.position());
            Member::new(scenario, index, a, start)
        };
        let team = (n > 1).then(|| TeamWorld {
            network: Network::new(scenario.network, scenario.seed, index, n),
            gaps: spec.target_gaps(),
            min_separation: spec.min_separation,
            acc: TeamAccumulator::new(n, scenario.steps, scenario.metric.last_steps, scenario.dt),
            commands: alloc::vec![Vec2::zeros(); n],
        });
        let others = (1..scenario.targets.count)
            .map(|j| {
                let start = scenario.targets.start(j, target.position(), agent_start);
                scenario.target.build(
                    index,
                    scenario.trials,
                    start,
                    scenario.dt,
                    CounterRng::for_target(scenario.seed, index as u64, Stream::Target, 0, j),
                )
            })
            .collect();
        let scans = if scenario.has_scans() {
            alloc::vec![bn_estimators::tracker::Scan::new(Default::default(), Default::default()); n]
        } else {
            Vec::new()
        };
        Self {
            scenario,
            first: member(0),
            rest: (1..n).map(member).collect(),
            target,
            others,
            scans,
            team,
            step: 0,
        }
    }

    /// Every agent's scan of the current step, in agent order (empty for a
    /// scenario without a scan sensor: see
    /// [`Scenario::has_scans`]).
    pub fn scans(&self) -> &[bn_estimators::tracker::Scan] {
        &self.scans
    }

    /// Where each bearing of agent `a`'s scan of this step came from (see
    /// [`ScanRecord::origins`]); empty without a scan sensor.
    pub fn scan_origins(&self, a: usize) -> &[i8] {
        match &self.member_ref(a).scanner {
            Some(s) => s.origins(),
            None => &[],
        }
    }

    /// The true positions of every target now, target 0 first.
    pub fn target_positions(&self, out: &mut Vec<Vec2>) {
        out.clear();
        out.push(self.target.position());
        out.extend(self.others.iter().map(|t| t.position()));
    }

    /// Advances every target by one step.
    #[inline(always)]
    fn advance_targets(&mut self) {
        self.target.advance();
        for t in self.others.iter_mut() {
            t.advance();
        }
    }

    /// The number of agents `N`.
    pub fn agents(&self) -> usize {
        1 + self.rest.len()
    }

    #[inline(always)]
    fn member(&mut self, a: usize) -> &mut Member {
        if a == 0 {
            &mut self.first
        } else {
            &mut self.rest[a - 1]
        }
    }

    #[inline(always)]
    fn member_ref(&self, a: usize) -> &Member {
        if a == 0 {
            &self.first
        } else {
            &self.rest[a - 1]
        }
    }

    /// Where agent `a` is now, `p_A(k)`.
    pub fn agent_position(&self, a: usize) -> Vec2 {
        self.member_ref(a).agent.position
    }

    /// The team's network (`None` for a team of one).
    pub fn network(&self) -> Option<&Network> {
        self.team.as_ref().map(|t| &t.network)
    }

    /// True once every step of the scenario has run.
    pub fn is_done(&self) -> bool {
        self.step >= self.scenario.steps
    }

    /// The current step index `k`.
    pub fn step(&self) -> usize {
        self.step
    }

    /// Step (1) of spec §6 for agent 0 (the single agent): measures `φ(k)`
    /// from the true positions and forms the observation. Where agent and
    /// target coincide the bearing is undefined and the last one is kept.
    #[inline(always)]
    pub fn measure(&mut self) -> Measurement {
        self.measure_agent(0)
    }

    /// Step (1) for agent `a`, on its own sensor.
    #[inline(always)]
    fn measure_agent(&mut self, a: usize) -> Measurement {
        let p_t = self.target.position();
        let v_t = self.target.velocity();
        let me = if a == 0 {
            &mut self.first
        } else {
            &mut self.rest[a - 1]
        };
        let d = p_t - me.agent.position;
        let (bx, by, range) = bearing_or_last(d.x, d.y, me.last_bearing.x, me.last_bearing.y);
        let bearing = Vec2::new(bx, by);
        me.last_bearing = bearing;
        // Target 0's detection (always, without a scan sensor).
        let detected = match &mut me.scanner {
            None => true,
            Some(s) => s.detect(),
        };
        // The sensor's faults: what the controller and the estimator see.
        let (bearing, measured, velocity) = match &mut me.faults {
            None if detected => {
                if me.scanner.is_some() {
                    me.held_bearing = bearing;
                }
                (bearing, bearing, me.agent.last_velocity)
            }
            None => (
                me.held_bearing,
                Vec2::new(f64::NAN, f64::NAN),
                me.agent.last_velocity,
            ),
            Some(f) => {
                let velocity = f.velocity(&me.agent.last_velocity);
                match f.measure(&bearing).filter(|_| detected) {
                    Some(b) => {
                        me.held_bearing = b;
                        (b, b, velocity)
                    }
                    None => (me.held_bearing, Vec2::new(f64::NAN, f64::NAN), velocity),
                }
            }
        };
        let observation = me.sensor.observe(&measured, &velocity, &me.agent.position);
        if let Some(scanner) = &mut me.scanner {
            let mut at = [Vec2::zeros(); crate::targets::MAX_TARGETS];
            for (p, t) in at.iter_mut().zip(self.others.iter()) {
                *p = t.position();
            }
            scanner.scan(
                &observation,
                &at[..self.others.len()],
                &me.agent.position,
                &velocity,
                &mut self.scans[a],
            );
        }
        Measurement {
            bearing,
            observation,
            truth: Estimate::new(to_f32(&d), to_f32(&v_t)),
            target_position: p_t,
            target_velocity: v_t,
            range,
        }
    }

    /// Step (1) for every agent of the team, in agent order, into `out`
    /// (`N` long); then each agent broadcasts its bearing and position, and
    /// the network delivers what reaches each agent at this step.
    pub fn measure_team(&mut self, out: &mut [Measurement]) {
        for (a, m) in out.iter_mut().enumerate().take(self.agents()) {
            *m = self.measure_agent(a);
        }
        let k = self.step;
        if let Some(team) = &mut self.team {
            let mut messages = [Message {
                bearing: bn_estimators::math::Vec2::zeros(),
                position: bn_estimators::math::Vec2::zeros(),
                velocity: bn_estimators::math::Vec2::zeros(),
                step: 0,
            }; MAX_AGENTS];
            for (msg, m) in messages.iter_mut().zip(out.iter()) {
                *msg = Message {
                    bearing: m.observation.bearing,
                    position: m.observation.agent_position,
                    velocity: m.observation.agent_velocity,
                    step: k as u32,
                };
            }
            team.network.exchange(k, &messages[..out.len()]);
        }
    }

    /// Adds this step to agent `a`'s multi-target metrics: `tracks` (its
    /// confirmed tracks; `None` for a single-target estimator, whose one
    /// track is `estimate`).
    pub fn push_tracks(
        &mut self,
        a: usize,
        estimate: &Estimate,
        tracks: Option<&[crate::estimator::TrackView]>,
    ) {
        let mut truths = [Vec2::zeros(); crate::targets::MAX_TARGETS];
        truths[0] = self.target.position();
        for (p, t) in truths[1..].iter_mut().zip(self.others.iter()) {
            *p = t.position();
        }
        let m = 1 + self.others.len();
        let me = self.member(a);
        let own = me.agent.position;
        let at_estimate = own + to_f64(&estimate.relative_position);
        match tracks {
            None => me
                .acc
                .push_targets(own, &truths[..m], &[at_estimate], Some(at_estimate)),
            Some(views) => {
                let mut positions = [Vec2::zeros(); bn_estimators::tracker::MAX_TRACKS];
                let mut n = 0;
                for (p, v) in positions.iter_mut().zip(views) {
                    *p = v.position;
                    n += 1;
                }
                let designated = views.iter().find(|v| v.designated).map(|v| v.position);
                me.acc
                    .push_targets(own, &truths[..m], &positions[..n], designated);
            }
        }
    }

    /// Counts a step at which agent `a`'s estimator failed.
    pub fn push_failure(&mut self, a: usize) {
        self.member(a).acc.push_failure();
    }

    /// Logs agent `a`'s errors for `estimate` at this step; returns the
    /// estimated target position `p̂_T = p_A + d̂`.
    #[inline(always)]
    fn log(&mut self, a: usize, m: &Measurement, estimate: &Estimate) -> (Vec2, StepErrors) {
        let d_star = self.scenario.control.d_star;
        let me = self.member(a);
        let estimate_position = me.agent.position + to_f64(&estimate.relative_position);
        let error = m.target_position - estimate_position;
        let errors = StepErrors::of(m.range, d_star, error.x, error.y);
        me.acc.push(&errors, m.range, m.target_velocity.norm());
        me.acc.push_standoff(
            &me.agent.position,
            &m.target_position,
            &m.target_velocity,
            m.range,
        );
        if estimate.covariance.is_some()
            && let Some(v) = crate::metrics::nees(estimate, &m.truth)
        {
            me.acc.push_nees(v);
        }
        (estimate_position, errors)
    }

    /// Steps (2)–(8): logs the errors of `estimate` (the estimate that
    /// applies at step `k`), computes `u(k)` with `controller`, records the
    /// step, moves the agent and advances the target.
    #[inline]
    pub fn act<C, R>(
        &mut self,
        m: &Measurement,
        estimate: Estimate,
        controller: &mut C,
        recorder: &mut R,
    ) where
        C: Controller + ?Sized,
        R: StepRecorder + ?Sized,
    {
        self.act_on(m, estimate, None, controller, recorder);
    }

    /// Like [`act`](Self::act), but the controller acts on `control`
    /// when it is `Some` (the ground truth, under the training schedule's
    /// mixing) while the errors are still those of `estimate`.
    ///
    /// For a team of one; a larger team steps with
    /// [`act_team`](Self::act_team).
    #[inline(always)]
    pub fn act_on<C, R>(
        &mut self,
        m: &Measurement,
        estimate: Estimate,
        control: Option<Estimate>,
        controller: &mut C,
        recorder: &mut R,
    ) where
        C: Controller + ?Sized,
        R: StepRecorder + ?Sized,
    {
        debug_assert_eq!(self.agents(), 1, "act_on steps a team of one");
        let dt = self.scenario.dt;
        let k = self.step;
        let (estimate_position, errors) = self.log(0, m, &estimate);
        let command = to_f64(&controller.control(&ControlInput {
            step: k as u32,
            bearing: to_f32(&m.bearing),
            estimate: control.unwrap_or(estimate),
        }));
        self.record(
            0,
            m,
            &estimate,
            estimate_position,
            errors,
            command,
            control.is_some(),
            recorder,
        );
        self.first.agent.step(command, dt);
        self.advance_targets();
        self.step += 1;
    }

    #[allow(clippy::too_many_arguments, reason = "one step's record, inlined")]
    #[inline(always)]
    fn record<R: StepRecorder + ?Sized>(
        &self,
        a: usize,
        m: &Measurement,
        estimate: &Estimate,
        estimate_position: Vec2,
        errors: StepErrors,
        command: Vec2,
        truth_used: bool,
        recorder: &mut R,
    ) {
        let k = self.step;
        recorder.record(&StepRecord {
            step: k as u32,
            agent: a as u32,
            time: k as f64 * self.scenario.dt,
            target_position: m.target_position,
            target_velocity: m.target_velocity,
            agent_position: self.member_ref(a).agent.position,
            command,
            bearing: m.bearing,
            observation: m.observation,
            estimate: *estimate,
            estimate_position,
            errors,
            truth_used,
        });
    }

    /// Steps (2)–(8) for every agent of a team: logs each agent's errors
    /// for `estimates[a]`, computes `u_a(k)` with `controllers` (knowing
    /// its gap to the agent ahead: the nearest counter-clockwise, about its
    /// own estimate, of the agents it has heard from, each at its newest
    /// message's position dead-reckoned to step `k`), enforces the minimum
    /// separation on the commanded steps, logs the team's spacing and
    /// separation, records every agent, moves them and advances the
    /// target. `control[a]`, when `Some`, replaces the estimate agent `a`'s
    /// controller acts on.
    pub fn act_team<C, R>(
        &mut self,
        ms: &[Measurement],
        estimates: &[Estimate],
        control: &[Option<Estimate>],
        controllers: &mut C,
        recorder: &mut R,
    ) where
        C: TeamControllers + ?Sized,
        R: StepRecorder + ?Sized,
    {
        let n = self.agents();
        if n == 1 {
            return self.act_on(
                &ms[0],
                estimates[0],
                control[0],
                controllers.agent(0),
                recorder,
            );
        }
        let dt = self.scenario.dt;
        let k = self.step;
        let mut logged = [(
            Vec2::zeros(),
            StepErrors {
                control: 0.0,
                estimation: 0.0,
            },
        ); MAX_AGENTS];
        for a in 0..n {
            logged[a] = self.log(a, &ms[a], &estimates[a]);
        }
        let Some(mut team) = self.team.take() else {
            return;
        };
        for a in 0..n {
            let e = control[a].unwrap_or(estimates[a]);
            let own = ms[a].observation.agent_position;
            let centre = own + e.relative_position;
            // The agent ahead: the nearest counter-clockwise of those this
            // agent has heard from, at its dead-reckoned position.
            let gap = (0..n)
                .filter(|&j| j != a)
                .filter_map(|j| {
                    let msg = team.network.latest(j, a)?;
                    let there = msg.dead_reckoned(k, dt as f32);
                    bn_control::team::gap_ahead(&own, &centre, &there)
                })
                .filter(|&beta| beta > 0.0)
                .min_by(f32::total_cmp)
                .map(|beta| OrbitGap {
                    gap: beta,
                    target: team.gaps[a] as f32,
                    team_size: n as u32,
                });
            let input = ControlInput {
                step: k as u32,
                bearing: to_f32(&ms[a].bearing),
                estimate: e,
            };
            let c = controllers.agent(a);
            team.commands[a] = to_f64(&match gap {
                Some(g) => c.control_in_team(&input, &g),
                None => c.control(&input),
            });
        }
        let positions: [Vec2; MAX_AGENTS] = core::array::from_fn(|a| {
            if a < n {
                self.member_ref(a).agent.position
            } else {
                Vec2::zeros()
            }
        });
        let interventions =
            crate::team::separate(&positions[..n], &mut team.commands, team.min_separation, dt);
        team.acc.push(
            &positions[..n],
            &ms[0].target_position,
            &team.gaps,
            team.min_separation,
            interventions,
        );
        for a in 0..n {
            let (estimate_position, errors) = logged[a];
            let command = team.commands[a];
            self.record(
                a,
                &ms[a],
                &estimates[a],
                estimate_position,
                errors,
                command,
                control[a].is_some(),
                recorder,
            );
            self.member(a).agent.step(command, dt);
        }
        self.team = Some(team);
        self.advance_targets();
        self.step += 1;
    }

    /// The trial's summary (valid once [`is_done`](Self::is_done)): agent
    /// 0's for a team of one; for a team, the means over agents of each
    /// agent's means, lost when any agent is lost, with the team's
    /// spacing and separation.
    pub fn summary(&self) -> TrialSummary {
        let first = self.first.acc.finish();
        let Some(team) = &self.team else {
            return first;
        };
        let each: Vec<TrialSummary> = core::iter::once(first)
            .chain(self.rest.iter().map(|m| m.acc.finish()))
            .collect();
        crate::metrics::team_summary(&each, team.acc.finish())
    }
}

/// Where the lanes' estimators put their estimates `d̂` (f32), one per lane,
/// for [`EpisodeLanes::act`].
#[derive(Debug, Clone, Copy)]
pub struct LaneEstimates<const N: usize> {
    /// `d̂_x` per lane.
    pub x: [f32; N],
    /// `d̂_y` per lane.
    pub y: [f32; N],
}

/// The lanes' velocity commands `u(k)` (f32), for [`EpisodeLanes::act`].
pub type LaneCommands<const N: usize> = LaneEstimates<N>;

impl<const N: usize> Default for LaneEstimates<N> {
    fn default() -> Self {
        Self {
            x: [0.0; N],
            y: [0.0; N],
        }
    }
}

/// What [`EpisodeLanes::measure`] saw at the current step, lane by lane:
/// the true bearing (what controllers see) and the estimators' observation
/// (noisy if asked), as a structure of arrays.
#[derive(Debug, Clone, Copy)]
pub struct LaneMeasurement<const N: usize> {
    /// True bearing `φ(k)`, x.
    pub true_bearing_x: [f64; N],
    /// True bearing `φ(k)`, y.
    pub true_bearing_y: [f64; N],
    /// Observed bearing (f32), x.
    pub bearing_x: [f32; N],
    /// Observed bearing (f32), y.
    pub bearing_y: [f32; N],
    /// Observed agent velocity `u(k−1)` (f32), x.
    pub velocity_x: [f32; N],
    /// Observed agent velocity `u(k−1)` (f32), y.
    pub velocity_y: [f32; N],
    /// Agent position `p_A(k)` (f32), x.
    pub agent_x: [f32; N],
    /// Agent position `p_A(k)` (f32), y.
    pub agent_y: [f32; N],
}

/// `N` trials of a scenario stepped together, as a structure of arrays: the
/// lane runners' [`Episode`]. It owns the world (targets, sensor, agents,
/// metrics) and applies the same laws in the same order as [`Episode`], so
/// a lane gives the per-trial bits; a runner supplies each step's estimates
/// and commands between [`measure`](Self::measure) and [`act`](Self::act).
#[derive(Debug)]
pub struct EpisodeLanes<'s, const N: usize> {
    scenario: &'s Scenario,
    targets: crate::target::TargetLanes<N>,
    sensors: Option<[BearingSensor; N]>,
    acc: crate::metrics::LaneAccumulator<N>,
    // Agent position and last velocity (f64, the world).
    ax: [f64; N],
    ay: [f64; N],
    vx: [f64; N],
    vy: [f64; N],
    // The last valid bearing.
    bx: [f64; N],
    by: [f64; N],
    // The targets at the current step.
    tx: [f64; N],
    ty: [f64; N],
    tvx: [f64; N],
    tvy: [f64; N],
    range: [f64; N],
    measurement: LaneMeasurement<N>,
    step: usize,
}

#[allow(
    clippy::needless_range_loop,
    reason = "lane loops index several arrays in step, which is what vectorises"
)]
impl<'s, const N: usize> EpisodeLanes<'s, N> {
    /// The start of trials `lanes` of `scenario` (a trial may repeat).
    #[inline(always)]
    pub fn new(scenario: &'s Scenario, lanes: &[usize; N]) -> Self {
        let each = lanes.map(|i| trial_target(scenario, i));
        let mut ax = [0.0; N];
        let mut ay = [0.0; N];
        for l in 0..N {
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
        let targets = crate::target::TargetLanes::new(each);
        let (mut tx, mut ty, mut tvx, mut tvy) = ([0.0; N], [0.0; N], [0.0; N], [0.0; N]);
        targets.state(&mut tx, &mut ty, &mut tvx, &mut tvy);
        Self {
            scenario,
            targets,
            sensors,
            acc: crate::metrics::LaneAccumulator::new(
                scenario.steps,
                scenario.metric.last_steps,
                scenario.track_loss,
            ),
            ax,
            ay,
            vx: [0.0; N],
            vy: [0.0; N],
            bx: [1.0; N],
            by: [0.0; N],
            tx,
            ty,
            tvx,
            tvy,
            range: [0.0; N],
            measurement: LaneMeasurement {
                true_bearing_x: [0.0; N],
                true_bearing_y: [0.0; N],
                bearing_x: [0.0; N],
                bearing_y: [0.0; N],
                velocity_x: [0.0; N],
                velocity_y: [0.0; N],
                agent_x: [0.0; N],
                agent_y: [0.0; N],
            },
            step: 0,
        }
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &'s Scenario {
        self.scenario
    }

    /// True once every step of the scenario has run.
    pub fn is_done(&self) -> bool {
        self.step >= self.scenario.steps
    }

    /// Step (1) of spec §6 for every lane: measures `φ(k)` from the true
    /// positions (keeping the last bearing where the range is 0) and forms
    /// the observations.
    #[inline(always)]
    pub fn measure(&mut self) -> &LaneMeasurement<N> {
        let m = &mut self.measurement;
        for l in 0..N {
            let (bx, by, r) = bearing_or_last(
                self.tx[l] - self.ax[l],
                self.ty[l] - self.ay[l],
                self.bx[l],
                self.by[l],
            );
            self.bx[l] = bx;
            self.by[l] = by;
            self.range[l] = r;
            m.true_bearing_x[l] = bx;
            m.true_bearing_y[l] = by;
        }
        match &mut self.sensors {
            None => {
                for l in 0..N {
                    m.bearing_x[l] = self.bx[l] as f32;
                    m.bearing_y[l] = self.by[l] as f32;
                    m.velocity_x[l] = self.vx[l] as f32;
                    m.velocity_y[l] = self.vy[l] as f32;
                    m.agent_x[l] = self.ax[l] as f32;
                    m.agent_y[l] = self.ay[l] as f32;
                }
            }
            Some(sensors) => {
                for l in 0..N {
                    let o = sensors[l].observe(
                        &Vec2::new(self.bx[l], self.by[l]),
                        &Vec2::new(self.vx[l], self.vy[l]),
                        &Vec2::new(self.ax[l], self.ay[l]),
                    );
                    m.bearing_x[l] = o.bearing.x;
                    m.bearing_y[l] = o.bearing.y;
                    m.velocity_x[l] = o.agent_velocity.x;
                    m.velocity_y[l] = o.agent_velocity.y;
                    m.agent_x[l] = o.agent_position.x;
                    m.agent_y[l] = o.agent_position.y;
                }
            }
        }
        &self.measurement
    }

    /// Counts a failed estimator step in every lane where `failed` is set,
    /// as the per-trial loop does when its estimator returns an error.
    #[inline(always)]
    pub fn push_failures(&mut self, failed: &[bool; N]) {
        self.acc.push_failures(failed);
    }

    /// Steps (2)–(8) for every lane, as [`Episode::act`]: logs the errors
    /// of `estimate` (`d̂` per lane), moves the agents by `command` and
    /// advances the targets.
    #[inline(always)]
    pub fn act(&mut self, estimate: &LaneEstimates<N>, command: &LaneCommands<N>) {
        let dt = self.scenario.dt;
        let d_star = self.scenario.control.d_star;
        let mut control = [0.0; N];
        let mut estimation = [0.0; N];
        let mut speed = [0.0; N];
        for l in 0..N {
            let errors = StepErrors::of(
                self.range[l],
                d_star,
                self.tx[l] - (self.ax[l] + f64::from(estimate.x[l])),
                self.ty[l] - (self.ay[l] + f64::from(estimate.y[l])),
            );
            control[l] = errors.control;
            estimation[l] = errors.estimation;
            speed[l] = (self.tvx[l] * self.tvx[l] + self.tvy[l] * self.tvy[l]).sqrt();
            let (ux, uy) = (f64::from(command.x[l]), f64::from(command.y[l]));
            self.ax[l] = crate::agent::integrate(self.ax[l], ux, dt);
            self.ay[l] = crate::agent::integrate(self.ay[l], uy, dt);
            self.vx[l] = ux;
            self.vy[l] = uy;
        }
        self.acc.push(&control, &estimation, &self.range, &speed);
        self.targets.advance();
        self.targets
            .state(&mut self.tx, &mut self.ty, &mut self.tvx, &mut self.tvy);
        self.step += 1;
    }

    /// Every lane's summary (valid once [`is_done`](Self::is_done)).
    pub fn summaries(&self) -> [TrialSummary; N] {
        self.acc.finish()
    }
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
) -> Result<TrialSummary, SimError>
where
    E: TrialEstimator + ?Sized,
    C: Controller + ?Sized,
    R: StepRecorder + ?Sized,
{
    drive(
        scenario,
        index,
        &mut One(estimator),
        &mut One(controller),
        |_| None,
        recorder,
    )
}

/// [`run_episode`] under the training schedule's mixing (seed §II-C): at
/// every step a uniform `r` is drawn from the trial's mixing stream and the
/// controller acts on the ground truth `[d, v_T]` when `r < s`
/// (`truth_probability`), on the estimate otherwise. The estimator is
/// updated at every step either way, and the errors are the estimate's.
///
/// The draws are those of [`collect_windows`](crate::collect::collect_windows),
/// so the same model and `s` give the same trajectories.
pub fn run_episode_mixed<E, C, R>(
    scenario: &Scenario,
    index: usize,
    estimator: &mut E,
    controller: &mut C,
    truth_probability: f64,
    recorder: &mut R,
) -> Result<TrialSummary, SimError>
where
    E: TrialEstimator + ?Sized,
    C: Controller + ?Sized,
    R: StepRecorder + ?Sized,
{
    let mut mixing = Mixing::new(scenario, index, truth_probability);
    let choose = |m: &Measurement| mixing.use_truth().then_some(m.truth);
    drive(
        scenario,
        index,
        &mut One(estimator),
        &mut One(controller),
        choose,
        recorder,
    )
}

/// The episode loop, the one closed loop of every trial: `estimation`
/// gives every agent's estimate of the step, `controllers` every agent's
/// command, and `control(m)` may replace the estimate a controller acts on
/// (`None`: the estimator's own; the closure inlines away for
/// [`run_episode`]). A team of one runs the single agent's loop of
/// [`Episode::measure`] and [`Episode::act_on`], monomorphic and inlined.
#[inline]
pub(crate) fn drive<E, C, R>(
    scenario: &Scenario,
    index: usize,
    estimation: &mut E,
    controllers: &mut C,
    mut control: impl FnMut(&Measurement) -> Option<Estimate>,
    recorder: &mut R,
) -> Result<TrialSummary, SimError>
where
    E: TeamEstimator + ?Sized,
    C: TeamControllers + ?Sized,
    R: StepRecorder + ?Sized,
{
    let mut episode = Episode::new(scenario, index);
    let n = episode.agents();
    // The last good estimate of each agent, as a target position and
    // velocity: what the loop holds through a failed estimator step (at
    // first the prior).
    let mut held = [(
        scenario.initial_estimate(),
        bn_estimators::math::Vec2::zeros(),
    ); MAX_AGENTS];
    let scans = scenario.has_scans();
    if n == 1 && !scans {
        while !episode.is_done() {
            let m = episode.measure();
            let estimate = held_or(
                &mut episode,
                0,
                &m,
                estimation.estimate_one(&m),
                &mut held[0],
            );
            let control = control(&m);
            episode.act_on(&m, estimate, control, controllers.agent(0), recorder);
        }
        return Ok(with_reinitialisations(episode.summary(), estimation));
    }
    let blank = Measurement {
        bearing: Vec2::zeros(),
        observation: bn_estimators::Observation {
            bearing: bn_estimators::math::Vec2::zeros(),
            agent_velocity: bn_estimators::math::Vec2::zeros(),
            agent_position: bn_estimators::math::Vec2::zeros(),
        },
        truth: Estimate::UNAVAILABLE,
        target_position: Vec2::zeros(),
        target_velocity: Vec2::zeros(),
        range: 0.0,
    };
    let mut ms = [blank; MAX_AGENTS];
    let mut results = [Ok(Estimate::UNAVAILABLE); MAX_AGENTS];
    let mut estimates = [Estimate::UNAVAILABLE; MAX_AGENTS];
    let mut controls = [None; MAX_AGENTS];
    let mut views = Vec::new();
    let mut truths = Vec::new();
    while !episode.is_done() {
        episode.measure_team(&mut ms[..n]);
        let k = episode.step();
        if scans {
            estimation.estimate_scans(
                &ms[..n],
                episode.scans(),
                episode.network(),
                k,
                &mut results[..n],
            );
        } else {
            estimation.estimate_team(&ms[..n], episode.network(), k, &mut results[..n]);
        }
        for a in 0..n {
            estimates[a] = held_or(&mut episode, a, &ms[a], results[a], &mut held[a]);
            controls[a] = control(&ms[a]);
            if scans {
                let tracked = estimation.tracks(a, &mut views);
                episode.push_tracks(a, &estimates[a], tracked.then_some(&views[..]));
                // The controller sees the confirmed tracks, from where the
                // agent is (none for a single-target estimator); a law
                // about one target ignores them.
                let own = to_f64(&ms[a].observation.agent_position);
                let mut inputs = [bn_control::TrackInput::default(); MAX_TRACKS];
                let mut seen = 0;
                for (i, v) in inputs.iter_mut().zip(views.iter().filter(|_| tracked)) {
                    *i = bn_control::TrackInput {
                        relative_position: to_f32(&(v.position - own)),
                        velocity: to_f32(&v.velocity),
                    };
                    seen += 1;
                }
                controllers.agent(a).observe_tracks(&inputs[..seen]);
                if a == 0 {
                    episode.target_positions(&mut truths);
                }
                recorder.record_scan(&ScanRecord {
                    step: k as u32,
                    agent: a as u32,
                    scan: &episode.scans()[a],
                    origins: episode.scan_origins(a),
                    tracks: tracked.then_some(&views[..]),
                    targets: &truths,
                });
            }
        }
        episode.act_team(
            &ms[..n],
            &estimates[..n],
            &controls[..n],
            controllers,
            recorder,
        );
    }
    Ok(with_reinitialisations(episode.summary(), estimation))
}

/// `summary` with the estimators' track re-initialisations of the trial.
#[inline]
fn with_reinitialisations<E: TeamEstimator + ?Sized>(
    summary: TrialSummary,
    estimation: &E,
) -> TrialSummary {
    TrialSummary {
        reinitialisations: estimation.reinitialisations(),
        ..summary
    }
}

/// `result`'s estimate, remembered in `held`; or, for a failed step, the
/// held one seen from the agent (the failure counted for agent `a`).
#[inline(always)]
fn held_or(
    episode: &mut Episode<'_>,
    a: usize,
    m: &Measurement,
    result: Result<Estimate, bn_estimators::EstimatorError>,
    held: &mut (bn_estimators::math::Vec2, bn_estimators::math::Vec2),
) -> Estimate {
    let agent = m.observation.agent_position;
    match result {
        Ok(e) => {
            *held = (e.target_position(&agent), e.target_velocity);
            e
        }
        Err(_) => {
            episode.push_failure(a);
            Estimate::new(held.0 - agent, held.1)
        }
    }
}

/// The training schedule's mixing (seed §II-C): at every step a uniform `r`
/// is drawn from the trial's own mixing stream, and the controller acts on
/// the ground truth when `r < s`. Shared by [`run_episode_mixed`] and
/// [`collect_windows`](crate::collect::collect_windows), so the same `s`
/// gives the same choices.
#[derive(Debug, Clone)]
pub struct Mixing {
    rng: CounterRng,
    truth_probability: f64,
}

impl Mixing {
    /// The mixing of trial `index`, with `s = truth_probability` clamped to
    /// `[0, 1]`.
    pub fn new(scenario: &Scenario, index: usize, truth_probability: f64) -> Self {
        Self {
            rng: CounterRng::new(scenario.seed, index as u64, Stream::Mixing),
            truth_probability: truth_probability.clamp(0.0, 1.0),
        }
    }

    /// Draws this step's choice: true when the controller uses the truth.
    #[inline]
    pub fn use_truth(&mut self) -> bool {
        self.rng.uniform01() < self.truth_probability
    }
}
