//! The Bayesian filters in closed loop: consistency on a target that
//! matches their model, and no lost trial on a short Table I run.

#![allow(clippy::unwrap_used)] // tests may unwrap

use std::path::Path;

use bearing_nav::sim::eval::evaluate;
use bearing_nav::sim::metrics::nees_band_95;
use bearing_nav::sim::{Method, Models, Scenario};

/// configs/eval/filters-nees-cv.toml: a constant-velocity target, 0.01 rad
/// of bearing noise, every filter told exactly that and no process noise.
/// The Gaussian filters' mean NEES lies in the 95 % χ² band; the
/// regularised particle filter is conservative (its kernel adds spread),
/// which the test records rather than hides.
#[test]
fn gaussian_filters_are_consistent_on_a_matched_target() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/eval/filters-nees-cv.toml");
    let scenario = Scenario::from_file(&path).unwrap();
    let report = evaluate(&scenario, &Method::FILTERS, &Models::default(), &|_| {}).unwrap();
    for m in &report.summary {
        let nees = m.nees.as_ref().expect("a filter reports NEES");
        let (lo, hi) = nees_band_95(4, nees.count);
        if m.method.is(Method::PF) {
            assert!(nees.mean < hi, "pf: {}", nees.mean);
        } else {
            assert!(
                (lo..=hi).contains(&nees.mean),
                "{}: mean NEES {} outside [{lo}, {hi}]",
                m.method.name(),
                nees.mean
            );
        }
        assert_eq!(m.lost, 0);
    }
}

/// A short Table I run: every filter keeps every track and beats the
/// Deghat observer on both errors.
#[test]
fn filters_keep_every_nonholonomic_track() {
    let mut s = Scenario::preset("nonholonomic").unwrap();
    s.trials = 16;
    s.steps = 400;
    let mut methods = Method::FILTERS.to_vec();
    methods.push(Method::DEGHAT);
    let report = evaluate(&s, &methods, &Models::default(), &|_| {}).unwrap();
    let deghat = report
        .summary
        .iter()
        .find(|m| m.method.is(Method::DEGHAT))
        .unwrap();
    for m in report
        .summary
        .iter()
        .filter(|m| !m.method.is(Method::DEGHAT))
    {
        assert_eq!(m.lost, 0, "{}", m.method.name());
        assert!(m.control.mean < deghat.control.mean, "{}", m.method.name());
        assert!(
            m.estimation.mean < deghat.estimation.mean,
            "{}",
            m.method.name()
        );
    }
}
