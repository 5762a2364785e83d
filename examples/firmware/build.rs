//! Compiles an LSTM model and a recorded closed-loop trial into the firmware.
//!
//! Reads, with the std build of `bn-estimators`:
//! - the model, in the project's weights format: `BN_FIRMWARE_WEIGHTS`,
//!   default `weights/lstm-h64.safetensors` (the shipped model);
//! - the trial, as `cargo run --release --example firmware_golden -- record`
//!   writes it: `BN_FIRMWARE_TRIAL`, default
//!   `examples/firmware/data/golden-trial.safetensors` (trial 0 of the Table I
//!   scenario, recorded with the shipped model in the loop). Its
//!   `observations` `[T, 6]` (`φ_x, φ_y, v_Ax, v_Ay, p_Ax, p_Ay`) and
//!   `held_position` `[2]` are used;
//! - `BN_FIRMWARE_STEPS` (optional): keep only the first N observations
//!   (`run.sh` uses a short run for the instruction-mix trace).
//!
//! Relative paths are taken from the repository root. A trial recorded with
//! other weights than the embedded ones still builds (with a warning), but
//! its LSTM estimates are then not the closed loop's.
//!
//! Writes `$OUT_DIR/model.rs`: the six tensors as `static` `f32` arrays
//! in PyTorch layout (as `LstmModel::tensors` returns them), the
//! `ModelConfig` fields as consts and the observations. Floats are written
//! with `{:?}`, the shortest text that reads back as the same `f32`.

use core::error::Error;
use core::fmt::Write as _;
use std::path::{Path, PathBuf};

use bn_estimators::lstm::{Frame, LoadedModel, PartialWindows, SafeTensors};

/// The embedded model unless `BN_FIRMWARE_WEIGHTS` says otherwise.
const DEFAULT_WEIGHTS: &str = "weights/lstm-h64.safetensors";
/// The replayed trial unless `BN_FIRMWARE_TRIAL` says otherwise.
const DEFAULT_TRIAL: &str = "examples/firmware/data/golden-trial.safetensors";

/// 64-bit FNV-1a (the fingerprint `firmware_golden record` stores).
fn fnv1a(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The path in environment variable `var`, or `default`; relative paths
/// from the repository root.
fn input(var: &str, default: &str, root: &Path) -> (String, PathBuf) {
    println!("cargo:rerun-if-env-changed={var}");
    let given = std::env::var(var).unwrap_or_else(|_| default.to_string());
    let path = PathBuf::from(&given);
    let path = if path.is_absolute() {
        path
    } else {
        root.join(path)
    };
    (given, path)
}

fn floats(values: &[f32]) -> Result<String, core::fmt::Error> {
    let mut s = String::with_capacity(values.len() * 14);
    for (i, v) in values.iter().enumerate() {
        if i % 8 == 0 {
            s.push_str("\n    ");
        } else {
            s.push(' ');
        }
        write!(s, "{v:?},")?;
    }
    s.push('\n');
    Ok(s)
}

fn quad(q: &[f32; 4]) -> String {
    format!("[{:?}, {:?}, {:?}, {:?}]", q[0], q[1], q[2], q[3])
}

fn main() -> Result<(), Box<dyn Error>> {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR")?);
    let root = manifest.join("../..");
    let (model_name, model_path) = input("BN_FIRMWARE_WEIGHTS", DEFAULT_WEIGHTS, &root);
    let (trial_name, cases_path) = input("BN_FIRMWARE_TRIAL", DEFAULT_TRIAL, &root);
    println!("cargo:rerun-if-env-changed=BN_FIRMWARE_STEPS");
    let keep_steps = match std::env::var("BN_FIRMWARE_STEPS") {
        Ok(v) => Some(
            v.parse::<usize>()
                .map_err(|e| format!("BN_FIRMWARE_STEPS={v}: {e}"))?,
        ),
        Err(_) => None,
    };
    for p in [&model_path, &cases_path] {
        println!("cargo:rerun-if-changed={}", p.display());
    }
    println!("cargo:rerun-if-changed=build.rs");

    let read = |p: &Path| std::fs::read(p).map_err(|e| format!("reading {}: {e}", p.display()));
    let model_bytes = read(&model_path)?;
    let loaded = LoadedModel::from_safetensors(&model_bytes)
        .map_err(|e| format!("{}: {e}", model_path.display()))?;
    let cases_bytes = read(&cases_path)?;
    let cases =
        SafeTensors::parse(&cases_bytes).map_err(|e| format!("{}: {e}", cases_path.display()))?;
    let (mut observations, obs_dims) = cases.read_f32_vec("observations")?;
    let (held, held_dims) = cases.read_f32_vec("held_position")?;
    if obs_dims.len() != 2 || obs_dims[1] != 6 {
        return Err(format!("observations: expected [T, 6], found {obs_dims:?}").into());
    }
    if held_dims != [2] {
        return Err(format!("held_position: expected [2], found {held_dims:?}").into());
    }
    if let Some(n) = keep_steps {
        observations.truncate(6 * n);
    }
    if observations.is_empty() {
        return Err(format!("{}: no observations", cases_path.display()).into());
    }
    let fingerprint = fnv1a(&model_bytes);
    if cases.metadata("weights_fnv1a")? != Some(fingerprint.as_str()) {
        println!(
            "cargo:warning={trial_name} was not recorded with {model_name}: the firmware's LSTM estimates are not that trial's closed loop (record one with `cargo run --release --example firmware_golden -- record --weights {model_name} --out ...` and pass it in BN_FIRMWARE_TRIAL)"
        );
    }

    let c = &loaded.config;
    let n = &c.normalization;
    let frame = match c.frame {
        Frame::World => "Frame::World",
        Frame::LatestBearing => "Frame::LatestBearing",
    };
    let partial_windows = match c.partial_windows {
        PartialWindows::Hold => "PartialWindows::Hold",
        PartialWindows::ZeroPad => "PartialWindows::ZeroPad",
    };
    let mut out = String::new();
    writeln!(
        out,
        "// @generated by build.rs from {model_name} and {trial_name}; do not edit.\n"
    )?;
    writeln!(out, "/// The embedded weights file, as given.")?;
    writeln!(out, "pub const WEIGHTS_NAME: &str = {model_name:?};")?;
    writeln!(out, "/// The replayed trial file, as given.")?;
    writeln!(out, "pub const TRIAL_NAME: &str = {trial_name:?};")?;
    writeln!(out, "/// Hidden size `H`.")?;
    writeln!(out, "pub const HIDDEN_SIZE: usize = {};", c.hidden_size)?;
    writeln!(out, "/// Window length `l`.")?;
    writeln!(out, "pub const HORIZON: usize = {};", c.horizon)?;
    writeln!(out, "/// Input/output frame.")?;
    writeln!(out, "pub const FRAME: Frame = {frame};")?;
    writeln!(out, "/// What the model does while its window fills.")?;
    writeln!(
        out,
        "pub const PARTIAL_WINDOWS: PartialWindows = {partial_windows};"
    )?;
    for (name, q) in [
        ("INPUT_OFFSET", &n.input_offset),
        ("INPUT_SCALE", &n.input_scale),
        ("OUTPUT_OFFSET", &n.output_offset),
        ("OUTPUT_SCALE", &n.output_scale),
    ] {
        writeln!(out, "/// Normalisation: `{}`.", name.to_lowercase())?;
        writeln!(out, "pub const {name}: [f32; 4] = {};", quad(q))?;
    }
    for (name, v) in [
        ("K_T", c.k_t),
        ("K_R", c.k_r),
        ("D_STAR", c.d_star),
        ("DT", c.dt),
    ] {
        writeln!(out, "/// Trained for `{}`.", name.to_lowercase())?;
        writeln!(out, "pub const {name}: f32 = {v:?};")?;
    }
    writeln!(
        out,
        "/// The model's configuration, as the weights file's metadata says.\n\
         pub const CONFIG: ModelConfig = ModelConfig {{\n    \
         hidden_size: HIDDEN_SIZE,\n    horizon: HORIZON,\n    frame: FRAME,\n    \
         normalization: Normalization {{\n        input_offset: INPUT_OFFSET,\n        \
         input_scale: INPUT_SCALE,\n        output_offset: OUTPUT_OFFSET,\n        \
         output_scale: OUTPUT_SCALE,\n    }},\n    \
         k_t: K_T,\n    k_r: K_R,\n    d_star: D_STAR,\n    dt: DT,\n    \
         partial_windows: PARTIAL_WINDOWS,\n}};\n"
    )?;

    let names = [
        ("WEIGHT_IH", "`lstm.weight_ih_l0`, `[4H, 4]`"),
        ("WEIGHT_HH", "`lstm.weight_hh_l0`, `[4H, H]`"),
        ("BIAS_IH", "`lstm.bias_ih_l0`, `[4H]`"),
        ("BIAS_HH", "`lstm.bias_hh_l0`, `[4H]`"),
        ("HEAD_WEIGHT", "`head.weight`, `[4, H]`"),
        ("HEAD_BIAS", "`head.bias`, `[4]`"),
    ];
    for ((name, doc), data) in names.iter().zip(loaded.model.tensors()) {
        writeln!(out, "/// {doc}, row-major.")?;
        writeln!(
            out,
            "pub static {name}: [f32; {}] = [{}];",
            data.len(),
            floats(data)?
        )?;
    }

    let steps = observations.len() / 6;
    writeln!(
        out,
        "/// Observations per step: `[φ_x, φ_y, v_Ax, v_Ay, p_Ax, p_Ay]`."
    )?;
    writeln!(out, "pub static OBSERVATIONS: [[f32; 6]; {steps}] = [")?;
    for o in observations.chunks_exact(6) {
        writeln!(
            out,
            "    [{:?}, {:?}, {:?}, {:?}, {:?}, {:?}],",
            o[0], o[1], o[2], o[3], o[4], o[5]
        )?;
    }
    writeln!(out, "];")?;
    writeln!(out, "/// `p̂_T(0)`, held until the window is full.")?;
    writeln!(
        out,
        "pub const HELD_POSITION: [f32; 2] = [{:?}, {:?}];",
        held[0], held[1]
    )?;

    let dest = PathBuf::from(std::env::var("OUT_DIR")?).join("model.rs");
    std::fs::write(&dest, out)?;
    Ok(())
}
