//! One trial of a scenario with scans, recorded scan by scan: each agent's
//! unlabelled bearings with their hidden origins, the agents' and targets'
//! positions, and the confirmed tracks the method's estimator reported.
//!
//! It is what a reference tracker needs to run on **identical scans** (the
//! Python wheel's `record_scans`, which the Stone Soup cross-check feeds to
//! Stone Soup's GNN and JPDA), and what a plot of the tracks needs. The
//! trial runs through the one closed loop ([`Method::run_trial`]), so its
//! summary is the one `eval` reports for the same trial.
//!
//! Arrays are flat and row-major; `S` steps, `N` agents, `M` targets,
//! [`MAX_SCAN`] bearings and [`MAX_TRACKS`] tracks per row, padding `NaN`
//! (floats), [`PADDING`] (origins) or `-1` (track ids).
//!
//! ```
//! use bn_sim::scan_record::record_scans;
//! use bn_sim::{Method, Models, Scenario};
//!
//! let mut scenario = Scenario::preset("nonholonomic").unwrap();
//! scenario.steps = 60;
//! scenario.targets.count = 2;
//! scenario.sensor.clutter_rate = 1.0;
//! let method: Method = "gnn-ekf".parse().unwrap();
//! let rec = record_scans(&scenario, method, &Models::default(), 0).unwrap().tables;
//! assert_eq!((rec.steps, rec.agents, rec.targets), (60, 1, 2));
//! // Every bearing is a unit vector, and says where it came from.
//! let n = rec.scan_count[10] as usize;
//! for j in 0..n {
//!     let b = rec.bearing(10, 0, j);
//!     assert!((b[0].hypot(b[1]) - 1.0).abs() < 1e-5);
//!     assert!(rec.origin(10, 0, j) >= bn_sim::scan::CLUTTER);
//! }
//! ```

use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;

use bn_estimators::tracker::{MAX_SCAN, MAX_TRACKS};

use crate::episode::{ScanRecord, StepRecord, StepRecorder};
use crate::error::{SimError, invalid};
use crate::limits::{product, try_vec};
use crate::method::Method;
use crate::metrics::TrialSummary;
use crate::models::Models;
use crate::scenario::Scenario;

/// The origin of an unused bearing slot (beyond the scan's count).
pub const PADDING: i8 = -2;

/// Bytes per (step, agent) row: the agent's position, the scan's
/// bearings, count and origins, and the tracks' ids, positions,
/// velocities, covariances and flags.
const ROW_BYTES: usize =
    2 * 4 + MAX_SCAN * (2 * 4 + 1) + 1 + MAX_TRACKS * (8 + 2 * 8 + 2 * 8 + 4 * 8 + 1);

/// One trial recorded scan by scan (see the [module docs](self)).
#[derive(Debug, Clone)]
pub struct ScanRecording {
    /// The trial index.
    pub index: usize,
    /// The recorded arrays.
    pub tables: ScanTables,
    /// The trial's summary, as `eval` reports it.
    pub summary: TrialSummary,
}

/// A [`ScanRecording`]'s arrays.
#[derive(Debug, Clone)]
pub struct ScanTables {
    /// Steps `S`.
    pub steps: usize,
    /// Agents `N`.
    pub agents: usize,
    /// Targets `M`.
    pub targets: usize,
    /// `[S, N, 2]`: where each agent took its scan (`f32`, as the tracker
    /// received it).
    pub agent_position: Vec<f32>,
    /// `[S, N, MAX_SCAN, 2]`: the scan's unit bearings, in the order the
    /// tracker received them; `NaN` beyond [`scan_count`](Self::scan_count).
    pub scan_bearing: Vec<f32>,
    /// `[S, N]`: bearings in the scan.
    pub scan_count: Vec<u8>,
    /// `[S, N, MAX_SCAN]`: each bearing's origin, the target's index or
    /// [`CLUTTER`](crate::scan::CLUTTER); [`PADDING`] beyond the count.
    pub scan_origin: Vec<i8>,
    /// `[S, M, 2]`: the true target positions, target 0 first.
    pub target_position: Vec<f64>,
    /// `[S, N, MAX_TRACKS]`: the ids of the confirmed tracks agent `a`'s
    /// estimator reported after the step (`-1`: none). A single-target
    /// estimator reports its estimate as track 0.
    pub track_id: Vec<i64>,
    /// `[S, N, MAX_TRACKS, 2]`: their positions (`NaN`: none).
    pub track_position: Vec<f64>,
    /// `[S, N, MAX_TRACKS, 2]`: their velocities.
    pub track_velocity: Vec<f64>,
    /// `[S, N, MAX_TRACKS, 4]`: their position covariances, row-major.
    pub track_covariance: Vec<f64>,
    /// `[S, N, MAX_TRACKS]`: true for the designated track.
    pub track_designated: Vec<bool>,
}

impl ScanTables {
    /// Bearing `j` of agent `a`'s scan at step `k`.
    pub fn bearing(&self, k: usize, a: usize, j: usize) -> [f32; 2] {
        let i = ((k * self.agents + a) * MAX_SCAN + j) * 2;
        [self.scan_bearing[i], self.scan_bearing[i + 1]]
    }

    /// The origin of bearing `j` of agent `a`'s scan at step `k`.
    pub fn origin(&self, k: usize, a: usize, j: usize) -> i8 {
        self.scan_origin[(k * self.agents + a) * MAX_SCAN + j]
    }
}

/// The bytes a [`ScanRecording`] of `steps` steps and `agents` agents
/// holds (`None` on overflow), besides its `steps × targets × 16` bytes of
/// target positions.
pub fn scan_recording_bytes(steps: usize, agents: usize, targets: usize) -> Option<u64> {
    product(&[steps, agents, ROW_BYTES])?.checked_add(product(&[steps, targets, 16])?)
}

/// Fills a [`ScanTables`].
struct ScanWriter<'a> {
    rec: &'a mut ScanTables,
}

impl StepRecorder for ScanWriter<'_> {
    #[inline(always)]
    fn record(&mut self, _step: &StepRecord) {}

    fn record_scan(&mut self, s: &ScanRecord<'_>) {
        let r = &mut *self.rec;
        let (k, a) = (s.step as usize, s.agent as usize);
        if k >= r.steps || a >= r.agents {
            return;
        }
        let row = k * r.agents + a;
        r.agent_position[row * 2] = s.scan.agent_position.x;
        r.agent_position[row * 2 + 1] = s.scan.agent_position.y;
        let bearings = s.scan.bearings();
        r.scan_count[row] = bearings.len() as u8;
        for (j, b) in bearings.iter().enumerate() {
            r.scan_bearing[(row * MAX_SCAN + j) * 2] = b.x;
            r.scan_bearing[(row * MAX_SCAN + j) * 2 + 1] = b.y;
        }
        for (j, &o) in s.origins.iter().enumerate().take(MAX_SCAN) {
            r.scan_origin[row * MAX_SCAN + j] = o;
        }
        if a == 0 {
            for (m, p) in s.targets.iter().enumerate().take(r.targets) {
                r.target_position[(k * r.targets + m) * 2] = p.x;
                r.target_position[(k * r.targets + m) * 2 + 1] = p.y;
            }
        }
        for (i, t) in s.tracks.unwrap_or(&[]).iter().enumerate().take(MAX_TRACKS) {
            let slot = row * MAX_TRACKS + i;
            r.track_id[slot] = i64::from(t.id);
            r.track_position[slot * 2] = t.position.x;
            r.track_position[slot * 2 + 1] = t.position.y;
            r.track_velocity[slot * 2] = t.velocity.x;
            r.track_velocity[slot * 2 + 1] = t.velocity.y;
            r.track_covariance[slot * 4..slot * 4 + 4].copy_from_slice(&t.position_covariance);
            r.track_designated[slot] = t.designated;
        }
    }
}

/// Runs trial `index` of `scenario` with `method` and records it scan by
/// scan.
///
/// # Errors
/// The scenario's own errors; an error naming `[targets]` and `[sensor]`
/// for a scenario without scans (one target, detection probability 1 and
/// no clutter: its one bearing is labelled); the trial index beyond
/// `trials`; an estimator or controller that cannot be built;
/// [`SimError::AllocationFailed`] when the arrays cannot be allocated.
pub fn record_scans(
    scenario: &Scenario,
    method: Method,
    models: &Models,
    index: usize,
) -> Result<ScanRecording, SimError> {
    scenario.validate()?;
    if !scenario.has_scans() {
        return Err(invalid(
            "[targets] count / [sensor] detection_probability / clutter_rate",
            String::from(
                "the scenario has no scans to record: it needs [targets] count > 1, \
                 [sensor] detection_probability < 1 or [sensor] clutter_rate > 0",
            ),
        ));
    }
    if index >= scenario.trials {
        return Err(invalid(
            "trial index",
            format!("{index} is not below trials = {}", scenario.trials),
        ));
    }
    let (s, n, m) = (
        scenario.steps,
        scenario.team.agents.max(1),
        scenario.targets.count,
    );
    let what = format!("the scan recording of {s} steps x {n} agents");
    let rows = s
        .checked_mul(n)
        .ok_or_else(|| invalid("steps", format!("{s} steps x {n} agents overflow")))?;
    let len = |per: usize| rows.saturating_mul(per);
    let mut tables = ScanTables {
        steps: s,
        agents: n,
        targets: m,
        agent_position: try_vec(len(2), f32::NAN, &what)?,
        scan_bearing: try_vec(len(MAX_SCAN * 2), f32::NAN, &what)?,
        scan_count: try_vec(rows, 0, &what)?,
        scan_origin: try_vec(len(MAX_SCAN), PADDING, &what)?,
        target_position: try_vec(s.saturating_mul(m * 2), f64::NAN, &what)?,
        track_id: try_vec(len(MAX_TRACKS), -1, &what)?,
        track_position: try_vec(len(MAX_TRACKS * 2), f64::NAN, &what)?,
        track_velocity: try_vec(len(MAX_TRACKS * 2), f64::NAN, &what)?,
        track_covariance: try_vec(len(MAX_TRACKS * 4), f64::NAN, &what)?,
        track_designated: try_vec(len(MAX_TRACKS), false, &what)?,
    };
    let summary = method.run_trial(
        scenario,
        models,
        index,
        &mut ScanWriter { rec: &mut tables },
    )?;
    Ok(ScanRecording {
        index,
        tables,
        summary,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan::CLUTTER;

    fn scenario() -> Scenario {
        let mut s = Scenario::preset("nonholonomic").unwrap();
        s.steps = 200;
        s.trials = 3;
        s.targets.count = 3;
        s.sensor.detection_probability = 0.9;
        s.sensor.clutter_rate = 2.0;
        s.noise.input_std = 0.01;
        s.targets.settle_s = 1.0;
        s
    }

    /// The recorded scans are the loop's: every bearing's origin is
    /// consistent with the truth (a detection points at its target within
    /// the noise), and the summary equals `eval`'s for the same trial.
    #[test]
    fn origins_label_the_bearings_and_the_summary_is_evals() {
        let s = scenario();
        let method: Method = "gnn-ekf".parse().unwrap();
        let recording = record_scans(&s, method, &Models::default(), 1).unwrap();
        let rec = &recording.tables;
        let (mut detections, mut clutter) = (0, 0);
        for k in 0..rec.steps {
            let p = [
                f64::from(rec.agent_position[k * 2]),
                f64::from(rec.agent_position[k * 2 + 1]),
            ];
            for j in 0..rec.scan_count[k] as usize {
                let b = rec.bearing(k, 0, j);
                match rec.origin(k, 0, j) {
                    CLUTTER => clutter += 1,
                    t => {
                        let t = t as usize;
                        assert!(t < 3);
                        let q = &rec.target_position[(k * 3 + t) * 2..(k * 3 + t) * 2 + 2];
                        let truth = (q[1] - p[1]).atan2(q[0] - p[0]);
                        let seen = f64::from(b[1]).atan2(f64::from(b[0]));
                        let e = bn_estimators::math::wrap_angle((seen - truth) as f32).abs();
                        assert!(e < 0.08, "step {k}: bearing {j} is {e} rad off target {t}");
                        detections += 1;
                    }
                }
            }
            for j in rec.scan_count[k] as usize..MAX_SCAN {
                assert_eq!(rec.origin(k, 0, j), PADDING);
                assert!(rec.bearing(k, 0, j)[0].is_nan());
            }
        }
        // About Pd × 3 detections and 2 clutter bearings per scan.
        let per = |n: usize| n as f64 / rec.steps as f64;
        assert!((per(detections) - 2.7).abs() < 0.3, "{}", per(detections));
        assert!((per(clutter) - 2.0).abs() < 0.4, "{}", per(clutter));
        let eval = method
            .run_trial(&s, &Models::default(), 1, &mut ())
            .unwrap();
        assert!(recording.summary.targets.unwrap().gospa.is_finite());
        // The size the limits check is that of what is built.
        let bytes = |n: usize, size: usize| (n * size) as u64;
        let built = bytes(rec.agent_position.len(), 4)
            + bytes(rec.scan_bearing.len(), 4)
            + bytes(rec.scan_count.len(), 1)
            + bytes(rec.scan_origin.len(), 1)
            + bytes(rec.target_position.len(), 8)
            + bytes(rec.track_id.len(), 8)
            + bytes(rec.track_position.len(), 8)
            + bytes(rec.track_velocity.len(), 8)
            + bytes(rec.track_covariance.len(), 8)
            + bytes(rec.track_designated.len(), 1);
        assert_eq!(scan_recording_bytes(rec.steps, 1, 3), Some(built));
        assert_eq!(scan_recording_bytes(usize::MAX, 2, 1), None);
        assert_eq!(recording.summary, eval);
        // The tracker's tracks are recorded: one is designated by the end.
        let last = (rec.steps - 1) * MAX_TRACKS;
        assert!(
            rec.track_designated[last..last + MAX_TRACKS]
                .iter()
                .any(|&d| d)
        );
    }

    #[test]
    fn a_scenario_without_scans_is_refused_by_name() {
        let s = Scenario::preset("nonholonomic").unwrap();
        let e = record_scans(
            &s,
            "gnn-ekf".parse::<Method>().unwrap(),
            &Models::default(),
            0,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("[targets] count"), "{e}");
        let e = record_scans(
            &scenario(),
            "gnn-ekf".parse::<Method>().unwrap(),
            &Models::default(),
            3,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("trial index"), "{e}");
    }
}
