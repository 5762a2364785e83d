//! Property tests (proptest) of what the documentation promises:
//!
//! - no NaN escapes an estimator's `step` without the error path, for
//!   observations in the documented domain (every estimator) and for any
//!   finite observation (the Bayesian filters); Deghat, Sui and the LSTM
//!   never fail;
//! - the per-trial summaries of an evaluation do not depend on how the
//!   trials are split into requests, in what order, on how many threads, or
//!   on the lock-step batch;
//! - a scenario survives JSON (serde, and the `base` document form
//!   `Scenario::from_value` and `Scenario::from_file` read) and TOML
//!   (`Scenario::from_file`), and an `EvalReport` survives JSON (floats
//!   bit for bit with `serde_json`'s `float_roundtrip`, which the workspace
//!   enables: `json_floats_read_back_bit_for_bit`; the round-trip
//!   properties still compare within a few ulp);
//! - the weights loader reads back exactly what `to_safetensors` writes,
//!   and a mutated file either fails with an error or loads a model that
//!   itself round-trips; a truncated or extended file is rejected.
//!
//! Each property runs a few hundred cases at most and takes well under a
//! few seconds (`cargo test --test properties`). The fuzz targets
//! (`fuzz/`) check the same estimator promises on arbitrary bytes.

#![allow(clippy::unwrap_used)] // tests may unwrap

#[path = "../fuzz/src/checks.rs"]
#[allow(dead_code)] // the fuzz crate's helpers these tests do not call
mod checks;

use core::f32::consts::PI;
use std::sync::OnceLock;

use bearing_nav::estimators::Observation;
use bearing_nav::estimators::lstm::{
    Frame, LoadedModel, LstmModel, ModelConfig, Normalization, PartialWindows,
};
use bearing_nav::estimators::math::Vec2;
use bearing_nav::sim::eval::{EvalReport, evaluate};
use bearing_nav::sim::metrics::TrialSummary;
use bearing_nav::sim::param::Param;
use bearing_nav::sim::runner::summarize_trials;
use bearing_nav::sim::scenario::PRESETS;
use bearing_nav::sim::target::TargetSpec;
use bearing_nav::sim::{Method, Models, Scenario};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use checks::{Kind, has_nan, json_close, subjects};

// ------------------------------------------------------------- estimators

/// A finite `f32` of any magnitude: normal, subnormal or zero, either sign.
fn finite_f32() -> impl Strategy<Value = f32> {
    use proptest::num::f32::{NEGATIVE, NORMAL, POSITIVE, SUBNORMAL, ZERO};
    POSITIVE | NEGATIVE | NORMAL | SUBNORMAL | ZERO
}

/// An observation in the documented domain, drawn independently each step:
/// a unit bearing (one in ten missing, NaN), agent velocity within 100 m/s
/// and position within 10 km.
fn domain_observation() -> impl Strategy<Value = Observation> {
    (
        prop_oneof![9 => (-PI..PI).prop_map(Some), 1 => Just(None)],
        -100.0f32..100.0,
        -100.0f32..100.0,
        -1e4f32..1e4,
        -1e4f32..1e4,
    )
        .prop_map(|(angle, vx, vy, px, py)| Observation {
            bearing: angle.map_or(Vec2::new(f32::NAN, f32::NAN), |a| {
                Vec2::new(a.cos(), a.sin())
            }),
            agent_velocity: Vec2::new(vx, vy),
            agent_position: Vec2::new(px, py),
        })
}

/// A coherent run in the documented domain: the agent orbits a target that
/// moves at constant velocity, the bearing carries angle noise and
/// dropouts (NaN), for 1 to 120 steps of 0.02 s.
fn orbit_run() -> impl Strategy<Value = Vec<Observation>> {
    (
        2.0f32..50.0,
        -2.0f32..2.0,
        (-15.0f32..15.0, -15.0f32..15.0),
        (-1e3f32..1e3, -1e3f32..1e3),
        prop::collection::vec((-0.1f32..0.1, prop::bool::weighted(0.1)), 1..120),
    )
        .prop_map(|(radius, omega, (tvx, tvy), (x0, y0), noise)| {
            noise
                .iter()
                .enumerate()
                .map(|(k, &(angle_noise, dropped))| {
                    let t = 0.02 * k as f32;
                    let target = Vec2::new(x0 + tvx * t, y0 + tvy * t);
                    let (s, c) = (omega * t).sin_cos();
                    let agent = target + Vec2::new(radius * c, radius * s);
                    let velocity = Vec2::new(tvx - radius * omega * s, tvy + radius * omega * c);
                    let d = target - agent;
                    let a = d.y.atan2(d.x) + angle_noise;
                    Observation {
                        bearing: if dropped {
                            Vec2::new(f32::NAN, f32::NAN)
                        } else {
                            Vec2::new(a.cos(), a.sin())
                        },
                        agent_velocity: velocity,
                        agent_position: agent,
                    }
                })
                .collect()
        })
}

/// Any finite observation (any magnitudes; the bearing need not be unit).
fn finite_observation() -> impl Strategy<Value = Observation> {
    prop::array::uniform6(finite_f32()).prop_map(|v| Observation {
        bearing: Vec2::new(v[0], v[1]),
        agent_velocity: Vec2::new(v[2], v[3]),
        agent_position: Vec2::new(v[4], v[5]),
    })
}

/// The outcome of feeding `observations` to every estimator: `Err` names
/// the first broken promise. With `nan_free_for_all`, every estimator's
/// `Ok` must be NaN-free (the documented domain); without, only the
/// filters' (any finite input).
fn feed_all(observations: &[Observation], nan_free_for_all: bool) -> Result<(), String> {
    for mut s in subjects() {
        for (k, obs) in observations.iter().enumerate() {
            match (s.estimator.step(obs), s.kind) {
                (Err(e), Kind::NeverFails) => {
                    return Err(format!("{} failed at step {k}: {e:?} ({obs:?})", s.name));
                }
                (Ok(e), kind) if (nan_free_for_all || kind == Kind::Filter) && has_nan(&e) => {
                    return Err(format!(
                        "{}: NaN estimate at step {k} without an error: {e:?} ({obs:?})",
                        s.name
                    ));
                }
                _ => {}
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(Config::with_cases(128))]

    /// Independent observations in the documented domain: no estimator
    /// returns a NaN estimate without an error; the observers and the
    /// LSTM never fail.
    #[test]
    fn no_nan_escapes_any_estimator_in_the_domain(
        observations in prop::collection::vec(domain_observation(), 1..100)
    ) {
        prop_assert_eq!(feed_all(&observations, true), Ok(()));
    }

    /// The same on coherent orbits with noise and dropouts (the filters
    /// converge here, so their correction and resampling paths run).
    #[test]
    fn no_nan_escapes_any_estimator_on_an_orbit(observations in orbit_run()) {
        prop_assert_eq!(feed_all(&observations, true), Ok(()));
    }

    /// Any finite observation, of any size: a filter's `Ok` estimate is
    /// never NaN ("never a panic or a NaN estimate"), and Deghat, Sui and
    /// the LSTM never fail (their estimates may overflow: no promise).
    #[test]
    fn no_nan_escapes_a_filter_for_any_finite_input(
        observations in prop::collection::vec(finite_observation(), 1..60)
    ) {
        prop_assert_eq!(feed_all(&observations, false), Ok(()));
    }
}

// ------------------------------------------------------------ determinism

/// The random-weight H = 16, l = 30 parity fixture (any weights do).
fn models() -> &'static Models {
    static MODELS: OnceLock<Models> = OnceLock::new();
    MODELS.get_or_init(|| {
        Models::with_lstm_file(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("crates/bn-estimators/tests/data/lstm_h16_l30.safetensors"),
        )
        .unwrap()
    })
}

/// 12 short trials with input noise and a faulty sensor (so every method
/// draws from its random streams), and the same with a perfect sensor (so
/// Deghat runs in lanes).
fn determinism_scenarios() -> [Scenario; 2] {
    let mut s = Scenario::preset("nonholonomic").unwrap();
    s.trials = 12;
    s.steps = 80;
    s.warmup_steps = 30;
    s.noise.input_std = 0.1;
    let perfect = s.clone();
    s.sensor.bearing_std = 0.01;
    s.sensor.dropout = 0.1;
    s.sensor.outlier = 0.02;
    [s, perfect]
}

/// The methods of the determinism property: every runner (lanes, lock
/// step, per trial) and random streams of their own (the particle filter).
const DETERMINISM_METHODS: [Method; 6] = [
    Method::DEGHAT,
    Method::LSTM,
    Method::SUI,
    Method::EKF,
    Method::IMM,
    Method::PF,
];

fn bits(s: &TrialSummary) -> String {
    format!("{s:?}")
}

/// The reference: one `evaluate` of every trial, in order.
fn reference() -> &'static [Vec<Vec<String>>; 2] {
    static REFERENCE: OnceLock<[Vec<Vec<String>>; 2]> = OnceLock::new();
    REFERENCE.get_or_init(|| {
        determinism_scenarios().map(|s| {
            let report = evaluate(&s, &DETERMINISM_METHODS, models(), &|_| {}).unwrap();
            report
                .trials
                .iter()
                .map(|t| t.results.iter().map(bits).collect())
                .collect()
        })
    })
}

/// Evaluating any subset of the trials in any order, split into any
/// requests, on 1 or 2 threads and with any lock-step batch, gives each
/// trial the bits one `evaluate` of all of them gives it.
#[test]
fn trial_summaries_do_not_depend_on_split_order_threads_or_batch() {
    let reference = reference();
    let scenarios = determinism_scenarios();
    let trials = scenarios[0].trials;
    let strategy = (
        0..scenarios.len(),
        Just((0..trials).collect::<Vec<usize>>()).prop_shuffle(),
        1..=trials,
        prop::collection::vec(1usize..=5, 1..=12),
        0usize..=7,
        1usize..=2,
    );
    let mut runner = TestRunner::new(Config::with_cases(32));
    runner
        .run(&strategy, |(which, order, take, cuts, batch, threads)| {
            let s = &scenarios[which];
            let models = Models {
                lockstep_batch: batch,
                ..models().clone()
            };
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let order = &order[..take];
            let mut chunks = Vec::new();
            let mut rest = order;
            for &n in cuts.iter().cycle() {
                if rest.is_empty() {
                    break;
                }
                let (chunk, tail) = rest.split_at(n.min(rest.len()));
                chunks.push(chunk);
                rest = tail;
            }
            for (m, &method) in DETERMINISM_METHODS.iter().enumerate() {
                for chunk in &chunks {
                    let got = pool
                        .install(|| summarize_trials(s, method, &models, None, chunk, &|_| {}))
                        .unwrap();
                    for (summary, &index) in got.iter().zip(chunk.iter()) {
                        prop_assert_eq!(
                            &bits(summary),
                            &reference[which][index][m],
                            "{} trial {} (chunk {:?}, batch {}, {} threads)",
                            method,
                            index,
                            chunk,
                            batch,
                            threads
                        );
                    }
                }
            }
            Ok(())
        })
        .unwrap();
}

// ------------------------------------------------------------ round trips

/// A number or one of the per-trial forms, with `low <= high` in
/// `[min, max)` (the magnitudes for `uniform_abs`).
fn param(min: f64, max: f64) -> impl Strategy<Value = Param> {
    let pair = (min..max, min..max).prop_map(|(a, b)| if a <= b { [a, b] } else { [b, a] });
    prop_oneof![
        (min..max).prop_map(Param::Fixed),
        pair.clone().prop_map(|p| Param::Uniform { uniform: p }),
        pair.clone().prop_map(|[a, b]| {
            let (a, b) = (a.abs(), b.abs());
            Param::UniformAbs {
                uniform_abs: [a.min(b), a.max(b)],
            }
        }),
        pair.prop_map(|p| Param::Linspace { linspace: p }),
    ]
}

/// A scenario and its preset: the preset with most fields redrawn within
/// their valid ranges, or `None` when the draw does not validate.
fn scenario() -> impl Strategy<Value = Option<(&'static str, Scenario)>> {
    scenario_unchecked().prop_map(|(preset, s)| s.validate().is_ok().then_some((preset, s)))
}

/// [`scenario`] before validation.
fn scenario_unchecked() -> impl Strategy<Value = (&'static str, Scenario)> {
    (
        prop::sample::select(PRESETS),
        (any::<u64>(), 1usize..100_000, 1usize..100_000, 1e-4f64..0.5),
        (any::<String>(), 0u32..200, 0.0f64..1.0),
        (0.0f64..1.0, -3.0f64..3.0, 0.0f64..0.99, 1.0f64..100.0),
        (0.0f64..1.0, 0u32..10, 0.0f64..2.0),
        prop::array::uniform6(-1e6f64..1e6),
        (
            param(0.0, 20.0),
            param(-1.0, 1.0),
            param(-PI as f64, PI as f64),
        ),
    )
        .prop_map(
            |(
                preset,
                (seed, trials, steps, dt),
                (name, warmup, noise),
                sensor,
                more,
                xy,
                params,
            )| {
                let mut s = Scenario::preset(preset).unwrap();
                s.seed = seed;
                s.trials = trials;
                s.steps = steps;
                s.dt = dt;
                s.name = name;
                s.warmup_steps = warmup;
                s.noise.input_std = noise;
                (
                    s.sensor.bearing_std,
                    s.sensor.bias,
                    s.sensor.dropout,
                    s.sensor.dropout_burst,
                ) = sensor;
                (
                    s.sensor.outlier,
                    s.sensor.latency_steps,
                    s.sensor.velocity_std,
                ) = more;
                s.initial.target_position = [xy[0], xy[1]];
                s.initial.agent_position = [xy[2], xy[3]];
                s.initial.estimate_position = [xy[4], xy[5]];
                let (a, b, c) = params;
                match &mut s.target {
                    TargetSpec::ConstantVelocity(t) => (t.speed, t.heading) = (a, c),
                    TargetSpec::Circle(t) => (t.omega, t.phase) = (b, c),
                    TargetSpec::Nonholonomic(t) => (t.initial_speed, t.initial_yaw_rate) = (a, b),
                    TargetSpec::WhiteNoiseAcceleration(t) => (t.speed, t.heading) = (a, c),
                }
                s.estimators.insert(
                    "ekf".into(),
                    serde_json::json!({ "accel_psd": dt * 100.0, "latency_steps": warmup % 4 }),
                );
                (preset, s)
            },
        )
}

fn scratch_file(extension: &str, text: &str) -> std::path::PathBuf {
    use core::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let path = std::env::temp_dir().join(format!(
        "bn-properties-{}-{}.{extension}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::write(&path, text).unwrap();
    path
}

proptest! {
    #![proptest_config(Config::with_cases(256))]

    /// A valid scenario → JSON → the same scenario; with its `base` added,
    /// the document reads back the same through `Scenario::from_value`,
    /// and through `Scenario::from_file` written as JSON and as TOML.
    ///
    /// From JSON text, floats only to within an ulp or so (`serde_json`
    /// without `float_roundtrip`, see [`json_floats_read_back_bit_for_bit`]);
    /// everything else exactly.
    #[test]
    fn scenarios_round_trip_through_json_and_toml(drawn in scenario()) {
        let Some((preset, s)) = drawn else {
            return Ok(());
        };
        let value = serde_json::to_value(&s).unwrap();
        let json = serde_json::to_string(&s).unwrap();
        let back: Scenario = serde_json::from_str(&json).unwrap();
        prop_assert!(json_close(&serde_json::to_value(&back).unwrap(), &value), "{}", json);
        prop_assert_eq!(&serde_json::from_value::<Scenario>(value.clone()).unwrap(), &s);

        let mut document = value;
        document["base"] = serde_json::Value::from(preset);
        prop_assert_eq!(&Scenario::from_value(document.clone()).unwrap(), &s);

        let path = scratch_file("json", &document.to_string());
        let from_json = Scenario::from_file(&path);
        let _ = std::fs::remove_file(&path);
        let from_json = serde_json::to_value(from_json.unwrap()).unwrap();
        document.as_object_mut().unwrap().remove("base");
        prop_assert!(json_close(&from_json, &document), "{}", json);

        // TOML integers are i64: a seed above i64::MAX is written as a
        // string (`toml::to_string` writes the integer, which the parser
        // rejects).
        let mut toml_text = format!("base = {:?}\n{}", preset, toml::to_string(&s).unwrap());
        if i64::try_from(s.seed).is_err() {
            let line = format!("\nseed = {}\n", s.seed);
            prop_assert!(toml_text.contains(&line), "{}", toml_text);
            toml_text = toml_text.replace(&line, &format!("\nseed = \"{}\"\n", s.seed));
        }
        let path = scratch_file("toml", &toml_text);
        let from_toml = Scenario::from_file(&path);
        let _ = std::fs::remove_file(&path);
        prop_assert_eq!(&from_toml.unwrap(), &s, "{}", toml_text);
    }
}

/// An `EvalReport` → JSON → a report with the same shape and values (the
/// same scenario and methods exactly).
///
/// Not bit for bit: `serde_json` (without its `float_roundtrip` feature)
/// may read a float back an ulp off, see
/// [`json_floats_read_back_bit_for_bit`].
#[test]
fn eval_reports_round_trip_through_json() {
    let methods = [
        Method::DEGHAT,
        Method::SUI,
        Method::LSTM,
        Method::ORACLE,
        Method::EKF,
        Method::IMM,
        Method::SUI_PLAIN,
    ];
    let strategy = (
        prop::sample::select(PRESETS),
        any::<u64>(),
        1usize..4,
        10usize..60,
        prop::sample::subsequence(methods.to_vec(), 1..=methods.len()),
        prop::bool::ANY,
    );
    let mut runner = TestRunner::new(Config::with_cases(24));
    runner
        .run(
            &strategy,
            |(preset, seed, trials, steps, mut methods, faulty)| {
                let mut s = Scenario::preset(preset).unwrap();
                (s.seed, s.trials, s.steps, s.warmup_steps) = (seed, trials, steps, 5);
                s.metric.last_steps = 5;
                if faulty {
                    s.sensor.dropout = 0.3;
                    s.sensor.outlier = 0.3;
                }
                // The fixture is trained for the presets' gains, not the fast ones.
                if models().check_lstm(&s).is_err() {
                    methods.retain(|m| !m.is(Method::LSTM));
                }
                prop_assume!(!methods.is_empty());
                let report = evaluate(&s, &methods, models(), &|_| {}).unwrap();
                let json = serde_json::to_string(&report).unwrap();
                let back: EvalReport = serde_json::from_str(&json).unwrap();
                prop_assert!(
                    json_close(
                        &serde_json::to_value(&back).unwrap(),
                        &serde_json::to_value(&report).unwrap()
                    ),
                    "{}",
                    json
                );
                prop_assert_eq!(&back.methods, &report.methods);
                prop_assert_eq!(&back.scenario, &report.scenario);
                Ok(())
            },
        )
        .unwrap();
}

/// What `bn_sim::metrics` promises ("a report ... round-trips") and
/// `serde_json`'s default float parser does not give: a report's
/// `mean_nees` and a scenario's `uniform_abs` bound that the round-trip
/// properties found, written with 17 significant digits, read back an ulp
/// off. The workspace's `serde_json` has the `float_roundtrip` feature for
/// this.
#[test]
fn json_floats_read_back_bit_for_bit() {
    for v in [1.778_137_735_124_970_5_f64, 0.426_014_283_374_275_55] {
        let text = serde_json::to_string(&v).unwrap();
        let back: f64 = serde_json::from_str(&text).unwrap();
        assert_eq!(back.to_bits(), v.to_bits(), "{text} read back as {back:?}");
    }
}

// ---------------------------------------------------------------- weights

/// A small random model: H in 1..=4, l in 1..=8, any finite weights, any
/// valid normalisation and gains, either partial-window rule, any
/// training-config text.
fn small_model() -> impl Strategy<Value = LoadedModel> {
    let positive = || prop_oneof![f32::MIN_POSITIVE..f32::MAX, 1e-3f32..1e3];
    let nonzero = || finite_f32().prop_filter("zero", |v| *v != 0.0);
    (1usize..=4, 1usize..=8, prop::bool::ANY, prop::bool::ANY)
        .prop_flat_map(move |(h, l, world, padded)| {
            let g = 4 * h;
            (
                Just((h, l, world, padded)),
                prop::collection::vec(finite_f32(), g * 4 + g * h + 2 * g + 4 * h + 4),
                (
                    prop::array::uniform4(finite_f32()),
                    prop::array::uniform4(nonzero()),
                    prop::array::uniform4(finite_f32()),
                    prop::array::uniform4(finite_f32()),
                ),
                prop::array::uniform4(positive()),
                prop::collection::vec(any::<char>(), 0..40),
            )
        })
        .prop_map(
            |((h, l, world, padded), w, (io, is, oo, os), gains, text)| {
                let g = 4 * h;
                let (w_ih, rest) = w.split_at(g * 4);
                let (w_hh, rest) = rest.split_at(g * h);
                let (b_ih, rest) = rest.split_at(g);
                let (b_hh, rest) = rest.split_at(g);
                let (head_w, head_b) = rest.split_at(4 * h);
                let model = LstmModel::from_pytorch(
                    h,
                    w_ih,
                    w_hh,
                    b_ih.to_vec(),
                    b_hh.to_vec(),
                    head_w.to_vec(),
                    head_b.to_vec(),
                )
                .unwrap();
                LoadedModel {
                    model,
                    config: ModelConfig {
                        hidden_size: h,
                        horizon: l,
                        frame: if world {
                            Frame::World
                        } else {
                            Frame::LatestBearing
                        },
                        normalization: Normalization {
                            input_offset: io,
                            input_scale: is,
                            output_offset: oo,
                            output_scale: os,
                        },
                        k_t: gains[0],
                        k_r: gains[1],
                        d_star: gains[2],
                        dt: gains[3],
                        partial_windows: if padded {
                            PartialWindows::ZeroPad
                        } else {
                            PartialWindows::Hold
                        },
                    },
                    training_config: text.into_iter().collect(),
                }
            },
        )
}

/// Every float of a model, by its bits (`==` on `f32` equates -0 and +0).
fn model_bits(m: &LoadedModel) -> Vec<u32> {
    let c = &m.config;
    let n = &c.normalization;
    let mut bits: Vec<u32> = m
        .model
        .tensors()
        .iter()
        .flat_map(|t| t.iter())
        .map(|v| v.to_bits())
        .collect();
    for q in [
        n.input_offset,
        n.input_scale,
        n.output_offset,
        n.output_scale,
    ] {
        bits.extend(q.map(f32::to_bits));
    }
    bits.extend([c.k_t, c.k_r, c.d_star, c.dt].map(f32::to_bits));
    bits
}

/// A mutation of a file: bytes overwritten (half of them in the header),
/// then an optional cut or extension.
#[derive(Debug, Clone)]
struct Mutation {
    writes: Vec<(prop::sample::Index, bool, u8)>,
    resize: Option<(prop::sample::Index, bool)>,
}

fn mutation() -> impl Strategy<Value = Mutation> {
    (
        prop::collection::vec(
            (any::<prop::sample::Index>(), prop::bool::ANY, any::<u8>()),
            1..6,
        ),
        prop::option::weighted(0.2, (any::<prop::sample::Index>(), prop::bool::ANY)),
    )
        .prop_map(|(writes, resize)| Mutation { writes, resize })
}

fn apply(file: &[u8], m: &Mutation) -> Vec<u8> {
    let mut out = file.to_vec();
    let header_end =
        (8 + u64::from_le_bytes(file[..8].try_into().unwrap()) as usize).min(file.len());
    for (at, in_header, byte) in &m.writes {
        let i = if *in_header {
            at.index(header_end)
        } else {
            at.index(out.len())
        };
        out[i] = *byte;
    }
    if let Some((at, cut)) = &m.resize {
        if *cut {
            out.truncate(at.index(out.len()));
        } else {
            out.extend(core::iter::repeat_n(0x20, 1 + at.index(16)));
        }
    }
    out
}

fn fixture_bytes() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        std::fs::read(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("crates/bn-estimators/tests/data/lstm_h16_l30.safetensors"),
        )
        .unwrap()
    })
}

/// Loads `bytes`; if it loads, the model must round-trip on its own.
fn load_or_reject(bytes: &[u8]) -> Result<Option<LoadedModel>, TestCaseError> {
    let Ok(m) = LoadedModel::from_safetensors(bytes) else {
        return Ok(None);
    };
    let written = m.to_safetensors().unwrap();
    let back = LoadedModel::from_safetensors(&written).unwrap();
    prop_assert_eq!(&back, &m);
    prop_assert_eq!(model_bits(&back), model_bits(&m));
    Ok(Some(m))
}

proptest! {
    #![proptest_config(Config::with_cases(256))]

    /// `to_safetensors` → `from_safetensors` gives the same model: every
    /// tensor and config float bit for bit, and the training config.
    #[test]
    fn the_loader_reads_back_what_it_writes(m in small_model()) {
        let bytes = m.to_safetensors().unwrap();
        let back = LoadedModel::from_safetensors(&bytes).unwrap();
        prop_assert_eq!(&back, &m);
        prop_assert_eq!(model_bits(&back), model_bits(&m));
        prop_assert_eq!(back.to_safetensors().unwrap(), bytes);
    }

    /// A cut or an extended file is rejected ("the byte buffer needs to be
    /// entirely indexed").
    #[test]
    fn truncated_or_extended_files_are_rejected(
        m in small_model(),
        cut in any::<prop::sample::Index>(),
        extra in 1usize..16,
    ) {
        let bytes = m.to_safetensors().unwrap();
        let short = &bytes[..cut.index(bytes.len())];
        prop_assert!(LoadedModel::from_safetensors(short).is_err(), "a {}-byte prefix loads", short.len());
        let mut long = bytes.clone();
        long.extend(core::iter::repeat_n(0u8, extra));
        prop_assert!(LoadedModel::from_safetensors(&long).is_err(), "{} trailing bytes load", extra);
    }

    /// Random byte mutations of the committed fixture and of random small
    /// models: an error, or a model whose own file round-trips.
    #[test]
    fn mutated_files_fail_or_round_trip(
        m in small_model(),
        fixture_mutation in mutation(),
        model_mutation in mutation(),
    ) {
        load_or_reject(&apply(fixture_bytes(), &fixture_mutation))?;
        load_or_reject(&apply(&m.to_safetensors().unwrap(), &model_mutation))?;
    }
}
