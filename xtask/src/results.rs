//! `cargo xtask results [--fast | --full | --check]`: every `slam` command behind the
//! README's result tables, run, stored and rendered.
//!
//! Each run is a [`Run`]: a key, the `slam` arguments, and the data folder it needs. Its
//! `--json` summary goes into `results.json` (accuracy metrics at full precision, the run
//! time beside them) and the tables are rendered from that file into the README between
//! `<!-- results:NAME -->` and `<!-- /results:NAME -->`.
//!
//! - `--fast` (the default) re-runs the [`Tier::Fast`] runs (a few minutes), `--full` all of
//!   them, and both rewrite `results.json` and the README tables (times included: they are
//!   regenerated, never asserted).
//! - `--only PREFIX[,PREFIX...]` with `--fast` or `--full` re-runs only the runs whose key
//!   starts with one of the prefixes (e.g. `victoria-park`), keeping the other records.
//! - `--check` (CI) re-runs the fast runs with the development build and fails when an
//!   accuracy figure differs from `results.json` by more than [`TOLERANCE`] relative, or when
//!   a README table is not the rendering of `results.json`: a figure cannot move without
//!   both files being regenerated in the same commit. Runs whose data folder is absent are
//!   skipped with the reason printed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::{Map, Value};

use crate::settings::{
    BACKENDS, OTHER_DATASETS, SEEDS, SIM_HYPOTHESES, UTIAS_DECISIONS, UTIAS_HYPOTHESES, UTIAS_SAMPLED, UTIAS_UNKNOWN,
    VICTORIA_PARK, particles_of, sim_hypotheses_key, utias_folder, utias_hypotheses_key, utias_sampled_key,
    utias_sampled_reference_key, victoria_park_key,
};
use crate::tables::{render, splice};

/// Largest relative difference of an accuracy figure that `--check` accepts.
pub const TOLERANCE: f64 = 1e-9;

/// The file the results are stored in, at the workspace root.
pub const RESULTS_FILE: &str = "results.json";

/// Which runs a mode re-runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Tier {
    /// Part of `--fast` and `--check`.
    Fast,
    /// Only `--full` (Victoria Park raw: minutes).
    Full,
}

/// One `slam` command behind a table cell.
#[derive(Debug, Clone)]
pub struct Run {
    /// Unique key in `results.json`.
    pub key: String,
    /// Arguments of `slam`.
    pub args: Vec<String>,
    /// The data folder it reads (relative to the data folder), if any.
    pub data: Option<String>,
    /// When it is re-run.
    pub tier: Tier,
    /// Whether the stored record is the printed decision table (`--decisions`) rather than
    /// the `--json` summary.
    pub decisions: bool,
}

fn run(key: String, args: &[&str], data: Option<&str>, tier: Tier) -> Run {
    Run {
        key,
        args: args.iter().map(|s| s.to_string()).collect(),
        data: data.map(str::to_string),
        tier,
        decisions: false,
    }
}

/// Every run behind the README tables.
pub fn runs() -> Vec<Run> {
    let mut out = Vec::new();
    for b in BACKENDS {
        out.push(run(
            format!("default-job/{b}"),
            &["run", "--backend", b, "--scenario", "loop", "--seed", "7", "--json"],
            None,
            Tier::Fast,
        ));
    }
    for robot in 1..=5 {
        let spec = format!("utias:robot{robot}");
        let folder = utias_folder(robot);
        for b in BACKENDS {
            out.push(run(
                format!("utias/robot{robot}/{b}"),
                &["run", "--backend", b, "--dataset", &spec, "--json"],
                Some(&folder),
                Tier::Fast,
            ));
        }
        for (b, a) in UTIAS_UNKNOWN {
            out.push(run(
                format!("utias-unknown/robot{robot}/{b}/{a}"),
                &["run", "--backend", b, "--assoc", a, "--dataset", &spec, "--json"],
                Some(&folder),
                Tier::Fast,
            ));
        }
    }
    // Sampled association over seeds: seed 0 of each robot in CI, the others with `--full`;
    // at 1,000 particles (a minute a run in the development build) only robot 1's seed 0 in
    // CI, and the known-id references with `--full`.
    let mut counts: Vec<&str> = UTIAS_SAMPLED
        .iter()
        .filter_map(|(_, extra)| particles_of(extra))
        .collect();
    counts.sort_unstable();
    counts.dedup();
    for p in counts {
        for robot in 1..=5 {
            let spec = format!("utias:robot{robot}");
            out.push(run(
                utias_sampled_reference_key(Some(p), robot),
                &[
                    "run",
                    "--backend",
                    "fastslam2",
                    "--assoc",
                    "known",
                    "--particles",
                    p,
                    "--dataset",
                    &spec,
                    "--json",
                ],
                Some(&utias_folder(robot)),
                Tier::Full,
            ));
        }
    }
    for (setting, extra) in UTIAS_SAMPLED {
        for robot in 1..=5 {
            let (spec, folder) = (format!("utias:robot{robot}"), utias_folder(robot));
            for seed in SEEDS {
                let fast = seed == 0 && (particles_of(extra).is_none() || robot == 1);
                let tier = if fast { Tier::Fast } else { Tier::Full };
                let seed_text = seed.to_string();
                let mut args = vec!["run", "--backend", "fastslam2", "--assoc", "ml-sampled"];
                args.extend_from_slice(extra);
                args.extend_from_slice(&["--dataset", &spec, "--seed", &seed_text, "--json"]);
                out.push(run(utias_sampled_key(setting, robot, seed), &args, Some(&folder), tier));
            }
        }
    }
    // The hypothesis bank: robot 1 at a beam of 10 in CI, the others with `--full`.
    for (setting, extra) in UTIAS_HYPOTHESES {
        for robot in 1..=5 {
            let spec = format!("utias:robot{robot}");
            let mut args = vec!["run", "--backend", "ekf"];
            args.extend_from_slice(extra);
            args.extend_from_slice(&["--dataset", &spec, "--json"]);
            let tier = if setting == "jcbb-10" && robot == 1 {
                Tier::Fast
            } else {
                Tier::Full
            };
            out.push(run(
                utias_hypotheses_key(setting, robot),
                &args,
                Some(&utias_folder(robot)),
                tier,
            ));
        }
    }
    // The bank and the single EKF on the simulated worlds without ids: seed 0 in CI.
    for (scenario, existence) in SIM_HYPOTHESES {
        for seed in SEEDS {
            let seed_text = seed.to_string();
            let tier = if seed == 0 { Tier::Fast } else { Tier::Full };
            for bank in [false, true] {
                let mut args = vec!["run", "--backend", "ekf", "--assoc", "jcbb", "--scenario", scenario];
                if bank {
                    args.extend_from_slice(&["--hypotheses", "10", "--existence", existence]);
                }
                args.extend_from_slice(&["--seed", &seed_text, "--json"]);
                out.push(run(sim_hypotheses_key(scenario, bank, seed), &args, None, tier));
            }
        }
    }
    for (_, key, extra) in UTIAS_DECISIONS {
        let mut args = vec!["run"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--dataset", "utias", "--decisions"]);
        let mut r = run(
            format!("utias-decisions/{key}"),
            &args,
            Some(&utias_folder(1)),
            Tier::Fast,
        );
        r.decisions = true;
        out.push(r);
    }
    for (_, spec, folder) in OTHER_DATASETS {
        for b in BACKENDS {
            out.push(run(
                format!("{spec}/{b}"),
                &["run", "--backend", b, "--dataset", spec, "--json"],
                Some(folder),
                Tier::Fast,
            ));
        }
    }
    let vp = "landmark_2d/victoria_park";
    for (b, a) in VICTORIA_PARK {
        let mut args = vec!["run", "--backend", b, "--dataset", "victoria-park", "--json"];
        if let Some(a) = a {
            args.extend(["--assoc", a]);
        }
        out.push(run(victoria_park_key(b, a), &args, Some(vp), Tier::Full));
    }
    for b in ["fastslam1", "fastslam2"] {
        for seed in SEEDS {
            let seed = seed.to_string();
            out.push(run(
                format!("victoria-park-seeds/{b}/{seed}"),
                &[
                    "run",
                    "--backend",
                    b,
                    "--assoc",
                    "ml",
                    "--dataset",
                    "victoria-park",
                    "--seed",
                    &seed,
                    "--json",
                ],
                Some(vp),
                Tier::Full,
            ));
        }
    }
    out
}

/// What `results.json` holds.
#[derive(Debug, Clone, Default)]
pub struct Results {
    /// Where and when the times were measured.
    pub machine: String,
    /// Date of the last regeneration (UTC).
    pub date: String,
    /// Each run's record: the `--json` summary, or `{"text": ...}` for a decision table.
    pub records: BTreeMap<String, Value>,
}

impl Results {
    fn read(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let v: Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let field = |name: &str| v.get(name).and_then(Value::as_str).unwrap_or_default().to_string();
        let records = v
            .get("records")
            .and_then(Value::as_object)
            .map(|m| m.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
            .unwrap_or_default();
        Ok(Self {
            machine: field("machine"),
            date: field("date"),
            records,
        })
    }

    fn write(&self, path: &Path) -> Result<(), String> {
        let mut top = Map::new();
        top.insert("machine".into(), self.machine.clone().into());
        top.insert("date".into(), self.date.clone().into());
        top.insert(
            "records".into(),
            Value::Object(self.records.iter().map(|(k, v)| (k.clone(), v.clone())).collect()),
        );
        let text = serde_json::to_string_pretty(&Value::Object(top)).map_err(|e| e.to_string())?;
        std::fs::write(path, text + "\n").map_err(|e| format!("{}: {e}", path.display()))
    }

    pub(crate) fn get(&self, key: &str) -> Option<&Value> {
        self.records.get(key)
    }

    pub(crate) fn num(&self, key: &str, field: &str) -> Option<f64> {
        self.get(key)?.get(field)?.as_f64()
    }
}

/// Fields of a summary that are not accuracy figures: never compared.
const UNCOMPARED: [&str; 2] = ["seconds", "warnings"];

/// Differences between a stored record and a fresh one, one line each.
fn compare(key: &str, stored: &Value, fresh: &Value) -> Vec<String> {
    let mut out = Vec::new();
    let (Some(a), Some(b)) = (stored.as_object(), fresh.as_object()) else {
        if stored != fresh {
            out.push(format!("{key}: stored {stored}, now {fresh}"));
        }
        return out;
    };
    let names: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
    for name in names {
        if UNCOMPARED.contains(&name.as_str()) {
            continue;
        }
        let (x, y) = (a.get(name).unwrap_or(&Value::Null), b.get(name).unwrap_or(&Value::Null));
        let same = match (x.as_f64(), y.as_f64()) {
            (Some(p), Some(q)) => (p - q).abs() <= TOLERANCE * p.abs().max(q.abs()),
            _ => x == y,
        };
        if !same {
            out.push(format!("{key}: {name} stored {x}, now {y}"));
        }
    }
    out
}

/// [`execute`] every run on `workers` threads (each run is its own `slam` process), the
/// outcomes in the order of `runs`.
fn execute_all(slam: &Path, runs: &[Run], workers: usize) -> Vec<Result<Value, String>> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    // Each worker takes the next run and keeps its outcomes with their indices.
    let mut outcomes: Vec<(usize, Result<Value, String>)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers.clamp(1, runs.len().max(1)))
            .map(|_| {
                scope.spawn(|| {
                    let mut done = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some(run) = runs.get(i) else { break done };
                        eprintln!("xtask results: slam {}", run.args.join(" "));
                        done.push((i, execute(slam, run, i)));
                    }
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)))
            .collect()
    });
    outcomes.sort_by_key(|(i, _)| *i);
    outcomes.into_iter().map(|(_, outcome)| outcome).collect()
}

/// Run `slam` with `run.args`: the `--json` summary (its last line), or the decision table
/// it prints for `--decisions` (written to a scratch file named by the process and `slot`).
fn execute(slam: &Path, run: &Run, slot: usize) -> Result<Value, String> {
    let mut args = run.args.clone();
    let scratch = std::env::temp_dir().join(format!("xtask-decisions-{}-{slot}.csv", std::process::id()));
    if run.decisions {
        args.push(scratch.display().to_string());
    }
    let out = Command::new(slam)
        .args(&args)
        .output()
        .map_err(|e| format!("{}: {e}", slam.display()))?;
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    if !out.status.success() {
        return Err(format!(
            "slam {} failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    if run.decisions {
        let _ = std::fs::remove_file(&scratch);
        let table = stdout
            .split_once("decisions against the withheld ids")
            .and_then(|(_, rest)| rest.split_once('\n'))
            .map(|(_, table)| table.trim().to_string())
            .ok_or_else(|| format!("slam {}: no decision table in its output", args.join(" ")))?;
        let mut m = Map::new();
        m.insert("text".into(), table.into());
        return Ok(Value::Object(m));
    }
    let last = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(last).map_err(|e| format!("slam {}: {e} in {last:?}", args.join(" ")))
}

/// Build `slam` (release, or the development profile) and return its path. Its features are
/// resolved for the whole workspace (`--workspace`), as in CI's other builds, so that their
/// dependency units are reused rather than built again with other features.
fn build_slam(release: bool) -> Result<PathBuf, String> {
    let mut args = vec!["build", "--quiet", "--workspace", "--bin", "slam"];
    if release {
        args.push("--release");
    }
    let status = crate::cargo().args(&args).status().map_err(|e| format!("cargo: {e}"))?;
    if !status.success() {
        return Err("cargo build --bin slam failed".into());
    }
    let target = std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| PathBuf::from("target"), PathBuf::from);
    Ok(target.join(if release { "release" } else { "debug" }).join("slam"))
}

/// Whether `run`'s data folder is there; prints the reason when not.
fn has_data(run: &Run) -> bool {
    match run.data.as_deref().map(slam::core::datasets::dataset_path) {
        Some(Err(reason)) => {
            println!("skipping {}: {reason}", run.key);
            false
        }
        _ => true,
    }
}

/// The machine, for the tables' notes: CPU model and cores.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cpu}, {cores} cores")
}

/// Today's UTC date, `YYYY-MM-DD` (the civil-from-days algorithm of H. Hinnant,
/// *chrono-Compatible Low-Level Date Algorithms*).
fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let z = (secs / 86_400) as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}")
}

/// `cargo xtask results`: see the module documentation.
pub fn main(args: &[String]) -> Result<(), String> {
    let check = args.iter().any(|a| a == "--check");
    let full = args.iter().any(|a| a == "--full");
    let only: Vec<String> = match args.iter().position(|a| a == "--only") {
        Some(i) if !check => args
            .get(i + 1)
            .ok_or("--only needs a comma-separated list of key prefixes")?
            .split(',')
            .map(str::to_string)
            .collect(),
        Some(_) => return Err("--only re-runs part of the tables; --check checks all of them".into()),
        None => Vec::new(),
    };
    let results_path = Path::new(RESULTS_FILE);
    let mut stored = if results_path.exists() {
        Results::read(results_path)?
    } else {
        Results::default()
    };
    let slam = build_slam(!check)?;
    let mut differences = Vec::new();
    let mut fresh = stored.clone();
    let selected: Vec<Run> = runs()
        .into_iter()
        .filter(|run| {
            let wanted = only.is_empty() || only.iter().any(|p| run.key.starts_with(p.as_str()));
            wanted && (run.tier == Tier::Fast || (full && !check)) && has_data(run)
        })
        .collect();
    // `--check` compares accuracy figures only, so its runs share the machine's cores; the
    // regenerating modes record run times and keep one run at a time.
    let workers = if check {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        1
    };
    for (run, value) in selected.iter().zip(execute_all(&slam, &selected, workers)) {
        let value = value?;
        match stored.get(&run.key) {
            Some(old) => differences.extend(compare(&run.key, old, &value)),
            None => differences.push(format!("{}: not in {RESULTS_FILE}", run.key)),
        }
        fresh.records.insert(run.key.clone(), value);
    }
    let readme = std::fs::read_to_string("README.md").map_err(|e| format!("README.md: {e}"))?;
    if check {
        let expected = splice(&readme, &render(&stored))?;
        if expected != readme {
            differences.push(format!(
                "README.md: its result tables are not the rendering of {RESULTS_FILE} (run `cargo xtask results`)"
            ));
        }
        if differences.is_empty() {
            println!("results: every figure as in {RESULTS_FILE}, README tables in step");
            return Ok(());
        }
        for d in &differences {
            println!("changed: {d}");
        }
        return Err(format!(
            "{} figures differ from {RESULTS_FILE}; regenerate it and the README with `cargo xtask results` in the same commit",
            differences.len()
        ));
    }
    for d in &differences {
        println!("changed: {d}");
    }
    fresh.machine = machine();
    fresh.date = today();
    stored = fresh;
    stored.write(results_path)?;
    std::fs::write("README.md", splice(&readme, &render(&stored))?).map_err(|e| format!("README.md: {e}"))?;
    println!(
        "results: wrote {RESULTS_FILE} and the README tables ({} changed figures)",
        differences.len()
    );
    Ok(())
}
