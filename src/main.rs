//! The `slam` command-line tool ([`slam::cli`]).

fn main() -> std::process::ExitCode {
    slam::cli::main()
}
