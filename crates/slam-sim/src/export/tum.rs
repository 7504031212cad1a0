//! TUM RGB-D trajectory files (Sturm et al., IROS 2012): one pose per line,
//! `t x y z qx qy qz qw`, here with `z = 0` and the heading as a rotation about z,
//! `q = (0, 0, sin(theta / 2), cos(theta / 2))`. The `evo` tools read them
//! (`evo_ape tum reference.tum estimate.tum --align --plot`).

#![deny(clippy::indexing_slicing)]

use std::fmt::Write as _;
use std::path::Path;

use slam_core::{Estimate, GroundTruth, Pose2};

use crate::datasets::parse::rows;
use crate::error::Result;
use crate::export::{read_text, write_text};

/// A timestamped planar pose.
pub type TimedPose = (f64, Pose2);

/// The estimate's path.
pub fn estimate_trajectory(estimate: &Estimate) -> Vec<TimedPose> {
    estimate.poses.iter().map(|p| (p.time, p.pose)).collect()
}

/// The reference path; a reference without heading (GPS) is written with heading 0, so
/// only its positions are meaningful (`evo_ape` without `--pose_relation full`).
pub fn reference_trajectory(truth: &GroundTruth) -> Vec<TimedPose> {
    truth
        .poses
        .iter()
        .map(|r| (r.time, Pose2::new(r.position.x, r.position.y, r.heading.unwrap_or(0.0))))
        .collect()
}

/// The TUM text of `poses`, numbers in shortest round-trip form.
pub fn to_tum_string(poses: &[TimedPose]) -> String {
    let mut out = String::with_capacity(poses.len() * 64);
    out.push_str("# timestamp tx ty tz qx qy qz qw\n");
    for (t, p) in poses {
        let (s, c) = (0.5 * p.theta).sin_cos();
        let _ = writeln!(out, "{t} {} {} 0 0 0 {s} {c}", p.x, p.y);
    }
    out
}

/// Write `poses` as a TUM file.
pub fn write_tum(path: &Path, poses: &[TimedPose]) -> Result<()> {
    write_text(path, &to_tum_string(poses))
}

/// Parse TUM text; `path` names the source in errors (`FILE:LINE: reason`). Blank lines
/// and `#` comments are skipped; the heading is the yaw of the quaternion,
/// `atan2(2 (qw qz + qx qy), 1 - 2 (qy^2 + qz^2))`.
pub fn parse_tum(text: &str, path: &Path) -> Result<Vec<TimedPose>> {
    rows(text.as_bytes(), path, |line| {
        let [t, x, y, _z, qx, qy, qz, qw]: [f64; 8] = line.numbers(0)?;
        let yaw = (2.0 * (qw * qz + qx * qy)).atan2(1.0 - 2.0 * (qy * qy + qz * qz));
        Ok((t, Pose2::new(x, y, yaw)))
    })
}

/// Read a TUM file.
pub fn read_tum(path: &Path) -> Result<Vec<TimedPose>> {
    parse_tum(&read_text(path)?, path)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn bad_lines_are_reported_with_file_and_line() {
        let err = parse_tum("# header\n0 1 2 0 0 0 0 1\n1 2 3 0 0 0 x 1\n", Path::new("t.tum")).unwrap_err();
        assert_eq!(err.to_string(), "t.tum:3: `x` is not a finite number");
        let err = parse_tum("0 1 2 0 0 0 1\n", Path::new("t.tum")).unwrap_err();
        assert!(err.to_string().starts_with("t.tum:1: expected 8 numbers"), "{err}");
    }

    #[test]
    fn quaternion_yaw_is_the_heading() {
        let q = (0.3f64).sin_cos();
        let text = format!("5 1 2 0 0 0 {} {}\n", q.0, q.1);
        let poses = parse_tum(&text, Path::new("x")).unwrap();
        assert!((poses[0].1.theta - 0.6).abs() < 1e-15);
    }
}
