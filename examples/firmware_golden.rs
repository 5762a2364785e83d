//! The host's side of the firmware check (`examples/firmware/run.sh`): runs
//! the windowed LSTM, Sui 2024 and Deghat 2014 over the same committed
//! fixtures as the Cortex-M4F firmware and prints the same lines,
//!
//! ```text
//! step lstm_dx lstm_dy lstm_vx lstm_vy sui_dx sui_dy sui_vx sui_vy deghat_dx deghat_dy
//! ```
//!
//! with every float in full precision (`{:?}`). Lines starting with `#` are
//! comments (the LSTM's FLOPs per update) that the comparison skips.
//!
//! `cargo run --release --example firmware_golden`

use std::path::Path;

use bearing_nav::estimators::filter::{Ekf, FilterConfig};
use bearing_nav::estimators::lstm::{LoadedModel, SafeTensors, WindowedLstm};
use bearing_nav::estimators::math::Vec2;
use bearing_nav::estimators::{Deghat, Estimator, Observation, Sui};

const MODEL: &str = "crates/bn-estimators/tests/data/lstm_h64_l60.safetensors";
const CASES: &str = "crates/bn-estimators/tests/data/lstm_h64_l60_cases.safetensors";

fn read_tensor(
    file: &SafeTensors<'_>,
    name: &'static str,
) -> Result<(Vec<f32>, Vec<usize>), Box<dyn core::error::Error>> {
    let dims = file.tensor(name)?.dims().to_vec();
    let mut out = vec![0.0; dims.iter().product()];
    file.read_f32_into(name, &dims, &mut out)?;
    Ok((out, dims))
}

fn read(path: &Path) -> Result<Vec<u8>, String> {
    std::fs::read(path).map_err(|e| format!("reading {}: {e}", path.display()))
}

fn main() -> Result<(), Box<dyn core::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let loaded = LoadedModel::from_safetensors(&read(&root.join(MODEL))?)?;
    let cases_bytes = read(&root.join(CASES))?;
    let cases = SafeTensors::parse(&cases_bytes)?;
    let (observations, dims) = read_tensor(&cases, "observations")?;
    let (held, _) = read_tensor(&cases, "held_position")?;
    if dims.len() != 2 || dims[1] != 6 || held.len() != 2 {
        return Err(format!("{CASES}: expected observations [T, 6] and held_position [2]").into());
    }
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
    let mut ekf = Ekf::new(FilterConfig::new(0.02, held))?;

    println!(
        "# firmware_golden (host): LSTM H={} l={}, Sui, Deghat, EKF on {} observations",
        config.hidden_size, config.horizon, dims[0]
    );
    println!("# lstm_flops_per_update {flops}");
    println!(
        "# step lstm_dx lstm_dy lstm_vx lstm_vy sui_dx sui_dy sui_vx sui_vy deghat_dx deghat_dy ekf_dx ekf_dy ekf_vx ekf_vy"
    );
    for (step, o) in observations.chunks_exact(6).enumerate() {
        let obs = Observation {
            bearing: Vec2::new(o[0], o[1]),
            agent_velocity: Vec2::new(o[2], o[3]),
            agent_position: Vec2::new(o[4], o[5]),
        };
        let l = lstm.update(&obs);
        let s = sui.update(&obs);
        let d = deghat.update(&obs);
        let k = ekf.update(&obs);
        println!(
            "{step} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
            l.relative_position.x,
            l.relative_position.y,
            l.target_velocity.x,
            l.target_velocity.y,
            s.relative_position.x,
            s.relative_position.y,
            s.target_velocity.x,
            s.target_velocity.y,
            d.relative_position.x,
            d.relative_position.y,
            k.relative_position.x,
            k.relative_position.y,
            k.target_velocity.x,
            k.target_velocity.y
        );
    }
    Ok(())
}
