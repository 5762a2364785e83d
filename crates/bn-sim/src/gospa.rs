//! The generalised optimal sub-pattern assignment (GOSPA) metric between
//! the true target positions and the track positions of one instant
//! (Rahmathullah, García-Fernández, Svensson, "Generalized optimal
//! sub-pattern assignment metric", FUSION 2017, arXiv 1601.05585).
//!
//! With cut-off `c > 0`, order `1 ≤ p < ∞` and `α = 2`, between truths
//! `X` and tracks `Y`:
//!
//! ```text
//! d(X, Y) = ( min over partial assignments γ of
//!             Σ_{(i,j) ∈ γ} d(x_i, y_j)^p + c^p/2 · (|X| − |γ| + |Y| − |γ|) )^(1/p)
//! ```
//!
//! where only pairs closer than `c` are worth assigning. It is found as a
//! full assignment of the smaller set into the larger one with costs
//! `min(d, c)^p` ([`bn_estimators::tracker::assignment::solve`]); a pair
//! at `d ≥ c` in that assignment costs `c^p = c^p/2 + c^p/2`, a missed
//! truth and a false track.
//!
//! # Conventions (Stone Soup's `GOSPAMetric`)
//!
//! The fields of [`Gospa`] follow Stone Soup's
//! `GOSPAMetric.compute_gospa_metric` (`stonesoup/metricgenerator/ospametric.py`):
//! [`distance`](Gospa::distance) is the metric itself, the `p`-th root,
//! while [`localisation`](Gospa::localisation), [`missed`](Gospa::missed)
//! and [`false_tracks`](Gospa::false_tracks) (Stone Soup's `'false'`) are
//! the three `p`-th-power sums, so that
//! `distance = (localisation + missed + false_tracks)^(1/p)` ("Note that
//! distance = (localisation + missed + false)^1/p", Stone Soup's
//! docstring). Like Stone Soup, a pair is localised when `d < c`, and is a
//! missed truth plus a false track (`c^p/2` each) otherwise.
//!
//! One difference: with no truths at all, Stone Soup leaves `'false'` at 0
//! (its `distance` still counts the tracks); here `false_tracks` is
//! `c^p/2` per track in that case too, so the sum above always holds.

use bn_estimators::tracker::assignment::{AssignmentError, CostMatrix, MAX_ASSIGN, solve};

use crate::math::Vec2;

/// The parameters of GOSPA; `α` is fixed at 2.
///
/// `α = 2` is the only value for which the metric splits into a
/// localisation error over assigned pairs plus `c^p/2` per missed truth
/// and per false track (Rahmathullah et al. 2017, Proposition 1): for
/// `α < 2` the cardinality penalty is not a sum over missed and false
/// points, so [`Gospa`]'s components would not exist. Stone Soup fixes
/// `α = 2` for the same reason.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GospaParams {
    /// The cut-off distance `c > 0` (m): pairs at least this far apart are
    /// a missed truth and a false track, each costing `c^p/2`.
    pub c: f64,
    /// The order `1 ≤ p < ∞`: larger values weigh outliers more.
    pub p: f64,
}

/// The GOSPA metric between truths and tracks, and its decomposition.
///
/// `distance = (localisation + missed + false_tracks)^(1/p)`: the three
/// components are `p`-th-power sums and `distance` their `p`-th root, as
/// in Stone Soup's `GOSPAMetric`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gospa {
    /// The metric, `(localisation + missed + false_tracks)^(1/p)` (m).
    pub distance: f64,
    /// `Σ d^p` over the assigned pairs (those with `d < c`) (m^p).
    pub localisation: f64,
    /// `c^p/2` per missed truth: `missed_count · c^p/2` (m^p).
    pub missed: f64,
    /// `c^p/2` per false track: `false_count · c^p/2` (m^p).
    pub false_tracks: f64,
    /// Truth–track pairs assigned (closer than `c`).
    pub assigned: usize,
    /// Truths with no track assigned: `truths.len() − assigned`.
    pub missed_count: usize,
    /// Tracks with no truth assigned: `tracks.len() − assigned`.
    pub false_count: usize,
}

/// Why [`gospa`] could not compute the metric.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum GospaError {
    /// More truths or tracks than the assignment solver takes.
    #[error("GOSPA takes at most {max} {what}, got {count}")]
    TooManyPoints {
        /// `truths` or `tracks`.
        what: &'static str,
        /// How many were given.
        count: usize,
        /// [`MAX_ASSIGN`].
        max: usize,
    },
    /// `c` or `p` (or `c^p`) is out of range.
    #[error("GOSPA parameter `{name}` = {value} {problem}")]
    InvalidParameter {
        /// `c`, `p` or `c^p`.
        name: &'static str,
        /// The rejected value.
        value: f64,
        /// What it must be.
        problem: &'static str,
    },
    /// A truth or track position has a NaN or infinite coordinate.
    #[error("GOSPA {what}[{index}] is not finite")]
    NonFinitePoint {
        /// `truths` or `tracks`.
        what: &'static str,
        /// Its index.
        index: usize,
    },
    /// The assignment solver failed (not expected once the inputs are
    /// checked: every cost is finite).
    #[error("GOSPA assignment failed: {0}")]
    Assignment(#[from] AssignmentError),
}

/// `x^p`, exact for the common orders 1 and 2.
fn pow(x: f64, p: f64) -> f64 {
    if p == 1.0 {
        x
    } else if p == 2.0 {
        x * x
    } else {
        x.powf(p)
    }
}

/// `x^(1/p)`, exact (correctly rounded) for the orders 1 and 2.
fn root(x: f64, p: f64) -> f64 {
    if p == 1.0 {
        x
    } else if p == 2.0 {
        x.sqrt()
    } else {
        x.powf(1.0 / p)
    }
}

/// Checks a point set's size and coordinates.
fn check_points(what: &'static str, points: &[Vec2]) -> Result<(), GospaError> {
    if points.len() > MAX_ASSIGN {
        return Err(GospaError::TooManyPoints {
            what,
            count: points.len(),
            max: MAX_ASSIGN,
        });
    }
    match points
        .iter()
        .position(|q| !(q.x.is_finite() && q.y.is_finite()))
    {
        Some(index) => Err(GospaError::NonFinitePoint { what, index }),
        None => Ok(()),
    }
}

/// The GOSPA metric (`α = 2`) between true target positions and track
/// positions, with its localisation, missed and false components (see the
/// [module](self) for the definition and the Stone Soup conventions).
///
/// Either set may be empty, and either may be the larger. Errors: more
/// than [`MAX_ASSIGN`] truths or tracks ([`GospaError::TooManyPoints`],
/// with the count), `c ≤ 0`, `p < 1`, either not finite, or `c^p` so
/// large that sums over `2 · MAX_ASSIGN` points overflow
/// ([`GospaError::InvalidParameter`]), a non-finite position
/// ([`GospaError::NonFinitePoint`]).
///
/// ```
/// use bn_sim::gospa::{gospa, GospaParams};
/// use bn_sim::math::Vec2;
///
/// let params = GospaParams { c: 10.0, p: 2.0 };
/// // One truth tracked 3 m off, one truth missed.
/// let truths = [Vec2::new(0.0, 0.0), Vec2::new(100.0, 0.0)];
/// let tracks = [Vec2::new(3.0, 0.0)];
/// let g = gospa(&truths, &tracks, &params).unwrap();
/// assert_eq!((g.assigned, g.missed_count, g.false_count), (1, 1, 0));
/// assert_eq!(g.localisation, 9.0);
/// assert_eq!(g.missed, 50.0); // c^p / 2
/// assert_eq!(g.false_tracks, 0.0);
/// assert_eq!(g.distance, 59.0_f64.sqrt());
/// ```
pub fn gospa(truths: &[Vec2], tracks: &[Vec2], params: &GospaParams) -> Result<Gospa, GospaError> {
    let GospaParams { c, p } = *params;
    if !(c.is_finite() && c > 0.0) {
        return Err(GospaError::InvalidParameter {
            name: "c",
            value: c,
            problem: "must be finite and positive",
        });
    }
    if !(p.is_finite() && p >= 1.0) {
        return Err(GospaError::InvalidParameter {
            name: "p",
            value: p,
            problem: "must be finite and at least 1",
        });
    }
    let cp = pow(c, p);
    if !(cp > 0.0 && (cp * (2 * MAX_ASSIGN) as f64).is_finite()) {
        return Err(GospaError::InvalidParameter {
            name: "c^p",
            value: cp,
            problem: "must be positive, and small enough that its sums over 2 MAX_ASSIGN points are finite",
        });
    }
    check_points("truths", truths)?;
    check_points("tracks", tracks)?;

    // The solver assigns every row, so the smaller set is the rows.
    let (rows, cols) = if truths.len() <= tracks.len() {
        (truths, tracks)
    } else {
        (tracks, truths)
    };
    let mut localisation = 0.0;
    let mut assigned = 0;
    if !rows.is_empty() {
        let distance = |r: usize, k: usize| (rows[r] - cols[k]).norm();
        let m = CostMatrix::from_fn(rows.len(), cols.len(), |r, k| pow(distance(r, k).min(c), p))?;
        let mut row_to_col = [0; MAX_ASSIGN];
        solve(&m, &mut row_to_col)?;
        for (r, &k) in row_to_col.iter().enumerate().take(rows.len()) {
            if distance(r, k) < c {
                localisation += m.get(r, k);
                assigned += 1;
            }
        }
    }

    let half = cp / 2.0;
    let missed_count = truths.len() - assigned;
    let false_count = tracks.len() - assigned;
    let missed = missed_count as f64 * half;
    let false_tracks = false_count as f64 * half;
    Ok(Gospa {
        // `missed + false_tracks` first: swapping truths and tracks gives
        // the same sum, bit for bit.
        distance: root(localisation + (missed + false_tracks), p),
        localisation,
        missed,
        false_tracks,
        assigned,
        missed_count,
        false_count,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
    }

    fn v(x: f64, y: f64) -> Vec2 {
        Vec2::new(x, y)
    }

    const C10P2: GospaParams = GospaParams { c: 10.0, p: 2.0 };

    #[test]
    fn one_truth_one_track() {
        let g = gospa(&[v(1.0, 1.0)], &[v(1.0, 4.0)], &C10P2).unwrap();
        assert_eq!(
            g,
            Gospa {
                distance: 3.0,
                localisation: 9.0,
                missed: 0.0,
                false_tracks: 0.0,
                assigned: 1,
                missed_count: 0,
                false_count: 0,
            }
        );
    }

    #[test]
    fn one_truth_no_tracks_and_the_reverse() {
        let g = gospa(&[v(0.0, 0.0)], &[], &C10P2).unwrap();
        assert_eq!(g.distance, 50.0_f64.sqrt()); // sqrt(c^2 / 2)
        assert_eq!((g.localisation, g.missed, g.false_tracks), (0.0, 50.0, 0.0));
        assert_eq!((g.assigned, g.missed_count, g.false_count), (0, 1, 0));

        let g = gospa(&[], &[v(0.0, 0.0), v(5.0, 5.0)], &C10P2).unwrap();
        assert_eq!(g.distance, 10.0); // sqrt(2 c^2 / 2)
        assert_eq!(
            (g.localisation, g.missed, g.false_tracks),
            (0.0, 0.0, 100.0)
        );
        assert_eq!((g.assigned, g.missed_count, g.false_count), (0, 0, 2));
    }

    #[test]
    fn nothing_at_all_is_zero() {
        let g = gospa(&[], &[], &C10P2).unwrap();
        assert_eq!(
            g,
            Gospa {
                distance: 0.0,
                localisation: 0.0,
                missed: 0.0,
                false_tracks: 0.0,
                assigned: 0,
                missed_count: 0,
                false_count: 0,
            }
        );
    }

    #[test]
    fn two_truths_one_track() {
        // The track is 1 m from the first truth; the second is missed.
        let params = GospaParams { c: 5.0, p: 2.0 };
        let g = gospa(&[v(0.0, 0.0), v(10.0, 0.0)], &[v(1.0, 0.0)], &params).unwrap();
        assert_eq!((g.assigned, g.missed_count, g.false_count), (1, 1, 0));
        assert_eq!((g.localisation, g.missed, g.false_tracks), (1.0, 12.5, 0.0));
        assert_eq!(g.distance, 13.5_f64.sqrt());
        // Truths and tracks swapped: the same distance, missed ↔ false.
        let s = gospa(&[v(1.0, 0.0)], &[v(0.0, 0.0), v(10.0, 0.0)], &params).unwrap();
        assert_eq!(s.distance, g.distance);
        assert_eq!((s.missed, s.false_tracks), (0.0, 12.5));
        assert_eq!((s.missed_count, s.false_count), (0, 1));
    }

    #[test]
    fn beyond_the_cut_off_is_missed_and_false() {
        let params = GospaParams { c: 5.0, p: 1.0 };
        let g = gospa(&[v(0.0, 0.0)], &[v(20.0, 0.0)], &params).unwrap();
        assert_eq!((g.assigned, g.missed_count, g.false_count), (0, 1, 1));
        assert_eq!((g.localisation, g.missed, g.false_tracks), (0.0, 2.5, 2.5));
        assert_eq!(g.distance, 5.0);
        // Exactly at the cut-off is not localised either (Stone Soup's
        // `d < c`).
        let g = gospa(&[v(0.0, 0.0)], &[v(5.0, 0.0)], &params).unwrap();
        assert_eq!((g.assigned, g.missed_count, g.false_count), (0, 1, 1));
        assert_eq!(g.distance, 5.0);
    }

    #[test]
    fn the_assignment_is_optimal_not_greedy() {
        // Nearest-neighbour would pair A with X (1 m), leaving B with Y
        // (3.5 m): 1 + 12.25. The optimum pairs A–Y, B–X: 2.25 + 1.
        let truths = [v(0.0, 0.0), v(2.0, 0.0)];
        let tracks = [v(1.0, 0.0), v(-1.5, 0.0)];
        let g = gospa(&truths, &tracks, &C10P2).unwrap();
        assert_eq!(g.localisation, 3.25);
        assert_eq!(g.distance, 3.25_f64.sqrt());
        assert_eq!(g.assigned, 2);
    }

    #[test]
    fn documented_errors() {
        let one = [v(0.0, 0.0)];
        for (c, p, name) in [
            (0.0, 2.0, "c"),
            (-1.0, 2.0, "c"),
            (f64::NAN, 2.0, "c"),
            (f64::INFINITY, 2.0, "c"),
            (10.0, 0.5, "p"),
            (10.0, f64::NAN, "p"),
            (10.0, f64::INFINITY, "p"),
            (1e200, 2.0, "c^p"),
            (1e-200, 2.0, "c^p"),
        ] {
            match gospa(&one, &one, &GospaParams { c, p }) {
                Err(GospaError::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
                other => panic!("c = {c}, p = {p}: {other:?}"),
            }
        }

        let many = [v(0.0, 0.0); MAX_ASSIGN + 1];
        let e = gospa(&many, &one, &C10P2).unwrap_err();
        assert_eq!(
            e,
            GospaError::TooManyPoints {
                what: "truths",
                count: MAX_ASSIGN + 1,
                max: MAX_ASSIGN
            }
        );
        assert_eq!(
            e.to_string(),
            format!(
                "GOSPA takes at most {MAX_ASSIGN} truths, got {}",
                MAX_ASSIGN + 1
            )
        );
        let e = gospa(&one, &many, &C10P2).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "GOSPA takes at most {MAX_ASSIGN} tracks, got {}",
                MAX_ASSIGN + 1
            )
        );
        assert!(gospa(&many[1..], &many[1..], &C10P2).is_ok());

        let e = gospa(&one, &[v(0.0, 0.0), v(1.0, f64::NAN)], &C10P2).unwrap_err();
        assert_eq!(e.to_string(), "GOSPA tracks[1] is not finite");
        assert_eq!(
            gospa(&[v(f64::INFINITY, 0.0)], &one, &C10P2).unwrap_err(),
            GospaError::NonFinitePoint {
                what: "truths",
                index: 0
            }
        );
        assert_eq!(
            GospaError::InvalidParameter {
                name: "c",
                value: 0.0,
                problem: "must be finite and positive"
            }
            .to_string(),
            "GOSPA parameter `c` = 0 must be finite and positive"
        );
    }

    /// A deterministic xorshift64 generator.
    struct XorShift(u64);

    impl XorShift {
        fn unit(&mut self) -> f64 {
            let mut x = self.0;
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            self.0 = x;
            (x >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// The points and parameters of a brute-force search.
    struct Search<'a> {
        truths: &'a [Vec2],
        tracks: &'a [Vec2],
        c: f64,
        p: f64,
    }

    impl Search<'_> {
        /// Assigns truths `i..` in every way given the free tracks, keeping
        /// the least `(total, localisation, assigned)` in `best`.
        fn go(
            &self,
            i: usize,
            taken: &mut [bool; 8],
            (loc, assigned): (f64, usize),
            best: &mut (f64, f64, usize),
        ) {
            if i == self.truths.len() {
                let unassigned = self.truths.len() + self.tracks.len() - 2 * assigned;
                let total = loc + unassigned as f64 * pow(self.c, self.p) / 2.0;
                if total < best.0 {
                    *best = (total, loc, assigned);
                }
                return;
            }
            // Truth `i` missed, or assigned to a free track.
            self.go(i + 1, taken, (loc, assigned), best);
            for k in 0..self.tracks.len() {
                if !taken[k] {
                    taken[k] = true;
                    let d = pow((self.truths[i] - self.tracks[k]).norm(), self.p);
                    self.go(i + 1, taken, (loc + d, assigned + 1), best);
                    taken[k] = false;
                }
            }
        }
    }

    /// GOSPA by brute force over every partial assignment of truths to
    /// distinct tracks (any pair may be assigned, even beyond `c`).
    fn brute_force(truths: &[Vec2], tracks: &[Vec2], c: f64, p: f64) -> Gospa {
        let search = Search {
            truths,
            tracks,
            c,
            p,
        };
        let mut best = (f64::INFINITY, 0.0, 0);
        search.go(0, &mut [false; 8], (0.0, 0), &mut best);
        let (total, localisation, assigned) = best;
        let half = pow(c, p) / 2.0;
        Gospa {
            distance: root(total, p),
            localisation,
            missed: (truths.len() - assigned) as f64 * half,
            false_tracks: (tracks.len() - assigned) as f64 * half,
            assigned,
            missed_count: truths.len() - assigned,
            false_count: tracks.len() - assigned,
        }
    }

    #[test]
    fn matches_brute_force_and_is_symmetric() {
        let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
        let mut points = || {
            let n = (rng.unit() * 6.0) as usize;
            let mut out = [Vec2::zeros(); 5];
            for q in &mut out[..n] {
                *q = v(rng.unit() * 20.0, rng.unit() * 20.0);
            }
            (out, n)
        };
        let mut rng2 = XorShift(0xD1B5_4A32_D192_ED03);
        for _ in 0..500 {
            let (truths, nt) = points();
            let (tracks, nk) = points();
            let (truths, tracks) = (&truths[..nt], &tracks[..nk]);
            let c = 1.0 + rng2.unit() * 14.0;
            let p = [1.0, 1.5, 2.0, 3.0][(rng2.unit() * 4.0) as usize];
            let params = GospaParams { c, p };

            let g = gospa(truths, tracks, &params).unwrap();
            let b = brute_force(truths, tracks, c, p);
            assert!(close(g.distance, b.distance), "{g:?} vs {b:?}");
            assert!(close(g.localisation, b.localisation), "{g:?} vs {b:?}");
            assert_eq!(
                (g.assigned, g.missed_count, g.false_count),
                (b.assigned, b.missed_count, b.false_count)
            );
            assert_eq!((g.missed, g.false_tracks), (b.missed, b.false_tracks));
            assert!(close(
                pow(g.distance, p),
                g.localisation + g.missed + g.false_tracks
            ));

            let s = gospa(tracks, truths, &params).unwrap();
            assert!(close(s.distance, g.distance), "{s:?} vs {g:?}");
            if nt != nk {
                // The solver sees the same matrix either way round.
                assert_eq!(s.distance, g.distance);
            }
            assert!(close(s.localisation, g.localisation));
            assert_eq!((s.missed, s.false_tracks), (g.false_tracks, g.missed));
            assert_eq!(
                (s.assigned, s.missed_count, s.false_count),
                (g.assigned, g.false_count, g.missed_count)
            );
        }
    }
}
