//! How a vehicle uses `bn-estimators` and `bn-control` without the
//! simulator: one estimator update and one control step per bearing.
//! Everything here is `no_std`-compatible, `f32` and allocation-free.
//!
//! `cargo run --example firmware_loop`

use bearing_nav::control::{ControlInput, Controller, Gains, SuiController, SuiVariant};
use bearing_nav::estimators::math::Vec2;
use bearing_nav::estimators::{Estimator, Observation, Sui};

fn main() -> Result<(), Box<dyn core::error::Error>> {
    const DT: f32 = 0.02;
    let mut estimator = Sui::new(12.0, 6.0, DT, Vec2::new(5.0, 0.0))?;
    let mut controller = SuiController::new(Gains::PAPER, SuiVariant::TangentialPi, DT, 50.0)?;

    // Stand-ins for the vehicle's sensors: a static target at the origin.
    let target = Vec2::new(0.0, 0.0);
    let mut position = Vec2::new(15.0, 0.0);
    let mut last_command = Vec2::zeros();

    for step in 0..1000u32 {
        let d = target - position;
        let bearing = d / d.norm(); // from the camera / direction finder
        let estimate = estimator.update(&Observation {
            bearing,
            agent_velocity: last_command,
            agent_position: position, // from odometry / GNSS
        });
        let command = controller.control(&ControlInput {
            step,
            bearing,
            estimate,
        });
        position += command * DT; // the autopilot tracks the velocity command
        last_command = command;
        if step % 200 == 0 {
            println!(
                "step {step:4}: range {:6.3} m, estimated target [{:6.3}, {:6.3}]",
                d.norm(),
                estimator.position().x,
                estimator.position().y
            );
        }
    }
    Ok(())
}
