//! EKF SLAM: the robot pose and every landmark in one joint Gaussian.
//!
//! The filter arrives with the EKF issue; it builds on `slam-core` models.
