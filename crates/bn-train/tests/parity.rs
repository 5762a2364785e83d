//! Parity of the Burn model with `bn_estimators::lstm` (export → nalgebra
//! forward), with the project's weights format (round trip) and with
//! PyTorch (the committed fixtures of `crates/bn-estimators/tests/data`).

#![allow(clippy::unwrap_used)] // tests may unwrap

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use bn_estimators::lstm::{Frame, LoadedModel, ModelConfig, Normalization, SafeTensors};
use bn_train::burn::module::Module;
use bn_train::burn::tensor::{Device, Tensor, TensorData};
use bn_train::{
    ExportError, LstmConfig, LstmEstimator, default_device, from_loaded_model, to_loaded_model,
};

/// Required agreement with `bn_estimators` and with torch.
const TOLERANCE: f32 = 1e-5;
/// Required agreement of a model with itself after a file round trip.
const ROUND_TRIP_TOLERANCE: f32 = 1e-6;

/// Burn's RNG is global to the backend: serialise seeding + init across the
/// test threads so that every seeded model is reproducible.
static SEEDED: Mutex<()> = Mutex::new(());

fn seeded_model(config: LstmConfig, seed: u64, device: &Device) -> LstmEstimator {
    let _guard = SEEDED.lock().unwrap_or_else(|e| e.into_inner());
    device.seed(seed);
    config.init(device)
}

/// SplitMix64 in `[-1, 1)`: test inputs independent of Burn's RNG.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }
}

/// `n` windows of `l` steps: unit bearings and agent velocities in
/// `[-1.5, 1.5]`; the last window is scaled by 50 to saturate the gates.
fn windows(n: usize, l: usize, seed: u64) -> Vec<Vec<[f32; 4]>> {
    let mut rng = Rng(seed);
    let mut out: Vec<Vec<[f32; 4]>> = (0..n)
        .map(|_| {
            (0..l)
                .map(|_| {
                    let a = rng.next() * core::f32::consts::PI;
                    [a.cos(), a.sin(), 1.5 * rng.next(), 1.5 * rng.next()]
                })
                .collect()
        })
        .collect();
    let last = out.last_mut().unwrap();
    for step in last.iter_mut() {
        for v in step.iter_mut() {
            *v *= 50.0;
        }
    }
    out
}

fn to_tensor(windows: &[Vec<[f32; 4]>], device: &Device) -> Tensor<3> {
    let l = windows[0].len();
    let flat: Vec<f32> = windows.iter().flatten().flatten().copied().collect();
    Tensor::from_data(TensorData::new(flat, [windows.len(), l, 4]), device)
}

fn burn_forward(model: &LstmEstimator, windows: &[Vec<[f32; 4]>], device: &Device) -> Vec<f32> {
    model
        .forward(to_tensor(windows, device))
        .try_into_vec_as::<f32>()
        .unwrap()
}

fn config(hidden_size: usize, horizon: usize) -> ModelConfig {
    ModelConfig {
        hidden_size,
        horizon,
        frame: Frame::LatestBearing,
        normalization: Normalization::for_gains(60.0, 10.0),
        k_t: 60.0,
        k_r: 10.0,
        d_star: 10.0,
        dt: 0.02,
        partial_windows: bn_estimators::lstm::PartialWindows::Hold,
    }
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn burn_forward_matches_bn_estimators() {
    let device = default_device();
    for (h, l, seed) in [(16, 30, 1), (16, 60, 2), (64, 60, 3)] {
        let model = seeded_model(
            LstmConfig {
                hidden_size: h,
                horizon: l,
            },
            seed,
            &device,
        );
        let loaded = to_loaded_model(&model, config(h, l)).unwrap();
        let windows = windows(6, l, 100 + seed);
        let got = burn_forward(&model, &windows, &device);
        let mut scratch = vec![0.0; loaded.model.scratch_len()];
        let want: Vec<f32> = windows
            .iter()
            .flat_map(|w| loaded.model.forward(w, &mut scratch).unwrap())
            .collect();
        let worst = max_abs_diff(&got, &want);
        eprintln!("H = {h}, l = {l}: worst |Δ| Burn vs bn_estimators = {worst:e}");
        assert!(
            worst <= TOLERANCE,
            "H = {h}, l = {l}: worst |Δ| = {worst:e}"
        );
        assert!(got.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn seeded_init_is_reproducible_and_pytorch_like() {
    let device = default_device();
    let c = LstmConfig::default();
    assert_eq!((c.hidden_size, c.horizon), (64, 60));
    let a = to_loaded_model(&seeded_model(c, 7, &device), config(64, 60)).unwrap();
    let b = to_loaded_model(&seeded_model(c, 7, &device), config(64, 60)).unwrap();
    let other = to_loaded_model(&seeded_model(c, 8, &device), config(64, 60)).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, other);
    // PyTorch's init: U(−1/√H, 1/√H) everywhere.
    let k = 1.0 / 8.0;
    for t in a.model.tensors() {
        assert!(t.iter().all(|v| v.abs() <= k), "{t:?}");
        assert!(t.iter().any(|v| v.abs() > 0.5 * k));
    }
}

#[test]
fn safetensors_round_trip_preserves_the_forward() {
    let device = default_device();
    for h in [16, 64] {
        let l = 60;
        let model = seeded_model(
            LstmConfig {
                hidden_size: h,
                horizon: l,
            },
            10 + h as u64,
            &device,
        );
        let mut loaded = to_loaded_model(&model, config(h, l)).unwrap();
        loaded.training_config = "{\"note\": \"bn-train round trip\"}".into();
        let bytes = loaded.to_safetensors().unwrap();
        let back = LoadedModel::from_safetensors(&bytes).unwrap();
        assert_eq!(back, loaded);
        let resumed = from_loaded_model(&back, &device);
        assert_eq!(resumed.config(), model.config());
        assert_eq!(resumed.num_params(), model.num_params());
        assert_eq!(model.num_params(), 4 * h * (4 + h) + 8 * h + 4 * h + 4);
        let windows = windows(5, l, 200 + h as u64);
        let before = burn_forward(&model, &windows, &device);
        let after = burn_forward(&resumed, &windows, &device);
        let worst = max_abs_diff(&before, &after);
        assert!(worst <= ROUND_TRIP_TOLERANCE, "H = {h}: {worst:e}");
        // Import → export is exact.
        let again = to_loaded_model(&resumed, back.config).unwrap();
        assert_eq!(again.model, loaded.model);
    }
}

#[test]
fn export_rejects_a_mismatched_config() {
    let device = default_device();
    let model = seeded_model(
        LstmConfig {
            hidden_size: 8,
            horizon: 10,
        },
        0,
        &device,
    );
    let err = to_loaded_model(&model, config(16, 10)).unwrap_err();
    assert!(
        matches!(
            err,
            ExportError::ConfigMismatch {
                field: "hidden_size",
                model: 8,
                config: 16
            }
        ),
        "{err}"
    );
    let err = to_loaded_model(&model, config(8, 60)).unwrap_err();
    assert!(
        matches!(
            err,
            ExportError::ConfigMismatch {
                field: "horizon",
                ..
            }
        ),
        "{err}"
    );
    let mut bad = config(8, 10);
    bad.dt = 0.0;
    let err = to_loaded_model(&model, bad).unwrap_err();
    assert!(matches!(err, ExportError::Weights(_)), "{err}");
    assert!(err.to_string().contains("dt"), "{err}");
}

fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../bn-estimators/tests/data")
}

#[test]
fn burn_forward_matches_torch_fixtures() {
    let device = default_device();
    for stem in ["lstm_h64_l60", "lstm_h16_l30"] {
        let dir = fixture_dir();
        let model_bytes = std::fs::read(dir.join(format!("{stem}.safetensors"))).unwrap();
        let loaded = LoadedModel::from_safetensors(&model_bytes).unwrap();
        let case_bytes = std::fs::read(dir.join(format!("{stem}_cases.safetensors"))).unwrap();
        let cases = SafeTensors::parse(&case_bytes).unwrap();
        let (windows, dims) = cases.read_f32_vec("windows").unwrap();
        let (want, out_dims) = cases.read_f32_vec("outputs").unwrap();
        let (n, l) = (dims[0], dims[1]);
        assert_eq!((dims[2], out_dims.as_slice()), (4, [n, 4].as_slice()));
        assert_eq!(l, loaded.config.horizon);
        let model = from_loaded_model(&loaded, &device);
        assert_eq!(model.hidden_size(), loaded.config.hidden_size);
        let got = model
            .forward(Tensor::from_data(
                TensorData::new(windows, [n, l, 4]),
                &device,
            ))
            .try_into_vec_as::<f32>()
            .unwrap();
        let worst = max_abs_diff(&got, &want);
        eprintln!("{stem}: {n} windows, worst |Δ| Burn vs torch = {worst:e}");
        assert!(worst <= TOLERANCE, "{stem}: worst |Δ| = {worst:e}");
        // Export gives back the file's tensors exactly.
        let again = to_loaded_model(&model, loaded.config).unwrap();
        assert_eq!(again.model, loaded.model);
    }
}

#[test]
fn module_paths_are_pytorch_names() {
    use bn_estimators::lstm::names;
    use bn_train::burn::module::{ModuleVisitor, Param};

    struct Paths {
        stack: Vec<String>,
        found: Vec<(String, Vec<usize>)>,
    }
    impl ModuleVisitor for Paths {
        fn enter_module(&mut self, name: &str, _container_type: &str) {
            self.stack.push(name.to_string());
        }
        fn exit_module(&mut self, _name: &str, _container_type: &str) {
            self.stack.pop();
        }
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            self.found
                .push((self.stack.join("."), param.val().dims().to_vec()));
        }
    }
    let device = default_device();
    let model = seeded_model(
        LstmConfig {
            hidden_size: 16,
            horizon: 30,
        },
        0,
        &device,
    );
    let mut paths = Paths {
        stack: Vec::new(),
        found: Vec::new(),
    };
    model.visit(&mut paths);
    let want = [
        (names::WEIGHT_IH, vec![64, 4]),
        (names::WEIGHT_HH, vec![64, 16]),
        (names::BIAS_IH, vec![64]),
        (names::BIAS_HH, vec![64]),
        (names::HEAD_WEIGHT, vec![4, 16]),
        (names::HEAD_BIAS, vec![4]),
    ];
    let want: Vec<(String, Vec<usize>)> =
        want.into_iter().map(|(n, d)| (n.to_string(), d)).collect();
    assert_eq!(paths.found, want);
}

/// Autodiff reaches every parameter, and its gradient matches a central
/// finite difference of the exported (nalgebra) forward pass.
#[test]
fn gradients_match_finite_differences() {
    let device = default_device().autodiff();
    let (h, l) = (4, 6);
    let model = seeded_model(
        LstmConfig {
            hidden_size: h,
            horizon: l,
        },
        42,
        &device,
    );
    let windows = windows(3, l, 7);
    let loss = model.forward(to_tensor(&windows, &device)).sum();
    let grads = loss.backward();
    let grad = |p: Tensor<2>| p.grad(&grads).unwrap().try_into_vec_as::<f32>().unwrap();
    let g_hh = grad(model.lstm.weight_hh_l0.val());
    let g_head = grad(model.head.weight.val());
    for p in [
        model.lstm.weight_ih_l0.val().grad(&grads).is_some(),
        model.lstm.bias_ih_l0.val().grad(&grads).is_some(),
        model.lstm.bias_hh_l0.val().grad(&grads).is_some(),
        model.head.bias.val().grad(&grads).is_some(),
    ] {
        assert!(p);
    }

    // f64 finite differences on the exported weights, in PyTorch layout.
    let loaded = to_loaded_model(&model, config(h, l)).unwrap();
    let (w_ih, w_hh) = loaded.model.gate_weights_pytorch();
    let [_, _, b_ih, b_hh, head_w, head_b] = loaded.model.tensors().map(<[f32]>::to_vec);
    let total = |w_hh: &[f32], head_w: &[f32]| -> f64 {
        let m = bn_estimators::lstm::LstmModel::from_pytorch(
            h,
            &w_ih,
            w_hh,
            b_ih.clone(),
            b_hh.clone(),
            head_w.to_vec(),
            head_b.clone(),
        )
        .unwrap();
        let mut scratch = vec![0.0; m.scratch_len()];
        windows
            .iter()
            .flat_map(|w| m.forward(w, &mut scratch).unwrap())
            .map(f64::from)
            .sum()
    };
    let eps = 1e-2f32;
    let mut worst = 0.0f64;
    for idx in [0, 5, 17, 4 * h * h - 1] {
        let (mut plus, mut minus) = (w_hh.clone(), w_hh.clone());
        plus[idx] += eps;
        minus[idx] -= eps;
        let fd = (total(&plus, &head_w) - total(&minus, &head_w)) / (2.0 * f64::from(eps));
        worst = worst.max((fd - f64::from(g_hh[idx])).abs());
    }
    for idx in [0, 3, 4 * h - 1] {
        let (mut plus, mut minus) = (head_w.clone(), head_w.clone());
        plus[idx] += eps;
        minus[idx] -= eps;
        let fd = (total(&w_hh, &plus) - total(&w_hh, &minus)) / (2.0 * f64::from(eps));
        worst = worst.max((fd - f64::from(g_head[idx])).abs());
    }
    eprintln!("worst |grad − finite difference| = {worst:e}");
    assert!(worst <= 2e-3, "worst |grad − fd| = {worst:e}");
}

#[test]
fn empty_window_gives_the_head_bias() {
    let device = default_device();
    let model = seeded_model(
        LstmConfig {
            hidden_size: 8,
            horizon: 4,
        },
        3,
        &device,
    );
    let out = model
        .forward(Tensor::<3>::zeros([2, 0, 4], &device))
        .try_into_vec_as::<f32>()
        .unwrap();
    let bias = model.head.bias.val().try_into_vec_as::<f32>().unwrap();
    assert_eq!(out, [bias.clone(), bias].concat());
}

/// A checkpoint in the project's format resumes on an autodiff device: Adam
/// steps lower a regression loss, and the trained model exports again.
#[test]
fn imported_checkpoint_trains_with_adam_and_exports() {
    use bn_train::burn::optim::{AdamConfig, GradientsParams};

    let (h, l) = (8, 10);
    let start = seeded_model(
        LstmConfig {
            hidden_size: h,
            horizon: l,
        },
        5,
        &default_device(),
    );
    let checkpoint = to_loaded_model(&start, config(h, l)).unwrap();
    let bytes = checkpoint.to_safetensors().unwrap();
    let device = default_device().autodiff();
    let mut model = from_loaded_model(&LoadedModel::from_safetensors(&bytes).unwrap(), &device);
    let inputs = to_tensor(&windows(16, l, 11)[..15], &device);
    let targets = Tensor::<2>::from_data(
        TensorData::new(
            (0..60).map(|i| (i % 7) as f32 / 7.0 - 0.4).collect(),
            [15, 4],
        ),
        &device,
    );
    let mut optim = AdamConfig::new().init();
    let mut losses = Vec::new();
    for _ in 0..30 {
        let loss = (model.forward(inputs.clone()) - targets.clone())
            .powi_scalar(2)
            .mean();
        losses.push(loss.clone().try_into_vec_as::<f32>().unwrap()[0]);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(1e-2, model, grads);
    }
    eprintln!("Adam: loss {} → {}", losses[0], losses[losses.len() - 1]);
    assert!(losses[losses.len() - 1] < 0.8 * losses[0], "{losses:?}");
    let trained = to_loaded_model(&model, checkpoint.config).unwrap();
    assert_ne!(trained.model, checkpoint.model);
    let again = LoadedModel::from_safetensors(&trained.to_safetensors().unwrap()).unwrap();
    assert_eq!(again, trained);
}
