//! Parity of the nalgebra LSTM with `torch.nn.LSTM` + `nn.Linear`, on
//! fixtures made by `weights/parity/make_fixtures.py` (committed, so no torch
//! is needed here). Set `BN_PARITY_DIR` to check extra fixtures (e.g. H = 512).

#![allow(clippy::unwrap_used)] // tests may unwrap

use std::path::{Path, PathBuf};

use bn_estimators::lstm::batch::forward_batch;
use bn_estimators::lstm::{LoadedModel, SafeTensors, WindowedLstm};
use bn_estimators::math::Vec2;
use bn_estimators::{Estimator, Observation};

const TOLERANCE: f32 = 1e-5;

fn fixtures() -> Vec<PathBuf> {
    let mut dirs = vec![Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")];
    if let Ok(extra) = std::env::var("BN_PARITY_DIR") {
        dirs.push(PathBuf::from(extra));
    }
    let mut models = Vec::new();
    for dir in dirs {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if name.starts_with("lstm_h")
                && name.ends_with(".safetensors")
                && !name.ends_with("_cases.safetensors")
            {
                models.push(path);
            }
        }
    }
    models.sort();
    assert!(
        models.len() >= 2,
        "expected the H = 16 and H = 64 fixtures, found {models:?}"
    );
    models
}

fn cases_path(model: &Path) -> PathBuf {
    let stem = model.file_stem().unwrap().to_string_lossy();
    model.with_file_name(format!("{stem}_cases.safetensors"))
}

#[test]
fn raw_forward_matches_torch() {
    for path in fixtures() {
        let loaded = LoadedModel::from_safetensors(&std::fs::read(&path).unwrap()).unwrap();
        let bytes = std::fs::read(cases_path(&path)).unwrap();
        let cases = SafeTensors::parse(&bytes).unwrap();
        let (windows, dims) = cases.read_f32_vec("windows").unwrap();
        let (outputs, _) = cases.read_f32_vec("outputs").unwrap();
        let (n, l) = (dims[0], dims[1]);
        assert_eq!(l, loaded.config.horizon);
        let windows: Vec<[f32; 4]> = windows
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect();
        let mut scratch = vec![0.0; loaded.model.scratch_len()];
        let batched = forward_batch(&loaded.model, &windows, l).unwrap();
        let mut worst = 0.0f32;
        for i in 0..n {
            let got = loaded
                .model
                .forward(&windows[i * l..(i + 1) * l], &mut scratch)
                .unwrap();
            for k in 0..4 {
                let want = outputs[i * 4 + k];
                worst = worst
                    .max((got[k] - want).abs())
                    .max((batched[i][k] - want).abs());
            }
        }
        assert!(
            worst <= TOLERANCE,
            "{}: worst |Δ| = {worst:e}",
            path.display()
        );
        eprintln!("{}: worst |Δ| vs torch = {worst:e}", path.display());
    }
}

#[test]
fn windowed_estimator_matches_the_torch_pipeline() {
    for path in fixtures() {
        let loaded = LoadedModel::from_safetensors(&std::fs::read(&path).unwrap()).unwrap();
        let bytes = std::fs::read(cases_path(&path)).unwrap();
        let cases = SafeTensors::parse(&bytes).unwrap();
        let (obs, dims) = cases.read_f32_vec("observations").unwrap();
        let (want, _) = cases.read_f32_vec("estimates").unwrap();
        let (held, _) = cases.read_f32_vec("held_position").unwrap();
        let buffer = vec![
            0.0;
            WindowedLstm::<Vec<f32>, Vec<f32>>::buffer_len(
                loaded.config.hidden_size,
                loaded.config.horizon
            )
        ];
        let mut est = WindowedLstm::new(
            loaded.model.clone(),
            loaded.config,
            buffer,
            Vec2::new(held[0], held[1]),
        )
        .unwrap();
        let mut worst = 0.0f32;
        for k in 0..dims[0] {
            let o = &obs[k * 6..k * 6 + 6];
            let e = est.update(&Observation {
                bearing: Vec2::new(o[0], o[1]),
                agent_velocity: Vec2::new(o[2], o[3]),
                agent_position: Vec2::new(o[4], o[5]),
            });
            let got = [
                e.relative_position.x,
                e.relative_position.y,
                e.target_velocity.x,
                e.target_velocity.y,
            ];
            assert_eq!(est.is_ready(), k + 1 >= loaded.config.horizon);
            for j in 0..4 {
                // outputs are scaled by 10 (output_scale): compare relative to that scale
                worst = worst.max((got[j] - want[k * 4 + j]).abs() / 10.0);
            }
        }
        assert!(
            worst <= TOLERANCE,
            "{}: worst scaled |Δ| = {worst:e}",
            path.display()
        );
    }
}

#[test]
fn metadata_is_read() {
    let path = fixtures()
        .into_iter()
        .find(|p| p.to_string_lossy().contains("h64"))
        .unwrap();
    let loaded = LoadedModel::from_safetensors(&std::fs::read(&path).unwrap()).unwrap();
    let c = loaded.config;
    assert_eq!((c.hidden_size, c.horizon), (64, 60));
    assert_eq!(c.frame, bn_estimators::lstm::Frame::LatestBearing);
    assert_eq!(c.normalization.input_scale, [1.0, 1.0, 60.0, 60.0]);
    assert_eq!((c.k_t, c.k_r, c.d_star, c.dt), (60.0, 10.0, 10.0, 0.02));
    assert!(
        loaded
            .training_config
            .contains(r#""note": "parity \"quoted\"""#),
        "{}",
        loaded.training_config
    );
    // Our writer round-trips the file exactly (tensors, metadata).
    let again = LoadedModel::from_safetensors(&loaded.to_safetensors().unwrap()).unwrap();
    assert_eq!(again, loaded);
}
