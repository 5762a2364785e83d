//! The paper's published numbers (Tables I and II of Torok, Deghat, Song),
//! for the report's side-by-side tables.

use bn_sim::Method;

/// A published `mean ± std` (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Published {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
}

const fn p(mean: f64, std: f64) -> Published {
    Published { mean, std }
}

/// Table I (nonholonomic target, 1000 trials × 1000 steps): control and
/// estimation error per method. The oracle is the project's, not the paper's.
pub fn table1(method: Method) -> Option<(Published, Published)> {
    if method == Method::DEGHAT {
        Some((p(2.406, 1.440), p(2.401, 1.516)))
    } else if method == Method::SUI {
        Some((p(1.658, 1.092), p(1.531, 1.128)))
    } else if method == Method::LSTM {
        Some((p(0.819, 0.236), p(0.524, 0.101)))
    } else {
        None
    }
}

/// Table II (the LSTM with input noise σ): control and estimation error.
/// For σ ≥ 0.1 the paper prints the same numbers in both columns
/// (spec §4(d): probably a copy error).
pub fn table2(sigma: f64) -> Option<(Published, Published)> {
    let rows = [
        (0.0, p(0.843, 0.282), p(0.628, 0.282)),
        (0.1, p(1.091, 0.327), p(1.091, 0.327)),
        (0.2, p(1.161, 0.289), p(1.161, 0.289)),
        (0.3, p(1.414, 0.341), p(1.414, 0.341)),
    ];
    rows.iter()
        .find(|(s, _, _)| (s - sigma).abs() < 1e-9)
        .map(|&(_, c, e)| (c, e))
}
