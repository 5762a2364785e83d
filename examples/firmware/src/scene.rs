//! A deterministic synthetic three-target scene for the multi-target
//! trackers (`gnn-ekf`, `jpda-ekf`), generated each step without a heap.
//!
//! Three targets on constant-velocity paths (0.63–0.64 m/s), targets 1 and
//! 2 starting 21 m and 23 m from target 0 and staying more than 19 m from
//! it, one agent circling target 0 at 15 m (3 m/s relative to it), and
//! every step one scan: the three targets' exact unit bearings, then two
//! clutter bearings at pseudo-random angles (xorshift32, fixed seed,
//! uniform in angle by rejection in the unit disk). No missed detections.
//! For the distributed filter, target 0's bearings from the agent and two
//! team-mates on its orbit 120° either side ([`Scene::team_bearings`]).
//! Plain `core` and `bn_estimators` only, so the same file runs on the
//! host with `std`.

use bn_estimators::filter::TeamBearing;
use bn_estimators::math::Vec2;
use bn_estimators::tracker::Scan;

/// Targets in the scene.
pub const TARGETS: usize = 3;
/// Clutter bearings per scan.
pub const CLUTTER: usize = 2;
/// Bearings per scan.
pub const BEARINGS: usize = TARGETS + CLUTTER;

/// The targets' positions at step 0 (m).
const START: [[f32; 2]; TARGETS] = [[0.0, 0.0], [20.0, 5.0], [-15.0, 18.0]];
/// The targets' constant velocities (m/s).
const VELOCITY: [[f32; 2]; TARGETS] = [[0.6, 0.2], [0.4, 0.5], [0.5, 0.4]];
/// The agent's orbit about target 0: radius (m) and speed relative to the
/// target (m/s).
const ORBIT_RADIUS: f32 = 15.0;
const ORBIT_SPEED: f32 = 3.0;
/// The clutter generator's seed.
const SEED: u32 = 0x9e37_79b9;

/// Where the trackers are cued: target 0's start.
pub const CUE: Vec2 = Vec2::new(START[0][0], START[0][1]);

/// The scene at one step.
pub struct Scene {
    dt: f32,
    step: u32,
    rng: u32,
    /// Unit vector from target 0 to the agent.
    phase: Vec2,
    /// `(cos, sin)` of the orbit's angle per step.
    rotation: (f32, f32),
    previous_agent: Option<Vec2>,
}

impl Scene {
    /// The scene at step 0, stepped every `dt` seconds.
    pub fn new(dt: f32) -> Self {
        // The orbit's angle per step, ω dt, is small (0.004 rad at
        // dt = 0.02 s): its cosine and sine by their series.
        let a = ORBIT_SPEED / ORBIT_RADIUS * dt;
        let a2 = a * a;
        let rotation = (
            1.0 - a2 / 2.0 + a2 * a2 / 24.0,
            a * (1.0 - a2 / 6.0 + a2 * a2 / 120.0),
        );
        Self {
            dt,
            step: 0,
            rng: SEED,
            phase: Vec2::new(-1.0, 0.0),
            rotation,
            previous_agent: None,
        }
    }

    /// The step the next [`scan`](Self::scan) is of.
    pub fn step(&self) -> u32 {
        self.step
    }

    /// Target `i`'s position at the current step.
    pub fn target(&self, i: usize) -> Vec2 {
        let t = self.step as f32 * self.dt;
        Vec2::new(
            START[i][0] + VELOCITY[i][0] * t,
            START[i][1] + VELOCITY[i][1] * t,
        )
    }

    /// The agent's position at the current step.
    pub fn agent(&self) -> Vec2 {
        self.target(0) + self.phase * ORBIT_RADIUS
    }

    fn uniform(&mut self) -> f32 {
        // xorshift32 (Marsaglia 2003); the top 24 bits as a float in [0, 1).
        let mut x = self.rng;
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        self.rng = x;
        (x >> 8) as f32 / (1u32 << 24) as f32
    }

    /// A unit vector at a pseudo-random angle (uniform).
    fn clutter(&mut self) -> Vec2 {
        loop {
            let v = Vec2::new(2.0 * self.uniform() - 1.0, 2.0 * self.uniform() - 1.0);
            let n2 = v.norm_squared();
            if n2 > 0.01 && n2 <= 1.0 {
                return v / v.norm();
            }
        }
    }

    /// Target 0's exact bearings at the current step from the agent and
    /// from two team-mates on its orbit 120° either side of it, in that
    /// order (a team of three's bearings, as a distributed agent fuses
    /// them). Call before [`scan`](Self::scan), which steps on.
    pub fn team_bearings(&self) -> [TeamBearing; 3] {
        let target = self.target(0);
        let offset = self.agent() - target;
        let (c, s) = (-0.5f32, 0.866_025_4f32);
        let mates = [
            offset,
            Vec2::new(c * offset.x - s * offset.y, s * offset.x + c * offset.y),
            Vec2::new(c * offset.x + s * offset.y, -s * offset.x + c * offset.y),
        ];
        mates.map(|o| TeamBearing::new(-o / o.norm(), target + o, 0))
    }

    /// The current step's scan (the three targets' bearings, then
    /// [`CLUTTER`] clutter bearings), then one step on.
    pub fn scan(&mut self) -> Scan {
        let agent = self.agent();
        let velocity = match self.previous_agent {
            Some(p) => (agent - p) / self.dt,
            None => {
                // The orbit's tangent plus target 0's velocity.
                let tangent = Vec2::new(-self.phase.y, self.phase.x);
                Vec2::new(VELOCITY[0][0], VELOCITY[0][1]) + tangent * ORBIT_SPEED
            }
        };
        let mut scan = Scan::new(agent, velocity);
        for i in 0..TARGETS {
            let d = self.target(i) - agent;
            scan.push(d / d.norm());
        }
        for _ in 0..CLUTTER {
            let c = self.clutter();
            scan.push(c);
        }
        self.previous_agent = Some(agent);
        let (c, s) = self.rotation;
        let p = self.phase;
        let rotated = Vec2::new(c * p.x - s * p.y, s * p.x + c * p.y);
        self.phase = rotated / rotated.norm();
        self.step += 1;
        scan
    }
}
