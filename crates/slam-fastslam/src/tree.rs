//! A persistent (copy-on-write, path-copying) map from `u64` keys to values.
//!
//! FastSLAM keeps one landmark map per particle, and after resampling many particles are
//! copies of one parent. Montemerlo, Thrun, Koller & Wegbreit (*FastSLAM: a factored
//! solution to the simultaneous localization and mapping problem*, AAAI 2002, section 4.2)
//! share those maps through a balanced tree of landmark filters: copying a particle copies
//! a pointer, and changing one landmark copies only the nodes on the path to it, so a step
//! costs O(M log n) instead of O(M n).
//!
//! This tree is an 8-ary radix tree (the shape of Bagwell's hash array mapped trie and of
//! Clojure's persistent vector, with a smaller fan-out): a key's base-8 digits, most
//! significant first, pick the child at each level, so the depth is `ceil(log8(max key +
//! 1))` and the tree is balanced by construction. Nodes are reference counted ([`Arc`]); a
//! mutation goes through [`Arc::make_mut`], which clones a node only when another map still
//! points at it, so memory grows with what particles actually changed. Eight children (64
//! bytes of pointers) make a branch no larger than a leaf holding a landmark filter, and a
//! path copy clones eight pointers per level: on the city scenario with 10^5 landmarks and
//! 100 particles, 16 children were no faster and took 60% more memory, 32 were slower.

use std::collections::HashMap;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

const BITS: u32 = 3;
const FANOUT: usize = 1 << BITS;
const MASK: u64 = (FANOUT as u64) - 1;
const MAX_DEPTH: u32 = u64::BITS.div_ceil(BITS);

/// A node: its children inline (one allocation per branch, one pointer to follow per
/// level), or a value.
#[derive(Debug, Clone)]
enum Node<V> {
    Branch([Option<Arc<Node<V>>>; FANOUT]),
    Leaf(V),
}

impl<V> Node<V> {
    fn empty_branch() -> Self {
        Node::Branch(std::array::from_fn(|_| None))
    }
}

/// A persistent map from `u64` keys to values; cloning is O(1) and shares every node.
#[derive(Debug, Clone)]
pub struct PersistentMap<V> {
    root: Option<Arc<Node<V>>>,
    /// Number of branch levels above the leaves: keys are `< 8^depth`.
    depth: u32,
    len: usize,
}

impl<V> Default for PersistentMap<V> {
    fn default() -> Self {
        Self {
            root: None,
            depth: 1,
            len: 0,
        }
    }
}

fn digit(key: u64, level_from_bottom: u32) -> usize {
    ((key >> (BITS * level_from_bottom)) & MASK) as usize
}

fn capacity_depth(key: u64) -> u32 {
    let bits = u64::BITS - key.leading_zeros();
    bits.div_ceil(BITS).clamp(1, MAX_DEPTH)
}

impl<V: Clone> PersistentMap<V> {
    /// An empty map.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when the map has no entries.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The value at `key`.
    pub fn get(&self, key: u64) -> Option<&V> {
        if capacity_depth(key) > self.depth {
            return None;
        }
        let mut node = self.root.as_deref()?;
        for level in (0..self.depth).rev() {
            match node {
                Node::Branch(children) => node = children[digit(key, level)].as_deref()?,
                Node::Leaf(_) => return None,
            }
        }
        match node {
            Node::Leaf(v) => Some(v),
            Node::Branch(_) => None,
        }
    }

    /// True when `key` has a value.
    pub fn contains_key(&self, key: u64) -> bool {
        self.get(key).is_some()
    }

    /// Mutable access to the value at `key`, copying the shared nodes on its path first, in
    /// one walk down (a missing key may leave equal copies of the nodes above it).
    pub fn get_mut(&mut self, key: u64) -> Option<&mut V> {
        if capacity_depth(key) > self.depth {
            return None;
        }
        let mut node = Arc::make_mut(self.root.as_mut()?);
        for level in (0..self.depth).rev() {
            match node {
                Node::Branch(children) => node = Arc::make_mut(children[digit(key, level)].as_mut()?),
                Node::Leaf(_) => return None,
            }
        }
        match node {
            Node::Leaf(v) => Some(v),
            Node::Branch(_) => None,
        }
    }

    /// Insert or replace the value at `key`; returns true when the key was new.
    pub fn insert(&mut self, key: u64, value: V) -> bool {
        while capacity_depth(key) > self.depth {
            if let Some(old) = self.root.take() {
                let mut branch = Node::empty_branch();
                if let Node::Branch(children) = &mut branch {
                    children[0] = Some(old);
                }
                self.root = Some(Arc::new(branch));
            }
            self.depth += 1;
        }
        let root = self.root.get_or_insert_with(|| Arc::new(Node::empty_branch()));
        let mut node = Arc::make_mut(root);
        for level in (1..self.depth).rev() {
            let Node::Branch(children) = node else {
                unreachable_branch()
            };
            let child = children[digit(key, level)].get_or_insert_with(|| Arc::new(Node::empty_branch()));
            node = Arc::make_mut(child);
        }
        let Node::Branch(children) = node else {
            unreachable_branch()
        };
        let slot = &mut children[digit(key, 0)];
        let is_new = slot.is_none();
        *slot = Some(Arc::new(Node::Leaf(value)));
        if is_new {
            self.len += 1;
        }
        is_new
    }

    /// Remove the value at `key`; returns it when it was there. Empty branches are pruned.
    pub fn remove(&mut self, key: u64) -> Option<V> {
        let value = self.get(key)?.clone();
        let depth = self.depth;
        if let Some(root) = self.root.as_mut()
            && remove_rec(root, key, depth)
        {
            self.root = None;
        }
        self.len -= 1;
        Some(value)
    }

    /// Entries in increasing key order.
    pub fn iter(&self) -> impl Iterator<Item = (u64, &V)> {
        let mut out = Vec::with_capacity(self.len);
        if let Some(root) = self.root.as_deref() {
            collect(root, 0, &mut out);
        }
        out.into_iter()
    }

    /// Calls `f` with the address of every node of this map (branches and leaves), so that
    /// the unique nodes of many maps can be counted: the memory they really use.
    pub fn for_each_node(&self, f: &mut impl FnMut(usize)) {
        fn walk<V>(node: &Arc<Node<V>>, f: &mut impl FnMut(usize)) {
            f(Arc::as_ptr(node) as *const () as usize);
            if let Node::Branch(children) = node.as_ref() {
                for child in children.iter().flatten() {
                    walk(child, f);
                }
            }
        }
        if let Some(root) = &self.root {
            walk(root, f);
        }
    }

    /// Whether the value at `key` is the very same allocation in `self` and `other`
    /// (shared, not merely equal).
    pub fn shares_value(&self, other: &Self, key: u64) -> bool {
        match (self.get(key), other.get(key)) {
            (Some(a), Some(b)) => std::ptr::eq(a, b),
            _ => false,
        }
    }
}

/// Heap bytes of one node (a branch or a leaf holding a `V`: one allocation each, the
/// reference counts and the node).
pub fn node_bytes<V>() -> usize {
    2 * std::mem::size_of::<usize>() + std::mem::size_of::<Node<V>>()
}

#[inline(never)]
#[cold]
fn unreachable_branch() -> ! {
    // Every level above the leaves is a branch by construction of `insert`.
    unreachable!("persistent map: a leaf above the bottom level")
}

/// Remove `key` below `node` (`levels` branch levels remain); returns true when `node`
/// became empty.
fn remove_rec<V: Clone>(node: &mut Arc<Node<V>>, key: u64, levels: u32) -> bool {
    let Node::Branch(children) = Arc::make_mut(node) else {
        return true;
    };
    let d = digit(key, levels - 1);
    let child_empty = match children[d].as_mut() {
        Some(child) if levels > 1 => remove_rec(child, key, levels - 1),
        Some(_) => true,
        None => false,
    };
    if child_empty {
        children[d] = None;
    }
    children.iter().all(Option::is_none)
}

fn collect<'a, V>(node: &'a Node<V>, prefix: u64, out: &mut Vec<(u64, &'a V)>) {
    match node {
        Node::Leaf(v) => out.push((prefix, v)),
        Node::Branch(children) => {
            for (d, child) in children.iter().enumerate() {
                if let Some(child) = child {
                    collect(child, (prefix << BITS) | d as u64, out);
                }
            }
        }
    }
}

/// One node of a [`NodeTable`]: a leaf's value, or a branch's children as
/// `(digit, index of the child in the table)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum NodeRecord<V> {
    /// A value.
    Leaf(V),
    /// Children by base-8 digit.
    Branch(Vec<(u8, u32)>),
}

/// The distinct nodes of several maps, each stored once however many maps share it, and
/// children before their parents; the serialized form of a set of [`PersistentMap`]s that
/// keeps their sharing (M particles' maps after resampling cost what they share once).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeTable<V> {
    nodes: Vec<NodeRecord<V>>,
}

impl<V> NodeTable<V> {
    /// Number of distinct nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True when the table has no node.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
}

/// One map of a [`NodeTable`]: its root node, depth and number of entries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct MapRecord {
    /// Index of the root in the table (`None` for an empty map).
    pub root: Option<u32>,
    /// Branch levels above the leaves.
    pub depth: u32,
    /// Number of entries.
    pub len: usize,
}

/// Builds a [`NodeTable`] from maps, identifying shared nodes by address.
#[derive(Debug)]
pub struct NodeTableWriter<V> {
    index: HashMap<usize, u32>,
    nodes: Vec<NodeRecord<V>>,
}

impl<V: Clone> Default for NodeTableWriter<V> {
    fn default() -> Self {
        Self {
            index: HashMap::new(),
            nodes: Vec::new(),
        }
    }
}

impl<V: Clone> NodeTableWriter<V> {
    /// Add `map`'s nodes that are not in the table yet; returns how to find the map again.
    pub fn add(&mut self, map: &PersistentMap<V>) -> MapRecord {
        MapRecord {
            root: map.root.as_ref().map(|root| self.add_node(root)),
            depth: map.depth,
            len: map.len,
        }
    }

    fn add_node(&mut self, node: &Arc<Node<V>>) -> u32 {
        let address = Arc::as_ptr(node) as *const () as usize;
        if let Some(&i) = self.index.get(&address) {
            return i;
        }
        let record = match node.as_ref() {
            Node::Leaf(v) => NodeRecord::Leaf(v.clone()),
            Node::Branch(children) => NodeRecord::Branch(
                children
                    .iter()
                    .enumerate()
                    .filter_map(|(d, c)| c.as_ref().map(|c| (d as u8, self.add_node(c))))
                    .collect(),
            ),
        };
        let i = self.nodes.len() as u32;
        self.nodes.push(record);
        self.index.insert(address, i);
        i
    }

    /// The table of every node added.
    pub fn finish(self) -> NodeTable<V> {
        NodeTable { nodes: self.nodes }
    }
}

/// A state-file error about a malformed node table.
fn malformed(reason: String) -> crate::FastSlamError {
    crate::error::malformed_state("node table", reason)
}

/// A built node of a [`NodeTableReader`]: the node, its height above the leaves and its
/// number of leaves.
type BuiltNode<V> = (Arc<Node<V>>, u32, usize);

/// Rebuilds the maps of a [`NodeTable`], shared nodes shared again; checks the table is a
/// well-formed tree (children before parents, leaves only at the bottom, sizes that agree).
#[derive(Debug)]
pub struct NodeTableReader<V> {
    nodes: Vec<BuiltNode<V>>,
}

impl<V: Clone> NodeTableReader<V> {
    /// Build every node of `table`; errors say which node is malformed.
    pub fn new(table: NodeTable<V>) -> crate::Result<Self> {
        Self::build(table).map_err(malformed)
    }

    /// The map `record` describes.
    pub fn map(&self, record: &MapRecord) -> crate::Result<PersistentMap<V>> {
        self.checked_map(record).map_err(malformed)
    }

    fn build(table: NodeTable<V>) -> std::result::Result<Self, String> {
        let mut nodes: Vec<BuiltNode<V>> = Vec::with_capacity(table.nodes.len());
        for (i, record) in table.nodes.into_iter().enumerate() {
            let built = match record {
                NodeRecord::Leaf(v) => (Arc::new(Node::Leaf(v)), 0, 1),
                NodeRecord::Branch(children) => {
                    let mut slots: [Option<Arc<Node<V>>>; FANOUT] = std::array::from_fn(|_| None);
                    let (mut height, mut leaves) = (None, 0usize);
                    for (d, c) in children {
                        let child = nodes.get(c as usize).filter(|_| (c as usize) < i);
                        let (Some((node, h, n)), Some(slot)) = (child, slots.get_mut(d as usize)) else {
                            return Err(format!("node {i}: child {c} at digit {d} is not an earlier node"));
                        };
                        if slot.is_some() || height.is_some_and(|x| x != *h) {
                            return Err(format!("node {i}: digit {d} repeated or children of unequal depth"));
                        }
                        *slot = Some(node.clone());
                        height = Some(*h);
                        leaves += n;
                    }
                    let Some(h) = height else {
                        return Err(format!("node {i}: a branch without children"));
                    };
                    (Arc::new(Node::Branch(slots)), h + 1, leaves)
                }
            };
            nodes.push(built);
        }
        Ok(Self { nodes })
    }

    fn checked_map(&self, record: &MapRecord) -> std::result::Result<PersistentMap<V>, String> {
        if !(1..=MAX_DEPTH).contains(&record.depth) {
            return Err(format!("map depth {} is outside 1..={MAX_DEPTH}", record.depth));
        }
        let root = match record.root {
            None if record.len == 0 => None,
            None => return Err(format!("an empty map cannot hold {} entries", record.len)),
            Some(r) => match self.nodes.get(r as usize) {
                Some((node, h, n)) if *h == record.depth && *n == record.len => Some(node.clone()),
                Some((_, h, n)) => {
                    return Err(format!(
                        "map of depth {} with {} entries has a root of depth {h} with {n}",
                        record.depth, record.len
                    ));
                }
                None => return Err(format!("map root {r} is not in the table")),
            },
        };
        Ok(PersistentMap {
            root,
            depth: record.depth,
            len: record.len,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::{BTreeMap, HashSet};

    #[test]
    fn behaves_like_a_btreemap() {
        let mut m = PersistentMap::new();
        let mut reference = BTreeMap::new();
        let mut x: u64 = 12345;
        for i in 0..5000u64 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let key = if i % 3 == 0 { x >> 40 } else { i };
            assert_eq!(m.insert(key, i), reference.insert(key, i).is_none());
            if i % 7 == 0 {
                let k = (x >> 50) % (i + 1);
                assert_eq!(m.remove(k), reference.remove(&k));
            }
        }
        assert_eq!(m.len(), reference.len());
        let ours: Vec<(u64, u64)> = m.iter().map(|(k, v)| (k, *v)).collect();
        let theirs: Vec<(u64, u64)> = reference.iter().map(|(k, v)| (*k, *v)).collect();
        assert_eq!(ours, theirs);
        let missing = (0..).find(|k| !reference.contains_key(k)).unwrap();
        assert!(m.get_mut(missing).is_none() && m.get_mut(1 << 60).is_none());
        assert_eq!(m.len(), reference.len());
        assert_eq!(m.get(u64::MAX), None);
        m.insert(u64::MAX, 1);
        assert_eq!(m.get(u64::MAX), Some(&1));
    }

    #[test]
    fn clones_share_everything_until_written_then_copy_one_path() {
        let mut a = PersistentMap::new();
        for k in 0..4096u64 {
            a.insert(k, k as f64);
        }
        let mut b = a.clone();
        assert!(a.shares_value(&b, 100));
        *b.get_mut(100).unwrap() = -1.0;
        assert_eq!(a.get(100), Some(&100.0));
        assert_eq!(b.get(100), Some(&-1.0));
        assert!(!a.shares_value(&b, 100));
        assert!(a.shares_value(&b, 101) && a.shares_value(&b, 4095));
        // The write copied one root-to-leaf path: every branch level and the leaf.
        let mut nodes = HashSet::new();
        a.for_each_node(&mut |p| {
            nodes.insert(p);
        });
        let before = nodes.len();
        b.for_each_node(&mut |p| {
            nodes.insert(p);
        });
        assert_eq!(nodes.len() - before, b.depth as usize + 1);
    }

    #[test]
    fn a_node_table_rebuilds_maps_with_their_sharing() {
        let mut a = PersistentMap::new();
        for k in 0..300u64 {
            a.insert(k * 7, k as f64);
        }
        let mut b = a.clone();
        *b.get_mut(21).unwrap() = -1.0;
        b.insert(5000, 2.5);
        let empty = PersistentMap::<f64>::new();
        let mut writer = NodeTableWriter::default();
        let records = [writer.add(&a), writer.add(&b), writer.add(&empty)];
        let table = writer.finish();
        let mut unique = HashSet::new();
        for m in [&a, &b] {
            m.for_each_node(&mut |p| {
                unique.insert(p);
            });
        }
        assert_eq!(table.len(), unique.len(), "each shared node stored once");
        let reader = NodeTableReader::new(table.clone()).unwrap();
        let (a2, b2, e2) = (
            reader.map(&records[0]).unwrap(),
            reader.map(&records[1]).unwrap(),
            reader.map(&records[2]).unwrap(),
        );
        let entries = |m: &PersistentMap<f64>| m.iter().map(|(k, v)| (k, v.to_bits())).collect::<Vec<_>>();
        assert_eq!(entries(&a2), entries(&a));
        assert_eq!(entries(&b2), entries(&b));
        assert!(e2.is_empty());
        assert!(a2.shares_value(&b2, 14) && !a2.shares_value(&b2, 21));
        // Malformed tables and records are errors, not panics.
        assert!(
            reader
                .map(&MapRecord {
                    root: records[0].root,
                    depth: records[0].depth,
                    len: 3
                })
                .is_err()
        );
        assert!(
            reader
                .map(&MapRecord {
                    root: Some(u32::MAX),
                    depth: 3,
                    len: 0
                })
                .is_err()
        );
        let cyclic = NodeTable {
            nodes: vec![NodeRecord::Branch(vec![(0, 0)])],
        };
        assert!(NodeTableReader::<f64>::new(cyclic).is_err());
        let bad_digit = NodeTable {
            nodes: vec![NodeRecord::Leaf(1.0), NodeRecord::Branch(vec![(16, 0)])],
        };
        assert!(NodeTableReader::new(bad_digit).is_err());
    }
}
