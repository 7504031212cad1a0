//! The `slam` command-line tool: its arguments ([`Cli`], parsed by clap) and one module
//! per command (and the helpers they share). The binary's `main` is [`main`]; the library
//! holds it so that the fuzz target of the argument parser ([`parse_args`]) links it too.
//! Not a stable API.

use clap::{CommandFactory, Parser, Subcommand};

pub use crate::backends;
pub mod demo;
pub mod eval;
pub mod failure;
pub mod graph_plot;
pub mod input;
pub mod optimize;
pub mod outliers;
pub mod progress;
pub mod ranges;
pub mod replay;
pub mod run;
pub mod simulate;

/// SLAM toolkit: EKF SLAM, FastSLAM and graph SLAM with swappable data association.
#[derive(Debug, Parser)]
#[command(name = "slam", version, about)]
pub struct Cli {
    /// No progress bars and no informational lines: only results, warnings and errors.
    #[arg(short, long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Option<Command>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// List the back ends, models and datasets this build knows.
    Info,
    /// Simulate a scenario and write its log as JSON.
    Simulate(simulate::Args),
    /// Evaluate a saved estimate against a saved log.
    Eval(eval::Args),
    /// Run a back end over a scenario or dataset and print its metrics.
    Run(Box<run::Args>),
    /// Optimize a g2o pose graph or landmark graph (batch graph SLAM).
    Optimize(optimize::Args),
    /// Replay a pose graph pose by pose through the incremental smoother (iSAM2), timing
    /// every update.
    Replay(replay::Args),
    /// Add random outlier loop closures to a g2o graph (robustness experiments).
    Outliers(outliers::Args),
    /// Print a shell completion script: `slam completions bash > /etc/bash_completion.d/slam`.
    Completions {
        /// The shell.
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Print the man page (roff): `slam man > slam.1 && man ./slam.1`.
    Man,
}

/// Parse the command line `args` (the program name first) as the binary does, without
/// running anything: the arguments, or clap's error (a usage error, exit status 2).
pub fn parse_args<I, T>(args: I) -> Result<Cli, clap::Error>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    Cli::try_parse_from(args)
}

/// The `slam` binary: parse the process's arguments, run the command, and return its exit
/// status ([`failure`]).
pub fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    progress::set_quiet(cli.quiet);
    on_pool(move || run_command(cli))
}

/// Stack of rayon's worker threads in the binary: a main thread's 8 MiB, with room to spare
/// (the command runs on one of them, [`on_pool`]; reserved, not committed).
const WORKER_STACK_BYTES: usize = 64 << 20;

/// Run `command` on a worker thread of rayon's global pool (built with
/// [`WORKER_STACK_BYTES`] stacks), not on the calling thread. A back end that splits each
/// step over the pool (FastSLAM, [`slam::fastslam::PARALLEL_MIN_WORK`]) then forks from
/// inside it: the other worker steals half of the step from its queue. Called from outside
/// the pool, every step would be injected into the pool's shared queue while the calling
/// thread blocks until a worker has run it and wakes it, two thread handoffs per step. On
/// `loop` (500 steps, 100 particles, 2 cores) that was 1,744 context switches per run
/// against 110 from inside, and FastSLAM 1.0's median cold run on two threads went from 244
/// to 216 µs/step (README, "FastSLAM speed"). Results are the same bit for bit (particles
/// draw from their own streams).
fn on_pool<R: Send>(command: impl FnOnce() -> R + Send) -> R {
    // Fails only when the global pool already exists; it is then used as it is.
    let _ = rayon::ThreadPoolBuilder::new()
        .stack_size(WORKER_STACK_BYTES)
        .build_global();
    rayon::scope(|_| command())
}

/// Run the parsed command and return its exit status.
fn run_command(cli: Cli) -> std::process::ExitCode {
    let result = match cli.command {
        None => demo::execute(),
        Some(Command::Info) => {
            print_info();
            Ok(())
        }
        Some(Command::Simulate(args)) => simulate::execute(&args),
        Some(Command::Eval(args)) => eval::execute(&args),
        Some(Command::Run(args)) => run::execute(&args),
        Some(Command::Optimize(args)) => return exit(optimize::execute(&args)),
        Some(Command::Outliers(args)) => outliers::execute(&args),
        Some(Command::Replay(args)) => replay::execute(&args),
        Some(Command::Completions { shell }) => {
            let mut script = Vec::new();
            clap_complete::generate(shell, &mut Cli::command(), "slam", &mut script);
            write_stdout(&script)
        }
        Some(Command::Man) => {
            let mut page = Vec::new();
            clap_mangen::Man::new(Cli::command())
                .render(&mut page)
                .map_err(|e| format!("rendering the man page: {e}"))
                .and_then(|()| write_stdout(&page))
        }
    };
    exit(result.map_err(failure::Failure::Error))
}

/// The exit status of a command's result ([`failure`]), its error printed.
fn exit(result: Result<(), failure::Failure>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(failure) => {
            eprintln!("error: {failure}");
            std::process::ExitCode::from(failure.status())
        }
    }
}

/// Write `bytes` to standard output, an error (a closed pipe) reported rather than a panic.
fn write_stdout(bytes: &[u8]) -> Result<(), String> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(bytes)
        .and_then(|()| out.flush())
        .map_err(|e| format!("writing to standard output: {e}"))
}

fn print_info() {
    let data = slam::datasets::data_dir();
    println!(
        "slam {}: simultaneous localization and mapping toolkit",
        env!("CARGO_PKG_VERSION")
    );
    println!();
    println!("motion models:      odometry_increment, rot_trans_rot_odometry, velocity, ackermann, world_translation");
    println!("measurement models: range_bearing, world_offset, robot_frame_offset");
    println!("back ends:          {}", backends::BACKENDS.join(", "));
    println!("scenarios:          {}", slam::sim::Scenario::NAMES.join(", "));
    let kinds: Vec<&str> = slam::sim::datasets::DatasetKind::ALL.iter().map(|(n, _)| *n).collect();
    println!("datasets:           {}", kinds.join(", "));
    println!("graph variables:    SE(2) pose, 2-D point, SE(3) pose, 3-D point");
    println!("graph files:        g2o 2-D and 3-D, TORO, iSAM (slam optimize detects which)");
    println!(
        "datasets folder:    {} ({})",
        data.display(),
        if data.is_dir() {
            "found"
        } else {
            "absent: set SLAM_DATA_DIR"
        }
    );
}
