//! The team's network (`[network]`): who hears whom, what is lost, how late.
//!
//! At every step `k` each agent broadcasts one [`Message`]: the bearing it
//! measured at `k` (non-finite through a dropout), the position it took it
//! from, its last velocity and `k` itself. A message from agent `s` reaches agent `r` when the
//! topology links them, it is not lost, and `latency_steps` steps have
//! passed: agent `r` uses it from step `k + latency_steps` on. Each agent
//! uses only what has reached it by its own step.
//!
//! ```toml
//! [network]
//! topology = "all"      # "ring" (agents a − 1 and a + 1), or "none"
//! loss = 0.1            # probability a message is lost, in [0, 1)
//! loss_burst = 1.0      # mean burst length (steps); 1: i.i.d.
//! latency_steps = 2     # 0..=64
//! ```
//!
//! Losses draw from stream [`Stream::NetworkLoss`] of each sender (one
//! uniform per other agent and step, in receiver order, whether or not
//! the topology links them), so neither the topology nor the loss rate
//! shifts any other random stream.

use alloc::format;
use alloc::vec::Vec;

use serde::{Deserialize, Serialize};

use crate::error::{SimError, invalid};
use crate::rng::{CounterRng, Stream};

/// The longest network latency (steps), the fused filters' longest lag.
pub const MAX_LATENCY_STEPS: u32 = bn_estimators::filter::MAX_FUSED_LAG;

/// Which agents hear each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Topology {
    /// Every agent hears every other.
    #[default]
    All,
    /// Agent `a` hears agents `a − 1` and `a + 1` (mod `N`): its
    /// neighbours in the orbit's order.
    Ring,
    /// No messages at all.
    None,
}

impl Topology {
    /// The topology's name in `[network] topology`.
    pub fn name(self) -> &'static str {
        match self {
            Self::All => "all",
            Self::Ring => "ring",
            Self::None => "none",
        }
    }

    /// True when agent `receiver` hears agent `sender` in a team of `n`.
    pub fn links(self, sender: usize, receiver: usize, n: usize) -> bool {
        if sender == receiver {
            return false;
        }
        match self {
            Self::All => true,
            Self::Ring => (sender + 1) % n == receiver || (receiver + 1) % n == sender,
            Self::None => false,
        }
    }
}

/// `[network]`: the team's links.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NetworkSpec {
    /// Which agents hear each other.
    pub topology: Topology,
    /// Probability that a message is lost, in `[0, 1)`.
    pub loss: f64,
    /// Mean length of a loss burst (steps, `≥ 1`; 1: i.i.d.), the same
    /// Gilbert model as the sensor's `dropout_burst`, per link.
    pub loss_burst: f64,
    /// Steps from sending to use, in `0..=64`.
    pub latency_steps: u32,
}

impl Default for NetworkSpec {
    fn default() -> Self {
        Self {
            topology: Topology::All,
            loss: 0.0,
            loss_burst: 1.0,
            latency_steps: 0,
        }
    }
}

impl NetworkSpec {
    /// True for the default, perfect network (left out of the JSON).
    pub fn is_perfect(&self) -> bool {
        *self == Self::default()
    }

    /// Checks the fields (errors name them).
    pub fn validate(&self) -> Result<(), SimError> {
        let l = self.loss;
        if !(l.is_finite() && (0.0..1.0).contains(&l)) {
            return Err(invalid(
                "network.loss",
                format!("must be finite, in [0, 1), got {l}"),
            ));
        }
        let b = self.loss_burst;
        if !(b.is_finite() && (1.0..=1e6).contains(&b)) {
            return Err(invalid(
                "network.loss_burst",
                format!("must be finite, in [1, 1e6] steps, got {b}"),
            ));
        }
        if self.latency_steps > MAX_LATENCY_STEPS {
            return Err(invalid(
                "network.latency_steps",
                format!(
                    "must be in 0..={MAX_LATENCY_STEPS}, got {}",
                    self.latency_steps
                ),
            ));
        }
        Ok(())
    }
}

/// What an agent broadcasts at each step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Message {
    /// The measured unit bearing (non-finite through a dropout).
    pub bearing: bn_estimators::math::Vec2,
    /// Where the agent took it (the position its own estimators see).
    pub position: bn_estimators::math::Vec2,
    /// The agent's last velocity `u(k − 1)` (as its estimators see it).
    pub velocity: bn_estimators::math::Vec2,
    /// The step it was taken at.
    pub step: u32,
}

impl Message {
    /// Where the sender is at step `k` by dead reckoning: its position
    /// moved on by its last velocity for the `k − step` steps of `dt`
    /// since (the position itself for a message of step `k`).
    pub fn dead_reckoned(&self, k: usize, dt: f32) -> bn_estimators::math::Vec2 {
        let lag = k.saturating_sub(self.step as usize) as f32;
        if lag == 0.0 {
            self.position
        } else {
            self.position + self.velocity * (lag * dt)
        }
    }
}

/// One trial's network: every sender's recent messages and every link's
/// losses, in fixed rings of `latency_steps + 1` steps.
#[derive(Debug, Clone)]
pub struct Network {
    spec: NetworkSpec,
    agents: usize,
    /// Per sender, its loss stream.
    rngs: Vec<CounterRng>,
    /// Per link `(sender, receiver)`, whether it is in a loss burst.
    in_burst: Vec<bool>,
    /// `sent[slot · N + sender]`: the message of the step in that slot.
    sent: Vec<Option<Message>>,
    /// `arrives[(slot · N + sender) · N + receiver]`: not lost on that link.
    arrives: Vec<bool>,
    /// `latest[receiver · N + sender]`: the newest message that reached
    /// `receiver` from `sender`.
    latest: Vec<Option<Message>>,
}

impl Network {
    /// The network of trial `index` for a team of `agents`.
    pub fn new(spec: NetworkSpec, seed: u64, index: usize, agents: usize) -> Self {
        let slots = spec.latency_steps as usize + 1;
        Self {
            spec,
            agents,
            rngs: (0..agents)
                .map(|a| CounterRng::for_agent(seed, index as u64, Stream::NetworkLoss, a))
                .collect(),
            in_burst: alloc::vec![false; agents * agents],
            sent: alloc::vec![None; slots * agents],
            arrives: alloc::vec![false; slots * agents * agents],
            latest: alloc::vec![None; agents * agents],
        }
    }

    /// The network's settings.
    pub fn spec(&self) -> &NetworkSpec {
        &self.spec
    }

    /// Sends step `k`'s messages (one per agent, in agent order), then
    /// delivers what reaches each agent at `k`.
    pub fn exchange(&mut self, k: usize, messages: &[Message]) {
        let n = self.agents;
        let slots = self.spec.latency_steps as usize + 1;
        let slot = k % slots;
        for (s, m) in messages.iter().enumerate().take(n) {
            self.sent[slot * n + s] = Some(*m);
            for r in 0..n {
                if r == s {
                    continue;
                }
                let u = self.rngs[s].uniform01();
                let lost = crate::rng::gilbert(
                    u,
                    self.spec.loss,
                    self.spec.loss_burst,
                    &mut self.in_burst[s * n + r],
                );
                let linked = self.spec.topology.links(s, r, n);
                self.arrives[(slot * n + s) * n + r] = linked && !lost;
            }
        }
        // What was sent `latency_steps` ago arrives now.
        let Some(from) = k.checked_sub(self.spec.latency_steps as usize) else {
            return;
        };
        let slot = from % slots;
        for s in 0..n {
            for r in 0..n {
                if self.arrives[(slot * n + s) * n + r] {
                    self.latest[r * n + s] = self.sent[slot * n + s];
                }
            }
        }
    }

    /// The message from `sender` that reached `receiver` at step `k` (sent
    /// at `k − latency_steps`), if any: valid after [`exchange`](Self::exchange) of `k`.
    pub fn arrived(&self, k: usize, sender: usize, receiver: usize) -> Option<Message> {
        let from = k.checked_sub(self.spec.latency_steps as usize)?;
        let n = self.agents;
        let slot = from % (self.spec.latency_steps as usize + 1);
        self.arrives[(slot * n + sender) * n + receiver]
            .then(|| self.sent[slot * n + sender])
            .flatten()
    }

    /// The newest message from `sender` that has reached `receiver`.
    pub fn latest(&self, sender: usize, receiver: usize) -> Option<Message> {
        self.latest[receiver * self.agents + sender]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(k: usize) -> Message {
        Message {
            bearing: bn_estimators::math::Vec2::new(1.0, 0.0),
            position: bn_estimators::math::Vec2::new(k as f32, 0.0),
            velocity: bn_estimators::math::Vec2::new(1.0, 0.0),
            step: k as u32,
        }
    }

    #[test]
    fn a_perfect_network_delivers_everything_after_the_latency() {
        let spec = NetworkSpec {
            latency_steps: 2,
            ..NetworkSpec::default()
        };
        let mut net = Network::new(spec, 1, 0, 3);
        for k in 0..10 {
            net.exchange(k, &[message(k); 3]);
            let got = net.arrived(k, 0, 1);
            if k < 2 {
                assert_eq!(got, None);
            } else {
                assert_eq!(got.unwrap().step as usize, k - 2);
                assert_eq!(net.latest(2, 1).unwrap().step as usize, k - 2);
            }
            assert_eq!(net.arrived(k, 1, 1), None);
        }
        let m = message(3);
        assert_eq!(m.dead_reckoned(3, 0.5), m.position);
        assert_eq!(m.dead_reckoned(5, 0.5).x, 4.0);
    }

    #[test]
    fn the_ring_links_neighbours_only_and_losses_match_the_rate() {
        assert!(Topology::Ring.links(0, 1, 4) && Topology::Ring.links(0, 3, 4));
        assert!(!Topology::Ring.links(0, 2, 4));
        assert!(!Topology::None.links(0, 1, 4) && !Topology::All.links(2, 2, 4));
        for burst in [1.0, 5.0] {
            let spec = NetworkSpec {
                loss: 0.3,
                loss_burst: burst,
                ..NetworkSpec::default()
            };
            let mut net = Network::new(spec, 9, 4, 2);
            let steps = 40_000;
            let got = (0..steps)
                .filter(|&k| {
                    net.exchange(k, &[message(k); 2]);
                    net.arrived(k, 0, 1).is_some()
                })
                .count();
            let rate = 1.0 - got as f64 / steps as f64;
            assert!((rate - 0.3).abs() < 0.02, "burst {burst}: loss {rate}");
        }
    }

    #[test]
    fn bad_networks_name_the_field() {
        let err = |n: NetworkSpec| n.validate().unwrap_err().to_string();
        assert!(
            err(NetworkSpec {
                loss: 1.0,
                ..NetworkSpec::default()
            })
            .contains("network.loss")
        );
        assert!(
            err(NetworkSpec {
                loss_burst: 0.5,
                ..NetworkSpec::default()
            })
            .contains("network.loss_burst")
        );
        assert!(
            err(NetworkSpec {
                latency_steps: 65,
                ..NetworkSpec::default()
            })
            .contains("network.latency_steps")
        );
    }
}
