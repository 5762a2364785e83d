#![allow(
    clippy::needless_range_loop,
    reason = "the loops index several fixed arrays (weights, marginals, bearings) in step"
)]
//! Joint probabilistic data association: the probability that each
//! bearing of a scan is each track's, over every feasible joint event.

use super::MAX_TRACKS;
use super::params::TrackerParams;
use super::scan::{MAX_SCAN, Scan};
use super::track::{BearingFit, Track, TrackStatus};
use crate::error::EstimatorError;
use crate::math::Real;

/// The most joint events one cluster of tracks is enumerated over; a
/// larger cluster takes Fitzgerald's cheap JPDA instead (see
/// [`marginals`]).
pub const MAX_EVENTS: u32 = 20_000;

/// The association probabilities of one scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marginals {
    /// `beta[t][j]`: the probability that bearing `j` is track `t`'s.
    pub beta: [[Real; MAX_SCAN]; MAX_TRACKS],
    /// `missed[t]`: the probability that no bearing is track `t`'s.
    pub missed: [Real; MAX_TRACKS],
    /// `gated_by_confirmed[j]`: some confirmed track gates bearing `j`.
    pub gated_by_confirmed: [bool; MAX_SCAN],
    /// `score[t]`: track `t`'s score increment, the expected log
    /// likelihood ratio under the association probabilities,
    /// `Σ_j β_tj ln(P_D L_tj / κ) + β_t0 ln(1 − P_D)`: a duplicate that
    /// shares a target's bearings with its track gains little and fades.
    pub score: [Real; MAX_TRACKS],
    /// Clusters that had more than [`MAX_EVENTS`] joint events and took the
    /// cheap approximation.
    pub approximated_clusters: u32,
}

/// The JPDA marginals of `scan` for `tracks` (Bar-Shalom, Daum & Huang
/// 2009). A joint event gives each track one gated bearing or none, and
/// each bearing at most one track; it weighs
/// `Π (P_D L_tj / κ) · Π (1 − P_D)` over its assigned pairs and its
/// missed tracks (`L_tj` the track's mixture likelihood of the bearing,
/// `κ = clutter_rate / 2π`). `β_tj` is the weight of the events that give
/// bearing `j` to track `t` over the weight of all of them.
///
/// Tracks that share no gated bearing, directly or through others, are
/// independent, so each cluster of tracks is enumerated on its own, depth
/// first with fixed stacks. A cluster with more than [`MAX_EVENTS`] events
/// takes Fitzgerald's cheap JPDA (1990) instead:
/// `β_tj = a_tj / (1 + S_t + S_j − a_tj)` with `a_tj = P_D L_tj / (κ (1 −
/// P_D))`, `S_t = Σ_j a_tj`, `S_j = Σ_t a_tj`.
pub fn marginals(
    tracks: &[Track],
    scan: &Scan,
    params: &TrackerParams,
) -> Result<Marginals, EstimatorError> {
    let bearings = scan.bearings();
    let (t_count, b_count) = (tracks.len().min(MAX_TRACKS), bearings.len());
    let mut out = Marginals {
        beta: [[0.0; MAX_SCAN]; MAX_TRACKS],
        missed: [1.0; MAX_TRACKS],
        gated_by_confirmed: [false; MAX_SCAN],
        score: [0.0; MAX_TRACKS],
        approximated_clusters: 0,
    };
    let r = params.bearing_std * params.bearing_std;
    let pd = params.detection_probability.min(0.999);
    let kappa = params.clutter_rate / core::f32::consts::TAU;
    // a[t][j]: the pair's weight relative to the track being missed (0:
    // not gated). In f64: a joint event multiplies up to 16 of them.
    let mut a = [[0.0f64; MAX_SCAN]; MAX_TRACKS];
    let mut log_ratio = [[0.0; MAX_SCAN]; MAX_TRACKS];
    let agent = scan.agent_position;
    for (t, track) in tracks.iter().enumerate().take(t_count) {
        for (j, b) in bearings.iter().enumerate() {
            let BearingFit { likelihood, gated } =
                track.fit(super::gnn::angle(b), &agent, r, params.gate);
            if gated && track.status == TrackStatus::Confirmed {
                out.gated_by_confirmed[j] = true;
            }
            if gated && likelihood > 0.0 && likelihood.is_finite() {
                a[t][j] = f64::from(pd * likelihood / (kappa * (1.0 - pd)));
                log_ratio[t][j] = libm::logf(pd * likelihood / kappa);
            }
        }
    }
    // Clusters: tracks joined through shared gated bearings.
    let mut cluster = [0usize; MAX_TRACKS];
    for (t, c) in cluster.iter_mut().enumerate() {
        *c = t;
    }
    let find = |cluster: &[usize; MAX_TRACKS], mut t: usize| {
        while cluster[t] != t {
            t = cluster[t];
        }
        t
    };
    for j in 0..b_count {
        let mut first = None;
        for t in 0..t_count {
            if a[t][j] > 0.0 {
                match first {
                    None => first = Some(t),
                    Some(f) => {
                        let (rf, rt) = (find(&cluster, f), find(&cluster, t));
                        if rf != rt {
                            cluster[rt.max(rf)] = rt.min(rf);
                        }
                    }
                }
            }
        }
    }
    let mut done = [false; MAX_TRACKS];
    for root in 0..t_count {
        if done[root] || find(&cluster, root) != root {
            continue;
        }
        let mut members = [0usize; MAX_TRACKS];
        let mut n = 0;
        for t in 0..t_count {
            if find(&cluster, t) == root {
                members[n] = t;
                n += 1;
                done[t] = true;
            }
        }
        if !enumerate(&members[..n], &a, b_count, &mut out) {
            cheap(&members[..n], &a, b_count, &mut out);
            out.approximated_clusters += 1;
        }
    }
    let log_miss = libm::logf(1.0 - pd);
    for t in 0..t_count {
        let mut score = out.missed[t] * log_miss;
        for j in 0..b_count {
            if out.beta[t][j] > 0.0 {
                score += out.beta[t][j] * log_ratio[t][j];
            }
        }
        out.score[t] = score;
    }
    Ok(out)
}

/// Exact marginals of one cluster by depth-first enumeration of its joint
/// events; false (nothing written) when it has more than [`MAX_EVENTS`].
fn enumerate(
    members: &[usize],
    a: &[[f64; MAX_SCAN]; MAX_TRACKS],
    b_count: usize,
    out: &mut Marginals,
) -> bool {
    let n = members.len();
    // choice[d]: 0 for missed, j + 1 for bearing j.
    let mut choice = [0usize; MAX_TRACKS];
    let mut weight = [1.0f64; MAX_TRACKS + 1];
    let mut used: u32 = 0;
    let mut acc = [[0.0f64; MAX_SCAN + 1]; MAX_TRACKS];
    let mut total = 0.0f64;
    let mut events = 0u32;
    let mut d = 0usize;
    // Walk: at depth d, `choice[d]` is the next option to try.
    loop {
        if d == n {
            events += 1;
            if events > MAX_EVENTS {
                return false;
            }
            let w = weight[n];
            total += w;
            for (k, &c) in choice.iter().enumerate().take(n) {
                acc[k][c] += w;
            }
            // Back up to the last depth and advance its choice.
            d -= 1;
            release(&mut used, choice[d]);
            choice[d] += 1;
            continue;
        }
        let t = members[d];
        // Find the next feasible option at this depth.
        let mut c = choice[d];
        while c > 0 && c <= b_count && (a[t][c - 1] <= 0.0 || used & (1 << (c - 1)) != 0) {
            c += 1;
        }
        if c > b_count {
            // Options exhausted: back up.
            choice[d] = 0;
            if d == 0 {
                break;
            }
            d -= 1;
            release(&mut used, choice[d]);
            choice[d] += 1;
            continue;
        }
        choice[d] = c;
        weight[d + 1] = if c == 0 {
            weight[d]
        } else {
            used |= 1 << (c - 1);
            weight[d] * a[t][c - 1]
        };
        d += 1;
        if d < n {
            choice[d] = 0;
        }
    }
    if !(total > 0.0 && total.is_finite()) {
        return false;
    }
    for (k, &t) in members.iter().enumerate() {
        out.missed[t] = (acc[k][0] / total) as Real;
        for j in 0..b_count {
            out.beta[t][j] = (acc[k][j + 1] / total) as Real;
        }
    }
    true
}

/// Clears bearing `choice − 1` from `used` (nothing for a miss).
#[inline]
fn release(used: &mut u32, choice: usize) {
    if choice > 0 {
        *used &= !(1 << (choice - 1));
    }
}

/// Fitzgerald's cheap JPDA for one cluster.
fn cheap(
    members: &[usize],
    a: &[[f64; MAX_SCAN]; MAX_TRACKS],
    b_count: usize,
    out: &mut Marginals,
) {
    for &t in members {
        let s_t: f64 = a[t][..b_count].iter().sum();
        let mut sum = 0.0;
        for j in 0..b_count {
            if a[t][j] <= 0.0 {
                continue;
            }
            let s_j: f64 = members.iter().map(|&u| a[u][j]).sum();
            let beta = a[t][j] / (1.0 + s_t + s_j - a[t][j]);
            out.beta[t][j] = beta as Real;
            sum += beta;
        }
        out.missed[t] = (1.0 - sum).max(0.0) as Real;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec2;
    use crate::tracker::track::RangeBank;

    fn bank() -> RangeBank {
        RangeBank {
            min_range: 5.0,
            max_range: 6.0,
            count: 1,
            velocity_std: 0.1,
            bearing_std: 0.01,
        }
    }

    #[test]
    fn marginals_sum_to_one_and_match_a_hand_count() {
        let agent = Vec2::zeros();
        // Two tracks 0.02 rad apart, three bearings between and around.
        let t0 = Track::start(0, &Vec2::new(1.0, 0.0), &agent, &bank());
        let t1 = Track::start(
            1,
            &Vec2::new(libm::cosf(0.02), libm::sinf(0.02)),
            &agent,
            &bank(),
        );
        let mut scan = Scan::new(agent, Vec2::zeros());
        for a in [0.0f32, 0.01, 0.02] {
            scan.push(Vec2::new(libm::cosf(a), libm::sinf(a)));
        }
        let params = TrackerParams {
            gate: 100.0,
            ..TrackerParams::new(0.02, Vec2::zeros())
        };
        let m = marginals(&[t0, t1], &scan, &params).unwrap();
        assert_eq!(m.approximated_clusters, 0);
        for t in 0..2 {
            let sum: f32 = m.missed[t] + m.beta[t][..3].iter().sum::<f32>();
            assert!((sum - 1.0).abs() < 1e-5, "track {t}: {sum}");
        }
        // Each bearing is at most certainly someone's.
        for j in 0..3 {
            assert!(m.beta[0][j] + m.beta[1][j] <= 1.0 + 1e-5);
        }
        // The nearest bearing is the likeliest for each track.
        assert!(m.beta[0][0] > m.beta[0][2]);
        assert!(m.beta[1][2] > m.beta[1][0]);
        // A brute-force count over the 13 joint events agrees.
        let pd = params.detection_probability.min(0.999);
        let kappa = params.clutter_rate / core::f32::consts::TAU;
        let r = params.bearing_std * params.bearing_std;
        let w = |t: &Track, j: usize| {
            let f = t.fit(
                super::super::gnn::angle(&scan.bearings()[j]),
                &agent,
                r,
                params.gate,
            );
            f64::from(pd * f.likelihood / (kappa * (1.0 - pd)))
        };
        let (mut total, mut b00) = (0.0, 0.0);
        for c0 in 0..4usize {
            for c1 in 0..4usize {
                if c0 > 0 && c0 == c1 {
                    continue;
                }
                let mut e = 1.0;
                if c0 > 0 {
                    e *= w(&t0, c0 - 1);
                }
                if c1 > 0 {
                    e *= w(&t1, c1 - 1);
                }
                total += e;
                if c0 == 1 {
                    b00 += e;
                }
            }
        }
        assert!(((b00 / total) as f32 - m.beta[0][0]).abs() < 1e-5);
    }

    #[test]
    fn a_large_cluster_takes_the_cheap_approximation() {
        let agent = Vec2::zeros();
        let tracks: [Track; MAX_TRACKS] = core::array::from_fn(|i| {
            let a = i as f32 * 0.001;
            Track::start(
                i as u32,
                &Vec2::new(libm::cosf(a), libm::sinf(a)),
                &agent,
                &bank(),
            )
        });
        let mut scan = Scan::new(agent, Vec2::zeros());
        for j in 0..MAX_SCAN {
            let a = j as f32 * 0.0007;
            scan.push(Vec2::new(libm::cosf(a), libm::sinf(a)));
        }
        let params = TrackerParams {
            gate: 1e4,
            ..TrackerParams::new(0.02, Vec2::zeros())
        };
        let m = marginals(&tracks, &scan, &params).unwrap();
        assert_eq!(m.approximated_clusters, 1);
        for t in 0..MAX_TRACKS {
            let sum: f32 = m.missed[t] + m.beta[t].iter().sum::<f32>();
            assert!(sum <= 1.0 + 1e-4 && m.missed[t] >= 0.0, "track {t}: {sum}");
        }
    }
}
