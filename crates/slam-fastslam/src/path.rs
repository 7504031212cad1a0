//! A persistent singly linked list of poses: each particle's path, shared with its
//! ancestors after resampling (Montemerlo et al. 2002 keep the path posterior the same way).
//!
//! The list is unrolled: a node holds up to [`CHUNK`] consecutive poses, and a path appends
//! to its newest node in place while it is that node's only owner (`Arc::get_mut`); a node
//! shared with another path (after resampling) is never changed, and the next pose starts a
//! node of its own. A step then costs one allocation per particle per [`CHUNK`] poses (and
//! one per particle after each resampling) instead of one per particle, and dropping a
//! dead branch frees `CHUNK` poses at a time: on UTIAS robot 1 (about 98,000 steps), one
//! node per pose had FastSLAM 2.0 spend 44% of its time in `malloc`, `free` and the
//! nodes' drop.

use std::collections::HashMap;
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use slam_core::Pose2;

/// Most poses one node of a [`Path`] holds.
pub const CHUNK: usize = 64;

#[derive(Debug)]
struct PathNode {
    /// Consecutive poses `(time, pose)`, oldest first; never empty.
    poses: Vec<(f64, Pose2)>,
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

    /// Append a pose: in place when this path alone holds its newest node and the node has
    /// room, else in a new node.
    pub fn push(&mut self, time: f64, pose: Pose2) {
        self.len += 1;
        if let Some(node) = self.head.as_mut().and_then(Arc::get_mut)
            && node.poses.len() < CHUNK
        {
            node.poses.push((time, pose));
            return;
        }
        let previous = self.head.take();
        let mut poses = Vec::with_capacity(4);
        poses.push((time, pose));
        self.head = Some(Arc::new(PathNode { poses, previous }));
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
            out.extend(n.poses.iter().rev());
            node = n.previous.as_deref();
        }
        out.reverse();
        out
    }
}

/// One pose of a [`PathTable`] and the index of the pose before it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PathNodeRecord {
    /// Time of the pose.
    pub time: f64,
    /// The pose.
    pub pose: Pose2,
    /// Index of the previous pose in the table (an earlier entry).
    pub previous: Option<u32>,
}

/// The distinct poses of several paths, each stored once however many paths share it,
/// oldest first: the serialized form of particles' paths that keeps their common ancestry.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PathTable {
    nodes: Vec<PathNodeRecord>,
}

impl PathTable {
    /// Number of distinct poses.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True when the table has no pose.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
}

/// One path of a [`PathTable`]: its newest pose and its length.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PathRecord {
    /// Index of the newest pose (`None` for an empty path).
    pub head: Option<u32>,
    /// Number of poses.
    pub len: usize,
}

/// Builds a [`PathTable`], identifying shared poses by address.
#[derive(Debug, Default)]
pub struct PathTableWriter {
    index: HashMap<usize, u32>,
    nodes: Vec<PathNodeRecord>,
}

impl PathTableWriter {
    /// Add the poses of `path` that are not in the table yet (iteratively: paths are long).
    /// A node is identified by its address; the index of its newest pose stands for it.
    pub fn add(&mut self, path: &Path) -> PathRecord {
        let mut fresh = Vec::new();
        let mut node = path.head.as_ref();
        let mut known = None;
        while let Some(n) = node {
            if let Some(&i) = self.index.get(&(Arc::as_ptr(n) as usize)) {
                known = Some(i);
                break;
            }
            fresh.push(n);
            node = n.previous.as_ref();
        }
        let mut previous = known;
        for n in fresh.into_iter().rev() {
            for &(time, pose) in &n.poses {
                let i = self.nodes.len() as u32;
                self.nodes.push(PathNodeRecord { time, pose, previous });
                previous = Some(i);
            }
            if let Some(last) = previous {
                self.index.insert(Arc::as_ptr(n) as usize, last);
            }
        }
        PathRecord {
            head: previous,
            len: path.len,
        }
    }

    /// The table of every pose added.
    pub fn finish(self) -> PathTable {
        PathTable { nodes: self.nodes }
    }
}

/// Rebuilds the paths of a [`PathTable`], shared poses shared again.
#[derive(Debug)]
pub struct PathTableReader {
    /// Each pose with the length of the path it ends.
    nodes: Vec<(Arc<PathNode>, usize)>,
}

impl PathTableReader {
    /// Build every pose of `table`; a pose must follow the one it points back to.
    pub fn new(table: PathTable) -> crate::Result<Self> {
        let mut nodes: Vec<(Arc<PathNode>, usize)> = Vec::with_capacity(table.nodes.len());
        for (i, record) in table.nodes.into_iter().enumerate() {
            let (previous, len) = match record.previous {
                None => (None, 1),
                Some(p) => match nodes.get(p as usize).filter(|_| (p as usize) < i) {
                    Some((node, len)) => (Some(node.clone()), len + 1),
                    None => return Err(malformed(format!("pose {i} points back to {p}, not an earlier pose"))),
                },
            };
            // One pose per node: any pose may be where paths branch.
            let node = Arc::new(PathNode {
                poses: vec![(record.time, record.pose)],
                previous,
            });
            nodes.push((node, len));
        }
        Ok(Self { nodes })
    }

    /// The path `record` describes.
    pub fn path(&self, record: &PathRecord) -> crate::Result<Path> {
        let (head, len) = match record.head {
            None => (None, 0),
            Some(h) => match self.nodes.get(h as usize) {
                Some((node, len)) => (Some(node.clone()), *len),
                None => return Err(malformed(format!("path head {h} is not in the table"))),
            },
        };
        if len != record.len {
            return Err(malformed(format!("a path of {} poses has {len}", record.len)));
        }
        Ok(Path { head, len })
    }
}

fn malformed(reason: String) -> crate::FastSlamError {
    crate::error::malformed_state("path table", reason)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    fn nodes(path: &Path) -> usize {
        let (mut n, mut node) = (0, path.head.as_deref());
        while let Some(x) = node {
            n += 1;
            node = x.previous.as_deref();
        }
        n
    }

    /// Pushes fill a node in place up to `CHUNK` poses while one path owns it; a shared node
    /// is left as it is, and each path sees exactly its own poses, also after a table round
    /// trip.
    #[test]
    fn an_unshared_node_fills_in_place_and_a_shared_one_never_changes() {
        let pose = |k: usize| Pose2::new(k as f64, -(k as f64), 0.001 * k as f64);
        let mut a = Path::start(0.0, pose(0));
        let mut expected_a = vec![(0.0, pose(0))];
        for k in 1..70 {
            a.push(k as f64, pose(k));
            expected_a.push((k as f64, pose(k)));
        }
        assert_eq!((a.len(), nodes(&a)), (70, 2));
        let mut b = a.clone();
        let mut expected_b = expected_a.clone();
        for k in 70..75 {
            a.push(k as f64, pose(k));
            expected_a.push((k as f64, pose(k)));
            b.push(-(k as f64), pose(1000 + k));
            expected_b.push((-(k as f64), pose(1000 + k)));
        }
        assert_eq!(a.to_vec(), expected_a);
        assert_eq!(b.to_vec(), expected_b);
        assert_eq!((nodes(&a), nodes(&b)), (3, 3), "each branch starts one node of its own");
        let mut writer = PathTableWriter::default();
        let records = [writer.add(&a), writer.add(&b)];
        let table = writer.finish();
        assert_eq!(table.len(), 70 + 5 + 5, "the common 70 poses are stored once");
        let reader = PathTableReader::new(table).unwrap();
        let (mut ra, rb) = (reader.path(&records[0]).unwrap(), reader.path(&records[1]).unwrap());
        drop(reader);
        assert_eq!(ra.to_vec(), expected_a);
        assert_eq!(rb.to_vec(), expected_b);
        ra.push(99.0, pose(99));
        expected_a.push((99.0, pose(99)));
        assert_eq!((ra.to_vec(), rb.to_vec()), (expected_a, expected_b));
    }

    #[test]
    fn a_path_table_keeps_common_ancestry_once() {
        let mut trunk = Path::start(0.0, Pose2::identity());
        for k in 1..50 {
            trunk.push(k as f64, Pose2::new(k as f64, 0.0, 0.1));
        }
        let (mut a, mut b) = (trunk.clone(), trunk.clone());
        a.push(50.0, Pose2::new(0.0, 1.0, 0.0));
        b.push(50.0, Pose2::new(0.0, -1.0, 0.0));
        b.push(51.0, Pose2::new(0.0, -2.0, 0.0));
        let mut writer = PathTableWriter::default();
        let records = [
            writer.add(&a),
            writer.add(&b),
            writer.add(&trunk),
            writer.add(&Path::default()),
        ];
        let table = writer.finish();
        assert_eq!(table.len(), 50 + 1 + 2);
        let reader = PathTableReader::new(table).unwrap();
        for (record, path) in records.iter().zip([&a, &b, &trunk, &Path::default()]) {
            assert_eq!(reader.path(record).unwrap().to_vec(), path.to_vec());
        }
        assert!(reader.path(&PathRecord { head: Some(3), len: 9 }).is_err());
        let looped = PathTable {
            nodes: vec![PathNodeRecord {
                time: 0.0,
                pose: Pose2::identity(),
                previous: Some(0),
            }],
        };
        assert!(PathTableReader::new(looped).is_err());
    }
}
