//! Streams that end early: a dataset is several time-stamped streams (odometry,
//! measurements, a reference) that cover one run. A file cut at a line boundary parses
//! cleanly, so the only sign of it is that its stream stops while the others go on; the
//! loaders compare the streams' ends and warn ([`slam_core::Metadata::warnings`]) when one
//! ends more than [`slack`] before the last.

use std::path::Path;

/// Seconds a stream may end before the others without a warning, at least.
pub const COVERAGE_SLACK_SECONDS: f64 = 10.0;
/// Share of the run's duration a stream may end before the others without a warning, at
/// least.
pub const COVERAGE_SLACK_SHARE: f64 = 0.02;

/// One time-stamped stream of a dataset: which file, what it holds, and its first and last
/// times (seconds, the dataset's clock) over `rows` rows.
#[derive(Debug, Clone, Copy)]
pub struct Stream<'a> {
    /// The file the stream is read from.
    pub path: &'a Path,
    /// What its rows are, plural ("odometry rows", "measurements", "GPS fixes").
    pub what: &'a str,
    /// Time of its first row.
    pub first: f64,
    /// Time of its last row.
    pub last: f64,
    /// Its number of rows.
    pub rows: usize,
}

impl<'a> Stream<'a> {
    /// The stream of `path` whose rows have these `times` (in file order), or `None` without
    /// rows.
    pub fn spanning(path: &'a Path, what: &'a str, times: impl IntoIterator<Item = f64>) -> Option<Self> {
        let mut times = times.into_iter();
        let first = times.next()?;
        let (last, rows) = times.fold((first, 1), |(_, n), t| (t, n + 1));
        Some(Self {
            path,
            what,
            first,
            last,
            rows,
        })
    }
}

/// How far a stream may end before the last one in a run of `duration` seconds:
/// `max(COVERAGE_SLACK_SECONDS, COVERAGE_SLACK_SHARE * duration)`.
pub fn slack(duration: f64) -> f64 {
    COVERAGE_SLACK_SECONDS.max(COVERAGE_SLACK_SHARE * duration)
}

/// One warning per stream that ends more than [`slack`] before the stream that ends last,
/// with both files, their ends and the share of the run the early one misses.
pub fn coverage_warnings(streams: &[Stream<'_>]) -> Vec<String> {
    let Some(latest) = streams.iter().max_by(|a, b| a.last.total_cmp(&b.last)) else {
        return Vec::new();
    };
    let start = streams.iter().map(|s| s.first).fold(f64::INFINITY, f64::min);
    let duration = latest.last - start;
    streams
        .iter()
        .filter(|s| latest.last - s.last > slack(duration))
        .map(|s| {
            let gap = latest.last - s.last;
            format!(
                "{}: its {} {} end at t = {:.3} s, {gap:.3} s ({:.1}% of the run) before the {} of {} (t = {:.3} s): \
                 the file may be cut short; the steps after it have no {}",
                s.path.display(),
                s.rows,
                s.what,
                s.last,
                100.0 * gap / duration,
                latest.what,
                latest.path.display(),
                latest.last,
                s.what
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stream<'a>(path: &'a Path, what: &'a str, last: f64) -> Stream<'a> {
        Stream {
            path,
            what,
            first: 0.0,
            last,
            rows: 10,
        }
    }

    #[test]
    fn a_stream_ending_past_the_slack_is_warned_about_and_one_within_it_is_not() {
        let (a, b, c) = (
            Path::new("odometry.dat"),
            Path::new("measurements.dat"),
            Path::new("gps.dat"),
        );
        // 1000 s run: the slack is max(10 s, 20 s) = 20 s.
        assert_eq!(slack(1000.0), 20.0);
        assert_eq!(slack(100.0), 10.0);
        let warnings = coverage_warnings(&[
            stream(a, "odometry rows", 1000.0),
            stream(b, "measurements", 981.0),
            stream(c, "GPS fixes", 600.0),
        ]);
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        assert!(
            warnings[0].starts_with("gps.dat: its 10 GPS fixes end at t = 600.000 s, 400.000 s (40.0% of the run)"),
            "{}",
            warnings[0]
        );
        assert!(warnings[0].contains("odometry rows of odometry.dat (t = 1000.000 s)"));
        assert!(coverage_warnings(&[]).is_empty());
        let s = Stream::spanning(a, "odometry rows", [1.0, 2.0, 4.5]).unwrap();
        assert_eq!((s.first, s.last, s.rows), (1.0, 4.5, 3));
        assert!(Stream::spanning(a, "odometry rows", []).is_none());
    }
}
