//! One agent's scan: the unlabelled bearings it detected at one step.

use crate::math::{Vec2, is_finite};
use crate::observation::Observation;

/// The most bearings one [`Scan`] holds (detections and clutter together).
pub const MAX_SCAN: usize = 24;

/// The bearings one agent's sensor reported at one step, in no particular
/// order and without labels: some are targets, some clutter, and a target
/// it missed is simply absent. Fixed capacity ([`MAX_SCAN`]), no heap.
///
/// ```
/// use bn_estimators::tracker::Scan;
/// use bn_estimators::math::Vec2;
/// let mut scan = Scan::new(Vec2::new(15.0, 0.0), Vec2::zeros());
/// assert!(scan.push(Vec2::new(-1.0, 0.0)));
/// assert_eq!(scan.bearings().len(), 1);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scan {
    bearings: [Vec2; MAX_SCAN],
    len: usize,
    /// The agent's position `p_A(k)` when it took the scan.
    pub agent_position: Vec2,
    /// The velocity the agent applied over the previous step.
    pub agent_velocity: Vec2,
}

impl Scan {
    /// An empty scan taken from `agent_position`.
    pub const fn new(agent_position: Vec2, agent_velocity: Vec2) -> Self {
        Self {
            bearings: [Vec2::new(0.0, 0.0); MAX_SCAN],
            len: 0,
            agent_position,
            agent_velocity,
        }
    }

    /// The scan of a single-target observation: its bearing when it has
    /// one (finite and non-zero), else nothing.
    pub fn of_observation(observation: &Observation) -> Self {
        let mut scan = Self::new(observation.agent_position, observation.agent_velocity);
        scan.push(observation.bearing);
        scan
    }

    /// Adds a unit bearing; returns false (and adds nothing) when the scan
    /// is full or the bearing is not finite or zero.
    pub fn push(&mut self, bearing: Vec2) -> bool {
        let usable = is_finite(&bearing) && (bearing.x != 0.0 || bearing.y != 0.0);
        if !usable || self.len == MAX_SCAN {
            return false;
        }
        self.bearings[self.len] = bearing;
        self.len += 1;
        true
    }

    /// Removes every bearing and moves the scan to `agent_position`.
    pub fn clear(&mut self, agent_position: Vec2, agent_velocity: Vec2) {
        self.len = 0;
        self.agent_position = agent_position;
        self.agent_velocity = agent_velocity;
    }

    /// The bearings, in the order the sensor reported them.
    pub fn bearings(&self) -> &[Vec2] {
        &self.bearings[..self.len]
    }

    /// Mutable access to the bearings (a simulator shuffling its scan).
    pub fn bearings_mut(&mut self) -> &mut [Vec2] {
        &mut self.bearings[..self.len]
    }

    /// The number of bearings.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True without any bearing.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}
