//! Optimal assignment (the linear sum assignment problem) without the heap.
//!
//! [`solve`] assigns every row of a [`CostMatrix`] to a distinct column
//! (rows ≤ columns) so that the total cost is least. It is the
//! shortest-augmenting-path Hungarian algorithm with row and column
//! potentials (Kuhn 1955, Munkres 1957, in the form of Jonker & Volgenant
//! 1987): one Dijkstra-like search per row over reduced costs, `O(n² m)`
//! for `n` rows and `m` columns, with no recursion and fixed-size stack
//! arrays of [`MAX_ASSIGN`] + 1 entries.
//!
//! An infinite cost ([`Cost::INFINITY`], the value [`CostMatrix::new`]
//! fills with) forbids a pair. Forbidden pairs are never added to a
//! potential or a sum: the search skips them, so there is no big-M
//! constant to overflow, and a row that no augmenting path of allowed
//! pairs reaches makes the problem [`AssignmentError::Infeasible`].
//!
//! Ties are broken deterministically: the search takes the lowest column
//! index among equal reduced costs, so the same matrix always gives the
//! same assignment (an all-zero square matrix gives the identity).

use core::fmt;
use core::ops::{Add, Sub};

/// The largest number of rows or columns [`solve`] takes.
pub const MAX_ASSIGN: usize = 40;

/// What [`solve`] writes for the rows past [`CostMatrix::rows`].
pub const UNASSIGNED: usize = usize::MAX;

/// A cost a solver can sum and compare (implemented for `f32` and `f64`).
pub trait Cost: Copy + PartialOrd + Add<Output = Self> + Sub<Output = Self> {
    /// The additive identity.
    const ZERO: Self;
    /// The cost of a forbidden pair.
    const INFINITY: Self;
    /// Whether the value is neither infinite nor NaN.
    fn is_finite(self) -> bool;
}

impl Cost for f32 {
    const ZERO: Self = 0.0;
    const INFINITY: Self = f32::INFINITY;
    #[inline]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
}

impl Cost for f64 {
    const ZERO: Self = 0.0;
    const INFINITY: Self = f64::INFINITY;
    #[inline]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
}

/// Why [`CostMatrix::new`] or [`solve`] failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AssignmentError {
    /// More rows or columns than [`MAX_ASSIGN`].
    TooLarge {
        /// Rows asked for.
        rows: usize,
        /// Columns asked for.
        cols: usize,
    },
    /// More rows than columns: not every row can get a column of its own
    /// (transpose the matrix).
    MoreRowsThanColumns {
        /// Rows of the matrix.
        rows: usize,
        /// Columns of the matrix.
        cols: usize,
    },
    /// A cost is NaN or −∞ (+∞ forbids a pair; −∞ has no minimum).
    InvalidCost {
        /// Its row.
        row: usize,
        /// Its column.
        col: usize,
    },
    /// No assignment of every row to a distinct column avoids the
    /// forbidden (infinite) pairs.
    Infeasible,
    /// The costs are so large that a potential or the total overflows to
    /// infinity.
    Overflow,
}

impl fmt::Display for AssignmentError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooLarge { rows, cols } => write!(
                f,
                "assignment of {rows} rows to {cols} columns is over the limit of \
                 {MAX_ASSIGN} rows and {MAX_ASSIGN} columns"
            ),
            Self::MoreRowsThanColumns { rows, cols } => write!(
                f,
                "assignment has more rows ({rows}) than columns ({cols}); transpose it"
            ),
            Self::InvalidCost { row, col } => {
                write!(
                    f,
                    "assignment cost at row {row}, column {col} is NaN or -inf"
                )
            }
            Self::Infeasible => {
                write!(f, "no assignment avoids the forbidden (infinite) pairs")
            }
            Self::Overflow => write!(f, "assignment costs overflow to infinity"),
        }
    }
}

impl core::error::Error for AssignmentError {}

/// A square-capacity cost matrix, row-major: `cost[r][c]`, rows × cols used.
///
/// Its storage is always [`MAX_ASSIGN`] × [`MAX_ASSIGN`] costs, on the
/// stack or wherever it is put; only the first `rows` rows and `cols`
/// columns take part.
#[derive(Debug, Clone, PartialEq)]
pub struct CostMatrix<T: Cost> {
    cost: [[T; MAX_ASSIGN]; MAX_ASSIGN],
    rows: usize,
    cols: usize,
}

impl<T: Cost> CostMatrix<T> {
    /// A `rows` × `cols` matrix with every pair forbidden
    /// ([`Cost::INFINITY`]).
    ///
    /// Fails with [`AssignmentError::TooLarge`] where `rows` or `cols` is
    /// over [`MAX_ASSIGN`]. More rows than columns is allowed here (fill it,
    /// then transpose it yourself); [`solve`] refuses it.
    pub fn new(rows: usize, cols: usize) -> Result<Self, AssignmentError> {
        if rows > MAX_ASSIGN || cols > MAX_ASSIGN {
            return Err(AssignmentError::TooLarge { rows, cols });
        }
        Ok(Self {
            cost: [[T::INFINITY; MAX_ASSIGN]; MAX_ASSIGN],
            rows,
            cols,
        })
    }

    /// A `rows` × `cols` matrix with `cost[r][c] = f(r, c)`.
    ///
    /// Fails as [`new`](Self::new) does.
    pub fn from_fn(
        rows: usize,
        cols: usize,
        mut f: impl FnMut(usize, usize) -> T,
    ) -> Result<Self, AssignmentError> {
        let mut m = Self::new(rows, cols)?;
        for (r, row) in m.cost.iter_mut().enumerate().take(rows) {
            for (c, v) in row.iter_mut().enumerate().take(cols) {
                *v = f(r, c);
            }
        }
        Ok(m)
    }

    /// Sets the cost of assigning row `r` to column `c`
    /// ([`Cost::INFINITY`] forbids the pair).
    ///
    /// # Panics
    ///
    /// Where `r ≥ rows()` or `c ≥ cols()`, as indexing out of bounds does.
    #[inline]
    pub fn set(&mut self, r: usize, c: usize, v: T) {
        assert!(
            r < self.rows && c < self.cols,
            "cost ({r}, {c}) is outside a {} x {} matrix",
            self.rows,
            self.cols
        );
        self.cost[r][c] = v;
    }

    /// The cost of assigning row `r` to column `c`.
    ///
    /// # Panics
    ///
    /// Where `r ≥ rows()` or `c ≥ cols()`, as indexing out of bounds does.
    #[inline]
    pub fn get(&self, r: usize, c: usize) -> T {
        assert!(
            r < self.rows && c < self.cols,
            "cost ({r}, {c}) is outside a {} x {} matrix",
            self.rows,
            self.cols
        );
        self.cost[r][c]
    }

    /// The number of rows used.
    #[inline]
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The number of columns used.
    #[inline]
    pub fn cols(&self) -> usize {
        self.cols
    }
}

/// Entries per search array: the columns `1..=MAX_ASSIGN` (or rows) and the
/// virtual column `0` the search for each new row starts from.
const SLOTS: usize = MAX_ASSIGN + 1;

/// `x`, or [`AssignmentError::Overflow`] where it is not finite.
#[inline]
fn finite<T: Cost>(x: T) -> Result<T, AssignmentError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(AssignmentError::Overflow)
    }
}

/// The optimal assignment: every row to a distinct column (rows ≤ cols),
/// minimising the total cost; an infinite cost forbids a pair.
///
/// On success returns the least total cost and writes `row_to_col[r]`, the
/// column of row `r`, for `r < m.rows()`, and [`UNASSIGNED`] for the other
/// entries. On failure `row_to_col` is left as it was. A matrix with no
/// rows costs [`Cost::ZERO`].
///
/// Errors: [`AssignmentError::MoreRowsThanColumns`],
/// [`AssignmentError::InvalidCost`] (NaN or −∞),
/// [`AssignmentError::Infeasible`] (the forbidden pairs leave no full
/// assignment) and [`AssignmentError::Overflow`] (costs near the type's
/// largest value).
///
/// Costs may be negative. Among assignments of equal cost the result is
/// deterministic (lowest column index first in each search), but which one
/// it is is not otherwise specified. `O(n² m)` time, no heap, no recursion.
///
/// ```
/// use bn_estimators::tracker::assignment::{solve, AssignmentError, CostMatrix, MAX_ASSIGN};
///
/// // Two tracks, three detections; track 1 may not take detection 2
/// // (left at its default, infinity).
/// let mut m = CostMatrix::<f64>::new(2, 3)?;
/// for (c, v) in [4.0, 1.0, 6.0].into_iter().enumerate() {
///     m.set(0, c, v);
/// }
/// m.set(1, 0, 2.0);
/// m.set(1, 1, 0.0);
///
/// let mut row_to_col = [0; MAX_ASSIGN];
/// let total = solve(&m, &mut row_to_col)?;
/// assert_eq!(total, 3.0);
/// assert_eq!(row_to_col[..2], [1, 0]);
/// # Ok::<(), AssignmentError>(())
/// ```
pub fn solve<T: Cost>(
    m: &CostMatrix<T>,
    row_to_col: &mut [usize; MAX_ASSIGN],
) -> Result<T, AssignmentError> {
    let (n, w) = (m.rows, m.cols);
    if n > w {
        return Err(AssignmentError::MoreRowsThanColumns { rows: n, cols: w });
    }
    for (r, row) in m.cost.iter().enumerate().take(n) {
        for (c, &v) in row.iter().enumerate().take(w) {
            // NaN and −∞ are not finite, and are not +∞.
            if !v.is_finite() && v != T::INFINITY {
                return Err(AssignmentError::InvalidCost { row: r, col: c });
            }
        }
    }

    // Rows and columns are numbered from 1 here; column 0 is virtual: it
    // holds the row being added while its augmenting path is searched.
    // `u[i]`, `v[j]`: the dual potentials (reduced cost
    // `cost - u[i] - v[j] ≥ 0` on every allowed pair, 0 on assigned ones).
    let mut u = [T::ZERO; SLOTS];
    let mut v = [T::ZERO; SLOTS];
    // `owner[j]`: the row assigned to column `j`, 0 for none.
    let mut owner = [0usize; SLOTS];
    // `way[j]`: the column before `j` on the shortest alternating path.
    let mut way = [0usize; SLOTS];

    for i in 1..=n {
        owner[0] = i;
        let mut j0 = 0;
        // `min_slack[j]`: the shortest reduced path length to column `j`
        // found so far (infinite: unreached by allowed pairs).
        let mut min_slack = [T::INFINITY; SLOTS];
        let mut used = [false; SLOTS];
        loop {
            used[j0] = true;
            let i0 = owner[j0];
            let row = &m.cost[i0 - 1];
            let mut delta = T::INFINITY;
            let mut j1 = 0;
            for j in 1..=w {
                if used[j] {
                    continue;
                }
                let a = row[j - 1];
                if a.is_finite() {
                    let reduced = finite(a - u[i0] - v[j])?;
                    if reduced < min_slack[j] {
                        min_slack[j] = reduced;
                        way[j] = j0;
                    }
                }
                // Strict `<`: among equal slacks the lowest column wins.
                if min_slack[j] < delta {
                    delta = min_slack[j];
                    j1 = j;
                }
            }
            if !delta.is_finite() {
                // No unvisited column is reachable through allowed pairs:
                // the rows so far cannot all be matched.
                return Err(AssignmentError::Infeasible);
            }
            for j in 0..=w {
                if used[j] {
                    let r = owner[j];
                    u[r] = finite(u[r] + delta)?;
                    v[j] = finite(v[j] - delta)?;
                } else if min_slack[j].is_finite() {
                    min_slack[j] = finite(min_slack[j] - delta)?;
                }
            }
            j0 = j1;
            if owner[j0] == 0 {
                break;
            }
        }
        // Flip the augmenting path, from the free column back to column 0.
        while j0 != 0 {
            let j1 = way[j0];
            owner[j0] = owner[j1];
            j0 = j1;
        }
    }

    let mut assigned = [UNASSIGNED; MAX_ASSIGN];
    for j in 1..=w {
        if owner[j] != 0 {
            assigned[owner[j] - 1] = j - 1;
        }
    }
    let mut total = T::ZERO;
    for (r, &c) in assigned.iter().enumerate().take(n) {
        total = finite(total + m.cost[r][c])?;
    }
    *row_to_col = assigned;
    Ok(total)
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::fmt::{Debug, Write};

    /// A deterministic xorshift64 generator.
    struct XorShift(u64);

    impl XorShift {
        fn next(&mut self) -> u64 {
            let mut x = self.0;
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            self.0 = x;
            x
        }

        /// Uniform in `0..n`.
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n
        }

        /// Uniform in `[0, 1)`.
        fn unit(&mut self) -> f64 {
            (self.next() >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    trait TestCost: Cost + Debug {
        fn from_f64(x: f64) -> Self;
        fn to_f64(self) -> f64;
    }

    impl TestCost for f32 {
        fn from_f64(x: f64) -> Self {
            x as f32
        }
        fn to_f64(self) -> f64 {
            f64::from(self)
        }
    }

    impl TestCost for f64 {
        fn from_f64(x: f64) -> Self {
            x
        }
        fn to_f64(self) -> f64 {
            self
        }
    }

    /// The least total over every injective assignment of rows to columns,
    /// summed in row order, or `None` where every one uses a forbidden pair.
    fn brute_force<T: Cost>(m: &CostMatrix<T>) -> Option<T> {
        fn go<T: Cost>(
            m: &CostMatrix<T>,
            r: usize,
            taken: &mut [bool; MAX_ASSIGN],
            sum: T,
            best: &mut Option<T>,
        ) {
            if r == m.rows() {
                if best.is_none_or(|b| sum < b) {
                    *best = Some(sum);
                }
                return;
            }
            for c in 0..m.cols() {
                let a = m.get(r, c);
                if !taken[c] && a.is_finite() {
                    taken[c] = true;
                    go(m, r + 1, taken, sum + a, best);
                    taken[c] = false;
                }
            }
        }
        let mut best = None;
        go(m, 0, &mut [false; MAX_ASSIGN], T::ZERO, &mut best);
        best
    }

    /// Checks that `row_to_col` is an injective assignment of allowed pairs
    /// whose cost, summed in row order, is `total`.
    fn check_assignment<T: Cost + Debug>(
        m: &CostMatrix<T>,
        row_to_col: &[usize; MAX_ASSIGN],
        total: T,
    ) {
        let mut taken = [false; MAX_ASSIGN];
        let mut sum = T::ZERO;
        for (r, &c) in row_to_col.iter().enumerate().take(m.rows()) {
            assert!(c < m.cols(), "row {r} got column {c}");
            assert!(!taken[c], "column {c} assigned twice");
            taken[c] = true;
            assert!(m.get(r, c).is_finite(), "row {r} got forbidden column {c}");
            sum = sum + m.get(r, c);
        }
        assert!(row_to_col[m.rows()..].iter().all(|&c| c == UNASSIGNED));
        assert_eq!(sum, total);
    }

    /// Random matrices up to 6 × 8, some pairs forbidden, against brute
    /// force. `integer` costs are compared exactly; fractional ones to a
    /// relative tolerance (an optimum found through rounded potentials may
    /// differ from the brute force's in the last bits).
    fn against_brute_force<T: TestCost>(seed: u64, integer: bool) {
        let mut rng = XorShift(seed);
        let (mut feasible, mut infeasible) = (0, 0);
        for _ in 0..400 {
            let rows = rng.below(7) as usize;
            let cols = rows + rng.below(9 - rows as u64) as usize;
            let forbid = rng.unit() * 0.8;
            let m = CostMatrix::<T>::from_fn(rows, cols, |_, _| {
                if rng.unit() < forbid {
                    T::INFINITY
                } else if integer {
                    T::from_f64(rng.below(31) as f64 - 10.0)
                } else {
                    T::from_f64(rng.unit() * 100.0 - 30.0)
                }
            })
            .unwrap();
            let mut row_to_col = [0; MAX_ASSIGN];
            let got = solve(&m, &mut row_to_col);
            match brute_force(&m) {
                None => {
                    infeasible += 1;
                    assert_eq!(got, Err(AssignmentError::Infeasible), "{m:?}");
                    assert_eq!(row_to_col, [0; MAX_ASSIGN], "left as it was");
                }
                Some(best) => {
                    feasible += 1;
                    let total = got.unwrap();
                    check_assignment(&m, &row_to_col, total);
                    if integer {
                        assert_eq!(total, best, "{m:?}");
                    } else {
                        let (t, b) = (total.to_f64(), best.to_f64());
                        let tol = 1e-5 * (1.0 + b.abs()) * (rows as f64 + 1.0);
                        assert!((t - b).abs() <= tol, "{t} vs {b}: {m:?}");
                    }
                }
            }
        }
        assert!(
            feasible > 100 && infeasible > 20,
            "{feasible} / {infeasible}"
        );
    }

    #[test]
    fn matches_brute_force_f64() {
        against_brute_force::<f64>(0x9E37_79B9_7F4A_7C15, true);
        against_brute_force::<f64>(0xD1B5_4A32_D192_ED03, false);
    }

    #[test]
    fn matches_brute_force_f32() {
        against_brute_force::<f32>(0x2545_F491_4F6C_DD1D, true);
        against_brute_force::<f32>(0x1234_5678_9ABC_DEF1, false);
    }

    #[test]
    fn ties_go_to_the_lowest_column() {
        let zeros = CostMatrix::<f64>::from_fn(5, 5, |_, _| 0.0).unwrap();
        let mut row_to_col = [0; MAX_ASSIGN];
        assert_eq!(solve(&zeros, &mut row_to_col), Ok(0.0));
        assert_eq!(row_to_col[..5], [0, 1, 2, 3, 4]);

        let ones = CostMatrix::<f32>::from_fn(1, 6, |_, _| 1.0).unwrap();
        assert_eq!(solve(&ones, &mut row_to_col), Ok(1.0));
        assert_eq!(row_to_col[0], 0);
        assert!(row_to_col[1..].iter().all(|&c| c == UNASSIGNED));
    }

    #[test]
    fn no_rows_cost_nothing() {
        let mut row_to_col = [7; MAX_ASSIGN];
        for cols in [0, 3] {
            let m = CostMatrix::<f64>::new(0, cols).unwrap();
            assert_eq!(solve(&m, &mut row_to_col), Ok(0.0));
            assert_eq!(row_to_col, [UNASSIGNED; MAX_ASSIGN]);
        }
    }

    #[test]
    fn full_size_with_a_planted_optimum() {
        // A shuffled permutation costs 0; every other pair costs at least
        // 1, or is forbidden. The planted permutation is the only optimum.
        let mut rng = XorShift(42);
        let mut planted: [usize; MAX_ASSIGN] = core::array::from_fn(|c| c);
        for i in (1..MAX_ASSIGN).rev() {
            planted.swap(i, rng.below(i as u64 + 1) as usize);
        }
        let m = CostMatrix::<f64>::from_fn(MAX_ASSIGN, MAX_ASSIGN, |r, c| {
            if c == planted[r] {
                0.0
            } else if rng.below(4) == 0 {
                f64::INFINITY
            } else {
                1.0 + rng.unit() * 50.0
            }
        })
        .unwrap();
        let mut row_to_col = [0; MAX_ASSIGN];
        assert_eq!(solve(&m, &mut row_to_col), Ok(0.0));
        assert_eq!(row_to_col, planted);

        // Adding r to row r (a row's constant changes no choice) keeps the
        // optimum, now 0 + 1 + … + (n − 1).
        let shifted = CostMatrix::<f32>::from_fn(MAX_ASSIGN, MAX_ASSIGN, |r, c| {
            m.get(r, c) as f32 + r as f32
        })
        .unwrap();
        let sum = (MAX_ASSIGN * (MAX_ASSIGN - 1) / 2) as f32;
        assert_eq!(solve(&shifted, &mut row_to_col), Ok(sum));
        assert_eq!(row_to_col, planted);
    }

    #[test]
    fn full_size_anti_diagonal() {
        // cost = |r + c − (n − 1)|: the anti-diagonal (total 0) is the only
        // zero-cost assignment.
        let last = (MAX_ASSIGN - 1) as f64;
        let m = CostMatrix::<f64>::from_fn(MAX_ASSIGN, MAX_ASSIGN, |r, c| {
            (r as f64 + c as f64 - last).abs()
        })
        .unwrap();
        let mut row_to_col = [0; MAX_ASSIGN];
        assert_eq!(solve(&m, &mut row_to_col), Ok(0.0));
        for (r, &c) in row_to_col.iter().enumerate() {
            assert_eq!(c, MAX_ASSIGN - 1 - r);
        }
    }

    #[test]
    fn documented_errors() {
        assert_eq!(
            CostMatrix::<f64>::new(MAX_ASSIGN + 1, MAX_ASSIGN + 1),
            Err(AssignmentError::TooLarge {
                rows: MAX_ASSIGN + 1,
                cols: MAX_ASSIGN + 1
            })
        );
        assert_eq!(
            CostMatrix::<f32>::new(1, MAX_ASSIGN + 1),
            Err(AssignmentError::TooLarge {
                rows: 1,
                cols: MAX_ASSIGN + 1
            })
        );
        assert!(CostMatrix::<f32>::new(MAX_ASSIGN, MAX_ASSIGN).is_ok());

        let mut row_to_col = [0; MAX_ASSIGN];
        let tall = CostMatrix::<f64>::from_fn(3, 2, |_, _| 1.0).unwrap();
        assert_eq!(
            solve(&tall, &mut row_to_col),
            Err(AssignmentError::MoreRowsThanColumns { rows: 3, cols: 2 })
        );

        for bad in [f64::NAN, f64::NEG_INFINITY] {
            let mut m = CostMatrix::<f64>::from_fn(2, 3, |_, _| 1.0).unwrap();
            m.set(1, 2, bad);
            assert_eq!(
                solve(&m, &mut row_to_col),
                Err(AssignmentError::InvalidCost { row: 1, col: 2 })
            );
        }
        let mut m = CostMatrix::<f32>::from_fn(1, 1, |_, _| 1.0).unwrap();
        m.set(0, 0, f32::NAN);
        assert_eq!(
            solve(&m, &mut row_to_col),
            Err(AssignmentError::InvalidCost { row: 0, col: 0 })
        );

        // Both rows may only take column 0.
        let mut m = CostMatrix::<f64>::new(2, 3).unwrap();
        m.set(0, 0, 1.0);
        m.set(1, 0, 2.0);
        assert_eq!(solve(&m, &mut row_to_col), Err(AssignmentError::Infeasible));
        // One row with every pair forbidden.
        let m = CostMatrix::<f32>::new(1, 4).unwrap();
        assert_eq!(solve(&m, &mut row_to_col), Err(AssignmentError::Infeasible));

        // The total of two f32::MAX is not an f32.
        let m = CostMatrix::<f32>::from_fn(2, 2, |_, _| f32::MAX).unwrap();
        assert_eq!(solve(&m, &mut row_to_col), Err(AssignmentError::Overflow));
        assert_eq!(row_to_col, [0; MAX_ASSIGN], "left as it was");
    }

    /// Formats into a fixed buffer (no allocation in this crate's tests).
    struct Buf {
        bytes: [u8; 256],
        len: usize,
    }

    impl Buf {
        fn of(args: fmt::Arguments<'_>) -> Self {
            let mut buf = Self {
                bytes: [0; 256],
                len: 0,
            };
            buf.write_fmt(args).unwrap();
            buf
        }

        fn as_str(&self) -> &str {
            core::str::from_utf8(&self.bytes[..self.len]).unwrap()
        }
    }

    impl Write for Buf {
        fn write_str(&mut self, s: &str) -> fmt::Result {
            let end = self.len + s.len();
            self.bytes
                .get_mut(self.len..end)
                .ok_or(fmt::Error)?
                .copy_from_slice(s.as_bytes());
            self.len = end;
            Ok(())
        }
    }

    #[test]
    fn errors_display() {
        let limit = Buf::of(format_args!(
            "assignment of 50 rows to 2 columns is over the limit of {MAX_ASSIGN} rows and \
             {MAX_ASSIGN} columns"
        ));
        let cases = [
            (
                AssignmentError::TooLarge { rows: 50, cols: 2 },
                limit.as_str(),
            ),
            (
                AssignmentError::MoreRowsThanColumns { rows: 3, cols: 2 },
                "assignment has more rows (3) than columns (2); transpose it",
            ),
            (
                AssignmentError::InvalidCost { row: 1, col: 2 },
                "assignment cost at row 1, column 2 is NaN or -inf",
            ),
            (
                AssignmentError::Infeasible,
                "no assignment avoids the forbidden (infinite) pairs",
            ),
            (
                AssignmentError::Overflow,
                "assignment costs overflow to infinity",
            ),
        ];
        for (e, text) in cases {
            assert_eq!(Buf::of(format_args!("{e}")).as_str(), text);
        }
    }

    #[test]
    #[should_panic(expected = "outside a 2 x 3 matrix")]
    fn set_outside_panics() {
        CostMatrix::<f64>::new(2, 3).unwrap().set(2, 0, 1.0);
    }
}
