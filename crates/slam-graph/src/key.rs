//! Typed variable keys: a pose and a landmark with the same number are different variables.

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Serialize};
use slam_core::{Point2, Pose2};

use crate::values::Values;

/// The key of a robot pose variable ([`Pose2`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct PoseKey(pub u64);

/// The key of a landmark position variable ([`Point2`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct PointKey(pub u64);

/// Either kind of variable key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Key {
    /// A pose.
    Pose(PoseKey),
    /// A landmark.
    Point(PointKey),
}

impl Key {
    /// Tangent-space dimension of the variable: 3 for a pose, 2 for a point.
    pub fn dim(&self) -> usize {
        match self {
            Key::Pose(_) => 3,
            Key::Point(_) => 2,
        }
    }
}

impl From<PoseKey> for Key {
    fn from(k: PoseKey) -> Self {
        Key::Pose(k)
    }
}

impl From<PointKey> for Key {
    fn from(k: PointKey) -> Self {
        Key::Point(k)
    }
}

impl fmt::Display for PoseKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "pose {}", self.0)
    }
}

impl fmt::Display for PointKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "landmark {}", self.0)
    }
}

impl fmt::Display for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Key::Pose(k) => k.fmt(f),
            Key::Point(k) => k.fmt(f),
        }
    }
}

/// A key type with the value type it stands for, so [`crate::Values`] can be
/// indexed by either kind of key with static typing.
pub trait VariableKey: Copy + Ord + Into<Key> {
    /// The value of the variable.
    type Value: Copy;
    /// The map of [`Values`] that holds variables of this kind.
    fn map(values: &Values) -> &BTreeMap<Self, Self::Value>;
    /// Mutable access to that map.
    fn map_mut(values: &mut Values) -> &mut BTreeMap<Self, Self::Value>;
}

impl VariableKey for PoseKey {
    type Value = Pose2;
    fn map(values: &Values) -> &BTreeMap<Self, Pose2> {
        &values.poses
    }
    fn map_mut(values: &mut Values) -> &mut BTreeMap<Self, Pose2> {
        &mut values.poses
    }
}

impl VariableKey for PointKey {
    type Value = Point2;
    fn map(values: &Values) -> &BTreeMap<Self, Point2> {
        &values.points
    }
    fn map_mut(values: &mut Values) -> &mut BTreeMap<Self, Point2> {
        &mut values.points
    }
}
