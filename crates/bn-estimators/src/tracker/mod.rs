//! Multi-target bearing-only tracking: unlabelled scans with missed
//! detections and clutter, associated to tracks by global nearest
//! neighbour or JPDA, each track a range-parameterised bank of constant-velocity
//! EKFs, managed by M-of-N. No heap: fixed capacities throughout.
//!
//! | module | what |
//! |---|---|
//! | [`scan`] | [`Scan`]: one agent's unlabelled bearings of one step |
//! | [`track`] | [`Track`]: one target's range-parameterised mixture and history |
//! | [`assignment`] | the optimal assignment solver |
//! | [`gnn`] | global nearest neighbour association of a scan |
//! | [`jpda`] | joint probabilistic data association of a scan |
//! | [`params`] | [`TrackerParams`] |
//! | [`tracks`] | [`Tracker`]: the table of tracks, their management and the designated one |

pub mod assignment;
pub mod gnn;
pub mod jpda;
pub mod params;
pub mod scan;
pub mod track;
pub mod tracks;

pub use params::{Association, TrackerParams};
pub use scan::{MAX_SCAN, Scan};
pub use track::{MAX_COMPONENTS, Track, TrackStatus};
pub use tracks::Tracker;

/// The most tracks (tentative and confirmed) one [`Tracker`] holds.
pub const MAX_TRACKS: usize = 16;

/// The most targets a scenario may give one tracker (half its table: the
/// rest is room for tentative tracks on clutter).
pub const MAX_TARGETS: usize = MAX_TRACKS / 2;

const _: () = assert!(MAX_TRACKS + MAX_SCAN <= assignment::MAX_ASSIGN);
