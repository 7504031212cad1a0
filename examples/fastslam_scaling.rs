//! FastSLAM scaling on the `city` scenario: time per step and map memory with M particles
//! for 10^3, 10^4 and 10^5 landmarks (issue: logarithmic growth, memory far below M full
//! copies thanks to the shared persistent tree of Montemerlo et al., AAAI 2002, sec. 4).
//!
//! `cargo run --release --example fastslam_scaling [-- --sizes 1000,10000,100000]
//! [--particles 100] [--unknown] [--repeat R]`
//!
//! Each size is run `R` times (default 1) and the fastest run is reported, after one
//! untimed run of the smallest size: the first run in a process also pays for growing the
//! heap and starting the thread pool, which doubled the 10^3 figure in some runs.
//!
//! Known ids find a landmark by key in the particle's tree (O(log n)); `--unknown` strips
//! the ids and uses maximum-likelihood association with candidates from the spatial grid
//! index (cells within 5 m of the observation's inverse-model position), which is what
//! keeps the unknown-association step independent of the map size. The step time is
//! reported over the whole run and over its last tenth, when the map is (nearly) complete.
//!
//! The example asserts the growth target: it exits non-zero when, for either variant, the
//! step time at the largest size exceeds `G` times that at the smallest (`--max-growth G`,
//! default [`MAX_GROWTH`]). With `--repeat 3` the 10^3 and 10^4 figures varied by under 10%
//! between runs on the project's 2-core machine.

use std::sync::Arc;
use std::time::Instant;

use slam::core::OnlineSlam;
use slam::fastslam::{AssociatorFactory, CandidateSearch, FastSlam, FastSlamConfig, Variant};
use slam::sim::Scenario;

/// The growth target of the step time from the smallest to the largest map.
const MAX_GROWTH: f64 = 2.0;

fn list(text: &str) -> Result<Vec<usize>, String> {
    text.split(',')
        .map(|s| s.trim().parse().map_err(|_| format!("`{s}` is not a size")))
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut sizes = vec![1000, 10_000, 100_000];
    let mut particles = 100;
    let mut unknown = false;
    let mut repeat = 1usize;
    let mut max_growth = MAX_GROWTH;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--unknown" => unknown = true,
            "--repeat" => repeat = args.next().ok_or("--repeat needs a value")?.parse::<usize>()?.max(1),
            "--sizes" => sizes = list(&args.next().ok_or("--sizes needs a value")?)?,
            "--particles" => particles = args.next().ok_or("--particles needs a value")?.parse()?,
            "--max-growth" => max_growth = args.next().ok_or("--max-growth needs a value")?.parse()?,
            _ => {
                return Err(
                    format!("unknown option {a} (--sizes, --particles, --unknown, --repeat, --max-growth)").into(),
                );
            }
        }
    }
    let association = if unknown { "ml" } else { "known" };
    if let Some(&smallest) = sizes.iter().min() {
        run(Variant::V1, smallest, particles, association)?; // warm-up, not reported
    }
    println!(
        "| variant | landmarks | steps | us/step (all) | us/step (last 10%) | map MiB | M full copies MiB | ratio |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    let mut missed = Vec::new();
    for variant in [Variant::V1, Variant::V2] {
        let mut times = Vec::new();
        for &n in &sizes {
            let mut best: Option<Run> = None;
            for _ in 0..repeat {
                let r = run(variant, n, particles, association)?;
                if best.as_ref().is_none_or(|b| r.all < b.all) {
                    best = Some(r);
                }
            }
            let Some(r) = best else { continue };
            times.push((n, r.all));
            let mib = |b: usize| b as f64 / (1024.0 * 1024.0);
            println!(
                "| {variant:?} {association} | {n} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.0}x |",
                r.steps,
                1e6 * r.all,
                1e6 * r.tail,
                mib(r.used),
                mib(r.full),
                r.full as f64 / r.used.max(1) as f64
            );
        }
        let smallest = times.iter().min_by_key(|t| t.0);
        let largest = times.iter().max_by_key(|t| t.0);
        if let (Some(&(a, ta)), Some(&(b, tb))) = (smallest, largest)
            && b > a
        {
            let growth = tb / ta;
            println!("{variant:?}: step time x{growth:.2} from {a} to {b} landmarks (target <= x{max_growth})");
            if growth > max_growth {
                missed.push(format!("{variant:?} x{growth:.2}"));
            }
        }
    }
    if missed.is_empty() {
        Ok(())
    } else {
        Err(format!("growth target x{max_growth} missed: {}", missed.join(", ")).into())
    }
}

/// One timed run: seconds per step over the run and over its last tenth, and the map
/// memory (used, M full copies) in bytes at the end.
struct Run {
    steps: usize,
    all: f64,
    tail: f64,
    used: usize,
    full: usize,
}

/// FastSLAM `variant` with `particles` particles on the city scenario with `n` landmarks;
/// `association` "ml" strips the ids and searches the spatial grid.
fn run(
    variant: Variant,
    n: usize,
    particles: usize,
    association: &'static str,
) -> Result<Run, Box<dyn std::error::Error>> {
    let mut log = Scenario::City { landmarks: n }.generate(0)?;
    let mut config = FastSlamConfig::new(variant, particles, 0);
    if association == "ml" {
        for o in log.steps.iter_mut().flat_map(|s| s.observations.iter_mut()) {
            o.id = None;
        }
        config.candidates = CandidateSearch::SPATIAL;
    }
    let strategy = slam::assoc::Strategy::parse(association)?;
    let factory: AssociatorFactory = Arc::new(move |seed| strategy.build(seed));
    let mut filter = FastSlam::for_log(&log, factory, config)?;
    let steps = log.steps.len();
    let tail_from = steps - steps / 10;
    let (mut all, mut tail) = (0.0, 0.0);
    for (k, step) in log.steps.iter().enumerate() {
        let t0 = Instant::now();
        filter.step(step)?;
        let dt = t0.elapsed().as_secs_f64();
        all += dt;
        if k >= tail_from {
            tail += dt;
        }
    }
    let (used, full) = filter.map_memory();
    Ok(Run {
        steps,
        all: all / steps as f64,
        tail: tail / (steps - tail_from) as f64,
        used,
        full,
    })
}
