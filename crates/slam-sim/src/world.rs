//! Worlds of point landmarks, and a uniform-grid index for range queries.

use std::collections::HashMap;

use rand::{Rng, RngExt};
use slam_core::{LandmarkId, LandmarkPosition, Point2};

use crate::error::{Result, SimError};

/// The landmarks of a simulated world, with ids `0..n` in the order given.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    /// The landmarks.
    pub landmarks: Vec<LandmarkPosition>,
}

impl World {
    /// A world with the given landmark positions, ids `0..n`.
    pub fn given(points: &[Point2]) -> Result<Self> {
        if let Some(p) = points.iter().find(|p| !p.x.is_finite() || !p.y.is_finite()) {
            return Err(SimError::invalid(
                "landmark position",
                format!("({}, {}) is not finite", p.x, p.y),
            ));
        }
        Ok(Self {
            landmarks: points
                .iter()
                .enumerate()
                .map(|(i, p)| LandmarkPosition {
                    id: LandmarkId(i),
                    position: *p,
                })
                .collect(),
        })
    }

    /// `n` landmarks drawn uniformly from the box `[min.x, max.x) x [min.y, max.y)`.
    pub fn uniform<R: Rng + ?Sized>(n: usize, min: Point2, max: Point2, rng: &mut R) -> Result<Self> {
        check_box(min, max)?;
        let points: Vec<Point2> = (0..n)
            .map(|_| {
                Point2::new(
                    min.x + (max.x - min.x) * rng.random::<f64>(),
                    min.y + (max.y - min.y) * rng.random::<f64>(),
                )
            })
            .collect();
        Self::given(&points)
    }

    /// `n` landmarks at integer coordinates drawn uniformly from `0..size` on both axes (the
    /// classroom world; two landmarks may share a cell, as in the original exercise).
    pub fn uniform_integer<R: Rng + ?Sized>(n: usize, size: u32, rng: &mut R) -> Result<Self> {
        if size == 0 {
            return Err(SimError::invalid("world size", "must be at least 1"));
        }
        let points: Vec<Point2> = (0..n)
            .map(|_| {
                Point2::new(
                    f64::from(rng.random_range(0..size)),
                    f64::from(rng.random_range(0..size)),
                )
            })
            .collect();
        Self::given(&points)
    }

    /// `nx * ny` landmarks on a grid with the given spacing, starting at `origin`, row by row.
    pub fn grid(nx: usize, ny: usize, spacing: f64, origin: Point2) -> Result<Self> {
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(SimError::invalid(
                "grid spacing",
                format!("{spacing} must be finite and > 0"),
            ));
        }
        let points: Vec<Point2> = (0..ny)
            .flat_map(|j| {
                (0..nx).map(move |i| Point2::new(origin.x + i as f64 * spacing, origin.y + j as f64 * spacing))
            })
            .collect();
        Self::given(&points)
    }

    /// A grid index of the landmarks with square cells of side `cell` (use the sensor's
    /// maximum range).
    pub fn index(&self, cell: f64) -> Result<GridIndex> {
        GridIndex::new(&self.landmarks, cell)
    }
}

fn check_box(min: Point2, max: Point2) -> Result<()> {
    if min.x.is_finite()
        && min.y.is_finite()
        && max.x.is_finite()
        && max.y.is_finite()
        && min.x < max.x
        && min.y < max.y
    {
        Ok(())
    } else {
        Err(SimError::invalid(
            "landmark box",
            format!("({min}) .. ({max}) is empty or not finite"),
        ))
    }
}

/// Landmarks bucketed into square cells, so that the landmarks near a point are found in
/// time proportional to their number, not to the size of the world (a uniform grid,
/// Bentley & Friedman, *Data structures for range searching*, ACM Comput. Surv. 11(4), 1979).
#[derive(Debug, Clone)]
pub struct GridIndex {
    cell: f64,
    cells: HashMap<(i64, i64), Vec<usize>>,
}

impl GridIndex {
    /// Index `landmarks` (by position in the slice) with cells of side `cell`.
    pub fn new(landmarks: &[LandmarkPosition], cell: f64) -> Result<Self> {
        if !(cell.is_finite() && cell > 0.0) {
            return Err(SimError::invalid(
                "grid index cell size",
                format!("{cell} must be finite and > 0"),
            ));
        }
        let mut cells: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        for (i, l) in landmarks.iter().enumerate() {
            cells.entry(Self::key(cell, &l.position)).or_default().push(i);
        }
        Ok(Self { cell, cells })
    }

    fn key(cell: f64, p: &Point2) -> (i64, i64) {
        ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64)
    }

    /// Indices of every landmark within `radius` of `center` (and possibly a few more just
    /// outside: callers test the exact distance), in increasing index order.
    pub fn near(&self, center: &Point2, radius: f64) -> Vec<usize> {
        let reach = (radius / self.cell).ceil() as i64;
        let (cx, cy) = Self::key(self.cell, center);
        let mut out: Vec<usize> = (cx - reach..=cx + reach)
            .flat_map(|x| (cy - reach..=cy + reach).map(move |y| (x, y)))
            .filter_map(|k| self.cells.get(&k))
            .flatten()
            .copied()
            .collect();
        out.sort_unstable();
        out
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn grid_index_finds_exactly_the_brute_force_neighbours() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let world = World::uniform(2000, Point2::new(-100.0, -50.0), Point2::new(100.0, 50.0), &mut rng).unwrap();
        let index = world.index(7.0).unwrap();
        for _ in 0..50 {
            let c = Point2::new(rng.random_range(-110.0..110.0), rng.random_range(-60.0..60.0));
            let found: Vec<usize> = index
                .near(&c, 7.0)
                .into_iter()
                .filter(|&i| (world.landmarks[i].position - c).norm() <= 7.0)
                .collect();
            let brute: Vec<usize> = (0..world.landmarks.len())
                .filter(|&i| (world.landmarks[i].position - c).norm() <= 7.0)
                .collect();
            assert_eq!(found, brute);
        }
    }

    #[test]
    fn layouts_have_the_requested_counts_and_bounds() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let w = World::uniform_integer(5, 100, &mut rng).unwrap();
        assert_eq!(w.landmarks.len(), 5);
        assert!(
            w.landmarks
                .iter()
                .all(|l| l.position.x.fract() == 0.0 && (0.0..100.0).contains(&l.position.y))
        );
        let g = World::grid(3, 2, 5.0, Point2::new(1.0, 1.0)).unwrap();
        assert_eq!(g.landmarks[5].position, Point2::new(11.0, 6.0));
        assert!(World::given(&[Point2::new(f64::NAN, 0.0)]).is_err());
        assert!(World::uniform(1, Point2::new(0.0, 0.0), Point2::new(0.0, 1.0), &mut rng).is_err());
    }
}
