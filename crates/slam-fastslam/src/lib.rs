//! FastSLAM 1.0 and 2.0: a particle filter over paths with per-particle landmark EKFs.
//!
//! The filters arrive with the FastSLAM issue; they build on `slam-core` models.
