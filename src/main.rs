//! The `slam` command-line tool.

use clap::{Parser, Subcommand};

/// SLAM toolkit: EKF SLAM, FastSLAM and graph SLAM with swappable data association.
#[derive(Debug, Parser)]
#[command(name = "slam", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// List the back ends, models and datasets this build knows.
    Info,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    match cli.command {
        None | Some(Command::Info) => {
            print_info();
            std::process::ExitCode::SUCCESS
        }
    }
}

fn print_info() {
    let data = slam::datasets::data_dir();
    println!(
        "slam {}: simultaneous localization and mapping toolkit",
        env!("CARGO_PKG_VERSION")
    );
    println!();
    println!("motion models:      odometry_increment, rot_trans_rot_odometry, velocity, ackermann, world_translation");
    println!("measurement models: range_bearing, world_offset");
    println!("back ends:          (EKF, FastSLAM and graph SLAM land with their issues)");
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
