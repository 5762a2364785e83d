use serde::{Deserialize, Serialize};

use crate::error::{SimError, invalid};
use crate::math::Vec2;
use crate::param::Param;
use crate::rng::CounterRng;

/// Parameters of the double-integrator nonholonomic target (spec §4c):
///
/// ```text
/// v' = a,  ω' = α,  x' = v cos θ,  y' = v sin θ,  θ' = ω
/// ```
///
/// stepped by explicit Euler at the scenario's `dt`. Every `resample_every`
/// steps (step 0 included) `a ~ U[accel]` and `α ~ U[angular_accel]` are
/// redrawn and `ω` is reset to 0; `v` and `ω` are clipped to their bounds
/// after each step.
///
/// Defaults are the paper's limits with the spec's recommended initial state
/// `v0 ~ U[0, 20]`, `θ0 = 0`, `ω0 = 0`. The fast-target variant fixes the
/// speed (`accel = [0, 0]`) and sweeps `initial_speed`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NonholonomicSpec {
    /// Initial speed `v0` (m/s).
    pub initial_speed: Param,
    /// Initial heading `θ0` (rad).
    pub initial_heading: Param,
    /// Initial yaw rate `ω0` (rad/s).
    pub initial_yaw_rate: Param,
    /// `[min, max]` speed (m/s), within `[0, 1e4]` (the constant-velocity
    /// target's limit).
    pub speed_limits: [f64; 2],
    /// Largest `|ω|` (rad/s), in `[0, 1e3]` (the circle's limit).
    pub max_yaw_rate: f64,
    /// `[min, max]` of the linear acceleration `a` (m/s²), within
    /// `[-1e4, 1e4]`.
    pub accel: [f64; 2],
    /// `[min, max]` of the angular acceleration `α` (rad/s²), within
    /// `[-1e4, 1e4]`.
    pub angular_accel: [f64; 2],
    /// Steps between re-draws of `a` and `α`.
    pub resample_every: u32,
    /// Reset `ω` to 0 at each re-draw (the paper's choice).
    pub reset_yaw_rate: bool,
}

impl Default for NonholonomicSpec {
    fn default() -> Self {
        use core::f64::consts::FRAC_PI_2;
        Self {
            initial_speed: Param::uniform(0.0, 20.0),
            initial_heading: Param::Fixed(0.0),
            initial_yaw_rate: Param::Fixed(0.0),
            speed_limits: [0.0, 20.0],
            max_yaw_rate: FRAC_PI_2,
            accel: [-5.0, 5.0],
            angular_accel: [-FRAC_PI_2, FRAC_PI_2],
            resample_every: 75,
            reset_yaw_rate: true,
        }
    }
}

/// The largest speed (m/s), `|acceleration|` (m/s², rad/s²) and yaw rate
/// (rad/s): within them the target moves at most `1e4 · dt` m per step.
const MAX_SPEED: f64 = 1e4;
const MAX_ACCEL: f64 = 1e4;
const MAX_YAW_RATE: f64 = 1e3;

fn check_range(field: &str, [lo, hi]: [f64; 2], limit: f64) -> Result<(), SimError> {
    if !(lo.is_finite() && hi.is_finite()) {
        return Err(invalid(field, "must be finite"));
    }
    if lo > hi {
        return Err(invalid(field, format!("has min {lo} above max {hi}")));
    }
    if lo < -limit || hi > limit {
        return Err(invalid(
            field,
            format!("must lie within [-{limit:e}, {limit:e}], got [{lo}, {hi}]"),
        ));
    }
    Ok(())
}

impl NonholonomicSpec {
    pub(crate) fn validate(&self) -> Result<(), SimError> {
        check_range("target.speed_limits", self.speed_limits, MAX_SPEED)?;
        if self.speed_limits[0] < 0.0 {
            return Err(invalid("target.speed_limits", "min must be >= 0"));
        }
        let w = self.max_yaw_rate;
        if !(w.is_finite() && (0.0..=MAX_YAW_RATE).contains(&w)) {
            return Err(invalid(
                "target.max_yaw_rate",
                format!("must be finite and >= 0, at most {MAX_YAW_RATE:e} rad/s, got {w}"),
            ));
        }
        check_range("target.accel", self.accel, MAX_ACCEL)?;
        check_range("target.angular_accel", self.angular_accel, MAX_ACCEL)?;
        if self.resample_every == 0 {
            return Err(invalid("target.resample_every", "must be >= 1"));
        }
        let [vmin, vmax] = self.speed_limits;
        self.initial_speed
            .check_within("target.initial_speed", vmin, vmax)?;
        self.initial_heading
            .check_within("target.initial_heading", -1e3, 1e3)?;
        self.initial_yaw_rate.check_within(
            "target.initial_yaw_rate",
            -self.max_yaw_rate,
            self.max_yaw_rate,
        )
    }

    pub(crate) fn build(
        &self,
        index: usize,
        trials: usize,
        start: Vec2,
        dt: f64,
        mut rng: CounterRng,
    ) -> Nonholonomic {
        let speed = self.initial_speed.value(index, trials, &mut rng);
        let heading = self.initial_heading.value(index, trials, &mut rng);
        let yaw_rate = self.initial_yaw_rate.value(index, trials, &mut rng);
        let (sin, cos) = heading.sin_cos();
        Nonholonomic {
            lane: NonholonomicLanes {
                x: [start.x],
                y: [start.y],
                heading: [heading],
                cos: [cos],
                sin: [sin],
                speed: [speed],
                yaw_rate: [yaw_rate],
                accel: [0.0],
                angular_accel: [0.0],
                rng: [rng],
                step: 0,
                dt,
                spec: NonholonomicLimits {
                    speed_limits: self.speed_limits,
                    max_yaw_rate: self.max_yaw_rate,
                    accel: self.accel,
                    angular_accel: self.angular_accel,
                    resample_every: self.resample_every,
                    reset_yaw_rate: self.reset_yaw_rate,
                },
            },
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
struct NonholonomicLimits {
    speed_limits: [f64; 2],
    max_yaw_rate: f64,
    accel: [f64; 2],
    angular_accel: [f64; 2],
    resample_every: u32,
    reset_yaw_rate: bool,
}

/// The nonholonomic target's state for one trial.
#[derive(Debug, Clone, PartialEq)]
pub struct Nonholonomic {
    /// The target as one lane: its law lives in [`NonholonomicLanes`] only.
    lane: NonholonomicLanes<1>,
}

impl Nonholonomic {
    /// Position at the current step.
    #[inline]
    pub fn position(&self) -> Vec2 {
        Vec2::new(self.lane.x[0], self.lane.y[0])
    }

    /// Velocity `v [cos θ, sin θ]` at the current step.
    #[inline]
    pub fn velocity(&self) -> Vec2 {
        Vec2::new(
            self.lane.cos[0] * self.lane.speed[0],
            self.lane.sin[0] * self.lane.speed[0],
        )
    }

    /// Current speed `v` (m/s).
    pub fn speed(&self) -> f64 {
        self.lane.speed[0]
    }

    /// Current yaw rate `ω` (rad/s).
    pub fn yaw_rate(&self) -> f64 {
        self.lane.yaw_rate[0]
    }

    /// Current inputs `(a, α)`.
    pub fn inputs(&self) -> (f64, f64) {
        (self.lane.accel[0], self.lane.angular_accel[0])
    }

    /// Moves to the next step: re-draws the inputs when due, then one
    /// explicit Euler step of the whole state, then clips `v` and `ω`.
    #[inline(always)]
    pub fn advance(&mut self) {
        self.lane.advance();
    }
}

/// `N` nonholonomic targets of one scenario stepped together, as a
/// structure of arrays (for [`crate::batch`]). Each lane performs exactly
/// the operations of [`Nonholonomic::advance`], in the same order, so its
/// trajectory is bit-identical; the trigonometry stays one scalar
/// `sin_cos` per lane.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct NonholonomicLanes<const N: usize> {
    x: [f64; N],
    y: [f64; N],
    heading: [f64; N],
    cos: [f64; N],
    sin: [f64; N],
    speed: [f64; N],
    yaw_rate: [f64; N],
    accel: [f64; N],
    angular_accel: [f64; N],
    rng: [CounterRng; N],
    step: u32,
    dt: f64,
    spec: NonholonomicLimits,
}

impl<const N: usize> NonholonomicLanes<N> {
    /// The lanes of `targets`, or `None` unless they share the step, `dt`
    /// and limits (targets of one scenario at one step always do).
    pub(crate) fn new(targets: [&Nonholonomic; N]) -> Option<Self> {
        let first = targets.first()?;
        let first = &first.lane;
        if targets.iter().any(|t| {
            let t = &t.lane;
            t.step != first.step || t.dt != first.dt || t.spec != first.spec
        }) {
            return None;
        }
        Some(Self {
            x: targets.map(|t| t.lane.x[0]),
            y: targets.map(|t| t.lane.y[0]),
            heading: targets.map(|t| t.lane.heading[0]),
            cos: targets.map(|t| t.lane.cos[0]),
            sin: targets.map(|t| t.lane.sin[0]),
            speed: targets.map(|t| t.lane.speed[0]),
            yaw_rate: targets.map(|t| t.lane.yaw_rate[0]),
            accel: targets.map(|t| t.lane.accel[0]),
            angular_accel: targets.map(|t| t.lane.angular_accel[0]),
            rng: targets.map(|t| t.lane.rng[0].clone()),
            step: first.step,
            dt: first.dt,
            spec: first.spec.clone(),
        })
    }

    /// Positions and velocities `v [cos θ, sin θ]` of every lane.
    #[inline(always)]
    pub(crate) fn state(
        &self,
        x: &mut [f64; N],
        y: &mut [f64; N],
        vx: &mut [f64; N],
        vy: &mut [f64; N],
    ) {
        for l in 0..N {
            x[l] = self.x[l];
            y[l] = self.y[l];
            vx[l] = self.cos[l] * self.speed[l];
            vy[l] = self.sin[l] * self.speed[l];
        }
    }

    /// [`Nonholonomic::advance`] for every lane.
    #[inline(always)]
    pub(crate) fn advance(&mut self) {
        let spec = &self.spec;
        if self.step.is_multiple_of(spec.resample_every) {
            for l in 0..N {
                self.accel[l] = self.rng[l].uniform(spec.accel[0], spec.accel[1]);
                self.angular_accel[l] =
                    self.rng[l].uniform(spec.angular_accel[0], spec.angular_accel[1]);
                if spec.reset_yaw_rate {
                    self.yaw_rate[l] = 0.0;
                }
            }
        }
        let dt = self.dt;
        let [vmin, vmax] = spec.speed_limits;
        let wmax = spec.max_yaw_rate;
        for l in 0..N {
            self.x[l] += (self.cos[l] * self.speed[l]) * dt;
            self.y[l] += (self.sin[l] * self.speed[l]) * dt;
            self.heading[l] += self.yaw_rate[l] * dt;
        }
        for l in 0..N {
            let (s, c) = self.heading[l].sin_cos();
            self.cos[l] = c;
            self.sin[l] = s;
        }
        for l in 0..N {
            self.speed[l] = clamp(self.speed[l] + self.accel[l] * dt, vmin, vmax);
            self.yaw_rate[l] = clamp(self.yaw_rate[l] + self.angular_accel[l] * dt, -wmax, wmax);
        }
        self.step = self.step.wrapping_add(1);
    }
}

/// `f64::clamp` without its `min <= max` assertion (the limits are
/// validated), as selects: `max` where `v > max`, `min` where `v < min`, `v`
/// otherwise (NaN stays NaN), exactly as `clamp` returns.
#[inline(always)]
fn clamp(v: f64, min: f64, max: f64) -> f64 {
    let v = if v < min { min } else { v };
    if v > max { max } else { v }
}
