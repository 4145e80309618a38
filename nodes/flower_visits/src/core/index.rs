//! A KD-tree (kiddo) over 3D points that grows as points arrive and tolerates any number
//! of points at exactly the same position.
//!
//! kiddo's mutable tree keeps fixed-size leaf buckets and cannot split more than a
//! bucket's worth of identical points (a landed insect, a trajectory repeated by a
//! client). The tree therefore holds each distinct position once; the points that share
//! a position are chained behind its first point.
//!
//! It serves flower-head detection (single linkage over the SfM cloud, at whatever link
//! distance the parameters give). The trajectories' points live in the grid of
//! [`super::grid`] instead: for the visit radius it answers about 4× faster (the
//! benchmark `query_latency` measures both on the same points).

use kiddo::float::kdtree::KdTree;
use kiddo::SquaredEuclidean;
use std::collections::HashMap;

/// Points per leaf bucket of the tree (kiddo's default).
const BUCKET: usize = 32;

/// The end of a chain of points that share a position.
const NO_POINT: u32 = u32::MAX;

/// A growing spatial index over points numbered 0, 1, 2… in insertion order.
pub struct PointIndex {
    tree: KdTree<f64, u32, 3, BUCKET, u32>,
    /// Bit pattern of a distinct position → its first point.
    first_at: HashMap<[u64; 3], u32>,
    /// Point → the next point at the same position, or [`NO_POINT`].
    next_same: Vec<u32>,
    /// Point → the last point of its position's chain (kept for the chain's first point).
    last_same: Vec<u32>,
    /// One bit per point: set on the first point of a position that others share, so a
    /// query reads `next_same` (a cache miss per hit on 2 M points) only for those.
    shared: Vec<u64>,
}

impl Default for PointIndex {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for PointIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PointIndex")
            .field("points", &self.next_same.len())
            .field("distinct_positions", &self.first_at.len())
            .finish()
    }
}

/// `-0.0` and `0.0` are the same position for the tree; give them one bit pattern.
fn position_key(p: &[f64; 3]) -> [u64; 3] {
    [
        (p[0] + 0.0).to_bits(),
        (p[1] + 0.0).to_bits(),
        (p[2] + 0.0).to_bits(),
    ]
}

impl PointIndex {
    /// An empty index.
    pub fn new() -> Self {
        PointIndex {
            tree: KdTree::new(),
            first_at: HashMap::new(),
            next_same: Vec::new(),
            last_same: Vec::new(),
            shared: Vec::new(),
        }
    }

    /// Points added so far (the next point's number).
    pub fn len(&self) -> usize {
        self.next_same.len()
    }

    /// Whether no point was added.
    pub fn is_empty(&self) -> bool {
        self.next_same.is_empty()
    }

    /// Adds a point and returns its number, or `None` (nothing added) when a coordinate
    /// is not finite or the index is full (2^32 - 1 points).
    pub fn add(&mut self, position: [f64; 3]) -> Option<u32> {
        if !position.iter().all(|c| c.is_finite()) {
            return None;
        }
        let id = u32::try_from(self.next_same.len())
            .ok()
            .filter(|&id| id != NO_POINT)?;
        self.next_same.push(NO_POINT);
        self.last_same.push(id);
        if id % 64 == 0 {
            self.shared.push(0);
        }
        match self.first_at.get(&position_key(&position)) {
            Some(&first) => {
                let last = self.last_same[first as usize];
                self.next_same[last as usize] = id;
                self.last_same[first as usize] = id;
                self.shared[first as usize / 64] |= 1 << (first % 64);
            }
            None => {
                self.first_at.insert(position_key(&position), id);
                self.tree.add(&position, id);
            }
        }
        Some(id)
    }

    /// Appends to `out` the number of every point within `radius_m` of `centre`
    /// (boundary included), in no particular order.
    pub fn within(&self, centre: &[f64; 3], radius_m: f64, out: &mut Vec<u32>) {
        if radius_m.is_nan() || radius_m < 0.0 || !centre.iter().all(|c| c.is_finite()) {
            return;
        }
        for neighbour in self
            .tree
            .within_unsorted::<SquaredEuclidean>(centre, radius_m * radius_m)
        {
            let first = neighbour.item;
            out.push(first);
            if self.shared[first as usize / 64] & (1 << (first % 64)) != 0 {
                let mut point = self.next_same[first as usize];
                while point != NO_POINT {
                    out.push(point);
                    point = self.next_same[point as usize];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn many_identical_points_are_all_found() {
        let mut index = PointIndex::new();
        for _ in 0..10 * BUCKET {
            index.add([0.0, 1.0, 2.0]);
            index.add([-0.0, 1.0, 2.0]);
        }
        index.add([0.5, 1.0, 2.0]);
        let mut hits = Vec::new();
        index.within(&[0.0, 1.0, 2.0], 0.1, &mut hits);
        assert_eq!(hits.len(), 20 * BUCKET);
        hits.clear();
        index.within(&[0.0, 1.0, 2.0], 0.5, &mut hits);
        assert_eq!(hits.len(), 20 * BUCKET + 1, "the boundary is inside");
    }

    #[test]
    fn non_finite_points_and_radii_are_refused() {
        let mut index = PointIndex::new();
        assert_eq!(index.add([f64::NAN, 0.0, 0.0]), None);
        assert_eq!(index.add([0.0, f64::INFINITY, 0.0]), None);
        assert_eq!(index.add([0.0, 0.0, 0.0]), Some(0));
        let mut hits = Vec::new();
        index.within(&[0.0, 0.0, 0.0], f64::NAN, &mut hits);
        index.within(&[0.0, 0.0, 0.0], -1.0, &mut hits);
        index.within(&[f64::NAN, 0.0, 0.0], 1.0, &mut hits);
        assert!(hits.is_empty());
    }

    #[test]
    fn matches_brute_force_on_a_plane_of_equal_x() {
        // Every point shares x = 0: the tree must still split on the other axes.
        let mut index = PointIndex::new();
        let mut points = Vec::new();
        for i in 0..2000u32 {
            let p = [0.0, f64::from(i % 50) * 0.01, f64::from(i / 50) * 0.01];
            points.push(p);
            index.add(p);
        }
        let centre = [0.0, 0.2, 0.2];
        let mut hits = Vec::new();
        index.within(&centre, 0.05, &mut hits);
        hits.sort_unstable();
        let expected: Vec<u32> = (0..2000u32)
            .filter(|&i| {
                let p = points[i as usize];
                let d2: f64 = (0..3).map(|k| (p[k] - centre[k]).powi(2)).sum();
                d2 <= 0.05 * 0.05
            })
            .collect();
        assert_eq!(hits, expected);
    }
}
