//! Rough throughput of the Burn model on the `flex` CPU backend (batch 64,
//! l = 60, H = 64), beside `bn_estimators`' batched nalgebra forward.
//!
//! ```sh
//! cargo run -p bn-train --example forward_throughput
//! ```
//!
//! A timing printout, not a benchmark: no statistics, noisy machines.

#![allow(clippy::unwrap_used)] // example

use std::time::Instant;

use bn_estimators::lstm::batch::forward_batch;
use bn_estimators::lstm::{Frame, ModelConfig, Normalization};
use bn_train::burn::tensor::{Distribution, Tensor};
use bn_train::{LstmConfig, default_device, to_loaded_model};

fn main() {
    let (batch, l, h) = (64, 60, 64);
    let device = default_device();
    device.seed(0);
    let model = LstmConfig {
        hidden_size: h,
        horizon: l,
    }
    .init(&device);
    let inputs = Tensor::<3>::random([batch, l, 4], Distribution::Uniform(-1.0, 1.0), &device);

    let time = |label: &str, iters: usize, mut f: Box<dyn FnMut() + '_>| {
        f(); // warm up
        let start = Instant::now();
        for _ in 0..iters {
            f();
        }
        let per = start.elapsed().as_secs_f64() / iters as f64;
        println!(
            "{label}: {:.2} ms per batch of {batch}, {:.0} windows/s",
            per * 1e3,
            batch as f64 / per
        );
    };

    time(
        "burn flex forward",
        50,
        Box::new(|| {
            let out = model.forward(inputs.clone());
            let _ = out.try_into_vec_as::<f32>().unwrap();
        }),
    );

    let ad = default_device().autodiff();
    ad.seed(0);
    let ad_model = LstmConfig {
        hidden_size: h,
        horizon: l,
    }
    .init(&ad);
    let ad_inputs = inputs.clone().autodiff();
    time(
        "burn flex autodiff forward + backward",
        20,
        Box::new(|| {
            let loss = ad_model.forward(ad_inputs.clone()).powi_scalar(2).mean();
            let grads = loss.backward();
            let g = ad_model.lstm.weight_hh_l0.val().grad(&grads).unwrap();
            let _ = g.try_into_vec_as::<f32>().unwrap();
        }),
    );

    let config = ModelConfig {
        hidden_size: h,
        horizon: l,
        frame: Frame::LatestBearing,
        normalization: Normalization::IDENTITY,
        k_t: 60.0,
        k_r: 10.0,
        d_star: 10.0,
        dt: 0.02,
        partial_windows: bn_estimators::lstm::PartialWindows::Hold,
    };
    let loaded = to_loaded_model(&model, config).unwrap();
    let flat = inputs.try_into_vec_as::<f32>().unwrap();
    let windows: Vec<[f32; 4]> = flat
        .chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect();
    time(
        "bn_estimators forward_batch (nalgebra)",
        50,
        Box::new(|| {
            let _ = forward_batch(&loaded.model, &windows, l).unwrap();
        }),
    );
}
