//! A persistent singly linked list of poses: each particle's path, shared with its
//! ancestors after resampling (Montemerlo et al. 2002 keep the path posterior the same way).

use std::sync::Arc;

use slam_core::Pose2;

#[derive(Debug)]
struct PathNode {
    time: f64,
    pose: Pose2,
    previous: Option<Arc<PathNode>>,
}

impl Drop for PathNode {
    /// Drop long chains iteratively: a recursive drop of a 10^5-pose path would overflow
    /// the stack.
    fn drop(&mut self) {
        let mut next = self.previous.take();
        while let Some(node) = next {
            match Arc::try_unwrap(node) {
                Ok(mut owned) => next = owned.previous.take(),
                Err(_) => break,
            }
        }
    }
}

/// A particle's path, newest pose first; cloning is O(1).
#[derive(Debug, Clone, Default)]
pub struct Path {
    head: Option<Arc<PathNode>>,
    len: usize,
}

impl Path {
    /// A path with one pose.
    pub fn start(time: f64, pose: Pose2) -> Self {
        let mut p = Self::default();
        p.push(time, pose);
        p
    }

    /// Append a pose.
    pub fn push(&mut self, time: f64, pose: Pose2) {
        let previous = self.head.take();
        self.head = Some(Arc::new(PathNode { time, pose, previous }));
        self.len += 1;
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when the path has no pose.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// `(time, pose)` in time order (oldest first).
    pub fn to_vec(&self) -> Vec<(f64, Pose2)> {
        let mut out = Vec::with_capacity(self.len);
        let mut node = self.head.as_deref();
        while let Some(n) = node {
            out.push((n.time, n.pose));
            node = n.previous.as_deref();
        }
        out.reverse();
        out
    }
}
