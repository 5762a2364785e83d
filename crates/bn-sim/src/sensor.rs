//! The bearing sensor (spec §0) and the estimators' observation `O = [φ, v_A]`.

use bn_estimators::Observation;

use crate::math::{Vec2, to_f32};
use crate::rng::{CounterRng, Stream};
use crate::scenario::Scenario;

/// The unit bearing `φ = d / ‖d‖` from the agent to the target, with
/// `d = p_T − p_A`. Returns `None` when the two coincide (range below 1e-9 m),
/// where the bearing is undefined.
///
/// ```
/// use bn_sim::{math::Vec2, sensor::bearing};
/// let phi = bearing(&Vec2::new(0.0, 0.0), &Vec2::new(15.0, 0.0)).unwrap();
/// assert_eq!(phi, Vec2::new(-1.0, 0.0));
/// ```
#[inline]
pub fn bearing(target: &Vec2, agent: &Vec2) -> Option<Vec2> {
    let d = target - agent;
    let (x, y, range) = bearing_or_last(d.x, d.y, f64::NAN, f64::NAN);
    (range > MIN_RANGE).then(|| Vec2::new(x, y))
}

/// Below this range (m) the bearing is undefined.
pub const MIN_RANGE: f64 = 1e-9;

/// The bearing rule on scalars, its only home: from `d = p_T − p_A`,
/// returns `(φ_x, φ_y, ‖d‖)` with `φ = d / ‖d‖`, or the last bearing where
/// `‖d‖ ≤` [`MIN_RANGE`]. Branch-free, so the lane runner's loop over
/// lanes that calls it vectorises.
#[inline(always)]
pub fn bearing_or_last(dx: f64, dy: f64, last_x: f64, last_y: f64) -> (f64, f64, f64) {
    let range = (dx * dx + dy * dy).sqrt();
    // Both quotients first, then a select (no branch).
    let (qx, qy) = (dx / range, dy / range);
    let valid = range > MIN_RANGE;
    (
        crate::math::select(valid, qx, last_x),
        crate::math::select(valid, qy, last_y),
        range,
    )
}

/// `φ̄`: the bearing rotated clockwise by π/2, `[φ_y, −φ_x]`.
///
/// ```
/// use bn_sim::{math::Vec2, sensor::perp_clockwise};
/// assert_eq!(perp_clockwise(&Vec2::new(-1.0, 0.0)), Vec2::new(0.0, 1.0));
/// ```
#[inline]
pub fn perp_clockwise(v: &Vec2) -> Vec2 {
    Vec2::new(v.y, -v.x)
}

/// The faults of `[sensor]` ([`SensorSpec`](crate::scenario::SensorSpec))
/// for one trial: latency, bias, noise, outliers and dropouts on the
/// bearing, noise on the agent velocity. Each fault draws from its own
/// stream of the trial.
#[derive(Debug, Clone)]
pub struct SensorFaults {
    spec: crate::scenario::SensorSpec,
    noise: CounterRng,
    dropout: CounterRng,
    outlier: CounterRng,
    velocity: CounterRng,
    /// The last `latency_steps + 1` true bearings, oldest first.
    delay: alloc::collections::VecDeque<Vec2>,
    /// Whether the dropout chain is in a burst.
    in_burst: bool,
}

impl SensorFaults {
    /// The faults of trial `index`, or `None` for a perfect sensor.
    pub fn of(scenario: &Scenario, index: usize) -> Option<Self> {
        Self::of_agent(scenario, index, 0)
    }

    /// The faults of agent `agent`'s sensor in trial `index` (agent 0's are
    /// [`of`](Self::of)'s), on the agent's own streams.
    pub fn of_agent(scenario: &Scenario, index: usize, agent: usize) -> Option<Self> {
        Self::of_channel(scenario, index, agent, 0)
    }

    /// The faults of agent `agent`'s channel to target `target` (several
    /// targets; target 0's are [`of_agent`](Self::of_agent)'s), on the
    /// channel's own streams. `None` when the bearing itself is perfect.
    pub fn of_channel(
        scenario: &Scenario,
        index: usize,
        agent: usize,
        target: usize,
    ) -> Option<Self> {
        let spec = scenario.sensor;
        if spec.has_no_faults() {
            return None;
        }
        let rng = |s| CounterRng::for_target(scenario.seed, index as u64, s, agent, target);
        Some(Self {
            spec,
            noise: rng(Stream::BearingNoise),
            dropout: rng(Stream::Dropout),
            outlier: rng(Stream::Outlier),
            velocity: rng(Stream::VelocityNoise),
            delay: alloc::collections::VecDeque::with_capacity(spec.latency_steps as usize + 1),
            in_burst: false,
        })
    }

    /// What the sensor reports at this step for the true unit bearing
    /// `truth`: a unit bearing, or `None` (no measurement: a dropout, or
    /// the first `latency_steps` steps).
    pub fn measure(&mut self, truth: &Vec2) -> Option<Vec2> {
        let s = &self.spec;
        // Every stream advances every step, so that one fault's draws do not
        // depend on another's outcome.
        let n = self.noise.standard_normal();
        let (u_outlier, u_angle) = (self.outlier.uniform01(), self.outlier.uniform01());
        let u_drop = self.dropout.uniform01();
        self.delay.push_back(*truth);
        let delayed = if self.delay.len() > s.latency_steps as usize {
            self.delay.pop_front()
        } else {
            None
        };
        let dropped = crate::rng::gilbert(u_drop, s.dropout, s.dropout_burst, &mut self.in_burst);
        let bearing = delayed?;
        if dropped {
            return None;
        }
        if u_outlier < s.outlier {
            let a = core::f64::consts::TAU * u_angle;
            return Some(Vec2::new(a.cos(), a.sin()));
        }
        let angle = s.bias + s.bearing_std * n;
        if angle == 0.0 {
            return Some(bearing);
        }
        let (sn, cs) = angle.sin_cos();
        Some(Vec2::new(
            cs * bearing.x - sn * bearing.y,
            sn * bearing.x + cs * bearing.y,
        ))
    }

    /// The agent velocity the estimators are given: `v` plus the noise.
    pub fn velocity(&mut self, v: &Vec2) -> Vec2 {
        if self.spec.velocity_std > 0.0 {
            let std = self.spec.velocity_std;
            Vec2::new(
                v.x + std * self.velocity.standard_normal(),
                v.y + std * self.velocity.standard_normal(),
            )
        } else {
            *v
        }
    }
}

/// Builds the estimators' observation, with optional i.i.d. Gaussian noise
/// of standard deviation `input_std` on each of `φ_x, φ_y, v_Ax, v_Ay`
/// (spec §4d; `φ` is not renormalised). The agent position is exact.
#[derive(Debug, Clone)]
pub struct BearingSensor {
    input_std: f64,
    rng: CounterRng,
}

impl BearingSensor {
    /// A sensor with noise `input_std` drawing from `rng` (the trial's noise
    /// stream). With `input_std = 0` nothing is drawn.
    pub fn new(input_std: f64, rng: CounterRng) -> Self {
        Self { input_std, rng }
    }

    /// The observation of one step.
    #[inline]
    pub fn observe(
        &mut self,
        bearing: &Vec2,
        agent_velocity: &Vec2,
        agent_position: &Vec2,
    ) -> Observation {
        let (mut phi, mut v) = (*bearing, *agent_velocity);
        if self.input_std > 0.0 {
            let s = self.input_std;
            phi.x += s * self.rng.standard_normal();
            phi.y += s * self.rng.standard_normal();
            v.x += s * self.rng.standard_normal();
            v.y += s * self.rng.standard_normal();
        }
        Observation {
            bearing: to_f32(&phi),
            agent_velocity: to_f32(&v),
            agent_position: to_f32(agent_position),
        }
    }
}

#[cfg(test)]
mod fault_tests {
    use super::*;
    use crate::scenario::SensorSpec;

    fn faults(spec: SensorSpec, seed: u64) -> SensorFaults {
        let mut s = Scenario::preset("nonholonomic").unwrap();
        s.seed = seed;
        s.sensor = spec;
        SensorFaults::of(&s, 3).unwrap()
    }

    /// A slowly turning true bearing.
    fn truth(k: usize) -> Vec2 {
        let a = k as f64 * 0.01;
        Vec2::new(a.cos(), a.sin())
    }

    const STEPS: usize = 200_000;

    #[test]
    fn iid_dropouts_happen_at_their_rate() {
        let mut f = faults(
            SensorSpec {
                dropout: 0.1,
                ..SensorSpec::default()
            },
            1,
        );
        let dropped = (0..STEPS)
            .filter(|&k| f.measure(&truth(k)).is_none())
            .count();
        let rate = dropped as f64 / STEPS as f64;
        assert!((rate - 0.1).abs() < 0.004, "dropout rate {rate}");
    }

    #[test]
    fn bursts_have_their_rate_and_mean_length() {
        let spec = SensorSpec {
            dropout: 0.1,
            dropout_burst: 5.0,
            ..SensorSpec::default()
        };
        let mut f = faults(spec, 2);
        let (mut dropped, mut bursts, mut previous) = (0usize, 0usize, false);
        for k in 0..STEPS {
            let d = f.measure(&truth(k)).is_none();
            dropped += usize::from(d);
            bursts += usize::from(d && !previous);
            previous = d;
        }
        let rate = dropped as f64 / STEPS as f64;
        let mean_burst = dropped as f64 / bursts as f64;
        assert!((rate - 0.1).abs() < 0.01, "dropout rate {rate}");
        assert!((mean_burst - 5.0).abs() < 0.3, "mean burst {mean_burst}");
    }

    #[test]
    fn outliers_happen_at_their_rate_and_are_uniform() {
        let mut f = faults(
            SensorSpec {
                outlier: 0.02,
                ..SensorSpec::default()
            },
            3,
        );
        let mut angles = Vec::new();
        for k in 0..STEPS {
            let t = truth(k);
            let m = f.measure(&t).unwrap();
            if m != t {
                angles.push((m.y * t.x - m.x * t.y).atan2(m.x * t.x + m.y * t.y));
            }
        }
        let rate = angles.len() as f64 / STEPS as f64;
        assert!((rate - 0.02).abs() < 0.002, "outlier rate {rate}");
        // Uniform on the circle: mean |angle| ≈ π / 2.
        let mean_abs = angles.iter().map(|a| a.abs()).sum::<f64>() / angles.len() as f64;
        assert!(
            (mean_abs - core::f64::consts::FRAC_PI_2).abs() < 0.05,
            "{mean_abs}"
        );
    }

    #[test]
    fn latency_bias_and_noise_are_what_they_say() {
        let spec = SensorSpec {
            latency_steps: 2,
            bias: 0.05,
            bearing_std: 0.01,
            ..SensorSpec::default()
        };
        let mut f = faults(spec, 4);
        assert!(f.measure(&truth(0)).is_none());
        assert!(f.measure(&truth(1)).is_none());
        let (mut sum, mut sq, n) = (0.0, 0.0, 50_000);
        for k in 2..n + 2 {
            let m = f.measure(&truth(k)).unwrap();
            let t = truth(k - 2);
            let a = (m.y * t.x - m.x * t.y).atan2(m.x * t.x + m.y * t.y);
            sum += a;
            sq += a * a;
            assert!((m.norm() - 1.0).abs() < 1e-12);
        }
        let mean = sum / n as f64;
        let std = (sq / n as f64 - mean * mean).sqrt();
        assert!((mean - 0.05).abs() < 2e-4, "bias {mean}");
        assert!((std - 0.01).abs() < 3e-4, "noise {std}");
    }

    #[test]
    fn velocity_noise_has_its_spread_and_streams_are_separate() {
        let spec = SensorSpec {
            velocity_std: 0.5,
            ..SensorSpec::default()
        };
        let mut f = faults(spec, 5);
        let v = Vec2::new(3.0, -1.0);
        let n = 50_000;
        let sq: f64 = (0..n).map(|_| (f.velocity(&v) - v).norm_squared()).sum();
        let std = (sq / (2.0 * n as f64)).sqrt();
        assert!((std - 0.5).abs() < 0.01, "{std}");
        // Adding velocity noise does not change the bearing draws.
        let mut a = faults(
            SensorSpec {
                bearing_std: 0.01,
                ..SensorSpec::default()
            },
            6,
        );
        let mut b = faults(
            SensorSpec {
                bearing_std: 0.01,
                velocity_std: 1.0,
                ..SensorSpec::default()
            },
            6,
        );
        for k in 0..1000 {
            b.velocity(&v);
            assert_eq!(a.measure(&truth(k)), b.measure(&truth(k)));
        }
    }
}
