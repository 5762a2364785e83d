//! Counter-based random streams: every trial's randomness depends only on
//! `(seed, trial index, stream)`, so any thread count, any chunking of the
//! trial range and any order of execution give bit-identical results.

/// Which consumer a stream feeds. Separate streams keep, for example, the
/// target's trajectory identical whether or not input noise is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// Target parameters and their re-draws.
    Target = 1,
    /// Sensor (input) noise.
    SensorNoise = 2,
    /// Initial conditions (agent start, estimate start).
    Initial = 3,
    /// Ground-truth/estimate mixing during training data collection.
    Mixing = 4,
    /// Shuffling of training windows (keyed by iteration and epoch instead
    /// of a trial).
    Shuffle = 5,
    /// An estimator's own randomness (a particle filter's draws).
    Estimator = 6,
    /// Noise on the measured bearing angle (`[sensor] bearing_std`).
    BearingNoise = 7,
    /// Bearing dropouts (`[sensor] dropout`).
    Dropout = 8,
    /// Outlier bearings (`[sensor] outlier`).
    Outlier = 9,
    /// Noise on the agent velocity given to estimators (`[sensor]
    /// velocity_std`).
    VelocityNoise = 10,
    /// Exploration during training data collection (the range jitter of
    /// [`Collection`](crate::collect::Collection)).
    Exploration = 11,
    /// A team's message losses (`[network] loss`), one stream per sender.
    NetworkLoss = 12,
    /// Whether each target is detected in a scan (`[sensor]
    /// detection_probability`), one stream per agent.
    Detection = 13,
    /// False bearings in a scan (`[sensor] clutter_rate`), one stream per
    /// agent.
    Clutter = 14,
    /// The order in which a scan reports its bearings (unlabelled), one
    /// stream per agent.
    ScanOrder = 15,
}

const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// The SplitMix64 finaliser: a bijective 64-bit mixer.
#[inline]
const fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A counter-based generator: output `n` is `mix64(key + (n+1)·γ)` (SplitMix64
/// with a key derived from `(seed, trial, stream)`).
///
/// ```
/// use bn_sim::rng::{CounterRng, Stream};
/// let mut a = CounterRng::new(7, 3, Stream::Target);
/// let mut b = CounterRng::new(7, 3, Stream::Target);
/// assert_eq!(a.next_u64(), b.next_u64());
/// assert_ne!(a.next_u64(), CounterRng::new(7, 4, Stream::Target).next_u64());
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CounterRng {
    key: u64,
    counter: u64,
    spare_normal: Option<u64>,
}

impl CounterRng {
    /// The stream for `(seed, trial, stream)`.
    pub fn new(seed: u64, trial: u64, stream: Stream) -> Self {
        let key = mix64(mix64(mix64(seed ^ 0xA076_1D64_78BD_642F) ^ trial) ^ (stream as u64));
        Self {
            key,
            counter: 0,
            spare_normal: None,
        }
    }

    /// The stream `stream` of agent `agent` of a team in trial `trial`:
    /// agent 0's is [`new`](Self::new)'s (the single agent's, unchanged),
    /// every other agent's key is further mixed with its index, so adding
    /// an agent never shifts another's draws.
    ///
    /// ```
    /// use bn_sim::rng::{CounterRng, Stream};
    /// assert_eq!(CounterRng::for_agent(7, 3, Stream::Dropout, 0), CounterRng::new(7, 3, Stream::Dropout));
    /// assert_ne!(CounterRng::for_agent(7, 3, Stream::Dropout, 1), CounterRng::new(7, 3, Stream::Dropout));
    /// ```
    pub fn for_agent(seed: u64, trial: u64, stream: Stream, agent: usize) -> Self {
        let mut rng = Self::new(seed, trial, stream);
        if agent > 0 {
            rng.key =
                mix64(rng.key ^ mix64((agent as u64).wrapping_mul(GOLDEN) ^ 0xD1B5_4A32_D192_ED03));
        }
        rng
    }

    /// The stream `stream` of target `target` seen by agent `agent`
    /// (several targets): target 0's is [`for_agent`](Self::for_agent)'s
    /// (the single target's, unchanged); every other target's key is
    /// further mixed with its index, so adding a target never shifts
    /// another's draws.
    ///
    /// ```
    /// use bn_sim::rng::{CounterRng, Stream};
    /// assert_eq!(CounterRng::for_target(7, 3, Stream::Target, 0, 0), CounterRng::new(7, 3, Stream::Target));
    /// assert_ne!(CounterRng::for_target(7, 3, Stream::Target, 0, 1), CounterRng::new(7, 3, Stream::Target));
    /// assert_ne!(CounterRng::for_target(7, 3, Stream::Target, 0, 1), CounterRng::for_agent(7, 3, Stream::Target, 1));
    /// ```
    pub fn for_target(seed: u64, trial: u64, stream: Stream, agent: usize, target: usize) -> Self {
        let mut rng = Self::for_agent(seed, trial, stream, agent);
        if target > 0 {
            rng.key = mix64(
                rng.key ^ mix64((target as u64).wrapping_mul(GOLDEN) ^ 0x8CB9_2BA7_2F3D_8DD7),
            );
        }
        rng
    }

    /// A Poisson draw with mean `mean` (Knuth's product of uniforms; for
    /// the small means of clutter), at most `cap`.
    pub fn poisson(&mut self, mean: f64, cap: usize) -> usize {
        if mean.is_nan() || mean <= 0.0 {
            return 0;
        }
        let limit = (-mean).exp();
        let mut product = self.uniform01();
        let mut n = 0;
        while product > limit && n < cap {
            n += 1;
            product *= self.uniform01();
        }
        n
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.counter = self.counter.wrapping_add(1);
        mix64(self.key.wrapping_add(self.counter.wrapping_mul(GOLDEN)))
    }

    /// A uniform draw in `[0, 1)` with 53 random bits.
    #[inline]
    pub fn uniform01(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform draw in `[low, high)`.
    #[inline]
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.uniform01()
    }

    /// A standard normal draw (Box–Muller; the second value of each pair is
    /// kept for the next call).
    pub fn standard_normal(&mut self) -> f64 {
        if let Some(bits) = self.spare_normal.take() {
            return f64::from_bits(bits);
        }
        // u1 in (0, 1] so that ln(u1) is finite.
        let u1 = 1.0 - self.uniform01();
        let u2 = self.uniform01();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (core::f64::consts::TAU * u2).sin_cos();
        self.spare_normal = Some((r * s).to_bits());
        r * c
    }
}

/// One step of a loss process with long-run rate `rate` and mean burst
/// length `burst` (steps), from the uniform draw `u`: i.i.d. (`u < rate`)
/// for `burst ≤ 1`, else a two-state Markov chain (Gilbert model) that
/// leaves a burst with probability `1 / burst` and enters one with
/// `rate / (burst (1 − rate))`. The sensor's dropouts and the network's
/// message losses both use it.
#[inline]
pub fn gilbert(u: f64, rate: f64, burst: f64, in_burst: &mut bool) -> bool {
    if burst <= 1.0 {
        u < rate
    } else {
        let stay_or_enter = if *in_burst {
            1.0 - 1.0 / burst
        } else {
            rate / (burst * (1.0 - rate))
        };
        *in_burst = u < stay_or_enter;
        *in_burst
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_moments() {
        let mut rng = CounterRng::new(1, 0, Stream::Target);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| rng.uniform01()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.005, "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.002, "var {var}");
        assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
    }

    #[test]
    fn normal_moments() {
        let mut rng = CounterRng::new(2, 5, Stream::SensorNoise);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| rng.standard_normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "var {var}");
    }

    #[test]
    fn streams_are_distinct() {
        let a = CounterRng::new(0, 0, Stream::Target).next_u64();
        let b = CounterRng::new(0, 0, Stream::SensorNoise).next_u64();
        let c = CounterRng::new(0, 1, Stream::Target).next_u64();
        let d = CounterRng::new(1, 0, Stream::Target).next_u64();
        assert!(a != b && a != c && a != d && c != d);
    }
}
