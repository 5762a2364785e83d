//! The closed loop of `examples/cpp/closed_loop.cpp`, on the Rust library
//! directly (`bn-estimators`, `bn-control`): the C++ program runs it
//! through the C ABI, and `examples/cpp/run.sh` checks that the two print
//! the same lines, bit for bit.
//!
//! ```sh
//! cargo run -p bn-ffi --example closed_loop -- weights/lstm-h64.safetensors [STEPS]
//! ```

use std::process::ExitCode;

use bn_control::{ControlInput, Controller, ExactOrbitController, Gains};
use bn_estimators::filter::{Ekf, FilterConfig, NonholonomicEkf, NonholonomicParams};
use bn_estimators::lstm::LoadedModel;
use bn_estimators::math::Vec2;
use bn_estimators::{Deghat, Estimate, Estimator, Observation, Sui, WindowedLstm};

fn hex(out: &mut String, v: f32) {
    out.push_str(&format!(" {:08x}", v.to_bits()));
}

fn four(out: &mut String, e: &Estimate) {
    for v in [
        e.relative_position.x,
        e.relative_position.y,
        e.target_velocity.x,
        e.target_velocity.y,
    ] {
        hex(out, v);
    }
}

fn run(weights: &str, steps: u32) -> Result<(), String> {
    let bytes = std::fs::read(weights).map_err(|e| format!("cannot read `{weights}`: {e}"))?;
    let loaded = LoadedModel::from_safetensors(&bytes).map_err(|e| format!("{weights}: {e}"))?;
    let dt = 0.02;
    let prior = Vec2::new(7.0, 2.0);
    let mut nh =
        NonholonomicEkf::new(NonholonomicParams::new(dt, prior)).map_err(|e| e.to_string())?;
    let mut law = ExactOrbitController::new(Gains::PAPER, dt).map_err(|e| e.to_string())?;
    let horizon = loaded.config.horizon;
    let mut buffer =
        vec![
            0.0;
            WindowedLstm::<&[f32], &mut [f32]>::buffer_len(loaded.config.hidden_size, horizon)
        ];
    let mut lstm = WindowedLstm::new(loaded.model.view(), loaded.config, &mut buffer[..], prior)
        .map_err(|e| e.to_string())?;
    let mut deghat = Deghat::new(12.0, dt, prior).map_err(|e| e.to_string())?;
    let mut sui = Sui::new(12.0, 6.0, dt, prior).map_err(|e| e.to_string())?;
    let mut ekf = Ekf::new(FilterConfig::new(dt, prior)).map_err(|e| e.to_string())?;

    let mut target = Vec2::new(5.0, 3.0);
    let target_velocity = Vec2::new(1.0, 0.5);
    let mut agent = Vec2::new(20.0, 3.0);
    let mut last = Vec2::zeros();
    println!(
        "# bn-ffi {} (ABI {}): closed loop, {steps} steps",
        env!("CARGO_PKG_VERSION"),
        bn_ffi::BN_ABI_VERSION
    );
    let (mut range, mut error) = (0.0f32, 0.0f32);
    for k in 0..steps {
        let (dx, dy) = (target.x - agent.x, target.y - agent.y);
        range = (dx * dx + dy * dy).sqrt();
        let obs = Observation {
            bearing: Vec2::new(dx / range, dy / range),
            agent_velocity: last,
            agent_position: agent,
        };
        let fail = |what: &str, e: bn_estimators::EstimatorError| format!("{what}: {e}");
        let e = nh.step(&obs).map_err(|x| fail("bearing-nav", x))?;
        let u = law.control(&ControlInput {
            step: k,
            bearing: obs.bearing,
            estimate: e,
        });
        let l = lstm.step(&obs).map_err(|x| fail("lstm", x))?;
        let d = deghat.step(&obs).map_err(|x| fail("deghat", x))?;
        let s = sui.step(&obs).map_err(|x| fail("sui", x))?;
        let f = ekf.step(&obs).map_err(|x| fail("ekf", x))?;
        let mut line = format!("{k}");
        four(&mut line, &e);
        hex(&mut line, u.x);
        hex(&mut line, u.y);
        four(&mut line, &l);
        hex(&mut line, d.relative_position.x);
        hex(&mut line, d.relative_position.y);
        four(&mut line, &s);
        four(&mut line, &f);
        hex(&mut line, range);
        println!("{line}");
        let (ex, ey) = (e.relative_position.x - dx, e.relative_position.y - dy);
        error = (ex * ex + ey * ey).sqrt();
        agent = Vec2::new(agent.x + u.x * dt, agent.y + u.y * dt);
        target = Vec2::new(
            target.x + target_velocity.x * dt,
            target.y + target_velocity.y * dt,
        );
        last = u;
    }
    println!(
        "# last step: range {range:.4} m (orbit 10 m), bearing-nav estimate error {error:.4} m"
    );
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let steps = match args.get(1).map(|s| s.parse::<u32>()) {
        None => Ok(500),
        Some(Ok(n)) if (1..=1_000_000).contains(&n) => Ok(n),
        Some(_) => Err(format!(
            "STEPS must be an integer from 1 to 1000000, not `{}`",
            args[1]
        )),
    };
    let result = match (args.first(), args.len(), steps) {
        (Some(w), 1 | 2, Ok(n)) => run(w, n),
        (_, _, Err(e)) => Err(e),
        _ => Err("usage: closed_loop WEIGHTS.safetensors [STEPS]".into()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
