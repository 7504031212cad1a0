//! [`Values`]: the current estimate of every variable of a graph.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use slam_core::{Point2, Pose2};

use crate::key::{Key, PointKey, PoseKey, VariableKey};

/// Poses and landmark positions by key, the estimate an optimizer starts from and returns
/// (GTSAM's `Values`). Iteration is in key order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Values {
    pub(crate) poses: BTreeMap<PoseKey, Pose2>,
    pub(crate) points: BTreeMap<PointKey, Point2>,
}

impl Values {
    /// No variables.
    pub fn new() -> Self {
        Self::default()
    }

    /// Insert or replace a variable; returns the previous value.
    pub fn insert<K: VariableKey>(&mut self, key: K, value: K::Value) -> Option<K::Value> {
        K::map_mut(self).insert(key, value)
    }

    /// The value of a variable, if present.
    pub fn get<K: VariableKey>(&self, key: K) -> Option<K::Value> {
        K::map(self).get(&key).copied()
    }

    /// True when the variable has a value.
    pub fn contains(&self, key: Key) -> bool {
        match key {
            Key::Pose(k) => self.poses.contains_key(&k),
            Key::Point(k) => self.points.contains_key(&k),
        }
    }

    /// The poses in key order.
    pub fn poses(&self) -> impl Iterator<Item = (PoseKey, Pose2)> + '_ {
        self.poses.iter().map(|(k, v)| (*k, *v))
    }

    /// The landmark positions in key order.
    pub fn points(&self) -> impl Iterator<Item = (PointKey, Point2)> + '_ {
        self.points.iter().map(|(k, v)| (*k, *v))
    }

    /// Number of poses.
    pub fn num_poses(&self) -> usize {
        self.poses.len()
    }

    /// Number of landmarks.
    pub fn num_points(&self) -> usize {
        self.points.len()
    }

    /// Total number of variables.
    pub fn len(&self) -> usize {
        self.poses.len() + self.points.len()
    }

    /// True when there are no variables.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
