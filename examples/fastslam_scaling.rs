//! FastSLAM scaling on the `city` scenario: time per step and map memory with M = 100
//! particles for n = 10^3, 10^4 and 10^5 landmarks (known ids), and the cost of the spatial
//! candidate index with unknown ids.
//!
//! `cargo run --release --example fastslam_scaling [-- N1 N2 ...]`
//!
//! For each n the whole route is driven; the reported step time is the mean over the last
//! 10% of the steps, when the map holds (nearly) every landmark. Memory is that of the
//! particles' landmark trees, shared nodes counted once, against M full copies.

use std::sync::Arc;
use std::time::Instant;

use slam::assoc::{KnownIds, MaximumLikelihood};
use slam::core::OnlineSlam;
use slam::fastslam::{AssociatorFactory, CandidateSearch, FastSlam, FastSlamConfig, Variant};
use slam::sim::Scenario;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sizes: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let sizes = if sizes.is_empty() {
        vec![1_000, 10_000, 100_000]
    } else {
        sizes
    };
    println!(
        "| landmarks | steps | mapped | known ids: us/step (last 10%) | spatial+ML: us/step (last 10%) | map memory MB (shared) | M full copies MB | ratio |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|");
    for n in sizes {
        let log = Scenario::City { landmarks: n }.generate(1)?;
        let known: AssociatorFactory = Arc::new(|_| Box::new(KnownIds));
        let cfg = FastSlamConfig::new(Variant::V2, 100, 1);
        let mut filter = FastSlam::for_log(&log, cfg, known)?;
        let tail = time_tail(&mut filter, &log.steps)?;
        let (used, full) = filter.map_memory();
        let mapped = filter.best_particle().landmarks.len();

        // Unknown ids: strip the ids, search candidates through the spatial index.
        let mut unknown = log.clone();
        for s in &mut unknown.steps {
            for o in &mut s.observations {
                o.id = None;
            }
        }
        let mut cfg = FastSlamConfig::new(Variant::V2, 100, 1);
        cfg.candidates = CandidateSearch::Spatial {
            radius: 2.0,
            cell_size: 4.0,
        };
        cfg.new_landmark_likelihood = 1e-3;
        let strategy = MaximumLikelihood::new(1e-3)?;
        let ml: AssociatorFactory = Arc::new(move |_| Box::new(strategy.clone()));
        let mut filter = FastSlam::for_log(&unknown, cfg, ml)?;
        let tail_spatial = time_tail(&mut filter, &unknown.steps)?;

        let mb = |b: usize| b as f64 / (1024.0 * 1024.0);
        println!(
            "| {n} | {} | {mapped} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1}x |",
            log.steps.len(),
            tail * 1e6,
            tail_spatial * 1e6,
            mb(used),
            mb(full),
            full as f64 / used.max(1) as f64
        );
    }
    Ok(())
}

/// Run every step; return the mean wall time of the last 10% of them.
fn time_tail(filter: &mut FastSlam, steps: &[slam::core::Step]) -> Result<f64, Box<dyn std::error::Error>> {
    let start_tail = steps.len() - steps.len() / 10;
    let mut t0 = Instant::now();
    for (i, s) in steps.iter().enumerate() {
        if i == start_tail {
            t0 = Instant::now();
        }
        filter.step(s)?;
    }
    Ok(t0.elapsed().as_secs_f64() / (steps.len() - start_tail).max(1) as f64)
}
