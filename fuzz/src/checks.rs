//! The fuzz targets' checks, shared by the libFuzzer targets
//! (`fuzz/fuzz_targets/*.rs`, nightly) and the stable corpus replay
//! (`tests/fuzz_corpus.rs`, which includes this file with `#[path]`).
//!
//! Each `check_*` takes arbitrary bytes and panics (an `assert!`) when a
//! promise of the documentation is broken; an input the code rightly
//! rejects (a malformed file, an invalid scenario) is not a failure.
//! Only `bn_estimators`, `bn_sim` and `serde_json` are used, so the
//! root package's tests can include this file as it is.
//!
//! | check | input | promise |
//! |---|---|---|
//! | [`check_weights`] | a weights file | the loader never panics; it accepts what it writes and reads back the same model; the loaded model's `WindowedLstm` steps without failing |
//! | [`check_scenario_toml`], [`check_scenario_json`] | a scenario file | `Scenario::parse_file` never panics; a valid scenario builds every method (`Method::check`) without a panic, runs a short trial, gives the same bits through the lane and lock-step runners and survives a JSON round trip |
//! | [`check_estimators`] | observations | every estimator of `bn-estimators` steps without a panic; the observers and the LSTM never fail; a filter never returns a NaN estimate (a non-finite agent position is an error); no estimator returns a NaN estimate for observations in their documented domain; `reset` gives the run of a new estimator |

extern crate alloc;

use alloc::sync::Arc;
use core::sync::atomic::{AtomicU64, Ordering};
use std::path::PathBuf;
use std::sync::OnceLock;

use bn_estimators::filter::{
    Ekf, FilterConfig, Imm, ImmParams, MpEkf, NonholonomicEkf, NonholonomicParams, ParticleFilter,
    ParticleParams, Plkf, Ukf, UnscentedParams,
};
use bn_estimators::lstm::{LoadedModel, WindowedLstm};
use bn_estimators::math::Vec2;
use bn_estimators::{Deghat, Estimate, Estimator, EstimatorError, Observation, Sui};
use bn_sim::method::Registry;
use bn_sim::{Method, Models, Scenario};

/// Most observations [`check_estimators`] decodes from one input.
pub const MAX_STEPS: usize = 96;

/// Most steps of a window [`check_weights`] feeds a loaded model (its
/// forward pass runs when the horizon is at most this).
pub const MAX_WEIGHTS_STEPS: usize = 64;

/// Steps of the short closed-loop trial [`check_scenario_toml`] runs.
pub const SCENARIO_STEPS: usize = 30;

/// The particles of the particle filter, as `bn-sim`'s `pf` method and the
/// firmware comparison.
pub const PARTICLES: usize = 1000;

/// The random-weight H = 16, l = 30 parity fixture: small, and trained for
/// the presets' gains and `dt`.
static FIXTURE_WEIGHTS: &[u8] =
    include_bytes!("../../crates/bn-estimators/tests/data/lstm_h16_l30.safetensors");

fn fixture_model() -> &'static LoadedModel {
    static MODEL: OnceLock<LoadedModel> = OnceLock::new();
    MODEL.get_or_init(|| {
        LoadedModel::from_safetensors(FIXTURE_WEIGHTS).expect("the committed fixture loads")
    })
}

fn fixture_models() -> &'static Models {
    static MODELS: OnceLock<Models> = OnceLock::new();
    MODELS.get_or_init(|| Models {
        lstm: Some(Arc::new(fixture_model().clone())),
        lockstep_batch: 0,
    })
}

// ------------------------------------------------------------------ weights

/// A fixed, in-domain observation for step `k`: the agent on a 10 m circle
/// around a target at the origin.
fn orbit_observation(k: usize) -> Observation {
    let theta = 0.01 * k as f32;
    let (s, c) = theta.sin_cos();
    Observation {
        bearing: Vec2::new(-c, -s),
        agent_velocity: Vec2::new(-5.0 * s, 5.0 * c),
        agent_position: Vec2::new(10.0 * c, 10.0 * s),
    }
}

/// `LoadedModel::from_safetensors` on arbitrary bytes.
///
/// Never panics. When it accepts the bytes: `to_safetensors` succeeds, its
/// bytes load back to the same model (tensors, config, training config),
/// and serialising that again gives the same bytes; a `WindowedLstm` on
/// the model builds and steps (up to [`MAX_WEIGHTS_STEPS`] steps of a fixed
/// orbit) without failing.
pub fn check_weights(data: &[u8]) {
    let Ok(loaded) = LoadedModel::from_safetensors(data) else {
        return;
    };
    let written = loaded
        .to_safetensors()
        .expect("a model the loader accepted serialises");
    let back = LoadedModel::from_safetensors(&written)
        .expect("the loader accepts what to_safetensors writes");
    assert_eq!(back, loaded, "the written file reads back another model");
    assert_eq!(
        back.to_safetensors().expect("serialises again"),
        written,
        "serialising is not a fixed point"
    );

    let config = loaded.config;
    let len = WindowedLstm::<&[f32], Vec<f32>>::buffer_len(config.hidden_size, config.horizon);
    let mut lstm = WindowedLstm::new(
        loaded.model.view(),
        config,
        vec![0.0f32; len],
        Vec2::new(5.0, 0.0),
    )
    .expect("a loaded model's own config builds its estimator");
    for k in 0..config.horizon.min(MAX_WEIGHTS_STEPS) {
        let obs = orbit_observation(k);
        if let Err(e) = lstm.step(&obs) {
            panic!("the LSTM never fails, but step {k} gave {e:?}");
        }
    }
}

// ---------------------------------------------------------------- scenarios

/// A path of its own for each call (the replay test runs in threads).
fn scratch_path(extension: &str) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    std::env::temp_dir().join(format!(
        "bn-fuzz-scenario-{}-{n}.{extension}",
        std::process::id()
    ))
}

/// `Scenario::parse_file` of `data` written to a `.toml` file, then
/// [`check_scenario`].
pub fn check_scenario_toml(data: &[u8]) {
    check_scenario_file(data, "toml");
}

/// `Scenario::parse_file` of `data` written to a `.json` file, then
/// [`check_scenario`].
pub fn check_scenario_json(data: &[u8]) {
    check_scenario_file(data, "json");
}

fn check_scenario_file(data: &[u8], extension: &str) {
    // parse_file reads text: bytes that are not UTF-8 only test `read_to_string`.
    if core::str::from_utf8(data).is_err() {
        return;
    }
    let path = scratch_path(extension);
    std::fs::write(&path, data).expect("writing the scratch scenario file");
    let parsed = Scenario::parse_file(&path);
    let _ = std::fs::remove_file(&path);
    if let Ok(scenario) = parsed {
        check_scenario(&scenario);
    }
}

/// The bits of a trial summary (NaN compares equal to itself here).
fn summary_bits(s: &bn_sim::metrics::TrialSummary) -> String {
    format!("{s:?}")
}

/// True when `a` and `b` are the same JSON document, floats within 4 ulp
/// (integers exactly).
pub fn json_close(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) if x.is_f64() && y.is_f64() => {
            let (x, y) = (x.as_f64().unwrap_or(0.0), y.as_f64().unwrap_or(0.0));
            x == y || (x.signum() == y.signum() && x.to_bits().abs_diff(y.to_bits()) <= 4)
        }
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| json_close(x, y))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .zip(y)
                    .all(|((kx, vx), (ky, vy))| kx == ky && json_close(vx, vy))
        }
        _ => a == b,
    }
}

/// What a parsed scenario must survive, if it validates: every method's
/// estimator and controller build (`Method::check`, errors allowed, no
/// panic), the scenario serialises to JSON and reads back equal (floats
/// within a few ulp from JSON text, see [`json_close`]), and trial
/// 0 cut to [`SCENARIO_STEPS`] steps runs with every method, the Deghat
/// lanes and the LSTM lock step giving the per-trial runner's bits.
pub fn check_scenario(scenario: &Scenario) {
    if scenario.validate().is_err() {
        return;
    }
    let models = fixture_models();
    let registry = Registry::builtin();
    let _ = registry.check_tables(scenario, models);
    let methods = registry
        .methods("all")
        .expect("the built-in registry has an `all` group");
    for &method in &methods {
        let _ = method.check(scenario, models);
    }
    let first = registry.estimators()[0];
    for &controller in registry.controllers() {
        let _ = Method::new(first, controller).check(scenario, models);
    }

    // Through a `Value`, exactly; through JSON text, floats to within a few
    // ulp: serde_json without its `float_roundtrip` feature (the
    // workspace's) reads some 17-digit floats back an ulp off
    // (`corpus/scenario_toml/regress-json-float-roundtrip.toml`).
    let value = serde_json::to_value(scenario).expect("a valid scenario serialises");
    let back: Scenario = serde_json::from_value(value.clone())
        .unwrap_or_else(|e| panic!("a scenario's JSON value does not read back ({e}): {value}"));
    assert_eq!(
        &back, scenario,
        "JSON value round trip changed the scenario: {value}"
    );
    let json = value.to_string();
    let back: Scenario = serde_json::from_str(&json)
        .unwrap_or_else(|e| panic!("a scenario's JSON does not read back ({e}): {json}"));
    let back = serde_json::to_value(&back).expect("serialises again");
    assert!(
        json_close(&back, &value),
        "JSON round trip changed the scenario: {json}"
    );

    let mut short = scenario.clone();
    short.steps = short.steps.min(SCENARIO_STEPS);
    if short.validate().is_err() {
        return;
    }
    let mut per_trial = Vec::new();
    for &method in &methods {
        if method.check(&short, models).is_ok() {
            let run = method.run_trial(&short, models, 0, &mut ());
            per_trial.push((method, run));
        }
    }
    let result_of = |m: Method| {
        per_trial
            .iter()
            .find(|(p, _)| p.is(m))
            .and_then(|(_, r)| r.as_ref().ok())
    };
    if short.sensor.is_perfect()
        && let Some(expected) = result_of(Method::DEGHAT)
    {
        let lanes = bn_sim::batch::deghat_summaries(&short, &[0])
            .expect("the Deghat lanes run what the per-trial runner ran");
        assert_eq!(
            summary_bits(&lanes[0]),
            summary_bits(expected),
            "Deghat lanes differ from the per-trial runner"
        );
    }
    if let Some(expected) = result_of(Method::LSTM) {
        let loaded = models.check_lstm(&short).expect("checked above");
        let runner = bn_sim::lockstep::LstmLockstep::new(loaded);
        let got = runner
            .run::<()>(&short, &[0], None)
            .expect("the lock step runs what the per-trial runner ran");
        assert_eq!(
            summary_bits(&got[0]),
            summary_bits(expected),
            "LSTM lock step differs from the per-trial runner"
        );
    }
}

// --------------------------------------------------------------- estimators

/// Scalars the structured decoding substitutes for a component (bytes
/// 240..=255).
const SPECIAL_SCALARS: [f32; 16] = [
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::MAX,
    -f32::MAX,
    1e30,
    -1e30,
    1e15,
    -1e15,
    f32::MIN_POSITIVE,
    1e-45,
    -1e-45,
    0.0,
    -0.0,
    f32::EPSILON,
    1e-38,
];

/// Bearings the structured decoding substitutes (bytes 240..=255 of the
/// bearing byte): missing, zero, subnormal, not unit, huge, and two unit
/// vectors.
const SPECIAL_BEARINGS: [(f32, f32); 16] = [
    (f32::NAN, f32::NAN),
    (f32::NAN, 0.0),
    (f32::INFINITY, 0.0),
    (f32::NEG_INFINITY, f32::INFINITY),
    (0.0, 0.0),
    (-0.0, 0.0),
    (1e-45, 0.0),
    (1e-45, 1e-45),
    (2.0, 0.0),
    (0.5, 0.5),
    (1e30, 1e30),
    (f32::MAX, f32::MAX),
    (1e-30, -1e-30),
    (1.0, 1e-45),
    (-1.0, 0.0),
    (0.0, -1.0),
];

/// Decodes observations from fuzz bytes. The first byte picks the decoding:
///
/// - even: raw, 24 bytes a step, six little-endian `f32` (`φ_x, φ_y,
///   v_Ax, v_Ay, p_Ax, p_Ay`), any bit pattern;
/// - odd: structured, 6 bytes a step around an orbit of a slowly moving
///   target (a unit bearing): byte 0 jitters the bearing angle, bytes 1–4
///   the agent velocity and position, byte 5 steers the target; a byte in
///   240..=255 replaces its component by a special value (NaN, ±∞, huge,
///   subnormal, zero, a bad bearing).
///
/// At most [`MAX_STEPS`] observations.
pub fn decode_observations(data: &[u8]) -> Vec<Observation> {
    let Some((&mode, rest)) = data.split_first() else {
        return Vec::new();
    };
    if mode % 2 == 0 {
        rest.chunks_exact(24)
            .take(MAX_STEPS)
            .map(|c| {
                let f = |i: usize| {
                    f32::from_le_bytes([c[4 * i], c[4 * i + 1], c[4 * i + 2], c[4 * i + 3]])
                };
                Observation {
                    bearing: Vec2::new(f(0), f(1)),
                    agent_velocity: Vec2::new(f(2), f(3)),
                    agent_position: Vec2::new(f(4), f(5)),
                }
            })
            .collect()
    } else {
        let mut target = Vec2::new(0.0, 0.0);
        rest.chunks_exact(6)
            .take(MAX_STEPS)
            .enumerate()
            .map(|(k, c)| {
                let heading = f32::from(c[5]) * (core::f32::consts::TAU / 256.0);
                target += Vec2::new(heading.cos(), heading.sin()) * (2.0 * 0.02);
                let theta = 0.01 * k as f32;
                let (s, co) = theta.sin_cos();
                let agent = target + Vec2::new(10.0 * co, 10.0 * s);
                let velocity = Vec2::new(-5.0 * s, 5.0 * co);
                let jitter = |b: u8, nominal: f32, scale: f32| match b {
                    240.. => SPECIAL_SCALARS[usize::from(b - 240)],
                    _ => nominal + (f32::from(b) - 120.0) * scale,
                };
                let bearing = match c[0] {
                    240.. => {
                        let (x, y) = SPECIAL_BEARINGS[usize::from(c[0] - 240)];
                        Vec2::new(x, y)
                    }
                    b => {
                        let to_target = target - agent;
                        let angle = to_target.y.atan2(to_target.x) + (f32::from(b) - 120.0) * 0.004;
                        Vec2::new(angle.cos(), angle.sin())
                    }
                };
                Observation {
                    bearing,
                    agent_velocity: Vec2::new(
                        jitter(c[1], velocity.x, 0.1),
                        jitter(c[2], velocity.y, 0.1),
                    ),
                    agent_position: Vec2::new(
                        jitter(c[3], agent.x, 0.05),
                        jitter(c[4], agent.y, 0.05),
                    ),
                }
            })
            .collect()
    }
}

/// Largest agent position (m) and velocity (m/s) component of the
/// documented input domain [`in_domain`] checks.
pub const DOMAIN_POSITION: f32 = 1e6;
/// See [`DOMAIN_POSITION`].
pub const DOMAIN_VELOCITY: f32 = 1e3;

/// True for an observation in the estimators' documented domain: the
/// bearing a unit vector ("unit bearing", within 1e-3) or non-finite ("no
/// measurement"), the agent velocity and position finite and of physical
/// size (within [`DOMAIN_VELOCITY`] m/s and [`DOMAIN_POSITION`] m).
pub fn in_domain(obs: &Observation) -> bool {
    let b = obs.bearing;
    let bearing_ok = !(b.x.is_finite() && b.y.is_finite()) || (b.x.hypot(b.y) - 1.0).abs() <= 1e-3;
    let within = |v: &Vec2, limit: f32| v.x.abs() <= limit && v.y.abs() <= limit;
    bearing_ok
        && within(&obs.agent_velocity, DOMAIN_VELOCITY)
        && within(&obs.agent_position, DOMAIN_POSITION)
}

/// True when any component of the estimate (covariance included) is NaN.
pub fn has_nan(e: &Estimate) -> bool {
    let vectors = [e.relative_position, e.target_velocity];
    vectors.iter().any(|v| v.x.is_nan() || v.y.is_nan())
        || e.covariance.is_some_and(|p| p.iter().any(|v| v.is_nan()))
}

/// What the documentation promises about an estimator's failures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Deghat, Sui and the LSTM: "never fail" but for a non-finite agent
    /// position (`Estimator` docs).
    NeverFails,
    /// A Bayesian filter: may fail, but "never a panic or a NaN estimate"
    /// (`bn_estimators::filter` docs).
    Filter,
}

/// One estimator under test.
pub struct Subject<'a> {
    /// Its name in messages.
    pub name: &'static str,
    /// What it promises.
    pub kind: Kind,
    /// The estimator.
    pub estimator: Box<dyn Estimator + 'a>,
}

/// Every estimator of `bn-estimators`, built with the default
/// configurations of `examples/firmware_golden.rs` (`p̂_T(0) = [5, 0]`,
/// `dt = 0.02`), plus the EKF with two steps of latency; the LSTM is the
/// H = 16, l = 30 fixture.
pub fn subjects() -> Vec<Subject<'static>> {
    let held = Vec2::new(5.0, 0.0);
    let filter = FilterConfig::new(0.02, held);
    let pf_config = FilterConfig {
        innovation_gate: FilterConfig::PARTICLE_INNOVATION_GATE,
        ..filter
    };
    let loaded = fixture_model();
    let c = loaded.config;
    let buffer =
        vec![0.0f32; WindowedLstm::<&[f32], Vec<f32>>::buffer_len(c.hidden_size, c.horizon)];
    let never = |name, estimator: Box<dyn Estimator>| Subject {
        name,
        kind: Kind::NeverFails,
        estimator,
    };
    let filt = |name, estimator: Box<dyn Estimator>| Subject {
        name,
        kind: Kind::Filter,
        estimator,
    };
    let built = "default configurations build";
    vec![
        never(
            "deghat",
            Box::new(Deghat::new(12.0, 0.02, held).expect(built)),
        ),
        never(
            "sui",
            Box::new(Sui::new(12.0, 6.0, 0.02, held).expect(built)),
        ),
        never(
            "lstm",
            Box::new(WindowedLstm::new(loaded.model.view(), c, buffer, held).expect(built)),
        ),
        filt("ekf", Box::new(Ekf::new(filter).expect(built))),
        filt(
            "ekf-latency-2",
            Box::new(Ekf::with_latency(filter, 2).expect(built)),
        ),
        filt(
            "ukf",
            Box::new(Ukf::new(filter, UnscentedParams::default()).expect(built)),
        ),
        filt("mp-ekf", Box::new(MpEkf::new(filter).expect(built))),
        filt("plkf", Box::new(Plkf::plain(filter).expect(built))),
        filt(
            "bc-plkf",
            Box::new(Plkf::bias_compensated(filter).expect(built)),
        ),
        filt(
            "imm",
            Box::new(Imm::new(filter, ImmParams::default()).expect(built)),
        ),
        filt(
            "nh-ekf",
            Box::new(NonholonomicEkf::new(NonholonomicParams::new(0.02, held)).expect(built)),
        ),
        filt(
            "pf",
            Box::new(
                ParticleFilter::<PARTICLES>::new(pf_config, ParticleParams::default())
                    .expect(built),
            ),
        ),
    ]
}

/// One step's outcome as text, every float by its bits, to compare runs.
fn outcome_bits(r: &Result<Estimate, EstimatorError>) -> String {
    match r {
        Ok(e) => {
            let mut bits = vec![
                e.relative_position.x.to_bits(),
                e.relative_position.y.to_bits(),
                e.target_velocity.x.to_bits(),
                e.target_velocity.y.to_bits(),
            ];
            if let Some(p) = e.covariance {
                bits.extend(p.iter().map(|x| x.to_bits()));
            }
            format!("{bits:x?}")
        }
        Err(e) => format!("{e:?}"),
    }
}

/// Feeds `observations` to one estimator and checks each step (see
/// [`check_estimators`]); returns each step's outcome bits.
fn run_subject(subject: &mut Subject<'_>, observations: &[Observation]) -> Vec<String> {
    let mut in_domain_so_far = true;
    let mut outcomes = Vec::with_capacity(observations.len());
    for (k, obs) in observations.iter().enumerate() {
        in_domain_so_far &= in_domain(obs);
        let r = subject.estimator.step(obs);
        let name = subject.name;
        match (&r, subject.kind) {
            // The observers and the LSTM fail only where their estimate,
            // relative to the agent, cannot be finite.
            (Err(EstimatorError::NonFiniteObservation("agent position")), Kind::NeverFails)
                if !(obs.agent_position.x.is_finite() && obs.agent_position.y.is_finite()) => {}
            (Err(e), Kind::NeverFails) => {
                panic!("{name} never fails, but step {k} gave {e:?} for {obs:?}")
            }
            (Ok(e), Kind::Filter) if has_nan(e) => panic!(
                "filter {name} returned a NaN estimate without an error at step {k}: \
                 {e:?} for {obs:?}"
            ),
            (Ok(e), _) if in_domain_so_far && has_nan(e) => panic!(
                "{name} returned a NaN estimate at step {k} with every observation so \
                 far in the documented domain: {e:?} for {obs:?}"
            ),
            _ => {}
        }
        // `update` is `step` with errors mapped to UNAVAILABLE: nothing to
        // check beyond `step`.
        outcomes.push(outcome_bits(&r));
    }
    outcomes
}

/// Every estimator of `bn-estimators` ([`subjects`]) fed the observations
/// [`decode_observations`] makes of `data`.
///
/// Checks at every step: no panic; Deghat, Sui and the LSTM return `Ok`;
/// a filter's `Ok` estimate has no NaN (position, velocity, covariance),
/// whatever the observation (a non-finite agent position is an error); no
/// estimator's `Ok`
/// estimate has a NaN while every observation so far is [`in_domain`].
/// Then `reset` and the same observations again must give the same bits
/// at every step as the new estimator did.
pub fn check_estimators(data: &[u8]) {
    let observations = decode_observations(data);
    if observations.is_empty() {
        return;
    }
    for mut subject in subjects() {
        let first = run_subject(&mut subject, &observations);
        subject.estimator.reset();
        let again = run_subject(&mut subject, &observations);
        if let Some(k) = (0..first.len()).find(|&k| first[k] != again[k]) {
            panic!(
                "{}: after reset, step {k} differs from a new estimator's",
                subject.name
            );
        }
    }
}
