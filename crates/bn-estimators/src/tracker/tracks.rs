//! The tracker: a fixed table of tracks, stepped once per control period
//! with one or more scans, its tracks started, confirmed and deleted by
//! M-of-N, and one of them designated as the target to circle.

use super::MAX_TRACKS;
use super::gnn::{angle, associate};
use super::params::{Association, TrackerParams};
use super::scan::Scan;
use super::track::{RangeBank, Track, TrackStatus};
use crate::error::EstimatorError;
use crate::estimator::Estimator;
use crate::filter::{ConstantVelocity, Matrix};
use crate::math::{Vec2, is_finite};
use crate::observation::{Covariance, Estimate, Observation};

/// A multi-target bearing-only tracker (global nearest neighbour over
/// range-parameterised constant-velocity EKFs, M-of-N track management).
///
/// Each step it predicts every track over one period, then takes each scan
/// in turn (one agent's, or every agent's of a team, in agent order): it
/// associates the scan's bearings with the tracks ([`associate`]),
/// corrects each track with its bearing, and starts a tentative track on
/// every bearing that no track took and no confirmed track gates, as a
/// bank of components along the bearing (one bearing gives no range).
/// After the scans, a tentative track with `confirm_hits` bearings in its
/// last `confirm_window` steps and a score of at least `confirm_score` is
/// confirmed; tracks that missed too many
/// steps in a row, whose log-likelihood ratio score fell `score_drop`
/// below its peak (a track fed by clutter, or starved of bearings), or
/// whose position spread grew past `max_position_std`, are deleted, and
/// of two tracks on one target (within `merge_gate` of each other) only
/// one stays. The first confirmed track nearest the cue is designated,
/// and its estimate is what [`step_scans`](Self::step_scans) returns; if
/// it is deleted the confirmed track nearest its last position takes over.
///
/// No heap: at most [`MAX_TRACKS`] tracks; a bearing that would start a
/// track beyond that is left unused.
///
/// ```
/// use bn_estimators::tracker::{Scan, Tracker, TrackerParams};
/// use bn_estimators::math::Vec2;
/// let mut tracker = Tracker::new(TrackerParams::new(0.02, Vec2::new(0.0, 0.0)))?;
/// let mut scan = Scan::new(Vec2::new(15.0, 0.0), Vec2::zeros());
/// scan.push(Vec2::new(-1.0, 0.0));
/// let e = tracker.step_scans(&[scan], &Vec2::new(15.0, 0.0))?;
/// assert_eq!(tracker.tracks().len(), 1);
/// assert!(e.is_finite());
/// # Ok::<(), bn_estimators::EstimatorError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Tracker {
    params: TrackerParams,
    model: ConstantVelocity,
    q: Matrix,
    tracks: [Track; MAX_TRACKS],
    live: usize,
    next_id: u32,
    designated: Option<u32>,
    /// The designated track's last position (the cue before there is one).
    anchor: Vec2,
    anchor_velocity: Vec2,
    started: bool,
}

/// Under JPDA, a bearing that the tracks claim with this total
/// probability or more starts no track (a lower bar than GNN's "assigned",
/// so that a target's bearing shared between its track and a clutter
/// track does not start a duplicate).
pub const JPDA_CLAIMED: crate::math::Real = 0.2;

/// The largest position spread `√tr P_pos` (m) of a track that may be
/// merged ([`Tracker`]'s duplicates).
pub const MERGE_MAX_STD: crate::math::Real = 2.0;

impl Tracker {
    /// An empty tracker with validated `params`.
    pub fn new(params: TrackerParams) -> Result<Self, EstimatorError> {
        let params = params.validated()?;
        let model = ConstantVelocity::new(params.dt, params.accel_psd);
        let blank = Track::start(
            0,
            &Vec2::new(1.0, 0.0),
            &Vec2::zeros(),
            &Self::bank_of(&params),
        );
        Ok(Self {
            params,
            model,
            q: model.process_noise(),
            tracks: [blank; MAX_TRACKS],
            live: 0,
            next_id: 0,
            designated: None,
            anchor: params.cue,
            anchor_velocity: Vec2::zeros(),
            started: false,
        })
    }

    fn bank_of(params: &TrackerParams) -> RangeBank {
        RangeBank {
            min_range: params.min_range,
            max_range: params.max_range,
            count: params.components,
            velocity_std: params.velocity_std,
            bearing_std: params.bearing_std,
        }
    }

    /// The parameters it was built with.
    pub fn params(&self) -> &TrackerParams {
        &self.params
    }

    /// Every live track (tentative and confirmed), oldest first.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks[..self.live]
    }

    /// The confirmed tracks, oldest first.
    pub fn confirmed(&self) -> impl Iterator<Item = &Track> {
        self.tracks()
            .iter()
            .filter(|t| t.status == TrackStatus::Confirmed)
    }

    /// The designated track, once there is one.
    pub fn designated(&self) -> Option<&Track> {
        let id = self.designated?;
        self.tracks().iter().find(|t| t.id == id)
    }

    /// One control period: predicts, takes `scans` in order, manages the
    /// tracks, and returns the designated track's estimate seen from
    /// `own_position` (the cue, with zero velocity and no covariance,
    /// until a track is designated).
    ///
    /// # Errors
    /// [`EstimatorError::NonFiniteObservation`] for a non-finite
    /// `own_position` (the step is still taken); a scan whose agent
    /// position is not finite is skipped. The tracker's state stays
    /// finite: a track whose update would not be is deleted.
    pub fn step_scans(
        &mut self,
        scans: &[Scan],
        own_position: &Vec2,
    ) -> Result<Estimate, EstimatorError> {
        if self.started {
            for t in self.tracks[..self.live].iter_mut() {
                t.predict(&self.model, &self.q);
                t.shift();
            }
        }
        self.started = true;
        let mut hit = [false; MAX_TRACKS];
        for scan in scans {
            if is_finite(&scan.agent_position) {
                self.take(scan, &mut hit);
            }
        }
        for (t, &h) in self.tracks[..self.live].iter_mut().zip(hit.iter()) {
            t.record(h);
        }
        self.manage();
        self.designate();
        if !is_finite(own_position) {
            return Err(EstimatorError::NonFiniteObservation("agent position"));
        }
        Ok(self.estimate_from(own_position))
    }

    /// One scan: associate, correct, start tracks on what is left.
    fn take(&mut self, scan: &Scan, hit: &mut [bool; MAX_TRACKS]) {
        let mut used = [false; super::scan::MAX_SCAN];
        let gated = match self.params.association {
            Association::Gnn => self.take_gnn(scan, hit, &mut used),
            Association::Jpda => self.take_jpda(scan, hit, &mut used),
        };
        let Some(gated) = gated else {
            return;
        };
        let bank = Self::bank_of(&self.params);
        let agent = scan.agent_position;
        for (j, bearing) in scan.bearings().iter().enumerate() {
            if used[j] || gated[j] || self.live == MAX_TRACKS {
                continue;
            }
            let track = Track::start(self.next_id, bearing, &agent, &bank);
            self.next_id = self.next_id.wrapping_add(1);
            self.tracks[self.live] = track;
            hit[self.live] = true;
            self.live += 1;
        }
    }

    /// GNN: each track corrected with its assigned bearing. Returns which
    /// bearings a confirmed track gates (`None`: the scan is skipped).
    fn take_gnn(
        &mut self,
        scan: &Scan,
        hit: &mut [bool; MAX_TRACKS],
        used: &mut [bool; super::scan::MAX_SCAN],
    ) -> Option<[bool; super::scan::MAX_SCAN]> {
        let p = self.params;
        let r = p.bearing_std * p.bearing_std;
        let assoc = associate(&self.tracks[..self.live], scan, &p).ok()?;
        let agent = scan.agent_position;
        for (i, (track, hit)) in self.tracks[..self.live]
            .iter_mut()
            .zip(hit.iter_mut())
            .enumerate()
        {
            track.add_score(assoc.score[i]);
            if let Some(j) = assoc.bearing[i] {
                used[j] = true;
                let z = angle(&scan.bearings()[j]);
                if track.correct(z, &agent, r, p.prune_weight) {
                    *hit = true;
                }
            }
        }
        Some(assoc.gated_by_confirmed)
    }

    /// JPDA: each track corrected with every gated bearing, weighed by its
    /// association probability. A track whose probability of having no
    /// bearing is below ½ counts as hit; a bearing that is the tracks'
    /// with a total probability of [`JPDA_CLAIMED`] or more starts none.
    fn take_jpda(
        &mut self,
        scan: &Scan,
        hit: &mut [bool; MAX_TRACKS],
        used: &mut [bool; super::scan::MAX_SCAN],
    ) -> Option<[bool; super::scan::MAX_SCAN]> {
        let p = self.params;
        let r = p.bearing_std * p.bearing_std;
        let m = super::jpda::marginals(&self.tracks[..self.live], scan, &p).ok()?;
        let agent = scan.agent_position;
        let mut claimed = [0.0; super::scan::MAX_SCAN];
        for (i, (track, hit)) in self.tracks[..self.live]
            .iter_mut()
            .zip(hit.iter_mut())
            .enumerate()
        {
            track.add_score(m.score[i]);
            let mut zs = [0.0; super::scan::MAX_SCAN];
            let mut betas = [0.0; super::scan::MAX_SCAN];
            let mut n = 0;
            for (j, b) in scan.bearings().iter().enumerate() {
                let beta = m.beta[i][j];
                if beta > 0.0 {
                    zs[n] = angle(b);
                    betas[n] = beta;
                    n += 1;
                    claimed[j] += beta;
                }
            }
            if n > 0
                && track.correct_pda(
                    &zs[..n],
                    &betas[..n],
                    m.missed[i],
                    &agent,
                    r,
                    p.prune_weight,
                )
                && m.missed[i] < 0.5
            {
                *hit = true;
            }
        }
        for (u, c) in used.iter_mut().zip(claimed.iter()) {
            *u = *c >= JPDA_CLAIMED;
        }
        Some(m.gated_by_confirmed)
    }

    /// Confirms and deletes by M-of-N and the spread limit, keeping the
    /// table in age order.
    fn manage(&mut self) {
        let p = self.params;
        let max_var = p.max_position_std * p.max_position_std;
        let mut kept = 0;
        for i in 0..self.live {
            let mut t = self.tracks[i];
            if t.status == TrackStatus::Tentative
                && t.hits_in(p.confirm_window) >= p.confirm_hits
                && t.score >= p.confirm_score
            {
                t.status = TrackStatus::Confirmed;
            }
            let limit = match t.status {
                TrackStatus::Tentative => p.tentative_misses,
                TrackStatus::Confirmed => p.confirmed_misses,
            };
            let dead = t.misses >= limit
                || t.score < t.peak - p.score_drop
                || !t.is_finite()
                || t.position_variance().partial_cmp(&max_var) != Some(core::cmp::Ordering::Less)
                || (t.status == TrackStatus::Tentative && t.age + 1 >= p.confirm_window);
            if !dead {
                self.tracks[kept] = t;
                kept += 1;
            }
        }
        self.live = kept;
        self.merge();
    }

    /// Deletes duplicates: of two confirmed tracks, each localised to
    /// `MERGE_MAX_STD` or better, whose states (position and velocity) are
    /// within `merge_gate` of each other in Mahalanobis distance,
    /// `d² = Δxᵀ (P₁ + P₂)⁻¹ Δx`, the designated one stays, else the older.
    /// Two targets that cross have different velocities and are not merged;
    /// a track still spread along its bearing (one agent, early on) is
    /// never merged, since its covariance would let it merge with anything
    /// on its line.
    fn merge(&mut self) {
        let gate = self.params.merge_gate;
        let n = self.live;
        let mut states = [(crate::filter::State::zeros(), Matrix::zeros()); MAX_TRACKS];
        for (s, t) in states.iter_mut().zip(self.tracks[..n].iter()) {
            *s = t.state();
        }
        let mut gone = [false; MAX_TRACKS];
        for i in 0..n {
            for j in (i + 1)..n {
                if gone[i] || gone[j] {
                    continue;
                }
                let (a, b) = (&self.tracks[i], &self.tracks[j]);
                let localised = |k: usize| {
                    let p = &states[k].1;
                    p[(0, 0)] + p[(1, 1)] <= MERGE_MAX_STD * MERGE_MAX_STD
                };
                if a.status != TrackStatus::Confirmed
                    || b.status != TrackStatus::Confirmed
                    || !localised(i)
                    || !localised(j)
                {
                    continue;
                }
                let dx = states[i].0 - states[j].0;
                let Some(inv) = (states[i].1 + states[j].1).try_inverse() else {
                    continue;
                };
                let d2 = (dx.transpose() * inv * dx)[0];
                if d2 <= gate {
                    // Keep the designated one, else the older (i < j: the
                    // table is in age order).
                    let keep_j = self.designated == Some(b.id);
                    if keep_j {
                        gone[i] = true;
                    } else {
                        gone[j] = true;
                    }
                }
            }
        }
        let mut kept = 0;
        for (i, &g) in gone.iter().enumerate().take(n) {
            if !g {
                self.tracks[kept] = self.tracks[i];
                kept += 1;
            }
        }
        self.live = kept;
    }

    /// Keeps, or picks, the designated track: without one, the live track
    /// (tentative or confirmed) that best explains the anchor (the cue, or
    /// the last designated position) is designated once it is confirmed.
    fn designate(&mut self) {
        if self.designated().is_none() {
            let anchor = self.anchor;
            let var = self.params.cue_std * self.params.cue_std;
            let best = self.tracks[..self.live]
                .iter()
                .map(|t| (t, t.density_at(&anchor, var)))
                .filter(|(_, d)| *d > 0.0)
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(t, _)| t);
            self.designated = best
                .filter(|t| t.status == TrackStatus::Confirmed)
                .map(|t| t.id);
        }
        if let Some(t) = self.designated() {
            let (x, _) = t.state();
            self.anchor = Vec2::new(x[0], x[1]);
            self.anchor_velocity = Vec2::new(x[2], x[3]);
        }
    }

    /// The designated track's id, once there is one.
    pub fn designated_id(&self) -> Option<u32> {
        self.designated
    }

    /// The designated target's estimate seen from `agent_position`: the
    /// designated track's moment-matched state with its covariance, or,
    /// without one, its last known position (at first the cue) with the
    /// last velocity and no covariance.
    pub fn estimate_from(&self, agent_position: &Vec2) -> Estimate {
        match self.designated() {
            Some(t) => {
                let (x, p) = t.state();
                let e = Estimate::new(
                    Vec2::new(x[0] - agent_position.x, x[1] - agent_position.y),
                    Vec2::new(x[2], x[3]),
                );
                let c: Covariance = p;
                e.with_covariance(c)
            }
            None => Estimate::new(self.anchor - agent_position, self.anchor_velocity),
        }
    }

    /// Back to an empty table (as built).
    pub fn clear(&mut self) {
        self.live = 0;
        self.next_id = 0;
        self.designated = None;
        self.anchor = self.params.cue;
        self.anchor_velocity = Vec2::zeros();
        self.started = false;
    }
}

impl Estimator for Tracker {
    /// One step on a single bearing (a scan of one detection or none).
    fn step(&mut self, observation: &Observation) -> Result<Estimate, EstimatorError> {
        let scan = Scan::of_observation(observation);
        self.step_scans(&[scan], &observation.agent_position)
    }

    fn reset(&mut self) {
        self.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unit bearing from `agent` to `target`.
    fn bearing(target: Vec2, agent: Vec2) -> Vec2 {
        (target - agent).normalize()
    }

    /// The agent on a circle of radius 10 m about the origin, step `k`.
    fn agent_at(k: usize) -> Vec2 {
        let a = k as f32 * 0.02;
        Vec2::new(10.0 * libm::cosf(a), 10.0 * libm::sinf(a))
    }

    #[test]
    fn two_static_targets_are_found_and_the_cued_one_designated() {
        for association in [Association::Gnn, Association::Jpda] {
            two_static_targets(association);
        }
    }

    fn two_static_targets(association: Association) {
        let targets = [Vec2::new(1.0, 0.5), Vec2::new(-15.0, 12.0)];
        let mut params = TrackerParams::new(0.02, Vec2::new(2.0, 0.0));
        params.bearing_std = 0.005;
        params.detection_probability = 1.0;
        params.association = association;
        let mut tracker = Tracker::new(params).unwrap();
        for k in 0..600 {
            let agent = agent_at(k);
            let mut scan = Scan::new(agent, Vec2::zeros());
            // Alternate the order: the scan carries no labels.
            if k % 2 == 0 {
                scan.push(bearing(targets[0], agent));
                scan.push(bearing(targets[1], agent));
            } else {
                scan.push(bearing(targets[1], agent));
                scan.push(bearing(targets[0], agent));
            }
            tracker.step_scans(&[scan], &agent).unwrap();
        }
        let confirmed: alloc_free::Positions = tracker.confirmed().map(|t| t.position()).collect();
        assert_eq!(
            confirmed.len(),
            2,
            "{association:?}: {:?}",
            confirmed.as_slice()
        );
        for t in &targets {
            let nearest = confirmed
                .as_slice()
                .iter()
                .map(|p| (p - t).norm())
                .fold(f32::INFINITY, f32::min);
            assert!(
                nearest < 0.5,
                "target {t:?}: nearest track {nearest} m away"
            );
        }
        let d = tracker.designated().unwrap().position();
        assert!((d - targets[0]).norm() < 0.5, "designated {d:?}");
        let e = tracker.estimate_from(&agent_at(600));
        assert!(e.covariance.is_some());
    }

    #[test]
    fn clutter_alone_seldom_confirms_a_track() {
        for association in [Association::Gnn, Association::Jpda] {
            clutter_alone(association);
        }
    }

    fn clutter_alone(association: Association) {
        let mut params = TrackerParams::new(0.02, Vec2::new(2.0, 0.0));
        params.clutter_rate = 2.0;
        params.association = association;
        let mut tracker = Tracker::new(params).unwrap();
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut uniform = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut confirmed_steps = 0;
        for k in 0..2000 {
            let agent = agent_at(k);
            let mut scan = Scan::new(agent, Vec2::zeros());
            for _ in 0..2 {
                let a = core::f32::consts::TAU * uniform();
                scan.push(Vec2::new(libm::cosf(a), libm::sinf(a)));
            }
            tracker.step_scans(&[scan], &agent).unwrap();
            confirmed_steps += tracker.confirmed().count();
            assert!(tracker.tracks().len() <= MAX_TRACKS);
        }
        let per_step = confirmed_steps as f32 / 2000.0;
        assert!(
            per_step < 0.05,
            "{per_step} confirmed false tracks per step"
        );
    }

    #[test]
    fn bad_parameters_are_named() {
        let base = TrackerParams::new(0.02, Vec2::zeros());
        let name = |p: TrackerParams| match Tracker::new(p).unwrap_err() {
            EstimatorError::BadGain { name, .. } => name,
            other => panic!("{other}"),
        };
        assert_eq!(
            name(TrackerParams {
                detection_probability: 0.0,
                ..base
            }),
            "detection_probability"
        );
        assert_eq!(
            name(TrackerParams {
                max_range: 1.0,
                ..base
            }),
            "max_range"
        );
        assert_eq!(
            name(TrackerParams {
                components: 9,
                ..base
            }),
            "components"
        );
        assert_eq!(
            name(TrackerParams {
                confirm_hits: 6,
                ..base
            }),
            "confirm_hits"
        );
        assert_eq!(name(TrackerParams { gate: -1.0, ..base }), "gate");
    }

    /// A fixed-capacity list of positions, so that the tests need no heap.
    mod alloc_free {
        use crate::math::Vec2;

        pub struct Positions {
            items: [Vec2; super::MAX_TRACKS],
            len: usize,
        }

        impl Positions {
            pub fn len(&self) -> usize {
                self.len
            }

            pub fn as_slice(&self) -> &[Vec2] {
                &self.items[..self.len]
            }
        }

        impl FromIterator<Vec2> for Positions {
            fn from_iter<I: IntoIterator<Item = Vec2>>(iter: I) -> Self {
                let mut out = Self {
                    items: [Vec2::zeros(); super::MAX_TRACKS],
                    len: 0,
                };
                for p in iter.into_iter().take(super::MAX_TRACKS) {
                    out.items[out.len] = p;
                    out.len += 1;
                }
                out
            }
        }
    }
}
