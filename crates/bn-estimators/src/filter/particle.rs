//! The bootstrap (SIR) particle filter on the bearing angle.

use super::config::{FilterConfig, Matrix, State};
use super::fast;
use super::gaussian::{check_agent_position, cholesky, estimate_of, usable_bearing};
use super::rng::SplitMix64;
use crate::error::EstimatorError;
use crate::estimator::Estimator;
use crate::math::Real;
use crate::observation::{Estimate, Observation};

/// How the particle filter resamples, and its random stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleParams {
    /// Resample (systematically) when the effective sample size
    /// `1 / Σ wᵢ²` falls below this fraction of the particle count
    /// (Stone Soup's `ESSResampler` default: 0.5).
    pub resample_threshold: Real,
    /// After each resampling, move every particle by a draw from a Gaussian
    /// kernel of the particles' covariance scaled by Silverman's optimal
    /// bandwidth (the regularised particle filter of Musso, Oudjane and
    /// Le Gland 2001), against sample impoverishment. On by default: with
    /// a vague prior and nearly noiseless bearings, plain SIR often loses
    /// the velocity.
    pub regularise: bool,
    /// Seed of the filter's random stream (initial draw, process noise,
    /// resampling, kernel). The same seed gives the same run.
    pub seed: u64,
}

impl Default for ParticleParams {
    fn default() -> Self {
        Self {
            resample_threshold: 0.5,
            regularise: true,
            seed: 0,
        }
    }
}

/// Four components per particle, stored as columns (structure of arrays).
#[derive(Debug, Clone, PartialEq)]
struct Cloud<const N: usize> {
    px: [Real; N],
    py: [Real; N],
    vx: [Real; N],
    vy: [Real; N],
}

impl<const N: usize> Cloud<N> {
    const ZERO: Self = Self {
        px: [0.0; N],
        py: [0.0; N],
        vx: [0.0; N],
        vy: [0.0; N],
    };
}

/// The bootstrap particle filter (Gordon, Salmond, Smith 1993) with `N`
/// particles held inline (no heap; about `36 N` bytes):
///
/// * prior: `N` draws from the [`FilterConfig`]'s Gaussian prior;
/// * predict: each particle moves by the constant-velocity model and a draw
///   of its process noise;
/// * correct: weights multiply by the bearing likelihood
///   `exp(−ν² / 2σ_β²)`, `ν` the wrapped angle innovation, floored at
///   `exp(−g / 2)` (`g` = [`FilterConfig::innovation_gate`]): a heavy tail,
///   so that an outlier far from every particle changes little;
/// * resample: systematic, when the effective sample size drops below
///   [`ParticleParams::resample_threshold`]` · N`; optionally regularised.
///
/// The estimate is the weighted mean, with the weighted covariance.
/// Deterministic given [`ParticleParams::seed`]. A non-finite bearing
/// means no correction; so does a non-finite agent position, and that step
/// (its prediction kept) fails with [`EstimatorError::NonFiniteObservation`].
///
/// ```
/// use bn_estimators::filter::{FilterConfig, ParticleFilter, ParticleParams};
/// use bn_estimators::{Estimator, Observation, math::Vec2};
/// let cfg = FilterConfig::new(0.02, Vec2::new(5.0, 0.0));
/// let mut pf = ParticleFilter::<256>::new(cfg, ParticleParams::default())?;
/// let obs = Observation {
///     bearing: Vec2::new(-1.0, 0.0),
///     agent_velocity: Vec2::zeros(),
///     agent_position: Vec2::new(15.0, 0.0),
/// };
/// let e = pf.step(&obs)?;
/// assert!(e.is_finite() && e.covariance.is_some());
/// # Ok::<(), bn_estimators::EstimatorError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleFilter<const N: usize> {
    config: FilterConfig,
    params: ParticleParams,
    /// Per-axis factor of the process noise: `[l11, l21, l22]`.
    noise: [Real; 3],
    rng: SplitMix64,
    cloud: Cloud<N>,
    scratch: Cloud<N>,
    weights: [Real; N],
    started: bool,
    resamples: u32,
}

impl<const N: usize> ParticleFilter<N> {
    /// Builds the filter from a validated `config` and `params`, and draws
    /// the initial cloud.
    pub fn new(config: FilterConfig, params: ParticleParams) -> Result<Self, EstimatorError> {
        let config = config.validated()?;
        if N == 0 {
            return Err(EstimatorError::BadGain {
                name: "particle count",
                value: 0.0,
            });
        }
        let t = params.resample_threshold;
        if !(t.is_finite() && (0.0..=1.0).contains(&t)) {
            return Err(EstimatorError::BadGain {
                name: "resample_threshold",
                value: t,
            });
        }
        let (dt, q) = (config.dt, config.accel_psd);
        let (a, b, c) = (q * dt * dt * dt / 3.0, q * dt * dt / 2.0, q * dt);
        let l11 = libm::sqrtf(a);
        let l21 = if l11 > 0.0 { b / l11 } else { 0.0 };
        let l22 = libm::sqrtf((c - l21 * l21).max(0.0));
        let mut pf = Self {
            config,
            params,
            noise: [l11, l21, l22],
            rng: SplitMix64::new(params.seed),
            cloud: Cloud::ZERO,
            scratch: Cloud::ZERO,
            weights: [1.0 / N as Real; N],
            started: false,
            resamples: 0,
        };
        pf.reset();
        Ok(pf)
    }

    /// How many times the filter has resampled since it was built or reset.
    pub fn resample_count(&self) -> u32 {
        self.resamples
    }

    /// The effective sample size `1 / Σ wᵢ²` of the current weights.
    pub fn effective_sample_size(&self) -> Real {
        1.0 / self.weights.iter().map(|w| w * w).sum::<Real>()
    }

    /// Adds to every particle a draw of `N(0, L Lᵀ)` (`L` lower triangular).
    #[inline(always)]
    fn jitter(&mut self, l: &Matrix) {
        self.draw_normals();
        let (c, n) = (&mut self.cloud, &self.scratch);
        for i in 0..N {
            let z = [n.px[i], n.py[i], n.vx[i], n.vy[i]];
            c.px[i] += l[(0, 0)] * z[0];
            c.py[i] += l[(1, 0)] * z[0] + l[(1, 1)] * z[1];
            c.vx[i] += l[(2, 0)] * z[0] + l[(2, 1)] * z[1] + l[(2, 2)] * z[2];
            c.vy[i] += l[(3, 0)] * z[0] + l[(3, 1)] * z[1] + l[(3, 2)] * z[2] + l[(3, 3)] * z[3];
        }
    }

    /// Fills the scratch columns with `4 N` standard normal draws: the
    /// random bits first (a sequential pass), then Box–Muller over whole
    /// columns (a loop the compiler vectorises).
    #[inline(always)]
    fn draw_normals(&mut self) {
        const SCALE: Real = 1.0 / (1u64 << 24) as Real;
        let s = &mut self.scratch;
        for i in 0..N {
            let a = self.rng.next_u64();
            let b = self.rng.next_u64();
            // u1 in (0, 1] (never ln 0), u2 in [0, 1).
            s.px[i] = ((a >> 40) as Real + 1.0) * SCALE;
            s.py[i] = ((a >> 16) & 0xFF_FFFF) as Real * SCALE;
            s.vx[i] = ((b >> 40) as Real + 1.0) * SCALE;
            s.vy[i] = ((b >> 16) & 0xFF_FFFF) as Real * SCALE;
        }
        for i in 0..N {
            let (n0, n1) = fast::box_muller(s.px[i], s.py[i]);
            let (n2, n3) = fast::box_muller(s.vx[i], s.vy[i]);
            s.px[i] = n0;
            s.py[i] = n1;
            s.vx[i] = n2;
            s.vy[i] = n3;
        }
    }

    #[inline(always)]
    fn predict(&mut self) {
        let dt = self.config.dt;
        let [l11, l21, l22] = self.noise;
        self.draw_normals();
        let (c, n) = (&mut self.cloud, &self.scratch);
        for i in 0..N {
            c.px[i] += dt * c.vx[i] + l11 * n.px[i];
            c.vx[i] += l21 * n.px[i] + l22 * n.py[i];
            c.py[i] += dt * c.vy[i] + l11 * n.vx[i];
            c.vy[i] += l21 * n.vx[i] + l22 * n.vy[i];
        }
    }

    /// Multiplies the weights by the bearing likelihood and normalises.
    ///
    /// The innovation of particle `i` is the angle from its bearing `d_i`
    /// to the measured one `(cos z, sin z)`, `atan2(d_i × φ, d_i · φ)`,
    /// already in `(−π, π]` (a polynomial `atan2`, error below 2e-6 rad).
    #[allow(
        clippy::needless_range_loop,
        reason = "one index over parallel columns: the form that vectorises"
    )]
    #[inline(always)]
    fn weigh(&mut self, z: Real, obs: &Observation) -> Result<(), EstimatorError> {
        let half_inv_r = 0.5 / self.config.bearing_variance();
        let (ax, ay) = (obs.agent_position.x, obs.agent_position.y);
        let (sz, cz) = (libm::sinf(z), libm::cosf(z));
        let c = &self.cloud;
        // Innovations and log-likelihoods into scratch columns.
        let ll = &mut self.scratch.px;
        for i in 0..N {
            let (dx, dy) = (c.px[i] - ax, c.py[i] - ay);
            let nu = fast::atan2(dx * sz - dy * cz, dx * cz + dy * sz);
            ll[i] = -half_inv_r * nu * nu;
        }
        // Outliers: the likelihood is floored at exp(−gate/2), a heavy tail
        // (a Gaussian-plus-uniform mixture, in effect), so that a bearing far
        // from every particle leaves the weights nearly as they were.
        let floor = -0.5 * self.config.innovation_gate;
        for l in ll.iter_mut() {
            *l = l.max(floor);
        }
        let max = ll.iter().fold(Real::NEG_INFINITY, |m, &l| m.max(l));
        if !max.is_finite() {
            return Err(EstimatorError::NumericalFailure("particle likelihood"));
        }
        for (w, l) in self.weights.iter_mut().zip(ll.iter()) {
            *w *= fast::exp_nonpositive(l - max);
        }
        let sum: Real = self.weights.iter().sum();
        if !(sum > 0.0 && sum.is_finite()) {
            return Err(EstimatorError::NumericalFailure("particle weights"));
        }
        let inv = 1.0 / sum;
        for w in &mut self.weights {
            *w *= inv;
        }
        Ok(())
    }

    /// The weighted mean and covariance of the cloud (sums over whole
    /// columns, which vectorise).
    #[allow(
        clippy::needless_range_loop,
        reason = "one index over parallel columns: the form that vectorises"
    )]
    #[inline(always)]
    fn moments(&self) -> (State, Matrix) {
        let (c, w) = (&self.cloud, &self.weights);
        let mut m = [0.0 as Real; 4];
        for i in 0..N {
            m[0] += w[i] * c.px[i];
            m[1] += w[i] * c.py[i];
            m[2] += w[i] * c.vx[i];
            m[3] += w[i] * c.vy[i];
        }
        // The ten distinct second moments about the mean.
        let mut s = [0.0 as Real; 10];
        for i in 0..N {
            let d = [
                c.px[i] - m[0],
                c.py[i] - m[1],
                c.vx[i] - m[2],
                c.vy[i] - m[3],
            ];
            let wd = [w[i] * d[0], w[i] * d[1], w[i] * d[2], w[i] * d[3]];
            s[0] += wd[0] * d[0];
            s[1] += wd[0] * d[1];
            s[2] += wd[0] * d[2];
            s[3] += wd[0] * d[3];
            s[4] += wd[1] * d[1];
            s[5] += wd[1] * d[2];
            s[6] += wd[1] * d[3];
            s[7] += wd[2] * d[2];
            s[8] += wd[2] * d[3];
            s[9] += wd[3] * d[3];
        }
        let cov = Matrix::new(
            s[0], s[1], s[2], s[3], s[1], s[4], s[5], s[6], s[2], s[5], s[7], s[8], s[3], s[6],
            s[8], s[9],
        );
        (State::new(m[0], m[1], m[2], m[3]), cov)
    }

    /// Systematic resampling: one uniform offset, `N` evenly spaced points
    /// on the weights' cumulative sum.
    #[inline(always)]
    fn resample(&mut self) {
        let step = 1.0 / N as Real;
        let mut u = self.rng.uniform() * step;
        let mut cumulative = self.weights[0];
        let mut j = 0;
        for i in 0..N {
            while u > cumulative && j + 1 < N {
                j += 1;
                cumulative += self.weights[j];
            }
            self.scratch.px[i] = self.cloud.px[j];
            self.scratch.py[i] = self.cloud.py[j];
            self.scratch.vx[i] = self.cloud.vx[j];
            self.scratch.vy[i] = self.cloud.vy[j];
            u += step;
        }
        core::mem::swap(&mut self.cloud, &mut self.scratch);
        self.weights = [step; N];
        self.resamples = self.resamples.saturating_add(1);
    }
}

impl<const N: usize> ParticleFilter<N> {
    /// One step, on whatever instruction set it is compiled for: the loops
    /// over particles are elementwise (vectorised) or sequential sums (not
    /// reordered), so every instruction set gives the same bits.
    #[inline(always)]
    fn step_portable(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
        if self.started {
            self.predict();
        }
        self.started = true;
        if let Some(z) = usable_bearing(obs) {
            self.weigh(z, obs)?;
            if self.effective_sample_size() < self.params.resample_threshold * N as Real {
                let kernel = if self.params.regularise {
                    let (_, cov) = self.moments();
                    cholesky(&cov)
                } else {
                    None
                };
                self.resample();
                if let Some(l) = kernel {
                    // Silverman's bandwidth for a Gaussian kernel in 4 dimensions.
                    let h = libm::powf(4.0 / 6.0, 0.125) * libm::powf(N as Real, -0.125);
                    self.jitter(&(l * h));
                }
            }
        }
        let (mean, cov) = self.moments();
        if !(mean.iter().all(|v| v.is_finite()) && cov.iter().all(|v| v.is_finite())) {
            return Err(EstimatorError::NumericalFailure("particle moments"));
        }
        check_agent_position(obs)?;
        Ok(estimate_of(&mean, &cov, &obs.agent_position))
    }
}

/// The step compiled for AVX2 (8 lanes instead of SSE2's 4), chosen at run
/// time. No FMA: the same roundings, so the same results as the portable
/// build.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[allow(unsafe_code)]
mod dispatch {
    use super::{Estimate, EstimatorError, Observation, ParticleFilter};

    #[target_feature(enable = "avx2")]
    fn step_avx2<const N: usize>(
        pf: &mut ParticleFilter<N>,
        obs: &Observation,
    ) -> Result<Estimate, EstimatorError> {
        pf.step_portable(obs)
    }

    #[inline]
    pub(super) fn step<const N: usize>(
        pf: &mut ParticleFilter<N>,
        obs: &Observation,
    ) -> Result<Estimate, EstimatorError> {
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: `step_avx2` needs AVX2, which the CPU was just checked
            // to support.
            unsafe { step_avx2(pf, obs) }
        } else {
            pf.step_portable(obs)
        }
    }
}

impl<const N: usize> Estimator for ParticleFilter<N> {
    fn step(&mut self, obs: &Observation) -> Result<Estimate, EstimatorError> {
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        return dispatch::step(self, obs);
        #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
        self.step_portable(obs)
    }

    fn reset(&mut self) {
        self.rng = SplitMix64::new(self.params.seed);
        self.weights = [1.0 / N as Real; N];
        self.cloud = Cloud::ZERO;
        self.started = false;
        self.resamples = 0;
        let x0 = self.config.initial_state();
        let l0 = cholesky(&self.config.initial_covariance()).unwrap_or_else(Matrix::zeros);
        for i in 0..N {
            self.cloud.px[i] = x0[0];
            self.cloud.py[i] = x0[1];
            self.cloud.vx[i] = x0[2];
            self.cloud.vy[i] = x0[3];
        }
        self.jitter(&l0);
    }
}

impl<const N: usize> super::recovery::Restart for ParticleFilter<N> {
    fn prior_position(&self) -> crate::math::Vec2 {
        self.config.initial_position
    }

    fn restart_at(&mut self, position: crate::math::Vec2) {
        let built = self.config;
        self.config.initial_position = position;
        self.reset();
        self.config = built;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate alloc;
    use crate::filter::testing::run_cv;
    use crate::math::Vec2;
    use alloc::boxed::Box;

    fn config() -> FilterConfig {
        FilterConfig {
            accel_psd: 0.05,
            bearing_std: 0.02,
            position_std: 3.0,
            velocity_std: 3.0,
            ..FilterConfig::new(0.02, Vec2::new(5.0, 0.0))
        }
    }

    #[test]
    fn converges_on_a_constant_velocity_target() {
        // Regularised (the default): plain SIR with 1000 particles and a
        // vague prior often impoverishes (its velocity never converges).
        for seed in 1..=4 {
            let params = ParticleParams {
                seed,
                ..Default::default()
            };
            let mut pf = Box::new(ParticleFilter::<1000>::new(config(), params).unwrap());
            let s = run_cv(&mut *pf, 1000, Vec2::new(2.0, 1.0), 0.02, seed);
            assert!(s.final_position_error < 0.5, "{s:?}");
            assert!(s.final_velocity_error < 0.5, "{s:?}");
            assert!(pf.resample_count() > 0);
        }
    }

    /// On a target that follows the filter's own model (white acceleration
    /// of the density the filter assumes, bearing noise as assumed) the
    /// regularised filter is consistent: its mean NEES over 16 runs lies in
    /// the 95 % χ² band for 16 runs, [2.74, 5.49].
    #[test]
    fn is_consistent_on_its_own_model() {
        let cfg = FilterConfig {
            accel_psd: 0.5,
            bearing_std: 0.01,
            ..FilterConfig::new(0.02, Vec2::new(5.0, 0.0))
        };
        let (mut nees, mut pos) = (0.0, 0.0);
        for seed in 0..16 {
            let params = ParticleParams {
                seed,
                ..Default::default()
            };
            let mut pf = Box::new(ParticleFilter::<1000>::new(cfg, params).unwrap());
            let s = crate::filter::testing::run_noisy_cv(
                &mut *pf,
                1500,
                Vec2::new(3.0, -1.0),
                0.5,
                0.01,
                seed + 100,
            );
            nees += s.mean_nees / 16.0;
            pos += f64::from(s.final_position_error) / 16.0;
        }
        assert!((2.74..5.49).contains(&nees), "mean NEES {nees}");
        assert!(pos < 0.3, "mean final position error {pos}");
    }

    /// The run-time choice of instruction set does not change a bit.
    #[test]
    fn every_instruction_set_gives_the_same_bits() {
        let mut a =
            Box::new(ParticleFilter::<256>::new(config(), ParticleParams::default()).unwrap());
        let mut b = a.clone();
        for k in 0..300 {
            let t = k as Real * 0.1;
            let obs = Observation {
                bearing: Vec2::new(-libm::cosf(t), -libm::sinf(t)),
                agent_velocity: Vec2::new(libm::sinf(t), -libm::cosf(t)) * 30.0,
                agent_position: Vec2::new(libm::cosf(t), libm::sinf(t)) * 10.0,
            };
            let x = a.step(&obs).unwrap();
            let y = b.step_portable(&obs).unwrap();
            assert_eq!(x, y, "step {k}");
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_run() {
        let params = ParticleParams {
            seed: 9,
            regularise: true,
            ..Default::default()
        };
        let mut a = Box::new(ParticleFilter::<128>::new(config(), params).unwrap());
        let mut b = a.clone();
        let sa = run_cv(&mut *a, 200, Vec2::new(2.0, 1.0), 0.02, 3);
        let sb = run_cv(&mut *b, 200, Vec2::new(2.0, 1.0), 0.02, 3);
        assert_eq!(
            sa.final_position_error.to_bits(),
            sb.final_position_error.to_bits()
        );
        a.reset();
        let sc = run_cv(&mut *a, 200, Vec2::new(2.0, 1.0), 0.02, 3);
        assert_eq!(
            sa.final_position_error.to_bits(),
            sc.final_position_error.to_bits()
        );
    }

    #[test]
    fn weights_stay_normalised_and_missing_bearings_only_predict() {
        let mut pf =
            Box::new(ParticleFilter::<64>::new(config(), ParticleParams::default()).unwrap());
        let obs = Observation {
            bearing: Vec2::new(-1.0, 0.0),
            agent_velocity: Vec2::zeros(),
            agent_position: Vec2::new(15.0, 0.0),
        };
        pf.step(&obs).unwrap();
        let sum: Real = pf.weights.iter().sum();
        assert!((sum - 1.0).abs() < 1e-4);
        let w = pf.weights;
        let e = pf
            .step(&Observation {
                bearing: Vec2::new(Real::INFINITY, 0.0),
                ..obs
            })
            .unwrap();
        assert_eq!(pf.weights, w);
        assert!(e.is_finite());
    }

    /// A non-finite agent position: that step fails after predicting, the
    /// rest of the run is that of a missing bearing there (the same random
    /// draws); the cloud, without that one reweighting, resamples
    /// differently, so it stays a few centimetres from the unspoiled run.
    #[test]
    fn a_non_finite_agent_position_fails_the_step_after_predicting() {
        let make = || ParticleFilter::<1000>::new(config(), ParticleParams::default()).unwrap();
        crate::filter::testing::check_non_finite_agent_position(
            make,
            (0.1, 0.25),
            (0.05, 0.1),
            true,
        );
    }
}
