//! Solve a g2o file with Levenberg-Marquardt and print the iteration log:
//! `cargo run --release -p slam-graph --example solve_g2o -- FILE [TAU] [gn|chordal]`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use slam_graph::Optimizer;
use slam_graph::io::g2o;
use slam_graph::{GaussNewton, LevenbergMarquardt, OptimizerParams};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let t0 = std::time::Instant::now();
    let f = g2o::read(&args[1]).unwrap();
    let load = t0.elapsed().as_secs_f64();
    let mut params = OptimizerParams::default();
    if let Some(tau) = args.get(2) {
        params.tau = tau.parse().unwrap();
    }
    let mode = args.get(3).map(String::as_str);
    let initial = if mode == Some("chordal") {
        let v = slam_graph::init::chordal_initialization(&f.graph, &f.values).unwrap();
        println!("chordal chi2 {}", f.graph.chi2(&v).unwrap());
        v
    } else {
        f.values.clone()
    };
    let result = if mode == Some("gn") {
        GaussNewton::new(params).optimize(&f.graph, initial)
    } else {
        LevenbergMarquardt::new(params).optimize(&f.graph, initial)
    }
    .unwrap();
    for r in &result.log {
        println!(
            "{:3} cost {:.9e} lambda {:.2e} step {:.2e} rejected {} t {:.4}",
            r.iteration, r.cost, r.lambda, r.step_norm, r.rejected, r.seconds
        );
    }
    println!(
        "load {load:.4} s, solve {:.4} s, {} -> {} ({}), L nnz {}",
        result.solve_seconds, result.initial_cost, result.final_cost, result.termination, result.factor_nnz
    );
}
