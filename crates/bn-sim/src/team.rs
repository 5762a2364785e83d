//! The team of a scenario (`[team]`): how many agents, where they start,
//! the spacing rule and the minimum separation.
//!
//! A scenario without `[team]` (or with `agents = 1`) is a team of one: the
//! single agent of every earlier scenario, bit for bit. Agent 0 is that
//! agent: it starts at `initial.agent_position` (or `initial.agent_polar`)
//! and draws from the trial's streams exactly as before; agent `a ≥ 1` has
//! streams of its own ([`CounterRng::for_agent`](crate::rng::CounterRng::for_agent)),
//! so adding an agent never changes the target's path or agent 0's sensor.
//!
//! ```toml
//! [team]
//! agents = 3                 # 1..=16
//! spacing = "informative"    # or "even"
//! min_separation = 2.0       # m
//! # positions = [[15.0, 0.0], [0.0, 15.0], [-15.0, 0.0]]   # else clustered
//! ```
//!
//! Without `positions` the team starts *clustered*: agent `a` at the range
//! of agent 0 from the target's start, `a · 0.3` rad counter-clockwise of
//! agent 0, so the spacing has to be reached.
//!
//! The agents orbit counter-clockwise, and agent `a`'s *agent ahead* is
//! the nearest agent counter-clockwise of it (at the clustered start,
//! agent `a + 1`; agent `N − 1`'s is agent 0). The team's order is not
//! fixed: two agents that pass each other (at different radii, or on a
//! stale message) swap roles, and a team cannot settle in a reversed
//! order with every gap off by the same amount. The spacing rule gives
//! every agent's target gap ([`TeamSpec::target_gaps`]): all even for
//! `N ≥ 3`, so that any order is the rule's.

use alloc::format;
use alloc::vec::Vec;

use serde::{Deserialize, Serialize};

use crate::error::{SimError, invalid};
use crate::math::Vec2;

/// The largest team (agents).
pub const MAX_AGENTS: usize = 16;

/// The clustered start's angle between neighbours (rad).
pub const CLUSTER_ANGLE: f64 = 0.3;

/// How the team spreads around the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Spacing {
    /// Even gaps `2π/N` for `N ≥ 3`, and 90° (with 270° back) for `N = 2`:
    /// two agents 180° apart are collinear with the target and their
    /// bearings do not triangulate, two agents 90° apart triangulate best.
    #[default]
    Informative,
    /// Even gaps `2π/N` for every `N` (180° for two agents).
    Even,
}

impl Spacing {
    /// The rule's name in `[team] spacing`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Informative => "informative",
            Self::Even => "even",
        }
    }
}

/// `[team]`: the agents of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TeamSpec {
    /// Number of agents `N`, in `1..=16` ([`MAX_AGENTS`]).
    pub agents: usize,
    /// Explicit start positions, one `[x, y]` per agent (m); empty for the
    /// clustered default. Agent 0's replaces `initial.agent_position`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub positions: Vec<[f64; 2]>,
    /// The spacing rule the team's laws and the spacing metric use.
    pub spacing: Spacing,
    /// No two agents closer than this (m), enforced on the commanded steps;
    /// 0 turns the rule off.
    pub min_separation: f64,
}

impl Default for TeamSpec {
    fn default() -> Self {
        Self {
            agents: 1,
            positions: Vec::new(),
            spacing: Spacing::Informative,
            min_separation: 2.0,
        }
    }
}

impl TeamSpec {
    /// True for a team of one with default settings (left out of the JSON).
    pub fn is_single(&self) -> bool {
        *self == Self::default()
    }

    /// True for more than one agent.
    pub fn is_team(&self) -> bool {
        self.agents > 1
    }

    /// The target gaps (rad), one per agent: `gaps[a]` is the gap from
    /// agent `a` to the agent ahead. They sum to `2π`.
    pub fn target_gaps(&self) -> Vec<f64> {
        let n = self.agents.max(1);
        let tau = core::f64::consts::TAU;
        let g = match (self.spacing, n) {
            (Spacing::Informative, 2) => core::f64::consts::FRAC_PI_2,
            _ => tau / n as f64,
        };
        let mut gaps = alloc::vec![g; n];
        gaps[n - 1] = tau - g * (n - 1) as f64;
        gaps
    }

    /// The start of agent `a` given agent 0's start and the target's.
    pub fn start(&self, agent: usize, agent0: Vec2, target: Vec2) -> Vec2 {
        if let Some(&[x, y]) = self.positions.get(agent) {
            return Vec2::new(x, y);
        }
        if agent == 0 {
            return agent0;
        }
        let d = agent0 - target;
        let (range, angle) = (d.norm(), d.y.atan2(d.x) + agent as f64 * CLUSTER_ANGLE);
        target + Vec2::new(angle.cos(), angle.sin()) * range
    }

    /// An error naming `team.agents` when the team has more than one agent:
    /// for the outputs that take one agent so far (`what` names them).
    pub fn require_single(&self, what: &str) -> Result<(), SimError> {
        if self.is_team() {
            return Err(invalid(
                "team.agents",
                format!(
                    "{what} takes a team of one for now, got {} agents (evaluate teams with `bn-cli eval` or `summarize`)",
                    self.agents
                ),
            ));
        }
        Ok(())
    }

    /// Checks the fields (errors name them).
    pub fn validate(&self, target_start: [f64; 2]) -> Result<(), SimError> {
        if self.agents == 0 || self.agents > MAX_AGENTS {
            return Err(invalid(
                "team.agents",
                format!("must be in 1..={MAX_AGENTS}, got {}", self.agents),
            ));
        }
        let s = self.min_separation;
        if !(s.is_finite() && (0.0..=1e3).contains(&s)) {
            return Err(invalid(
                "team.min_separation",
                format!("must be finite, in [0, 1000] m, got {s}"),
            ));
        }
        if self.positions.is_empty() {
            return Ok(());
        }
        if self.positions.len() != self.agents {
            return Err(invalid(
                "team.positions",
                format!(
                    "has {} positions for {} agents (give one per agent, or none for the clustered start)",
                    self.positions.len(),
                    self.agents
                ),
            ));
        }
        for (a, p) in self.positions.iter().enumerate() {
            if p.iter()
                .any(|v| !v.is_finite() || v.abs() > crate::limits::MAX_POSITION)
            {
                return Err(invalid(
                    format!("team.positions[{a}]"),
                    format!("must be finite (and within 1e7 m), got {p:?}"),
                ));
            }
            if *p == target_start {
                return Err(invalid(
                    format!("team.positions[{a}]"),
                    "must differ from initial.target_position (the bearing is undefined)",
                ));
            }
            if let Some(b) = self.positions[..a].iter().position(|q| q == p) {
                return Err(invalid(
                    format!("team.positions[{a}]"),
                    format!("coincides with team.positions[{b}] ({p:?})"),
                ));
            }
        }
        Ok(())
    }
}

/// The separation rule on a team's commanded steps: where two agents'
/// next positions `p + u dt` would be closer than `min_separation`, both
/// are pushed apart along the line between them, each by half the
/// shortfall (a little more, so that rounding leaves them at the minimum),
/// pair by pair in index order, in passes until no pair is too close (at
/// most `N` passes). Only changed commands are rewritten. Returns how many
/// pushes it made; 0 when `min_separation` is 0.
pub fn separate(positions: &[Vec2], commands: &mut [Vec2], min_separation: f64, dt: f64) -> u32 {
    let n = positions.len().min(commands.len()).min(MAX_AGENTS);
    if min_separation <= 0.0 || n < 2 {
        return 0;
    }
    let mut next = [Vec2::zeros(); MAX_AGENTS];
    for a in 0..n {
        next[a] = positions[a] + commands[a] * dt;
    }
    let mut moved = [false; MAX_AGENTS];
    let mut pushes = 0u32;
    let want = min_separation * (1.0 + 1e-9);
    for _ in 0..n {
        let mut changed = false;
        for a in 0..n {
            for b in a + 1..n {
                let d = next[a] - next[b];
                let dist = d.norm();
                if dist.is_nan() || dist >= min_separation {
                    continue;
                }
                let from_now = positions[a] - positions[b];
                let dir = if dist > 1e-9 {
                    d / dist
                } else if from_now.norm() > 1e-9 {
                    from_now / from_now.norm()
                } else {
                    Vec2::new(1.0, 0.0)
                };
                let push = dir * ((want - dist) / 2.0);
                next[a] += push;
                next[b] -= push;
                moved[a] = true;
                moved[b] = true;
                pushes = pushes.saturating_add(1);
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    for a in 0..n {
        if moved[a] {
            commands[a] = (next[a] - positions[a]) / dt;
        }
    }
    pushes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_sum_to_a_turn() {
        for n in 1..=MAX_AGENTS {
            for spacing in [Spacing::Informative, Spacing::Even] {
                let t = TeamSpec {
                    agents: n,
                    spacing,
                    ..TeamSpec::default()
                };
                let sum: f64 = t.target_gaps().iter().sum();
                assert!(
                    (sum - core::f64::consts::TAU).abs() < 1e-12,
                    "{n} {spacing:?}"
                );
            }
        }
        let two = TeamSpec {
            agents: 2,
            ..TeamSpec::default()
        };
        let g = two.target_gaps();
        assert!(
            (g[0].to_degrees() - 90.0).abs() < 1e-9 && (g[1].to_degrees() - 270.0).abs() < 1e-9
        );
    }

    #[test]
    fn the_clustered_start_fans_out_from_agent_0() {
        let t = TeamSpec {
            agents: 3,
            ..TeamSpec::default()
        };
        let (a0, target) = (Vec2::new(15.0, 0.0), Vec2::zeros());
        assert_eq!(t.start(0, a0, target), a0);
        let a2 = t.start(2, a0, target);
        assert!((a2.norm() - 15.0).abs() < 1e-12);
        assert!((a2.y.atan2(a2.x) - 0.6).abs() < 1e-12);
    }

    #[test]
    fn separation_pushes_close_pairs_apart_and_leaves_the_rest() {
        let positions = [
            Vec2::new(0.0, 0.0),
            Vec2::new(3.0, 0.0),
            Vec2::new(20.0, 0.0),
        ];
        // The first two would meet at x = 1.5; the third moves freely.
        let mut commands = [
            Vec2::new(75.0, 0.0),
            Vec2::new(-75.0, 0.0),
            Vec2::new(5.0, 1.0),
        ];
        let dt = 0.02;
        assert_eq!(separate(&positions, &mut commands, 2.0, dt), 1);
        let next = |a: usize| positions[a] + commands[a] * dt;
        assert!(((next(0) - next(1)).norm() - 2.0).abs() < 1e-6);
        assert_eq!(commands[2], Vec2::new(5.0, 1.0));
        let mut free = [Vec2::new(1.0, 0.0), Vec2::new(-1.0, 0.0), Vec2::zeros()];
        assert_eq!(separate(&positions, &mut free, 0.0, dt), 0);
        assert_eq!(separate(&positions, &mut free, 2.0, dt), 0);
    }

    #[test]
    fn bad_teams_name_the_field() {
        let err = |t: TeamSpec| t.validate([0.0, 0.0]).unwrap_err().to_string();
        assert!(
            err(TeamSpec {
                agents: 0,
                ..TeamSpec::default()
            })
            .contains("team.agents")
        );
        assert!(
            err(TeamSpec {
                agents: 17,
                ..TeamSpec::default()
            })
            .contains("team.agents")
        );
        let twins = TeamSpec {
            agents: 2,
            positions: alloc::vec![[1.0, 2.0], [1.0, 2.0]],
            ..TeamSpec::default()
        };
        assert!(err(twins).contains("team.positions[1]"));
        let short = TeamSpec {
            agents: 3,
            positions: alloc::vec![[1.0, 2.0]],
            ..TeamSpec::default()
        };
        assert!(err(short).contains("team.positions"));
        let bad = TeamSpec {
            min_separation: f64::NAN,
            ..TeamSpec::default()
        };
        assert!(err(bad).contains("team.min_separation"));
    }
}
