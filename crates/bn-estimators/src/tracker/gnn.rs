//! Global nearest neighbour association: the one assignment of a scan's
//! bearings to tracks that maximises their joint likelihood.

use super::assignment::{CostMatrix, MAX_ASSIGN, UNASSIGNED, solve};
use super::params::TrackerParams;
use super::scan::Scan;
use super::track::{BearingFit, Track};
use crate::error::EstimatorError;
use crate::math::Real;

/// Which bearing of the scan each track took (`None`: missed), and for
/// every bearing whether some track gates it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Association {
    /// `bearing[t]`: the index in the scan of track `t`'s bearing.
    pub bearing: [Option<usize>; super::MAX_TRACKS],
    /// `gated[b]`: some confirmed track gates bearing `b`.
    pub gated_by_confirmed: [bool; super::scan::MAX_SCAN],
    /// `score[t]`: track `t`'s score increment, `ln(P_D L / κ)` for its
    /// bearing or `ln(1 − P_D)` for none.
    pub score: [Real; super::MAX_TRACKS],
}

/// The bearing angle of a unit bearing.
#[inline]
pub(crate) fn angle(b: &crate::math::Vec2) -> Real {
    libm::atan2f(b.y, b.x)
}

/// Associates `scan` with `tracks` (at most [`MAX_TRACKS`](super::MAX_TRACKS))
/// by global nearest neighbour: the assignment of bearings to tracks, each
/// track taking one bearing or none and each bearing going to one track or
/// none, with the least total cost, where a gated pair costs
/// `−ln(P_D L / κ)` (`L` the track's mixture likelihood of the bearing,
/// `κ` the clutter density per radian) and a missed track `−ln(1 − P_D)`.
/// The assignment is solved exactly ([`solve`]) on the matrix of tracks ×
/// (bearings + one "missed" column per track).
pub fn associate(
    tracks: &[Track],
    scan: &Scan,
    params: &TrackerParams,
) -> Result<Association, EstimatorError> {
    let bearings = scan.bearings();
    let (t, b) = (tracks.len(), bearings.len());
    let mut out = Association {
        bearing: [None; super::MAX_TRACKS],
        gated_by_confirmed: [false; super::scan::MAX_SCAN],
        score: [0.0; super::MAX_TRACKS],
    };
    if t == 0 {
        return Ok(out);
    }
    let r = params.bearing_std * params.bearing_std;
    let pd = params.detection_probability.min(0.999);
    let kappa = params.clutter_rate / core::f32::consts::TAU;
    let miss = -libm::logf(1.0 - pd);
    let mut cost = CostMatrix::<Real>::new(t, b + t)
        .map_err(|_| EstimatorError::NumericalFailure("association size"))?;
    let agent = scan.agent_position;
    for (i, track) in tracks.iter().enumerate() {
        for (j, bearing) in bearings.iter().enumerate() {
            let BearingFit { likelihood, gated } =
                track.fit(angle(bearing), &agent, r, params.gate);
            if gated && track.status == super::TrackStatus::Confirmed {
                out.gated_by_confirmed[j] = true;
            }
            if gated && likelihood > 0.0 {
                let c = -libm::logf(pd * likelihood / kappa);
                if c.is_finite() {
                    cost.set(i, j, c);
                }
            }
        }
        cost.set(i, b + i, miss);
    }
    let mut row_to_col = [UNASSIGNED; MAX_ASSIGN];
    solve(&cost, &mut row_to_col).map_err(|_| EstimatorError::NumericalFailure("association"))?;
    for (i, &c) in row_to_col.iter().enumerate().take(t) {
        out.bearing[i] = (c < b).then_some(c);
        out.score[i] = -cost.get(i, c);
    }
    Ok(out)
}
