//! Data association for SLAM: which observation belongs to which landmark.
//!
//! Strategies (known ids, nearest neighbour, Mahalanobis gating, GNN, JCBB, maximum
//! likelihood) arrive with the association issue; this crate is the seam they plug into.
