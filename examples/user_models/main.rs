//! Bring your own models: a motion model and a sensor model written against the traits of
//! `slam::core` (an Euler-step unicycle, and a line stereo
//! camera measuring image coordinate and disparity) run unchanged in all five back ends.
//!
//! `cargo run --release --example user_models` simulates the `loop` world as seen by the
//! camera and prints each back end's trajectory and map error; `tests/user_models.rs`
//! asserts the same run.

mod models;

use models::{example_models, five_back_ends, stereo_log};

fn main() -> Result<(), slam::core::BoxError> {
    let (motion, camera) = example_models();
    let log = stereo_log(&camera)?;
    println!("| back end | ATE (m) | landmark RMSE (m) | landmarks |");
    println!("|---|---:|---:|---:|");
    for (name, mut slam) in five_back_ends(&log, motion, camera)? {
        let estimate = slam::core::run_log(slam.as_mut(), &log)?;
        let m = slam::sim::evaluate(&log, &estimate);
        let map = m.landmark_rmse.map_or("-".into(), |r| format!("{r:.3}"));
        println!(
            "| {name} | {:.3} | {map} | {} |",
            m.ate_rmse.unwrap_or(f64::NAN),
            m.matched_landmarks
        );
    }
    Ok(())
}
