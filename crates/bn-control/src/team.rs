//! A team's place in the orbit: the gap to the agent ahead, which the
//! spacing laws (the exact orbit law's slots, Deghat's ring law) regulate.
//!
//! The agents orbit counter-clockwise (the paper's sense). Agent `i`'s
//! *agent ahead* is the next one counter-clockwise in the team's order, and
//! its gap `β_i ∈ [0, 2π)` is the angle from agent `i` to the agent ahead
//! about the target, as agent `i` sees it: about its own estimate `p̂_T`,
//! with the position the agent ahead last sent. The spacing rule gives each
//! agent its target gap; the gaps of a team always sum to `2π`.

use bn_estimators::math::Vec2;

/// What a spacing law needs about the agent ahead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitGap {
    /// The gap `β` (rad, counter-clockwise, in `[0, 2π)`) from this agent to
    /// the agent ahead, about the estimated target ([`gap_ahead`]).
    pub gap: f32,
    /// The gap the spacing rule wants for this agent (rad).
    pub target: f32,
    /// The team's size `N` (at least 2).
    pub team_size: u32,
}

impl OrbitGap {
    /// The even gap `2π / N`.
    pub fn even(&self) -> f32 {
        core::f32::consts::TAU / self.team_size.max(1) as f32
    }

    /// The gap error `β − target`, not wrapped: with `β ∈ [0, 2π)` and
    /// a target in `(0, 2π)` it lies in `(−2π, 2π)`, and its sign says
    /// which way to close it without agents passing each other (wrapped,
    /// the agent behind a gap of 5.7 rad where 2.1 are wanted would slow
    /// down instead of catching up, and a team can settle in the reversed
    /// order, every gap off by the same amount).
    pub fn error(&self) -> f32 {
        self.gap - self.target
    }
}

/// The counter-clockwise angle in `[0, 2π)` from the agent at `own` to the
/// agent at `ahead`, about `target` (all in the same frame). `None` when
/// either agent sits on the target or a position is not finite.
///
/// ```
/// use bn_control::team::gap_ahead;
/// use bn_estimators::math::Vec2;
/// let g = gap_ahead(&Vec2::new(10.0, 0.0), &Vec2::zeros(), &Vec2::new(0.0, 10.0)).unwrap();
/// assert!((g - core::f32::consts::FRAC_PI_2).abs() < 1e-6);
/// ```
pub fn gap_ahead(own: &Vec2, target: &Vec2, ahead: &Vec2) -> Option<f32> {
    let (a, b) = (own - target, ahead - target);
    let finite = a.x.is_finite() && a.y.is_finite() && b.x.is_finite() && b.y.is_finite();
    if !finite || a.norm() == 0.0 || b.norm() == 0.0 {
        return None;
    }
    let angle = libm::atan2f(a.x * b.y - a.y * b.x, a.x * b.x + a.y * b.y);
    Some(if angle < 0.0 {
        angle + core::f32::consts::TAU
    } else {
        angle
    })
}

/// `a` wrapped into `(−π, π]`.
pub fn wrap_pi(a: f32) -> f32 {
    let tau = core::f32::consts::TAU;
    let mut w = a - tau * libm::floorf(a / tau);
    if w > core::f32::consts::PI {
        w -= tau;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_go_counter_clockwise_and_sum_to_a_turn() {
        let t = Vec2::new(1.0, -2.0);
        let at = |a: f32| t + Vec2::new(libm::cosf(a), libm::sinf(a)) * 10.0;
        let (p0, p1, p2) = (at(0.3), at(2.0), at(4.5));
        let g = |a, b| gap_ahead(&a, &t, &b).unwrap();
        assert!((g(p0, p1) - 1.7).abs() < 1e-5);
        assert!((g(p1, p0) - (core::f32::consts::TAU - 1.7)).abs() < 1e-5);
        let sum = g(p0, p1) + g(p1, p2) + g(p2, p0);
        assert!((sum - core::f32::consts::TAU).abs() < 1e-5);
        assert_eq!(gap_ahead(&t, &t, &p1), None);
        assert_eq!(gap_ahead(&p0, &t, &Vec2::new(f32::NAN, 0.0)), None);
    }

    #[test]
    fn errors_do_not_wrap() {
        let gap = OrbitGap {
            gap: 5.68,
            target: 2.09,
            team_size: 3,
        };
        assert!((gap.error() - 3.59).abs() < 1e-5);
        assert!((wrap_pi(core::f32::consts::PI) - core::f32::consts::PI).abs() < 1e-6);
        assert!((gap.even() - core::f32::consts::TAU / 3.0).abs() < 1e-7);
    }
}
