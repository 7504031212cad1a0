//! CSV tables of an estimate: one for the path, one for the map, one for its error over time.

use std::fmt::Write as _;
use std::path::Path;

use slam_core::{EstimatedLandmark, EstimatedPose};

use crate::error::Result;
use crate::evaluation::PoseError;
use crate::export::write_text;

fn optional<const N: usize>(values: Option<[f64; N]>) -> String {
    match values {
        Some(v) => v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(","),
        None => vec![""; N].join(","),
    }
}

/// `time,x,y,theta,cov_xx,cov_xy,cov_xtheta,cov_yy,cov_ytheta,cov_thetatheta`; the
/// covariance columns are empty where the back end gives none.
pub fn poses_csv(poses: &[EstimatedPose]) -> String {
    let mut out = String::from("time,x,y,theta,cov_xx,cov_xy,cov_xtheta,cov_yy,cov_ytheta,cov_thetatheta\n");
    for p in poses {
        let cov = p
            .covariance
            .map(|c| [c[(0, 0)], c[(0, 1)], c[(0, 2)], c[(1, 1)], c[(1, 2)], c[(2, 2)]]);
        let _ = writeln!(
            out,
            "{},{},{},{},{}",
            p.time,
            p.pose.x,
            p.pose.y,
            p.pose.theta,
            optional(cov)
        );
    }
    out
}

/// `id,x,y,cov_xx,cov_xy,cov_yy`.
pub fn landmarks_csv(landmarks: &[EstimatedLandmark]) -> String {
    let mut out = String::from("id,x,y,cov_xx,cov_xy,cov_yy\n");
    for l in landmarks {
        let cov = l.covariance.map(|c| [c[(0, 0)], c[(0, 1)], c[(1, 1)]]);
        let _ = writeln!(out, "{},{},{},{}", l.id.0, l.position.x, l.position.y, optional(cov));
    }
    out
}

/// `time,aligned_error,unaligned_error,nees`: the position error of every matched pose
/// ([`crate::evaluation::errors_over_time`]); `nees` is empty where undefined.
pub fn errors_csv(errors: &[PoseError]) -> String {
    let mut out = String::from(
        "time,aligned_error,unaligned_error,nees
",
    );
    for e in errors {
        let nees = e.nees.map(|v| v.to_string()).unwrap_or_default();
        let _ = writeln!(out, "{},{},{},{nees}", e.time, e.aligned, e.unaligned);
    }
    out
}

/// Write [`errors_csv`] to `path`.
pub fn write_errors_csv(path: &Path, errors: &[PoseError]) -> Result<()> {
    write_text(path, &errors_csv(errors))
}

/// Write [`poses_csv`] to `path`.
pub fn write_poses_csv(path: &Path, poses: &[EstimatedPose]) -> Result<()> {
    write_text(path, &poses_csv(poses))
}

/// Write [`landmarks_csv`] to `path`.
pub fn write_landmarks_csv(path: &Path, landmarks: &[EstimatedLandmark]) -> Result<()> {
    write_text(path, &landmarks_csv(landmarks))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use nalgebra::Matrix3;
    use slam_core::Pose2;

    #[test]
    fn rows_have_one_field_per_header_column() {
        let poses = [
            EstimatedPose {
                time: 0.5,
                pose: Pose2::new(1.0, 2.0, 0.25),
                covariance: Some(Matrix3::identity()),
            },
            EstimatedPose {
                time: 1.0,
                pose: Pose2::new(1.0, 2.0, 0.25),
                covariance: None,
            },
        ];
        let text = poses_csv(&poses);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[1], "0.5,1,2,0.25,1,0,0,1,0,1");
        assert!(lines.iter().all(|l| l.split(',').count() == 10));
    }
}
