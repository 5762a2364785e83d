//! The scan sensor: what an agent's sensor reports when it cannot tell its
//! targets apart, misses some and sees false bearings.
//!
//! Each step, for each agent, in target order: target `j`'s bearing goes
//! through the `[sensor]` faults of the agent's channel to it (target 0's
//! channel is the single-target sensor, on its streams), then it is
//! detected with probability `[sensor] detection_probability`; then
//! `Poisson([sensor] clutter_rate)` false bearings, uniform in angle, are
//! added, and the scan is shuffled, so that its order says nothing about
//! which bearing is which. A scan holds at most
//! [`MAX_SCAN`] bearings: clutter beyond
//! that is not drawn.
//!
//! Streams (per trial, per agent): [`Stream::Detection`] (one uniform per
//! target per step), [`Stream::Clutter`] (the count, then one uniform per
//! false bearing), [`Stream::ScanOrder`] (the shuffle); target `j ≥ 1`'s
//! channel noise and faults on [`CounterRng::for_target`]. A scenario with
//! one target, detection probability 1 and no clutter has no scan sensor
//! at all: its loop is the single-target loop, bit for bit.

use alloc::vec::Vec;

use bn_estimators::Observation;
use bn_estimators::tracker::{MAX_SCAN, Scan};

use crate::math::{Vec2, to_f32};
use crate::rng::{CounterRng, Stream};
use crate::scenario::Scenario;
use crate::sensor::{BearingSensor, SensorFaults, bearing_or_last};

/// One agent's channel to target `j ≥ 1`.
#[derive(Debug, Clone)]
struct Channel {
    sensor: BearingSensor,
    faults: Option<SensorFaults>,
    last_bearing: Vec2,
}

/// One agent's scan sensor in one trial (see the [module docs](self)).
#[derive(Debug, Clone)]
pub struct ScanSensor {
    detection: CounterRng,
    clutter: CounterRng,
    order: CounterRng,
    detection_probability: f64,
    clutter_rate: f64,
    channels: Vec<Channel>,
    /// Where each bearing of the last scan came from, in the scan's order:
    /// the target's index, or [`CLUTTER`].
    origins: [i8; MAX_SCAN],
    len: usize,
}

/// The origin [`ScanSensor::origins`] gives a false bearing.
pub const CLUTTER: i8 = -1;

impl ScanSensor {
    /// Agent `agent`'s scan sensor in trial `index`, or `None` for a
    /// scenario whose scans are its single labelled bearing.
    pub fn of_agent(scenario: &Scenario, index: usize, agent: usize) -> Option<Self> {
        if !scenario.has_scans() {
            return None;
        }
        let rng = |s| CounterRng::for_agent(scenario.seed, index as u64, s, agent);
        let channels = (1..scenario.targets.count)
            .map(|j| Channel {
                sensor: BearingSensor::new(
                    scenario.noise.input_std,
                    CounterRng::for_target(
                        scenario.seed,
                        index as u64,
                        Stream::SensorNoise,
                        agent,
                        j,
                    ),
                ),
                faults: SensorFaults::of_channel(scenario, index, agent, j),
                last_bearing: Vec2::new(1.0, 0.0),
            })
            .collect();
        Some(Self {
            detection: rng(Stream::Detection),
            clutter: rng(Stream::Clutter),
            order: rng(Stream::ScanOrder),
            detection_probability: scenario.sensor.detection_probability,
            clutter_rate: scenario.sensor.clutter_rate,
            channels,
            origins: [CLUTTER; MAX_SCAN],
            len: 0,
        })
    }

    /// Where each bearing of the last [`scan`](Self::scan) came from, in
    /// the scan's (shuffled) order: the target's index (`0..count`), or
    /// [`CLUTTER`]. The truth a tracker never sees, for scoring its
    /// association and for exports ([`record_scans`](crate::scan_record::record_scans)).
    pub fn origins(&self) -> &[i8] {
        &self.origins[..self.len]
    }

    /// Whether the next target in order is detected this step (one draw).
    #[inline]
    pub fn detect(&mut self) -> bool {
        self.detection.uniform01() < self.detection_probability
    }

    /// This step's scan into `out`: target 0's `observation` (its bearing
    /// already through its faults and its detection; non-finite when
    /// missed), then targets `1..` at `others` (their true positions) seen
    /// from `agent`, then clutter, shuffled.
    pub fn scan(
        &mut self,
        observation: &Observation,
        others: &[Vec2],
        agent: &Vec2,
        agent_velocity: &Vec2,
        out: &mut Scan,
    ) {
        out.clear(observation.agent_position, observation.agent_velocity);
        let mut n = 0;
        if out.push(observation.bearing) {
            self.origins[n] = 0;
            n += 1;
        }
        for (j, (channel, target)) in self.channels.iter_mut().zip(others).enumerate() {
            let d = target - agent;
            let (bx, by, _) =
                bearing_or_last(d.x, d.y, channel.last_bearing.x, channel.last_bearing.y);
            let truth = Vec2::new(bx, by);
            channel.last_bearing = truth;
            let measured = match &mut channel.faults {
                None => Some(truth),
                Some(f) => f.measure(&truth),
            };
            let detected = self.detection.uniform01() < self.detection_probability;
            let seen = channel.sensor.observe(
                &measured.unwrap_or(Vec2::new(f64::NAN, f64::NAN)),
                agent_velocity,
                agent,
            );
            if detected && out.push(seen.bearing) {
                self.origins[n] = (j + 1) as i8;
                n += 1;
            }
        }
        let room = MAX_SCAN - out.len();
        let false_bearings = self.clutter.poisson(self.clutter_rate, room);
        for _ in 0..false_bearings {
            let a = core::f64::consts::TAU * self.clutter.uniform01();
            if out.push(to_f32(&Vec2::new(a.cos(), a.sin()))) {
                self.origins[n] = CLUTTER;
                n += 1;
            }
        }
        self.len = n;
        // Fisher–Yates: the order carries no label.
        let bearings = out.bearings_mut();
        for i in (1..bearings.len()).rev() {
            let j = ((self.order.uniform01() * (i + 1) as f64) as usize).min(i);
            bearings.swap(i, j);
            self.origins.swap(i, j);
        }
    }
}
