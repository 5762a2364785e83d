//! Enclosing the group: the exact orbit law about the centroid of the
//! confirmed tracks, at a radius that keeps every track at least `d*` from
//! the agent (issue 32, `docs/targets.md`).

use bn_estimators::Estimate;
use bn_estimators::math::Vec2;
use bn_estimators::tracker::MAX_TRACKS;

use crate::controller::{ControlInput, Controller, TrackInput};
use crate::error::{ControlError, check_positive};
use crate::exact::ExactOrbitController;
use crate::gains::Gains;

/// The group a set of tracks makes, seen from the agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Group {
    /// The tracks' centroid `c`, relative to the agent (m).
    pub centroid: Vec2,
    /// The tracks' mean velocity, the centroid's (m/s).
    pub velocity: Vec2,
    /// The enclosing radius `R = max_i ‖p̂_i − c‖ + d*` (m).
    pub radius: f32,
}

impl Group {
    /// The group of `tracks` for clearance `d_star`, or `None` for no
    /// tracks (or a non-finite result).
    pub fn of(tracks: &[TrackInput], d_star: f32) -> Option<Self> {
        if tracks.is_empty() {
            return None;
        }
        let n = tracks.len() as f32;
        let mut centroid = Vec2::zeros();
        let mut velocity = Vec2::zeros();
        for t in tracks {
            centroid += t.relative_position;
            velocity += t.velocity;
        }
        centroid /= n;
        velocity /= n;
        let spread = tracks
            .iter()
            .map(|t| (t.relative_position - centroid).norm())
            .fold(0.0f32, f32::max);
        let radius = spread + d_star;
        let finite = bn_estimators::math::is_finite(&centroid)
            && bn_estimators::math::is_finite(&velocity)
            && radius.is_finite();
        finite.then_some(Self {
            centroid,
            velocity,
            radius,
        })
    }
}

/// The enclosing law: the agent circles the centroid `c` of the confirmed
/// tracks, treated as one virtual target moving at their mean velocity,
/// with the exact orbit law ([`ExactOrbitController`], its math unchanged)
/// at radius
///
/// ```text
/// R = max_i ‖p̂_i − c‖ + d*
/// ```
///
/// instead of `d*`. On that circle every track is at least `d*` from the
/// agent (`‖p_A − p̂_i‖ ≥ ‖p_A − c‖ − ‖p̂_i − c‖ ≥ d*`), and with a single
/// track the law is the exact orbit law about it. `R` follows the tracks
/// step by step; the range to `c` closes on it as `e^(−k_r dt)` per step,
/// and the agent moves at `k_t` m/s about `c` (turning `k_t dt / R` per
/// step).
///
/// The tracks come from [`Controller::observe_tracks`] (at most
/// [`MAX_TRACKS`]; non-finite ones are dropped). With none (no confirmed
/// track yet, a single-target estimator, or a scenario without scans) the
/// law is the exact orbit law at `d*` about the designated estimate of its
/// [`ControlInput`], today's behaviour. In a team it ignores the slots (the
/// gap is measured about the designated estimate, not the centroid): each
/// agent keeps the phase it reaches the circle with.
///
/// ```
/// use bn_control::{Controller, ControlInput, EncloseController, Gains, TrackInput};
/// use bn_estimators::{Estimate, math::Vec2};
/// let mut ctrl = EncloseController::new(Gains::PAPER, 0.02).unwrap();
/// // Two still tracks 10 m apart, centred 25 m east of the agent: R = 5 + 10.
/// let at = |x: f32| TrackInput { relative_position: Vec2::new(x, 0.0), velocity: Vec2::zeros() };
/// ctrl.observe_tracks(&[at(20.0), at(30.0)]);
/// let input = ControlInput {
///     step: 0,
///     bearing: Vec2::new(1.0, 0.0),
///     estimate: Estimate::new(Vec2::new(20.0, 0.0), Vec2::zeros()),
/// };
/// let u = ctrl.control(&input);
/// assert_eq!(ctrl.last_radius(), 15.0);
/// // The range to the centroid closes on R as e^(−k_r dt).
/// let range = (Vec2::new(25.0, 0.0) - u * 0.02).norm();
/// assert!((range - (15.0 + 10.0 * (-0.2f32).exp())).abs() < 1e-3);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncloseController {
    gains: Gains,
    dt: f32,
    /// The exact orbit law at `d*`, for a step without tracks.
    alone: ExactOrbitController,
    tracks: [TrackInput; MAX_TRACKS],
    count: usize,
    last_radius: f32,
}

impl EncloseController {
    /// Builds the law for gains `gains` (`d_star` is the clearance `d*`
    /// every track keeps) at period `dt` (s).
    ///
    /// # Errors
    /// [`ControlError::BadParameter`] for a non-finite or non-positive gain
    /// or `dt`.
    pub fn new(gains: Gains, dt: f32) -> Result<Self, ControlError> {
        let gains = gains.validated()?;
        let dt = check_positive("dt", dt)?;
        Ok(Self {
            gains,
            dt,
            alone: ExactOrbitController::new(gains, dt)?,
            tracks: [TrackInput::default(); MAX_TRACKS],
            count: 0,
            last_radius: gains.d_star,
        })
    }

    /// The gains the law was built with.
    pub fn gains(&self) -> Gains {
        self.gains
    }

    /// The radius (m) the last [`control`](Controller::control) orbited
    /// at: `R`, or `d*` without tracks.
    pub fn last_radius(&self) -> f32 {
        self.last_radius
    }

    /// The tracks of the last [`observe_tracks`](Controller::observe_tracks).
    pub fn tracks(&self) -> &[TrackInput] {
        &self.tracks[..self.count]
    }
}

impl Controller for EncloseController {
    fn observe_tracks(&mut self, tracks: &[TrackInput]) {
        self.count = 0;
        for t in tracks.iter().filter(|t| {
            bn_estimators::math::is_finite(&t.relative_position)
                && bn_estimators::math::is_finite(&t.velocity)
        }) {
            if self.count == MAX_TRACKS {
                break;
            }
            self.tracks[self.count] = *t;
            self.count += 1;
        }
    }

    fn control(&mut self, input: &ControlInput) -> Vec2 {
        let group = Group::of(self.tracks(), self.gains.d_star);
        let law = group.and_then(|g| {
            let at = Gains {
                d_star: g.radius,
                ..self.gains
            };
            Some((g, ExactOrbitController::new(at, self.dt).ok()?))
        });
        match law {
            Some((g, mut law)) => {
                self.last_radius = g.radius;
                law.control(&ControlInput {
                    step: input.step,
                    bearing: input.bearing,
                    estimate: Estimate::new(g.centroid, g.velocity),
                })
            }
            None => {
                self.last_radius = self.gains.d_star;
                self.alone.control(input)
            }
        }
    }

    fn reset(&mut self) {
        self.count = 0;
        self.last_radius = self.gains.d_star;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn still(x: f32, y: f32) -> Vec2 {
        Vec2::new(x, y)
    }

    /// Flies the law about three still tracks (their true positions) for
    /// `steps` steps from `start`; returns the agent's last position and
    /// its smallest distance to a track over the last half.
    fn fly(targets: &[Vec2; 3], start: Vec2, steps: usize) -> (Vec2, f32) {
        let dt = 0.02;
        let mut ctrl = EncloseController::new(Gains::PAPER, dt).unwrap();
        let mut agent = start;
        let mut clearance = f32::INFINITY;
        for k in 0..steps {
            let tracks = targets.map(|p| TrackInput {
                relative_position: p - agent,
                velocity: Vec2::zeros(),
            });
            ctrl.observe_tracks(&tracks);
            let d = targets[0] - agent;
            let u = ctrl.control(&ControlInput {
                step: k as u32,
                bearing: d / d.norm(),
                estimate: Estimate::new(d, Vec2::zeros()),
            });
            agent += u * dt;
            if k >= steps / 2 {
                for p in targets {
                    clearance = clearance.min((p - agent).norm());
                }
            }
        }
        (agent, clearance)
    }

    #[test]
    fn three_still_tracks_are_enclosed_at_r_about_their_centroid() {
        let targets = [still(0.0, 0.0), still(20.0, 10.0), still(20.0, -10.0)];
        let centroid = (targets[0] + targets[1] + targets[2]) / 3.0;
        let radius = targets
            .iter()
            .map(|p| (p - centroid).norm())
            .fold(0.0f32, f32::max)
            + 10.0;
        let (agent, clearance) = fly(&targets, still(-15.0, 0.0), 400);
        assert!(
            ((agent - centroid).norm() - radius).abs() < 1e-3,
            "{agent:?} {radius}"
        );
        assert!(clearance >= 10.0 - 1e-3, "{clearance}");
    }

    #[test]
    fn one_track_is_the_exact_orbit_law_and_none_falls_back_to_the_estimate() {
        let dt = 0.02;
        let input = ControlInput {
            step: 3,
            bearing: Vec2::new(1.0, 0.0),
            estimate: Estimate::new(Vec2::new(12.0, 1.0), Vec2::new(1.0, 2.0)),
        };
        let mut exact = ExactOrbitController::new(Gains::PAPER, dt).unwrap();
        let mut ctrl = EncloseController::new(Gains::PAPER, dt).unwrap();
        // No tracks: today's law on the designated estimate.
        assert_eq!(ctrl.control(&input), exact.control(&input));
        assert_eq!(ctrl.last_radius(), 10.0);
        // One track, at the estimate: the same law, R = d*.
        ctrl.observe_tracks(&[TrackInput {
            relative_position: input.estimate.relative_position,
            velocity: input.estimate.target_velocity,
        }]);
        assert_eq!(ctrl.control(&input), exact.control(&input));
        // Non-finite tracks are dropped; reset forgets the tracks.
        ctrl.observe_tracks(&[TrackInput {
            relative_position: Vec2::new(f32::NAN, 0.0),
            velocity: Vec2::zeros(),
        }]);
        assert!(ctrl.tracks().is_empty());
        ctrl.observe_tracks(&[TrackInput::default(); 20]);
        assert_eq!(ctrl.tracks().len(), MAX_TRACKS);
        ctrl.reset();
        assert!(ctrl.tracks().is_empty());
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(EncloseController::new(Gains::PAPER, 0.0).is_err());
        let bad = Gains {
            d_star: -1.0,
            ..Gains::PAPER
        };
        assert_eq!(
            EncloseController::new(bad, 0.02),
            Err(ControlError::BadParameter {
                name: "d_star",
                value: -1.0
            })
        );
    }
}
