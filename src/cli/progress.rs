//! Progress on standard error (indicatif): a bar with rate and ETA while a back end steps
//! through a log, a spinner with the iteration, cost and elapsed time during a graph solve.
//! Both are hidden with `--quiet`, and wherever standard error is not a terminal
//! (indicatif's own check), so redirected output stays clean.

use std::sync::atomic::{AtomicBool, Ordering};

use indicatif::{ProgressBar, ProgressStyle};

static QUIET: AtomicBool = AtomicBool::new(false);

/// `--quiet`: no progress and no informational lines, only results and errors.
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, Ordering::Relaxed);
}

/// True under `--quiet`.
pub fn quiet() -> bool {
    QUIET.load(Ordering::Relaxed)
}

/// A bar over `len` steps of a log: `[elapsed] bar pos/len steps (rate, ETA)`.
pub fn steps(len: u64) -> ProgressBar {
    if quiet() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    if let Ok(style) =
        ProgressStyle::with_template("[{elapsed_precise}] {wide_bar} {pos}/{len} steps ({per_sec}, ETA {eta})")
    {
        bar.set_style(style);
    }
    bar
}

/// A spinner for an iterative solve; the caller sets its message each iteration.
pub fn iterations() -> ProgressBar {
    if quiet() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new_spinner();
    if let Ok(style) = ProgressStyle::with_template("[{elapsed_precise}] {spinner} {msg}") {
        bar.set_style(style);
    }
    bar
}
