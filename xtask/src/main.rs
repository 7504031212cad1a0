//! `cargo xtask`: workspace automation.
//!
//! `cargo xtask verify` runs the cross-crate consistency checks ([`checks`]), prints a table
//! (check, expected, measured, pass/fail) and exits non-zero on any failure. `--full` also
//! runs every test of the workspace, the `#[ignore]`d heavy ones included, and more seeds.
//! `cargo xtask results [--fast|--full|--check]` runs the commands behind the README's result
//! tables and regenerates (or, with `--check`, checks) `results.json` and the tables
//! ([`results`]).

mod checks;
mod results;
mod settings;
mod tables;

use std::process::{Command, ExitCode};

use checks::CheckResult;

fn cargo() -> Command {
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
}

/// Run a cargo command; pass when it exits 0.
fn cargo_check(name: &str, args: &[&str]) -> CheckResult {
    eprintln!("xtask: cargo {}", args.join(" "));
    let status = cargo().args(args).status();
    let (measured, pass) = match status {
        Ok(s) if s.success() => ("exit 0".to_string(), true),
        Ok(s) => (
            format!("exit {}", s.code().map_or("signal".into(), |c| c.to_string())),
            false,
        ),
        Err(e) => (format!("could not run cargo: {e}"), false),
    };
    CheckResult {
        name: name.into(),
        expected: "exit 0".into(),
        measured,
        pass: Some(pass),
    }
}

fn verify(full: bool) -> ExitCode {
    let mut results = vec![cargo_check(
        "workspace builds (all targets)",
        &["build", "--workspace", "--all-targets", "--quiet"],
    )];
    let seeds = if full { 10 } else { 2 };
    results.push(checks::linear_gaussian_equivalence(if full { 20 } else { 3 }));
    results.push(checks::incremental_equals_batch(if full { 20 } else { 3 }));
    results.push(checks::fastslam_linear_mean(
        if full { 4000 } else { 2000 },
        if full { 20 } else { 8 },
    ));
    results.extend(checks::association_invariance());
    results.extend(checks::fastslam_association_invariance());
    results.extend(checks::loop_accuracy(seeds));
    results.push(checks::ekf_loop_nees(if full { 50 } else { 20 }));
    results.push(checks::tum_round_trip());
    results.extend(checks::reference_optima());
    if full {
        results.push(cargo_check(
            "every test, ignored ones included (release)",
            &["test", "--workspace", "--release", "--quiet", "--", "--include-ignored"],
        ));
    }
    print_table(&results);
    if results.iter().all(|r| r.pass != Some(false)) {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn print_table(results: &[CheckResult]) {
    let w = |f: fn(&CheckResult) -> usize, min: usize| results.iter().map(f).max().unwrap_or(min).max(min);
    let (wn, we, wm) = (
        w(|r| r.name.len(), 5),
        w(|r| r.expected.len(), 8),
        w(|r| r.measured.len(), 8),
    );
    println!("{:<wn$}  {:<we$}  {:<wm$}  result", "check", "expected", "measured");
    for r in results {
        let verdict = match r.pass {
            Some(true) => "pass",
            Some(false) => "FAIL",
            None => "skip",
        };
        println!("{:<wn$}  {:<we$}  {:<wm$}  {verdict}", r.name, r.expected, r.measured);
    }
    let count = |v: Option<bool>| results.iter().filter(|r| r.pass == v).count();
    println!(
        "verify: {} passed, {} failed, {} skipped",
        count(Some(true)),
        count(Some(false)),
        count(None)
    );
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("verify") => verify(args.iter().any(|a| a == "--full")),
        Some("results") => match results::main(&args[1..]) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("xtask results: {e}");
                ExitCode::FAILURE
            }
        },
        _ => {
            eprintln!("usage: cargo xtask verify [--full] | cargo xtask results [--fast|--full|--check]");
            ExitCode::from(2)
        }
    }
}
