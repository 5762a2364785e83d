//! The host's side of the firmware check (`examples/firmware/run.sh`).
//!
//! `record` runs one closed-loop trial on the host, the `lstm` method (the
//! windowed LSTM estimator with the paper's controller) of the Table I
//! scenario, and writes what the estimator saw and said at every step:
//!
//! ```text
//! cargo run --release --example firmware_golden -- record \
//!     [--weights weights/lstm-h64.safetensors] [--trial 0] [--steps 1000] \
//!     --out examples/firmware/data/golden-trial.safetensors
//! ```
//!
//! The file (safetensors) holds `observations` `[T, 6]` (`φ_x, φ_y, v_Ax,
//! v_Ay, p_Ax, p_Ay`, the `f32` observations the estimator was given),
//! `held_position` `[2]` (`p̂_T(0)`, held until the window is full) and
//! `lstm_estimates` `[T, 4]` (`d̂_x, d̂_y, v̂_x, v̂_y` the estimator returned
//! in the loop), with the scenario, trial and the weights' FNV-1a
//! fingerprint as metadata. The firmware's `build.rs` compiles the
//! observations in.
//!
//! `replay` (the default) prints, for each step of such a file,
//!
//! ```text
//! step lstm_dx lstm_dy lstm_vx lstm_vy sui_dx … deghat_dx deghat_dy ekf_dx … pf_vy nh_ekf_dx … nh_ekf_vy exact_orbit_ux exact_orbit_uy
//! ```
//!
//! with every float in full precision (`{:?}`): the LSTM columns are the
//! closed loop's own estimates (checked here to equal a fresh replay of the
//! observations through `WindowedLstm`), the other columns are Sui 2024,
//! Deghat 2014 and every Bayesian filter (EKF, UKF, MP-EKF, PLKF, BC-PLKF,
//! IMM, the 1000-particle filter, the model-matched nonholonomic EKF;
//! default configurations) run over the same observations, and the
//! exact-orbit law's command (`ExactOrbitController`, `Gains::PAPER`) on the
//! nonholonomic EKF's estimate. The nonholonomic EKF is built with the plain
//! `NonholonomicParams::new(dt, p̂_T(0))` defaults, as in the firmware (the
//! `nh-ekf` method of `bn-sim` takes its limits and bearing noise from the
//! scenario). `run.sh` compares these lines with the firmware's. Lines
//! starting with `#` are comments.
//!
//! ```text
//! cargo run --release --example firmware_golden -- replay \
//!     [--trial-file examples/firmware/data/golden-trial.safetensors] [--weights ...]
//! ```

use std::path::{Path, PathBuf};

use bearing_nav::control::{ControlInput, Controller, ExactOrbitController, Gains};
use bearing_nav::estimators::filter::{
    Ekf, FilterConfig, Imm, ImmParams, MpEkf, NonholonomicEkf, NonholonomicParams, ParticleFilter,
    ParticleParams, Plkf, Ukf, UnscentedParams,
};
use bearing_nav::estimators::lstm::{LoadedModel, SafeTensors, WindowedLstm};
use bearing_nav::estimators::math::Vec2;
use bearing_nav::estimators::{Deghat, Estimate, Estimator, Observation, Sui};
use bearing_nav::sim::episode::StepRecord;
use bearing_nav::sim::experiments::fnv1a64;
use bearing_nav::sim::{Method, Models, Scenario};

type Error = Box<dyn core::error::Error>;

/// The output columns after `step`, as the firmware prints them.
const COLUMNS: &str = " lstm_dx lstm_dy lstm_vx lstm_vy sui_dx sui_dy sui_vx sui_vy deghat_dx deghat_dy \
ekf_dx ekf_dy ekf_vx ekf_vy ukf_dx ukf_dy ukf_vx ukf_vy mp_ekf_dx mp_ekf_dy mp_ekf_vx mp_ekf_vy \
plkf_dx plkf_dy plkf_vx plkf_vy bc_plkf_dx bc_plkf_dy bc_plkf_vx bc_plkf_vy \
imm_dx imm_dy imm_vx imm_vy pf_dx pf_dy pf_vx pf_vy nh_ekf_dx nh_ekf_dy nh_ekf_vx nh_ekf_vy \
exact_orbit_ux exact_orbit_uy";

/// Particles of the particle filter (as `bn-sim`'s `pf` method).
const PARTICLES: usize = 1000;

/// `[d̂_x, d̂_y, v̂_x, v̂_y]`.
fn four(e: &Estimate) -> [f32; 4] {
    [
        e.relative_position.x,
        e.relative_position.y,
        e.target_velocity.x,
        e.target_velocity.y,
    ]
}

/// The model the firmware embeds by default.
const DEFAULT_WEIGHTS: &str = "weights/lstm-h64.safetensors";
/// The recorded trial the firmware replays by default.
const DEFAULT_TRIAL: &str = "examples/firmware/data/golden-trial.safetensors";
/// The scenario preset the trial comes from (Table I).
const PRESET: &str = "nonholonomic";

const USAGE: &str = "usage:
  firmware_golden record [--weights PATH] [--trial N] [--steps N] --out PATH
  firmware_golden [replay] [--trial-file PATH] [--weights PATH]";

/// The fingerprint that ties a recorded trial to its weights: 64-bit
/// FNV-1a (`bn_sim::experiments::fnv1a64`) in hex. The firmware's
/// `build.rs`, which cannot depend on `bn-sim`, computes the same.
fn fnv1a(bytes: &[u8]) -> String {
    format!("{:016x}", fnv1a64(bytes))
}

fn read(path: &Path) -> Result<Vec<u8>, String> {
    std::fs::read(path).map_err(|e| format!("reading {}: {e}", path.display()))
}

/// A path as given, or relative to the repository root.
fn resolve(path: &str) -> PathBuf {
    let p = PathBuf::from(path);
    if p.is_absolute() || p.exists() {
        p
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
    }
}

/// Serialises `f32` tensors and string metadata to safetensors.
fn write_safetensors(
    tensors: &[(&str, Vec<usize>, &[f32])],
    metadata: &[(&str, String)],
) -> Result<Vec<u8>, Error> {
    let mut header = serde_json::Map::new();
    header.insert(
        "__metadata__".into(),
        metadata
            .iter()
            .map(|(k, v)| ((*k).to_string(), serde_json::Value::String(v.clone())))
            .collect::<serde_json::Map<_, _>>()
            .into(),
    );
    let mut offset = 0usize;
    for (name, dims, data) in tensors {
        if dims.iter().product::<usize>() != data.len() {
            return Err(format!("tensor {name}: shape {dims:?} but {} values", data.len()).into());
        }
        let end = offset + 4 * data.len();
        header.insert(
            (*name).to_string(),
            serde_json::json!({ "dtype": "F32", "shape": dims, "data_offsets": [offset, end] }),
        );
        offset = end;
    }
    let mut header = serde_json::to_string(&header)?;
    while (header.len() + 8) % 8 != 0 {
        header.push(' ');
    }
    let mut out = Vec::with_capacity(8 + header.len() + offset);
    out.extend_from_slice(&(header.len() as u64).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for (_, _, data) in tensors {
        for v in *data {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    Ok(out)
}

/// Command-line options of both modes.
struct Options {
    weights: String,
    trial_file: String,
    trial: usize,
    steps: Option<usize>,
    out: Option<PathBuf>,
}

fn parse_options(args: &[String]) -> Result<Options, Error> {
    let mut o = Options {
        weights: DEFAULT_WEIGHTS.into(),
        trial_file: DEFAULT_TRIAL.into(),
        trial: 0,
        steps: None,
        out: None,
    };
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        let mut value = || {
            it.next()
                .cloned()
                .ok_or_else(|| format!("{flag} needs a value\n{USAGE}"))
        };
        match flag.as_str() {
            "--weights" => o.weights = value()?,
            "--trial-file" => o.trial_file = value()?,
            "--trial" => {
                let v = value()?;
                o.trial = v.parse().map_err(|e| format!("--trial {v}: {e}"))?;
            }
            "--steps" => {
                let v = value()?;
                o.steps = Some(v.parse().map_err(|e| format!("--steps {v}: {e}"))?);
            }
            "--out" => o.out = Some(PathBuf::from(value()?)),
            other => return Err(format!("unknown argument {other:?}\n{USAGE}").into()),
        }
    }
    Ok(o)
}

/// Runs and writes the closed-loop trial.
fn record(o: &Options) -> Result<(), Error> {
    let out = o
        .out
        .as_ref()
        .ok_or(format!("record needs --out\n{USAGE}"))?;
    let weights_path = resolve(&o.weights);
    let weights = read(&weights_path)?;
    let mut scenario = Scenario::preset(PRESET)?;
    if let Some(steps) = o.steps {
        scenario.steps = steps;
    }
    if o.trial >= scenario.trials {
        return Err(format!(
            "--trial {}: the preset has trials 0..{}",
            o.trial, scenario.trials
        )
        .into());
    }
    scenario.validate()?;
    let models = Models::with_lstm_file(&weights_path)?;
    let method: Method = "lstm".parse()?;
    let mut steps: Vec<StepRecord> = Vec::with_capacity(scenario.steps);
    let summary = method.run_trial(&scenario, &models, o.trial, &mut steps)?;
    let observations: Vec<f32> = steps
        .iter()
        .flat_map(|s| {
            let o = &s.observation;
            [
                o.bearing.x,
                o.bearing.y,
                o.agent_velocity.x,
                o.agent_velocity.y,
                o.agent_position.x,
                o.agent_position.y,
            ]
        })
        .collect();
    let estimates: Vec<f32> = steps
        .iter()
        .flat_map(|s| {
            let e = &s.estimate;
            [
                e.relative_position.x,
                e.relative_position.y,
                e.target_velocity.x,
                e.target_velocity.y,
            ]
        })
        .collect();
    let held = scenario.initial_estimate();
    let held = [held.x, held.y];
    let t = steps.len();
    let bytes = write_safetensors(
        &[
            ("observations", vec![t, 6], &observations),
            ("held_position", vec![2], &held),
            ("lstm_estimates", vec![t, 4], &estimates),
        ],
        &[
            ("scenario", PRESET.into()),
            ("seed", scenario.seed.to_string()),
            ("trial", o.trial.to_string()),
            ("steps", t.to_string()),
            ("method", "lstm".into()),
            ("weights", o.weights.clone()),
            ("weights_fnv1a", fnv1a(&weights)),
            ("control_error_m", format!("{:?}", summary.control.whole)),
            (
                "estimation_error_m",
                format!("{:?}", summary.estimation.whole),
            ),
        ],
    )?;
    // Whole or nothing: a temporary file beside the target, then a rename.
    let tmp = out.with_extension("safetensors.partial");
    std::fs::write(&tmp, &bytes).map_err(|e| format!("writing {}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, out).map_err(|e| format!("writing {}: {e}", out.display()))?;
    eprintln!(
        "recorded {PRESET} trial {} (seed {}), {t} steps, method lstm with {}: control {:.3} m, estimation {:.3} m -> {}",
        o.trial,
        scenario.seed,
        o.weights,
        summary.control.whole,
        summary.estimation.whole,
        out.display()
    );
    Ok(())
}

/// Prints the host's lines for a recorded trial.
fn replay(o: &Options) -> Result<(), Error> {
    let trial_path = resolve(&o.trial_file);
    let weights_path = resolve(&o.weights);
    let weights = read(&weights_path)?;
    let trial_bytes = read(&trial_path)?;
    let trial = SafeTensors::parse(&trial_bytes)?;
    let shown = trial_path.display();
    let (observations, dims) = trial.read_f32_vec("observations")?;
    let (held, _) = trial.read_f32_vec("held_position")?;
    let (recorded, rec_dims) = trial.read_f32_vec("lstm_estimates")?;
    if dims.len() != 2 || dims[1] != 6 || held.len() != 2 || rec_dims != [dims[0], 4] {
        return Err(format!(
            "{shown}: expected observations [T, 6], held_position [2], lstm_estimates [T, 4]"
        )
        .into());
    }
    let fingerprint = fnv1a(&weights);
    match trial.metadata("weights_fnv1a")? {
        Some(f) if f == fingerprint => {}
        found => {
            return Err(format!(
                "{shown} was recorded with other weights (fingerprint {found:?}, {} has {fingerprint}): record it again with `firmware_golden record --weights {}`",
                o.weights, o.weights
            )
            .into());
        }
    }
    let loaded = LoadedModel::from_safetensors(&weights)?;
    let config = loaded.config;
    let flops = loaded.model.flops_per_window(config.horizon);
    let held = Vec2::new(held[0], held[1]);
    let buffer =
        vec![
            0.0f32;
            WindowedLstm::<Vec<f32>, Vec<f32>>::buffer_len(config.hidden_size, config.horizon)
        ];
    let mut lstm = WindowedLstm::new(loaded.model, config, buffer, held)?;
    let mut sui = Sui::new(12.0, 6.0, 0.02, held)?;
    let mut deghat = Deghat::new(12.0, 0.02, held)?;
    let filter = FilterConfig::new(0.02, held);
    let mut ekf = Ekf::new(filter)?;
    let mut ukf = Ukf::new(filter, UnscentedParams::default())?;
    let mut mp_ekf = MpEkf::new(filter)?;
    let mut plkf = Plkf::plain(filter)?;
    let mut bc_plkf = Plkf::bias_compensated(filter)?;
    let mut imm = Imm::new(filter, ImmParams::default())?;
    let pf_config = FilterConfig {
        innovation_gate: FilterConfig::PARTICLE_INNOVATION_GATE,
        ..filter
    };
    let mut pf = Box::new(ParticleFilter::<PARTICLES>::new(
        pf_config,
        ParticleParams::default(),
    )?);
    let mut nh_ekf = NonholonomicEkf::new(NonholonomicParams::new(0.02, held))?;
    let mut exact_orbit = ExactOrbitController::new(Gains::PAPER, 0.02)?;

    println!(
        "# firmware_golden (host): LSTM H={} l={} ({}), Sui, Deghat, the filters and exact-orbit on {} observations of {} trial {} (closed loop, seed {})",
        config.hidden_size,
        config.horizon,
        o.weights,
        dims[0],
        trial.metadata("scenario")?.unwrap_or("?"),
        trial.metadata("trial")?.unwrap_or("?"),
        trial.metadata("seed")?.unwrap_or("?"),
    );
    println!("# lstm_flops_per_update {flops}");
    println!("# step{COLUMNS}");
    for (step, (o, l)) in observations
        .chunks_exact(6)
        .zip(recorded.chunks_exact(4))
        .enumerate()
    {
        let obs = Observation {
            bearing: Vec2::new(o[0], o[1]),
            agent_velocity: Vec2::new(o[2], o[3]),
            agent_position: Vec2::new(o[4], o[5]),
        };
        // The closed loop's estimate must be what the estimator gives on
        // the recorded observations alone (same bits).
        let fresh = four(&lstm.update(&obs));
        if fresh.map(f32::to_bits) != [l[0], l[1], l[2], l[3]].map(f32::to_bits) {
            return Err(format!(
                "{shown} step {step}: the recorded closed-loop estimate {l:?} differs from a replay of its observations {fresh:?}"
            )
            .into());
        }
        let s = four(&sui.update(&obs));
        let d = four(&deghat.update(&obs));
        let nh = nh_ekf.update(&obs);
        let command = exact_orbit.control(&ControlInput {
            step: step as u32,
            bearing: obs.bearing,
            estimate: nh,
        });
        let mut line = format!("{step}");
        let filters = [
            ekf.update(&obs),
            ukf.update(&obs),
            mp_ekf.update(&obs),
            plkf.update(&obs),
            bc_plkf.update(&obs),
            imm.update(&obs),
            pf.update(&obs),
            nh,
        ];
        let values = l
            .iter()
            .chain(&s)
            .chain(&d[..2])
            .copied()
            .chain(filters.iter().flat_map(four))
            .chain([command.x, command.y]);
        for v in values {
            line.push_str(&format!(" {v:?}"));
        }
        println!("{line}");
    }
    Ok(())
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("record") => parse_options(&args[1..]).and_then(|o| record(&o)),
        Some("replay") => parse_options(&args[1..]).and_then(|o| replay(&o)),
        Some("-h" | "--help") => {
            println!("{USAGE}");
            Ok(())
        }
        _ => parse_options(&args).and_then(|o| replay(&o)),
    };
    if let Err(e) = result {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
