//! A uniform grid over 3D points, the index of the trajectories' points: the points sorted
//! by cell, stored contiguously, so that a radius query reads a few short runs of memory.
//!
//! A [`SortedGrid`] is built once from a set of points: a dense grid of cubes of
//! [`GRID_CELL_M`] over their bounding box (coarser when the box is large and the points
//! few), a counting sort that stores the points cell after cell as struct-of-arrays
//! (x, y, z, point number), cells in x-fastest order, so one row of cells along x is one
//! slice. A query visits the rows (y, z) that the sphere reaches and, in each, only the x
//! span that the sphere covers at the row's nearest y–z distance, testing each point
//! there.
//!
//! [`GridIndex`] grows as points arrive (log-structured, in two levels): new points wait
//! in an unsorted tail, which every query scans; [`GridIndex::prepare`] (called before
//! answering queries) sorts them into a small second grid, and merges everything into the
//! main grid when the second one reaches half of it, so every point is sorted O(log n)
//! times over the whole run and a query after new arrivals pays for those arrivals only.
//!
//! The answer is exactly the brute-force one: every distance is `dx·dx + dy·dy + dz·dz`
//! in f64, the operations a brute-force test does; what the grid skips lies farther than
//! the radius by a margin that covers rounding.

/// Edge of a grid cell (m): the paper's 10 cm visit radius, so a default query reads at
/// most 3 × 3 rows of 3 cells. `cargo bench -p flower_visits --bench query_latency`
/// measured it faster than half and twice that (BENCHMARKS.md): with smaller cells the
/// start of each row is a cache miss, with larger ones more points outside the sphere are
/// tested. Any radius gives exact answers.
pub const GRID_CELL_M: f64 = 0.10;

/// A grid has at most this many cells per point (and at least [`MIN_CELL_BUDGET`]); the
/// cell edge doubles until the bounding box fits, so scattered points cannot make the
/// grid's memory explode.
const CELLS_PER_POINT: f64 = 4.0;
/// Cells any grid may use, however few its points.
const MIN_CELL_BUDGET: f64 = 65_536.0;

/// Relative margin on every skipping decision: a point is assigned to its cell by a
/// rounded division, and distances are rounded, both to a few ulps of the coordinates;
/// this is ~10^4 ulps, far below anything that changes which cells are read.
const MARGIN: f64 = 1e-12;

/// Points of one grid: positions and numbers, in the same order.
#[derive(Debug, Default)]
struct Points {
    xyz: Vec<[f64; 3]>,
    id: Vec<u32>,
}

/// Hits are gathered this many points at a time into a buffer without a branch per point
/// (a hit rate near one half would mispredict every other branch).
const CHUNK: usize = 64;

impl Points {
    fn len(&self) -> usize {
        self.id.len()
    }

    fn push(&mut self, p: &[f64; 3], id: u32) {
        self.xyz.push(*p);
        self.id.push(id);
    }

    fn append(&mut self, other: &Points) {
        self.xyz.extend_from_slice(&other.xyz);
        self.id.extend_from_slice(&other.id);
    }

    /// Appends to `out` the points of `range` within the sphere.
    fn collect(&self, range: std::ops::Range<usize>, c: &[f64; 3], r2: f64, out: &mut Vec<u32>) {
        let mut hits = [0u32; CHUNK];
        for (xyz, id) in self.xyz[range.clone()]
            .chunks(CHUNK)
            .zip(self.id[range].chunks(CHUNK))
        {
            let mut n = 0;
            for (p, &id) in xyz.iter().zip(id) {
                let (dx, dy, dz) = (p[0] - c[0], p[1] - c[1], p[2] - c[2]);
                hits[n] = id;
                n += usize::from(dx * dx + dy * dy + dz * dz <= r2);
            }
            out.extend_from_slice(&hits[..n]);
        }
    }
}

/// Points sorted by the cell of a dense grid over their bounding box.
#[derive(Debug, Default)]
pub struct SortedGrid {
    origin: [f64; 3],
    cell_m: f64,
    dims: [usize; 3],
    /// `start[cell]..start[cell + 1]` are the points of `cell` (x fastest, then y, z).
    start: Vec<u32>,
    points: Points,
}

impl SortedGrid {
    /// Sorts `points` (finite coordinates; fewer than 2^32) into a grid of cubes of
    /// `cell_m` (or coarser, see [`CELLS_PER_POINT`]).
    fn build(points: Points, cell_m: f64) -> Self {
        let n = points.len();
        if n == 0 {
            return SortedGrid::default();
        }
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &points.xyz {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let budget = (CELLS_PER_POINT * n as f64).max(MIN_CELL_BUDGET);
        let mut cell_m = cell_m;
        let cells_along = |cell_m: f64| -> [f64; 3] {
            [0, 1, 2].map(|k| ((hi[k] - lo[k]) / cell_m).floor() + 1.0)
        };
        while cells_along(cell_m).iter().product::<f64>() > budget {
            cell_m *= 2.0;
        }
        // At most `budget` cells, so each count fits a usize.
        let dims = cells_along(cell_m).map(|d| d as usize);
        let mut grid = SortedGrid {
            origin: lo,
            cell_m,
            dims,
            start: Vec::new(),
            points: Points::default(),
        };
        let cells = dims[0] * dims[1] * dims[2];
        let cell_of: Vec<u32> = points.xyz.iter().map(|p| grid.cell_of(p) as u32).collect();
        let mut start = vec![0u32; cells + 1];
        for &c in &cell_of {
            start[c as usize + 1] += 1;
        }
        for c in 0..cells {
            start[c + 1] += start[c];
        }
        let mut next: Vec<u32> = start[..cells].to_vec();
        let mut order = vec![0u32; n];
        for (i, &c) in cell_of.iter().enumerate() {
            order[next[c as usize] as usize] = i as u32;
            next[c as usize] += 1;
        }
        grid.points = Points {
            xyz: order.iter().map(|&i| points.xyz[i as usize]).collect(),
            id: order.iter().map(|&i| points.id[i as usize]).collect(),
        };
        grid.start = start;
        grid
    }

    /// The cube coordinate of `v` along axis `k`, clamped to the grid.
    fn cube(&self, k: usize, v: f64) -> usize {
        let c = ((v - self.origin[k]) / self.cell_m).floor();
        if c <= 0.0 {
            0
        } else {
            (c as usize).min(self.dims[k] - 1)
        }
    }

    fn cell_of(&self, p: &[f64; 3]) -> usize {
        let [x, y, z] = [0, 1, 2].map(|k| self.cube(k, p[k]));
        (z * self.dims[1] + y) * self.dims[0] + x
    }

    /// Distance from `v` to the slab of cube `i` along axis `k` (0 inside).
    fn gap(&self, k: usize, i: usize, v: f64) -> f64 {
        let from = self.origin[k] + i as f64 * self.cell_m;
        let to = from + self.cell_m;
        if v < from {
            from - v
        } else if v > to {
            v - to
        } else {
            0.0
        }
    }

    /// Appends the points within `radius_m` of `c` to `out`.
    fn within(&self, c: &[f64; 3], radius_m: f64, out: &mut Vec<u32>) {
        if self.points.len() == 0 {
            return;
        }
        let r2 = radius_m * radius_m;
        let slack =
            |k: usize| MARGIN * (radius_m + c[k].abs() + self.origin[k].abs() + self.cell_m);
        let reach = |k: usize| radius_m + slack(k);
        let misses = |k: usize| {
            let top = self.origin[k] + self.dims[k] as f64 * self.cell_m;
            c[k] + reach(k) < self.origin[k] || c[k] - reach(k) > top
        };
        if (0..3).any(misses) {
            return;
        }
        let [z0, y0] = [2, 1].map(|k| self.cube(k, c[k] - reach(k)));
        let [z1, y1] = [2, 1].map(|k| self.cube(k, c[k] + reach(k)));
        for z in z0..=z1 {
            let gz = self.gap(2, z, c[2]);
            for y in y0..=y1 {
                let gy = self.gap(1, y, c[1]);
                // What is left of r² for dx² at this row's nearest y-z distance. The
                // tolerance covers the rounding of the gaps (a point may sit a few ulps
                // outside its cube), and passes under the square root as well.
                let left = r2 - gz * gz - gy * gy;
                let tolerance = slack(1) * (radius_m + 1.0);
                if left < -tolerance {
                    continue;
                }
                let half = (left + tolerance).sqrt() + slack(0);
                let x0 = self.cube(0, c[0] - half);
                let x1 = self.cube(0, c[0] + half);
                let row = (z * self.dims[1] + y) * self.dims[0];
                let range = self.start[row + x0] as usize..self.start[row + x1 + 1] as usize;
                self.points.collect(range, c, r2, out);
            }
        }
    }
}

/// A growing grid index over points numbered 0, 1, 2… in insertion order.
#[derive(Debug)]
pub struct GridIndex {
    /// Edge of the cells (m).
    cell_m: f64,
    /// Most points, sorted.
    main: SortedGrid,
    /// Points sorted since the last merge into `main`.
    recent: SortedGrid,
    /// Points added since the last [`GridIndex::prepare`].
    unsorted: Points,
}

impl Default for GridIndex {
    fn default() -> Self {
        Self::new()
    }
}

impl GridIndex {
    /// An empty index with cells of [`GRID_CELL_M`].
    pub fn new() -> Self {
        GridIndex {
            cell_m: GRID_CELL_M,
            main: SortedGrid::default(),
            recent: SortedGrid::default(),
            unsorted: Points::default(),
        }
    }

    /// An empty index with cells of `cell_m` (the benchmark compares sizes); `None`
    /// unless `cell_m` is finite and positive.
    pub fn with_cell_m(cell_m: f64) -> Option<Self> {
        (cell_m.is_finite() && cell_m > 0.0).then(|| GridIndex {
            cell_m,
            ..Self::new()
        })
    }

    /// Points added so far (the next point's number).
    pub fn len(&self) -> usize {
        self.main.points.len() + self.recent.points.len() + self.unsorted.len()
    }

    /// Whether no point was added.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Adds a point and returns its number, or `None` (nothing added) when a coordinate
    /// is not finite or the index is full (2^32 - 1 points).
    pub fn add(&mut self, position: [f64; 3]) -> Option<u32> {
        if !position.iter().all(|c| c.is_finite()) {
            return None;
        }
        let id = u32::try_from(self.len())
            .ok()
            .filter(|&id| id != u32::MAX)?;
        self.unsorted.push(&position, id);
        Some(id)
    }

    /// Sorts the points added since the last call into the grids, so that queries read
    /// them cell by cell instead of one by one. Answers are the same without it.
    pub fn prepare(&mut self) {
        if self.unsorted.len() == 0 {
            return;
        }
        let mut recent = std::mem::take(&mut self.recent.points);
        recent.append(&std::mem::take(&mut self.unsorted));
        if 2 * recent.len() >= self.main.points.len() {
            let mut all = std::mem::take(&mut self.main.points);
            all.append(&recent);
            self.main = SortedGrid::build(all, self.cell_m);
            self.recent = SortedGrid::default();
        } else {
            self.recent = SortedGrid::build(recent, self.cell_m);
        }
    }

    /// Appends to `out` the number of every point within `radius_m` of `centre`
    /// (boundary included), in a fixed order that depends only on the points added and
    /// the calls of [`GridIndex::prepare`].
    pub fn within(&self, centre: &[f64; 3], radius_m: f64, out: &mut Vec<u32>) {
        if radius_m.is_nan() || radius_m < 0.0 || !centre.iter().all(|c| c.is_finite()) {
            return;
        }
        self.main.within(centre, radius_m, out);
        self.recent.within(centre, radius_m, out);
        let r2 = radius_m * radius_m;
        self.unsorted
            .collect(0..self.unsorted.len(), centre, r2, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_force(points: &[[f64; 3]], c: &[f64; 3], r: f64) -> Vec<u32> {
        (0..points.len() as u32)
            .filter(|&i| {
                let p = points[i as usize];
                let d2: f64 = (0..3).map(|k| (p[k] - c[k]).powi(2)).sum();
                d2 <= r * r
            })
            .collect()
    }

    fn sorted_hits(index: &GridIndex, c: &[f64; 3], r: f64) -> Vec<u32> {
        let mut hits = Vec::new();
        index.within(c, r, &mut hits);
        hits.sort_unstable();
        hits
    }

    #[test]
    fn many_identical_points_are_all_found() {
        let mut index = GridIndex::new();
        for _ in 0..1000 {
            index.add([0.0, 1.0, 2.0]);
            index.add([-0.0, 1.0, 2.0]);
        }
        index.add([0.5, 1.0, 2.0]);
        assert_eq!(sorted_hits(&index, &[0.0, 1.0, 2.0], 0.1).len(), 2000);
        assert_eq!(
            sorted_hits(&index, &[0.0, 1.0, 2.0], 0.5).len(),
            2001,
            "the boundary is inside"
        );
        assert_eq!(sorted_hits(&index, &[0.0, 1.0, 2.0], 0.0).len(), 2000);
    }

    #[test]
    fn non_finite_points_and_radii_are_refused() {
        let mut index = GridIndex::new();
        assert_eq!(index.add([f64::NAN, 0.0, 0.0]), None);
        assert_eq!(index.add([0.0, f64::INFINITY, 0.0]), None);
        assert_eq!(index.add([0.0, 0.0, 0.0]), Some(0));
        let mut hits = Vec::new();
        index.within(&[0.0, 0.0, 0.0], f64::NAN, &mut hits);
        index.within(&[0.0, 0.0, 0.0], -1.0, &mut hits);
        index.within(&[f64::NAN, 0.0, 0.0], 1.0, &mut hits);
        assert!(hits.is_empty());
        assert!(GridIndex::new().is_empty());
    }

    #[test]
    fn matches_brute_force_on_lattices_and_walks() {
        // A lattice of 1 cm puts many points exactly on spheres of whole-centimetre radii
        // and on cell faces; a random walk with negative and far coordinates exercises the
        // per-point tests, whole cells and the every-cell path of wide spheres.
        let mut points = Vec::new();
        for i in 0..4000u32 {
            points.push([
                0.0,
                f64::from(i % 50) * 0.01 - 0.2,
                f64::from(i / 50) * 0.01,
            ]);
        }
        let mut state = 0x1234_5678_9ABC_DEF0u64;
        let mut unit = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut p = [-3.0, 1e4, 0.5];
        for _ in 0..6000 {
            for c in &mut p {
                *c += unit() * 0.02;
            }
            points.push(p);
        }
        let mut centres: Vec<[f64; 3]> = points.iter().step_by(97).copied().collect();
        centres.push([0.0, 0.05, 0.2]);
        centres.push([-0.013, -0.1, 0.33]);
        centres.push([-1e6, 0.0, 0.0]);
        // Answers in every state of the two-level index: all unsorted, all in the main
        // grid, main + recent + unsorted.
        let mut index = GridIndex::new();
        let stages = [
            (0, 4000, false),
            (4000, 4100, true),
            (4100, 7000, true),
            (7000, 10_000, false),
        ];
        for (from, to, prepare_after) in stages {
            for (i, p) in points.iter().enumerate().take(to).skip(from) {
                assert_eq!(index.add(*p), Some(i as u32));
            }
            if prepare_after {
                index.prepare();
            }
            for c in &centres {
                for r in [0.0, 0.01, 0.05, 0.1, 0.37, 50.0, 1e5] {
                    assert_eq!(
                        sorted_hits(&index, c, r),
                        brute_force(&points[..to], c, r),
                        "{c:?} r {r} after {to} points"
                    );
                }
            }
        }
        index.prepare();
        assert!(index.recent.points.len() > 0 || index.main.points.len() == 10_000);
        assert_eq!(index.len(), 10_000);
        assert!(
            index.main.cell_m > GRID_CELL_M,
            "points 10 km apart make the grid coarser"
        );
    }

    #[test]
    fn the_order_of_hits_is_repeatable() {
        let mut a = GridIndex::new();
        let mut b = GridIndex::new();
        for i in 0..3000u32 {
            let p = [f64::from(i % 17) * 0.013, f64::from(i % 23) * 0.011, 0.1];
            a.add(p);
            b.add(p);
            if i % 1000 == 999 {
                a.prepare();
                b.prepare();
            }
        }
        let (mut ha, mut hb) = (Vec::new(), Vec::new());
        a.within(&[0.1, 0.1, 0.1], 0.1, &mut ha);
        b.within(&[0.1, 0.1, 0.1], 0.1, &mut hb);
        assert!(!ha.is_empty());
        assert_eq!(ha, hb);
    }
}
