//! An estimator and a controller as built for one trial.
//!
//! The built-in ones are held by value in enums, and
//! [`BuiltEstimator::visit_pair`] matches both once per trial, then runs a
//! [`PairVisitor`] (the episode loop) on the concrete types: every
//! built-in pair gets a loop of its own, with the laws inlined. Any other
//! estimator or controller is boxed behind a trait object
//! ([`BuiltEstimator::boxed`], [`BuiltController::boxed`]) and pays an
//! indirect call per step. Measured with `cargo bench --bench
//! episode_throughput` (256 trials × 1000 steps, one thread, the project's
//! 2-core VM): Sui's closed loop takes 10.4 ms on concrete types, 17.3 ms
//! with the enums matched at every step and 18.2 ms behind trait objects.

use alloc::boxed::Box;
use alloc::vec::Vec;

use bn_control::{
    ControlInput, Controller, DeghatController, ExactOrbitController, SuiController,
    TorokController,
};
use bn_estimators::filter::{
    Ekf, Imm, MpEkf, NonholonomicEkf, ParticleFilter, Plkf, Recovering, Ukf,
};
use bn_estimators::math::Vec2;
use bn_estimators::{Deghat, Estimate, EstimatorError, Sui, WindowedLstm};

use crate::estimator::{Measurement, TrialEstimator};
use crate::truth::Oracle;

/// The particle count of the `pf` entry (its particles are held by value
/// in [`BuiltEstimator::Particle`]).
pub const PARTICLES: usize = 1000;

/// An estimator built for one trial.
#[allow(
    clippy::large_enum_variant,
    reason = "one per trial, on the stack; boxing the LSTM would add a load per step"
)]
pub enum BuiltEstimator<'a> {
    /// Deghat 2014.
    Deghat(Deghat),
    /// Sui 2024.
    Sui(Sui),
    /// The windowed LSTM, with weights borrowed from the models.
    Lstm(WindowedLstm<&'a [f32], Vec<f32>>),
    /// Ground truth.
    Oracle(Oracle),
    /// The extended Kalman filter (its latency modelled inside).
    Ekf(Recovering<Ekf>),
    /// The unscented Kalman filter.
    Ukf(Recovering<Ukf>),
    /// The modified-polar EKF.
    MpEkf(Recovering<MpEkf>),
    /// The pseudo-linear Kalman filter (plain or bias-compensated).
    Plkf(Recovering<Plkf>),
    /// The IMM.
    Imm(Recovering<Imm>),
    /// The model-matched nonholonomic EKF (its latency modelled inside).
    Nonholonomic(Recovering<NonholonomicEkf>),
    /// The particle filter (its particles on the heap, one allocation per
    /// trial).
    Particle(Box<Recovering<ParticleFilter<PARTICLES>>>),
    /// The multi-target tracker (its track table on the heap, one
    /// allocation per trial).
    Tracker(Box<crate::tracker::TrackerEstimator>),
    /// Any other estimator.
    Boxed(Box<dyn TrialEstimator + 'a>),
}

/// A filter behind the divergence guard, on time or behind its sensor's
/// latency (what a filter entry builds).
#[allow(
    clippy::large_enum_variant,
    reason = "built once per trial and moved at once into a BuiltEstimator"
)]
pub enum Guarded<F> {
    /// Bearings on time.
    Now(Recovering<F>),
    /// Bearings `n` steps late.
    Late(bn_estimators::filter::Delayed<Recovering<F>>),
}

/// Work to run on a concrete estimator and controller (see
/// [`BuiltEstimator::visit_pair`]).
pub trait PairVisitor {
    /// What the work returns.
    type Output;
    /// Runs the work.
    fn visit<E, C>(self, estimator: &mut E, controller: &mut C) -> Self::Output
    where
        E: TrialEstimator + ?Sized,
        C: Controller + ?Sized;
}

impl<'a> BuiltEstimator<'a> {
    /// Any estimator, boxed (a vehicle-side `bn_estimators::Estimator` or a
    /// [`TrialEstimator`]).
    pub fn boxed(estimator: impl TrialEstimator + 'a) -> Self {
        Self::Boxed(Box::new(estimator))
    }

    /// Runs `visitor` on this estimator and `controller` as their concrete
    /// types (a boxed one as its trait object).
    #[inline]
    pub fn visit_pair<V: PairVisitor>(
        &mut self,
        controller: &mut BuiltController,
        visitor: V,
    ) -> V::Output {
        match self {
            Self::Deghat(e) => controller.visit_with(e, visitor),
            Self::Sui(e) => controller.visit_with(e, visitor),
            Self::Lstm(e) => controller.visit_with(e, visitor),
            Self::Oracle(e) => controller.visit_with(e, visitor),
            Self::Ekf(e) => controller.visit_with(e, visitor),
            Self::Ukf(e) => controller.visit_with(e, visitor),
            Self::MpEkf(e) => controller.visit_with(e, visitor),
            Self::Plkf(e) => controller.visit_with(e, visitor),
            Self::Imm(e) => controller.visit_with(e, visitor),
            Self::Nonholonomic(e) => controller.visit_with(e, visitor),
            Self::Particle(e) => controller.visit_with(&mut **e, visitor),
            Self::Tracker(e) => controller.visit_with(&mut **e, visitor),
            Self::Boxed(e) => controller.visit_with(&mut **e, visitor),
        }
    }
}

impl<'a> BuiltEstimator<'a> {
    /// True for the multi-target tracker.
    pub fn is_tracker(&self) -> bool {
        matches!(self, Self::Tracker(_))
    }

    /// This estimator as the multi-target tracker; `None` for any other.
    pub fn into_tracker(self) -> Option<bn_estimators::tracker::Tracker> {
        match self {
            Self::Tracker(t) => Some(t.0),
            _ => None,
        }
    }

    /// This estimator as a fused filter ([`FusedEstimator`](bn_estimators::filter::FusedEstimator)):
    /// the EKF and the nonholonomic EKF; `None` for any other.
    pub fn into_fused(self) -> Option<crate::fusion::FusedFilter> {
        match self {
            Self::Ekf(e) => Some(crate::fusion::FusedFilter::Ekf(e.into_inner())),
            Self::Nonholonomic(e) => Some(crate::fusion::FusedFilter::Nonholonomic(e.into_inner())),
            _ => None,
        }
    }
}

impl TrialEstimator for BuiltEstimator<'_> {
    #[inline(always)]
    fn estimate(&mut self, m: &Measurement) -> Result<Estimate, EstimatorError> {
        match self {
            Self::Deghat(e) => e.estimate(m),
            Self::Sui(e) => e.estimate(m),
            Self::Lstm(e) => e.estimate(m),
            Self::Oracle(e) => e.estimate(m),
            Self::Ekf(e) => e.estimate(m),
            Self::Ukf(e) => e.estimate(m),
            Self::MpEkf(e) => e.estimate(m),
            Self::Plkf(e) => e.estimate(m),
            Self::Imm(e) => e.estimate(m),
            Self::Nonholonomic(e) => e.estimate(m),
            Self::Particle(e) => e.estimate(m),
            Self::Tracker(e) => e.estimate(m),
            Self::Boxed(e) => e.estimate(m),
        }
    }

    fn estimate_scan(
        &mut self,
        m: &Measurement,
        scan: &bn_estimators::tracker::Scan,
    ) -> Result<Estimate, EstimatorError> {
        match self {
            Self::Tracker(e) => e.estimate_scan(m, scan),
            Self::Boxed(e) => e.estimate_scan(m, scan),
            _ => self.estimate(m),
        }
    }

    fn tracks(&self, out: &mut Vec<crate::estimator::TrackView>) -> bool {
        match self {
            Self::Tracker(e) => e.tracks(out),
            Self::Boxed(e) => e.tracks(out),
            _ => false,
        }
    }

    fn reinitialisations(&self) -> u32 {
        match self {
            Self::Deghat(_) | Self::Sui(_) | Self::Lstm(_) | Self::Oracle(_) => 0,
            Self::Ekf(e) => TrialEstimator::reinitialisations(e),
            Self::Ukf(e) => TrialEstimator::reinitialisations(e),
            Self::MpEkf(e) => TrialEstimator::reinitialisations(e),
            Self::Plkf(e) => TrialEstimator::reinitialisations(e),
            Self::Imm(e) => TrialEstimator::reinitialisations(e),
            Self::Nonholonomic(e) => TrialEstimator::reinitialisations(e),
            Self::Particle(e) => TrialEstimator::reinitialisations(&**e),
            Self::Tracker(_) => 0,
            Self::Boxed(e) => TrialEstimator::reinitialisations(&**e),
        }
    }
}

impl From<Deghat> for BuiltEstimator<'_> {
    fn from(e: Deghat) -> Self {
        Self::Deghat(e)
    }
}

impl From<Sui> for BuiltEstimator<'_> {
    fn from(e: Sui) -> Self {
        Self::Sui(e)
    }
}

impl<'a> From<WindowedLstm<&'a [f32], Vec<f32>>> for BuiltEstimator<'a> {
    fn from(e: WindowedLstm<&'a [f32], Vec<f32>>) -> Self {
        Self::Lstm(e)
    }
}

impl From<Oracle> for BuiltEstimator<'_> {
    fn from(e: Oracle) -> Self {
        Self::Oracle(e)
    }
}

impl From<Ekf> for BuiltEstimator<'_> {
    /// The filter with recovery switched off.
    fn from(e: Ekf) -> Self {
        Self::Ekf(Recovering::off(e))
    }
}

impl From<Ukf> for BuiltEstimator<'_> {
    /// The filter with recovery switched off.
    fn from(e: Ukf) -> Self {
        Self::Ukf(Recovering::off(e))
    }
}

impl From<Guarded<Ukf>> for BuiltEstimator<'_> {
    fn from(e: Guarded<Ukf>) -> Self {
        match e {
            Guarded::Now(e) => Self::Ukf(e),
            Guarded::Late(e) => Self::boxed(e),
        }
    }
}

impl From<MpEkf> for BuiltEstimator<'_> {
    /// The filter with recovery switched off.
    fn from(e: MpEkf) -> Self {
        Self::MpEkf(Recovering::off(e))
    }
}

impl From<Guarded<MpEkf>> for BuiltEstimator<'_> {
    fn from(e: Guarded<MpEkf>) -> Self {
        match e {
            Guarded::Now(e) => Self::MpEkf(e),
            Guarded::Late(e) => Self::boxed(e),
        }
    }
}

impl From<Plkf> for BuiltEstimator<'_> {
    /// The filter with recovery switched off.
    fn from(e: Plkf) -> Self {
        Self::Plkf(Recovering::off(e))
    }
}

impl From<Guarded<Plkf>> for BuiltEstimator<'_> {
    fn from(e: Guarded<Plkf>) -> Self {
        match e {
            Guarded::Now(e) => Self::Plkf(e),
            Guarded::Late(e) => Self::boxed(e),
        }
    }
}

impl From<Imm> for BuiltEstimator<'_> {
    /// The filter with recovery switched off.
    fn from(e: Imm) -> Self {
        Self::Imm(Recovering::off(e))
    }
}

impl From<Guarded<Imm>> for BuiltEstimator<'_> {
    fn from(e: Guarded<Imm>) -> Self {
        match e {
            Guarded::Now(e) => Self::Imm(e),
            Guarded::Late(e) => Self::boxed(e),
        }
    }
}

impl From<NonholonomicEkf> for BuiltEstimator<'_> {
    /// The filter with recovery switched off.
    fn from(e: NonholonomicEkf) -> Self {
        Self::Nonholonomic(Recovering::off(e))
    }
}

impl From<Box<ParticleFilter<PARTICLES>>> for BuiltEstimator<'_> {
    /// The filter with recovery switched off.
    fn from(e: Box<ParticleFilter<PARTICLES>>) -> Self {
        Self::Particle(Box::new(Recovering::off(*e)))
    }
}

/// A controller built for one trial.
pub enum BuiltController {
    /// Deghat's law.
    Deghat(DeghatController),
    /// Sui's law (T-PI or plain P).
    Sui(SuiController),
    /// The paper's law.
    Torok(TorokController),
    /// The discretisation-exact orbit law.
    ExactOrbit(ExactOrbitController),
    /// Any other controller.
    Boxed(Box<dyn Controller>),
}

impl BuiltController {
    /// Any controller, boxed.
    pub fn boxed(controller: impl Controller + 'static) -> Self {
        Self::Boxed(Box::new(controller))
    }

    #[inline]
    fn visit_with<E, V>(&mut self, estimator: &mut E, visitor: V) -> V::Output
    where
        E: TrialEstimator + ?Sized,
        V: PairVisitor,
    {
        match self {
            Self::Deghat(c) => visitor.visit(estimator, c),
            Self::Sui(c) => visitor.visit(estimator, c),
            Self::Torok(c) => visitor.visit(estimator, c),
            Self::ExactOrbit(c) => visitor.visit(estimator, c),
            Self::Boxed(c) => visitor.visit(estimator, &mut **c),
        }
    }
}

impl Controller for BuiltController {
    #[inline(always)]
    fn control(&mut self, input: &ControlInput) -> Vec2 {
        match self {
            Self::Deghat(c) => c.control(input),
            Self::Sui(c) => c.control(input),
            Self::Torok(c) => c.control(input),
            Self::ExactOrbit(c) => c.control(input),
            Self::Boxed(c) => c.control(input),
        }
    }

    fn control_in_team(&mut self, input: &ControlInput, gap: &bn_control::OrbitGap) -> Vec2 {
        match self {
            Self::Deghat(c) => c.control_in_team(input, gap),
            Self::Sui(c) => c.control_in_team(input, gap),
            Self::Torok(c) => c.control_in_team(input, gap),
            Self::ExactOrbit(c) => c.control_in_team(input, gap),
            Self::Boxed(c) => c.control_in_team(input, gap),
        }
    }

    fn observe_tracks(&mut self, tracks: &[bn_control::TrackInput]) {
        match self {
            Self::Deghat(c) => c.observe_tracks(tracks),
            Self::Sui(c) => c.observe_tracks(tracks),
            Self::Torok(c) => c.observe_tracks(tracks),
            Self::ExactOrbit(c) => c.observe_tracks(tracks),
            Self::Boxed(c) => c.observe_tracks(tracks),
        }
    }

    fn reset(&mut self) {
        match self {
            Self::Deghat(c) => c.reset(),
            Self::Sui(c) => c.reset(),
            Self::Torok(c) => c.reset(),
            Self::ExactOrbit(c) => c.reset(),
            Self::Boxed(c) => c.reset(),
        }
    }
}

impl From<DeghatController> for BuiltController {
    fn from(c: DeghatController) -> Self {
        Self::Deghat(c)
    }
}

impl From<SuiController> for BuiltController {
    fn from(c: SuiController) -> Self {
        Self::Sui(c)
    }
}

impl From<TorokController> for BuiltController {
    fn from(c: TorokController) -> Self {
        Self::Torok(c)
    }
}

impl From<ExactOrbitController> for BuiltController {
    fn from(c: ExactOrbitController) -> Self {
        Self::ExactOrbit(c)
    }
}
