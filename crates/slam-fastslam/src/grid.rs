//! The spatial index of a particle's map: square grid cells keyed in Morton order, each
//! holding the keys of the landmarks whose mean lies in it. The index is a persistent map
//! like the landmarks themselves, so particles share it after resampling.

use slam_core::Point2;

use crate::tree::PersistentMap;

/// Grid cell index of the coordinate `v` for cells of side `cell` (clamped to +-(2^31 - 1),
/// which only widens the search that far out).
pub(crate) fn cell_index(v: f64, cell: f64) -> i64 {
    const LIMIT: f64 = 2_147_483_647.0;
    (v / cell).floor().clamp(-LIMIT, LIMIT) as i64
}

/// Key of grid cell `(ix, iy)`: each index zigzag-encoded (0, -1, 1, -2, .. to 0, 1, 2,
/// 3, ..) and their bits interleaved (Morton's Z-order, IBM technical report, 1966), so the
/// key, and with it the depth of the cells' tree, grows with the mapped area around the
/// origin rather than with the coordinate range, and neighbouring cells share subtrees.
pub(crate) fn cell_key(ix: i64, iy: i64) -> u64 {
    fn spread(v: u64) -> u64 {
        let mut v = v & 0xFFFF_FFFF;
        v = (v | (v << 16)) & 0x0000_FFFF_0000_FFFF;
        v = (v | (v << 8)) & 0x00FF_00FF_00FF_00FF;
        v = (v | (v << 4)) & 0x0F0F_0F0F_0F0F_0F0F;
        v = (v | (v << 2)) & 0x3333_3333_3333_3333;
        (v | (v << 1)) & 0x5555_5555_5555_5555
    }
    let zigzag = |i: i64| ((i << 1) ^ (i >> 63)) as u64;
    spread(zigzag(ix)) | (spread(zigzag(iy)) << 1)
}

/// Key of the grid cell of side `cell_size` holding `p`.
pub(crate) fn cell_of(p: &Point2, cell_size: f64) -> u64 {
    cell_key(cell_index(p.x, cell_size), cell_index(p.y, cell_size))
}

/// Add `key` to the list of grid cell `cell`.
pub(crate) fn add_to_cell(cells: &mut PersistentMap<Vec<u64>>, cell: u64, key: u64) {
    match cells.get_mut(cell) {
        Some(list) => list.push(key),
        None => {
            cells.insert(cell, vec![key]);
        }
    }
}

/// Remove `key` from the list of grid cell `cell`, and the cell when its list empties.
pub(crate) fn remove_from_cell(cells: &mut PersistentMap<Vec<u64>>, cell: u64, key: u64) {
    let empty = match cells.get_mut(cell) {
        Some(list) => {
            list.retain(|&k| k != key);
            list.is_empty()
        }
        None => false,
    };
    if empty {
        cells.remove(cell);
    }
}

/// Keys of the landmarks in the grid cells overlapping the disc of `radius` around `center`.
pub(crate) fn query_cells(
    cells: &PersistentMap<Vec<u64>>,
    center: &Point2,
    radius: f64,
    cell: f64,
    out: &mut Vec<u64>,
) {
    let (x0, x1) = (cell_index(center.x - radius, cell), cell_index(center.x + radius, cell));
    let (y0, y1) = (cell_index(center.y - radius, cell), cell_index(center.y + radius, cell));
    for ix in x0..=x1 {
        for iy in y0..=y1 {
            if let Some(list) = cells.get(cell_key(ix, iy)) {
                out.extend_from_slice(list);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashSet;

    use super::*;

    #[test]
    fn cell_keys_are_distinct_and_grow_with_the_distance_from_the_origin() {
        let mut seen = HashSet::new();
        for ix in -64..64 {
            for iy in -64..64 {
                let key = cell_key(ix, iy);
                assert!(seen.insert(key), "({ix}, {iy}) repeats key {key}");
                // |i| <= 64: zigzag < 2^7 per axis, so the key has at most 14 bits.
                assert!(key < 1 << 14, "({ix}, {iy}) -> {key}");
            }
        }
        let far = i64::from(i32::MAX);
        let corners = [(far, far), (-far, -far), (far, -far), (-far, far)];
        let keys: HashSet<u64> = corners.iter().map(|&(x, y)| cell_key(x, y)).collect();
        assert_eq!(keys.len(), 4);
        assert_eq!(cell_index(-0.5, 5.0), -1);
        assert_eq!(cell_index(1e300, 5.0), far);
        assert_eq!(cell_index(-1e300, 5.0), -far);
    }
}
