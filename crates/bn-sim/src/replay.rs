//! Open-loop replay: any estimator run on recorded observations (a flight
//! log, or a recording of this simulator), with no controller and no
//! ground truth.
//!
//! ```
//! use bn_sim::replay::{Recorded, replay};
//! use bn_sim::{Models, Scenario};
//!
//! let scenario = Scenario::preset("nonholonomic").unwrap();
//! // Two steps of one trial: the target due west of the agent, then north-west.
//! let log = Recorded {
//!     bearing: vec![[-1.0, 0.0], [-0.7071, 0.7071]],
//!     agent_velocity: vec![[0.0, 0.0], [0.0, 60.0]],
//!     agent_position: vec![[15.0, 0.0], [15.0, 1.2]],
//! };
//! let out = replay(&scenario, &Models::default(), "ekf", &[log]).unwrap();
//! assert_eq!(out[0].estimates.len(), 2);
//! assert!(out[0].covariances[1].iter().all(|v| v.is_finite()));
//! ```

use alloc::format;
use alloc::vec::Vec;

use bn_estimators::{Estimate, Observation};

use crate::error::{SimError, invalid};
use crate::estimator::{Measurement, TrialEstimator};
use crate::math::Vec2;
use crate::method::{Registry, Setup, builtin};
use crate::models::Models;
use crate::runner::par_map;
use crate::scenario::Scenario;

/// One recorded trial: per step the unit bearing agent → target (a
/// non-finite one means no measurement), the agent velocity applied over
/// the previous step and the agent position, all in the world frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recorded {
    /// Unit bearing `φ(k)` (`[x, y]`).
    pub bearing: Vec<[f32; 2]>,
    /// Agent velocity `u(k − 1)` (`[x, y]`, m/s; zero at the first step).
    pub agent_velocity: Vec<[f32; 2]>,
    /// Agent position `p_A(k)` (`[x, y]`, m).
    pub agent_position: Vec<[f32; 2]>,
}

impl Recorded {
    /// The number of steps, or an error naming the arrays when their
    /// lengths differ.
    pub fn steps(&self) -> Result<usize, SimError> {
        let n = self.bearing.len();
        if self.agent_velocity.len() != n || self.agent_position.len() != n {
            return Err(invalid(
                "replay input",
                format!(
                    "bearing, agent_velocity and agent_position must have the same length, got {}, {} and {}",
                    n,
                    self.agent_velocity.len(),
                    self.agent_position.len()
                ),
            ));
        }
        Ok(n)
    }
}

/// What an estimator made of one recorded trial.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Replayed {
    /// Per step `[d̂_x, d̂_y, v̂_x, v̂_y]` (NaN where the step failed).
    pub estimates: Vec<[f32; 4]>,
    /// Per step the row-major 4 × 4 covariance of the estimate (NaN for an
    /// estimator without one, or where the step failed).
    pub covariances: Vec<[f32; 16]>,
    /// Per step: whether the estimator's step failed (numerically). The
    /// filter then keeps its last good state and goes on.
    pub failed: Vec<bool>,
}

/// Runs estimator `estimator` (a registry name such as `ekf`; parameters
/// from `scenario`'s `[estimators.NAME]` table, the time step and prior
/// from `scenario`) on every trial of `trials`, in parallel. Trial `i` is
/// built as trial `i` of the scenario, so an estimator with its own random
/// stream (the particle filter) draws from `(scenario.seed, i)`.
///
/// # Errors
/// An unknown estimator, one that needs ground truth (`oracle`), bad
/// parameters or weights, or arrays of different lengths.
pub fn replay(
    scenario: &Scenario,
    models: &Models,
    estimator: &str,
    trials: &[Recorded],
) -> Result<Vec<Replayed>, SimError> {
    replay_from(scenario, models, estimator, trials, 0)
}

/// [`replay`] of trials `first, first + 1, …`: `trials[i]` is built as
/// trial `first + i` of the scenario. Replaying a batch in consecutive
/// slices this way gives what one [`replay`] of the whole batch gives.
pub fn replay_from(
    scenario: &Scenario,
    models: &Models,
    estimator: &str,
    trials: &[Recorded],
    first: usize,
) -> Result<Vec<Replayed>, SimError> {
    scenario.validate()?;
    if first.checked_add(trials.len()).is_none() {
        return Err(invalid("trial index", "overflows"));
    }
    let entry = Registry::builtin().estimator(estimator)?;
    if core::ptr::eq(entry, &builtin::ORACLE) {
        return Err(invalid(
            "estimator",
            "`oracle` needs the ground truth, which a recording does not have",
        ));
    }
    for t in trials {
        t.steps()?;
    }
    // Built once up front: bad parameters fail before any work.
    (entry.build)(&Setup::for_estimator(scenario, models, entry))?;
    let jobs: Vec<(usize, &Recorded)> = trials.iter().enumerate().collect();
    par_map(jobs, |(index, rec)| {
        let mut est = (entry.build)(
            &Setup::for_estimator(scenario, models, entry).with_trial(first + index),
        )?;
        let steps = rec.bearing.len();
        let mut out = Replayed {
            estimates: Vec::with_capacity(steps),
            covariances: Vec::with_capacity(steps),
            failed: Vec::with_capacity(steps),
        };
        let v = |a: &[f32; 2]| Vec2::new(f64::from(a[0]), f64::from(a[1]));
        for k in 0..steps {
            let observation = Observation {
                bearing: bn_estimators::math::Vec2::new(rec.bearing[k][0], rec.bearing[k][1]),
                agent_velocity: bn_estimators::math::Vec2::new(
                    rec.agent_velocity[k][0],
                    rec.agent_velocity[k][1],
                ),
                agent_position: bn_estimators::math::Vec2::new(
                    rec.agent_position[k][0],
                    rec.agent_position[k][1],
                ),
            };
            let m = Measurement {
                bearing: v(&rec.bearing[k]),
                observation,
                truth: Estimate::UNAVAILABLE,
                target_position: Vec2::new(f64::NAN, f64::NAN),
                target_velocity: Vec2::new(f64::NAN, f64::NAN),
                range: f64::NAN,
            };
            match est.estimate(&m) {
                Ok(e) => {
                    let d = e.relative_position;
                    let vt = e.target_velocity;
                    out.estimates.push([d.x, d.y, vt.x, vt.y]);
                    let mut c = [f32::NAN; 16];
                    if let Some(p) = e.covariance {
                        for i in 0..4 {
                            for j in 0..4 {
                                c[4 * i + j] = p[(i, j)];
                            }
                        }
                    }
                    out.covariances.push(c);
                    out.failed.push(false);
                }
                Err(_) => {
                    out.estimates.push([f32::NAN; 4]);
                    out.covariances.push([f32::NAN; 16]);
                    out.failed.push(true);
                }
            }
        }
        Ok(out)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Method;
    use crate::record::{field, record_trials};

    /// Replaying the EKF on a closed-loop recording of the EKF method gives
    /// back the estimates the loop used, bit for bit.
    #[test]
    fn replay_reproduces_the_closed_loop_estimates() {
        let mut scenario = Scenario::preset("nonholonomic").unwrap();
        scenario.steps = 200;
        let models = Models::default();
        let rec = record_trials(&scenario, Method::EKF, &models, None, &[0, 1]).unwrap();
        let col = |name: &str| field(name).unwrap();
        let (obs, rel, vel) = (
            col("observation"),
            col("estimate_relative"),
            col("estimate_velocity"),
        );
        let logs: Vec<Recorded> = (0..2)
            .map(|t| {
                let mut r = Recorded::default();
                for k in 0..scenario.steps {
                    let row = rec.row(t, k);
                    let o = &row[obs.offset..obs.offset + obs.width];
                    r.bearing.push([o[0], o[1]]);
                    r.agent_velocity.push([o[2], o[3]]);
                    let p = col("agent_position");
                    r.agent_position.push([row[p.offset], row[p.offset + 1]]);
                }
                r
            })
            .collect();
        let out = replay(&scenario, &models, "ekf", &logs).unwrap();
        for (t, replayed) in out.iter().enumerate() {
            for k in 0..scenario.steps {
                let row = rec.row(t, k);
                let d = &row[rel.offset..rel.offset + 2];
                let v = &row[vel.offset..vel.offset + 2];
                assert_eq!(
                    replayed.estimates[k],
                    [d[0], d[1], v[0], v[1]],
                    "trial {t} step {k}"
                );
            }
        }
    }

    #[test]
    fn bad_requests_are_errors() {
        let scenario = Scenario::preset("nonholonomic").unwrap();
        let models = Models::default();
        let short = Recorded {
            bearing: vec![[1.0, 0.0]],
            ..Recorded::default()
        };
        assert!(replay(&scenario, &models, "ekf", &[short]).is_err());
        assert!(replay(&scenario, &models, "oracle", &[]).is_err());
        assert!(replay(&scenario, &models, "nope", &[]).is_err());
    }
}
