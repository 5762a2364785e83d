//! One track: a range-parameterised bank of constant-velocity EKFs, started
//! along the bearing that began it, with its M-of-N history.

use crate::filter::gaussian::{innovation, symmetrised};
use crate::filter::{ConstantVelocity, Matrix, State};
use crate::math::{Real, Vec2, is_finite};

/// The most range components a track holds.
pub const MAX_COMPONENTS: usize = 8;

/// A track's state in its life cycle (M-of-N management).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackStatus {
    /// Started, not yet confirmed: M of its last N steps have not all had
    /// a bearing yet.
    Tentative,
    /// Confirmed: a target the tracker reports.
    Confirmed,
}

/// One range component: a CV EKF with its weight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Component {
    pub(crate) weight: Real,
    pub(crate) x: State,
    pub(crate) p: Matrix,
}

/// What a track predicts for a bearing seen from an agent: the mixture's
/// likelihood and whether any component gates it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BearingFit {
    /// `Σ w_i N(ν_i; 0, S_i)` (per radian).
    pub(crate) likelihood: Real,
    /// True when some component has `ν²/S ≤ gate`.
    pub(crate) gated: bool,
}

/// One track of the [`Tracker`](super::Tracker): a Gaussian mixture over
/// range (the range-parameterised EKF of Peach 1995, as in Ristic,
/// Arulampalam & Gordon 2004, §6.3), each component a constant-velocity EKF
/// in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    pub(crate) id: u32,
    pub(crate) status: TrackStatus,
    pub(crate) components: [Component; MAX_COMPONENTS],
    pub(crate) count: usize,
    /// Bit `i` set: a bearing was assigned `i` steps ago (bit 0: this step).
    pub(crate) hits: u32,
    /// Steps since the last assigned bearing.
    pub(crate) misses: u32,
    /// Steps since the track started.
    pub(crate) age: u32,
    /// The track's log-likelihood ratio score (Blackman & Popoli 1999,
    /// §6.2): `+ln(P_D L / κ)` per assigned bearing, `+ln(1 − P_D)` per
    /// step without one.
    pub(crate) score: Real,
    /// The highest score so far.
    pub(crate) peak: Real,
}

/// How a track starts from one bearing: `count` components whose ranges
/// split `[min_range, max_range]` in equal ratios.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RangeBank {
    pub(crate) min_range: Real,
    pub(crate) max_range: Real,
    pub(crate) count: usize,
    pub(crate) velocity_std: Real,
    pub(crate) bearing_std: Real,
}

impl Track {
    /// A tentative track started by `bearing` seen from `agent`: component
    /// `i` centred at range `r_i` on the bearing, its range spread the
    /// width of its interval over √12, its cross-range spread `r_i σ_β`, its
    /// velocity zero with spread `velocity_std`.
    pub(crate) fn start(id: u32, bearing: &Vec2, agent: &Vec2, bank: &RangeBank) -> Self {
        let n = bank.count.clamp(1, MAX_COMPONENTS);
        let phi = bearing / bearing.norm();
        let ratio = libm::powf(bank.max_range / bank.min_range, 1.0 / n as Real);
        let blank = Component {
            weight: 0.0,
            x: State::zeros(),
            p: Matrix::identity(),
        };
        let mut components = [blank; MAX_COMPONENTS];
        let mut low = bank.min_range;
        let v = bank.velocity_std * bank.velocity_std;
        for c in components.iter_mut().take(n) {
            let high = low * ratio;
            let r = 0.5 * (low + high);
            let along = (high - low) / libm::sqrtf(12.0);
            let across = (r * bank.bearing_std).max(0.05);
            let at = agent + phi * r;
            // Covariance: R diag(along², across²) Rᵀ in the position block.
            let (cx, cy) = (phi.x, phi.y);
            let (a2, c2) = (along * along, across * across);
            let mut p = Matrix::zeros();
            p[(0, 0)] = cx * cx * a2 + cy * cy * c2;
            p[(1, 1)] = cy * cy * a2 + cx * cx * c2;
            p[(0, 1)] = cx * cy * (a2 - c2);
            p[(1, 0)] = p[(0, 1)];
            p[(2, 2)] = v;
            p[(3, 3)] = v;
            *c = Component {
                weight: 1.0 / n as Real,
                x: State::new(at.x, at.y, 0.0, 0.0),
                p,
            };
            low = high;
        }
        Self {
            id,
            status: TrackStatus::Tentative,
            components,
            count: n,
            hits: 1,
            misses: 0,
            age: 0,
            score: 0.0,
            peak: 0.0,
        }
    }

    /// Steps since the track started.
    pub fn age(&self) -> u32 {
        self.age
    }

    /// The M-of-N history: bit `i` set when a bearing was assigned `i`
    /// steps ago.
    pub fn hit_history(&self) -> u32 {
        self.hits
    }

    /// The track's log-likelihood ratio score (see the field).
    pub fn score(&self) -> Real {
        self.score
    }

    /// Adds `delta` to the score.
    pub(crate) fn add_score(&mut self, delta: Real) {
        if delta.is_finite() {
            self.score += delta;
            self.peak = self.peak.max(self.score);
        }
    }

    /// The track's identity (unique within one tracker's life).
    pub fn id(&self) -> u32 {
        self.id
    }

    /// Tentative or confirmed.
    pub fn status(&self) -> TrackStatus {
        self.status
    }

    /// The number of range components still alive.
    pub fn components(&self) -> usize {
        self.count
    }

    /// The moment-matched mean and covariance of the mixture, `[p_T, v_T]`
    /// in the world frame.
    pub fn state(&self) -> (State, Matrix) {
        let live = &self.components[..self.count];
        let mut mean = State::zeros();
        for c in live {
            mean += c.x * c.weight;
        }
        let mut cov = Matrix::zeros();
        for c in live {
            let d = c.x - mean;
            cov += (c.p + d * d.transpose()) * c.weight;
        }
        (mean, symmetrised(&cov))
    }

    /// The estimated target position `p̂_T`.
    pub fn position(&self) -> Vec2 {
        let (x, _) = self.state();
        Vec2::new(x[0], x[1])
    }

    /// The mixture's density at `point` with every component's position
    /// covariance widened by `extra_var` (m²) on each axis: how well the
    /// track explains a target believed to be at `point`.
    pub fn density_at(&self, point: &Vec2, extra_var: Real) -> Real {
        let mut total = 0.0;
        for c in &self.components[..self.count] {
            let (a, b, d) = (
                c.p[(0, 0)] + extra_var,
                c.p[(0, 1)],
                c.p[(1, 1)] + extra_var,
            );
            let det = a * d - b * b;
            if !(det > 0.0 && det.is_finite()) {
                continue;
            }
            let (ex, ey) = (point.x - c.x[0], point.y - c.x[1]);
            let m2 = (d * ex * ex - 2.0 * b * ex * ey + a * ey * ey) / det;
            total += c.weight * libm::expf(-0.5 * m2) / (core::f32::consts::TAU * libm::sqrtf(det));
        }
        total
    }

    /// Predicts every component over one period.
    pub(crate) fn predict(&mut self, model: &ConstantVelocity, q: &Matrix) {
        for c in self.components[..self.count].iter_mut() {
            c.x = model.predict_mean(&c.x);
            c.p = model.predict_covariance(&c.p, q);
        }
        self.age = self.age.saturating_add(1);
    }

    /// How well the bearing angle `z` from `agent` fits the track.
    pub(crate) fn fit(&self, z: Real, agent: &Vec2, r: Real, gate: Real) -> BearingFit {
        let mut likelihood = 0.0;
        let mut gated = false;
        for c in &self.components[..self.count] {
            let Some((nu, s, _)) = innovation_of(c, z, agent, r) else {
                continue;
            };
            let e2 = nu * nu / s;
            gated |= e2 <= gate;
            likelihood +=
                c.weight * libm::expf(-0.5 * e2) / libm::sqrtf(core::f32::consts::TAU * s);
        }
        BearingFit { likelihood, gated }
    }

    /// Corrects every component with the bearing angle `z` from `agent`
    /// (Joseph form), reweights them by their likelihoods and drops the
    /// ones whose weight falls below `prune` (the heaviest always stays).
    /// Returns false, leaving the track as it was, when no component could
    /// be corrected (a degenerate geometry).
    pub(crate) fn correct(&mut self, z: Real, agent: &Vec2, r: Real, prune: Real) -> bool {
        let mut next = self.components;
        let mut total = 0.0;
        let mut any = false;
        for c in next[..self.count].iter_mut() {
            let Some((nu, s, h)) = innovation_of(c, z, agent, r) else {
                c.weight = 0.0;
                continue;
            };
            let ph = c.p * h.transpose();
            let k = ph / s;
            let x = c.x + k * nu;
            let a = Matrix::identity() - k * h;
            let p = symmetrised(&(a * c.p * a.transpose() + k * (r * k.transpose())));
            let l = libm::expf(-0.5 * nu * nu / s) / libm::sqrtf(s);
            if !(l.is_finite() && x.iter().all(|v| v.is_finite())) {
                c.weight = 0.0;
                continue;
            }
            c.x = x;
            c.p = p;
            c.weight *= l;
            total += c.weight;
            any = true;
        }
        if !any {
            return false;
        }
        if !(total > 0.0 && total.is_finite()) {
            // Every likelihood underflowed: weigh the corrected components
            // equally.
            for c in next[..self.count].iter_mut() {
                c.weight = 1.0;
            }
            total = self.count as Real;
        }
        self.keep_normalised(next, total, prune);
        true
    }

    /// The probabilistic data association correction (JPDA's per-track
    /// update) of the mixture with the bearing angles `zs` from `agent`,
    /// bearing `j` the track's with probability `betas[j]` and none with
    /// `missed`: each component takes the `β`-weighted innovation, its
    /// covariance the PDA's blend of the prior, the corrected one and the
    /// innovations' spread, and its weight `w_i (β_0 + Σ_j β_j N_ij /
    /// L_j)` (`N_ij` its likelihood of bearing `j`, `L_j = Σ_i w_i N_ij`).
    /// Components below `prune` are dropped (the heaviest always stays).
    /// Returns false, leaving the track as it was, when nothing could be
    /// corrected.
    pub(crate) fn correct_pda(
        &mut self,
        zs: &[Real],
        betas: &[Real],
        missed: Real,
        agent: &Vec2,
        r: Real,
        prune: Real,
    ) -> bool {
        let n = zs.len().min(betas.len()).min(super::scan::MAX_SCAN);
        if n == 0 {
            return true;
        }
        // Each component's innovations and likelihoods, and each bearing's
        // mixture likelihood.
        let mut nu = [[0.0; super::scan::MAX_SCAN]; MAX_COMPONENTS];
        let mut like = [[0.0; super::scan::MAX_SCAN]; MAX_COMPONENTS];
        let mut mixture = [0.0; super::scan::MAX_SCAN];
        let mut geometry = [None; MAX_COMPONENTS];
        for (i, c) in self.components[..self.count].iter().enumerate() {
            for j in 0..n {
                let Some((v, s, h)) = innovation_of(c, zs[j], agent, r) else {
                    break;
                };
                nu[i][j] = v;
                like[i][j] = libm::expf(-0.5 * v * v / s) / libm::sqrtf(core::f32::consts::TAU * s);
                mixture[j] += c.weight * like[i][j];
                geometry[i] = Some((s, h));
            }
        }
        let mut next = self.components;
        let mut total = 0.0;
        let mut any = false;
        for (i, c) in next[..self.count].iter_mut().enumerate() {
            let Some((s, h)) = geometry[i] else {
                c.weight *= missed;
                total += c.weight;
                continue;
            };
            // The component's share of each bearing.
            let mut b = [0.0; super::scan::MAX_SCAN];
            let mut w = missed * c.weight;
            for j in 0..n {
                if mixture[j] > 0.0 {
                    b[j] = betas[j] * c.weight * like[i][j] / mixture[j];
                    w += b[j];
                }
            }
            if !(w > 0.0 && w.is_finite()) {
                c.weight = 0.0;
                continue;
            }
            let b0 = missed * c.weight / w;
            let mut mean_nu = 0.0;
            let mut mean_nu2 = 0.0;
            for j in 0..n {
                let bj = b[j] / w;
                mean_nu += bj * nu[i][j];
                mean_nu2 += bj * nu[i][j] * nu[i][j];
            }
            let ph = c.p * h.transpose();
            let k = ph / s;
            let x = c.x + k * mean_nu;
            let a = Matrix::identity() - k * h;
            let corrected = a * c.p * a.transpose() + k * (r * k.transpose());
            let spread = (mean_nu2 - mean_nu * mean_nu).max(0.0);
            let p =
                symmetrised(&(c.p * b0 + corrected * (1.0 - b0) + k * (spread * k.transpose())));
            if !(x.iter().all(|v| v.is_finite()) && p.iter().all(|v| v.is_finite())) {
                c.weight = 0.0;
                continue;
            }
            c.x = x;
            c.p = p;
            c.weight = w;
            total += w;
            any = true;
        }
        if !(any && total > 0.0 && total.is_finite()) {
            return false;
        }
        self.keep_normalised(next, total, prune);
        true
    }

    /// Takes `next` (weights summing to `total`) as the components:
    /// normalised, keeping those of weight `prune` or more (the heaviest
    /// always), renormalised.
    fn keep_normalised(&mut self, mut next: [Component; MAX_COMPONENTS], total: Real, prune: Real) {
        let best = (0..self.count)
            .max_by(|&a, &b| next[a].weight.total_cmp(&next[b].weight))
            .unwrap_or(0);
        let mut kept = 0;
        let mut sum = 0.0;
        for i in 0..self.count {
            let c = next[i];
            let w = c.weight / total;
            if w >= prune || i == best {
                next[kept] = Component { weight: w, ..c };
                sum += w;
                kept += 1;
            }
        }
        for c in next[..kept].iter_mut() {
            c.weight /= sum;
        }
        self.components = next;
        self.count = kept;
    }

    /// True when the track's state and covariance are finite.
    pub(crate) fn is_finite(&self) -> bool {
        self.components[..self.count]
            .iter()
            .all(|c| c.x.iter().all(|v| v.is_finite()) && c.p.iter().all(|v| v.is_finite()))
    }

    /// Records this step's outcome in the M-of-N history.
    pub(crate) fn record(&mut self, hit: bool) {
        if hit {
            self.hits |= 1;
            self.misses = 0;
        } else {
            self.misses = self.misses.saturating_add(1);
        }
    }

    /// Shifts the history at the start of a step.
    pub(crate) fn shift(&mut self) {
        self.hits <<= 1;
    }

    /// Hits within the last `n` steps.
    pub(crate) fn hits_in(&self, n: u32) -> u32 {
        let mask = if n >= 32 { u32::MAX } else { (1u32 << n) - 1 };
        (self.hits & mask).count_ones()
    }

    /// The trace of the position block of the mixture's covariance (m²).
    pub(crate) fn position_variance(&self) -> Real {
        let (_, p) = self.state();
        p[(0, 0)] + p[(1, 1)]
    }
}

/// A component's innovation `ν`, its variance `S` and the Jacobian row for
/// the bearing angle `z` from `agent`; `None` where the component sits on
/// the agent.
#[inline]
fn innovation_of(
    c: &Component,
    z: Real,
    agent: &Vec2,
    r: Real,
) -> Option<(Real, Real, nalgebra::RowVector4<Real>)> {
    let dx = c.x[0] - agent.x;
    let dy = c.x[1] - agent.y;
    let r2 = dx * dx + dy * dy;
    if !(r2 > 0.0 && r2.is_finite() && is_finite(agent)) {
        return None;
    }
    let h = nalgebra::RowVector4::new(-dy / r2, dx / r2, 0.0, 0.0);
    let s = (h * (c.p * h.transpose()))[0] + r;
    if !(s > 0.0 && s.is_finite()) {
        return None;
    }
    Some((innovation(z, libm::atan2f(dy, dx)), s, h))
}
