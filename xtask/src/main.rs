//! `cargo xtask`: workspace automation.
//!
//! `cargo xtask verify` runs the cross-crate consistency checks, prints a table
//! (check, expected, measured, pass/fail) and exits non-zero on any failure.

use std::process::{Command, ExitCode};

/// One row of the verification table.
struct CheckResult {
    name: String,
    expected: String,
    measured: String,
    pass: bool,
}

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
        pass,
    }
}

fn verify(full: bool) -> ExitCode {
    let mut results = vec![cargo_check(
        "workspace builds (all targets)",
        &["build", "--workspace", "--all-targets", "--quiet"],
    )];
    if results.iter().all(|r| r.pass) {
        let mut args = vec!["test", "--workspace", "--quiet"];
        if full {
            args.extend(["--", "--include-ignored"]);
        }
        results.push(cargo_check("every crate's tests pass", &args));
    }
    print_table(&results);
    if results.iter().all(|r| r.pass) {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn print_table(results: &[CheckResult]) {
    let w = results.iter().map(|r| r.name.len()).max().unwrap_or(5).max(5);
    println!("{:<w$}  {:<10}  {:<12}  result", "check", "expected", "measured");
    for r in results {
        println!(
            "{:<w$}  {:<10}  {:<12}  {}",
            r.name,
            r.expected,
            r.measured,
            if r.pass { "pass" } else { "FAIL" }
        );
    }
    let failed = results.iter().filter(|r| !r.pass).count();
    println!("verify: {} passed, {} failed", results.len() - failed, failed);
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("verify") => verify(args.iter().any(|a| a == "--full")),
        _ => {
            eprintln!("usage: cargo xtask verify [--full]");
            ExitCode::from(2)
        }
    }
}
