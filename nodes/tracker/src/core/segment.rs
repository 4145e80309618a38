//! Streaming 4D instance segmentation of insect points into trajectories (after Arning
//! et al. 2025, as the paper does): points in the log-scaled space (x_mod, y_mod, z_mod)
//! plus time scaled to the same units are subsampled into 4D cubes; cubes are clustered
//! by single linkage (two cubes whose centroids lie within `link_distance_mod` belong to
//! the same cluster, which is exactly the minimum spanning tree of the centroids cut at
//! that length); a cluster that went quiet may be rejoined by a new cluster starting near
//! its last position within `gap_ms` (an insect sitting still makes no events); a
//! cluster closes once no point has joined it for `gap_ms` of event time, and is then
//! split where two tracks merged ([`crate::core::split`]).
//!
//! Streaming: time is cut into slices one cube long; a slice is linked once the
//! watermark (all points before it have arrived) has passed its end. Only the cubes of
//! the last few slices (the link reach in time) are searched, and a closed cluster's
//! cubes are freed, so memory is bounded by the open clusters. No window borders exist:
//! a cluster lives as long as points keep joining it.

use crate::core::split::{tracks_of_cluster, RawTrack};
use std::collections::BTreeMap;

/// One 3D point of an insect event (from stereo_depth).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthSample {
    /// Event time (ns).
    pub t_ns: i64,
    /// Unscaled position, event frame (m).
    pub position_m: [f64; 3],
    /// Log-scaled coordinates (x_mod, y_mod, z_mod), mod units.
    pub mod_coords: [f64; 3],
}

/// Parameters of the segmentation (see the node README for their defaults and units).
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentParams {
    /// How many mod units one millisecond of event time counts as.
    pub time_scale_mod_per_ms: f64,
    /// Edge of the 4D subsampling cubes (mod units; time edge = this / time scale).
    pub cube_edge_mod: f64,
    /// Single-linkage distance between cube centroids in 4D (mod units).
    pub link_distance_mod: f64,
    /// A cluster closes when no point joined it for this long (ms of event time).
    pub gap_ms: f64,
    /// A new cluster joins a quiet one whose last position is this close (mod units).
    pub rejoin_radius_mod: f64,
    /// A cluster longer than this is closed anyway (s), bounding memory.
    pub max_trajectory_s: f64,
    /// Slices with two or more separate blobs before a cluster is split.
    pub split_min_slices: usize,
    /// Blobs beside a slice's largest one count (as another track) from this many points.
    pub split_min_blob_points: u64,
    /// Largest distance from a track's predicted position to a blob it takes (mod units).
    pub split_gate_mod: f64,
    /// How long a track of a split cluster may go without a blob (ms).
    pub split_coast_ms: f64,
    /// Tracks with fewer raw points are dropped (noise).
    pub min_points: u64,
    /// Tracks shorter than this are dropped (ms).
    pub min_duration_ms: f64,
    /// A track whose samples all stay within this of their median position (m) ...
    pub still_extent_m: f64,
    /// ... and that gathered fewer points than this per second of its duration is
    /// clutter (a flickering or swaying spot of the scene), not an insect: dropped.
    pub still_min_points_per_s: f64,
    /// A trajectory whose curve's median speed exceeds this (m/s) is clutter linked
    /// across the scene (wrong-disparity points along a line of sight, plant parts
    /// taken in turn), not an insect: dropped after the curve stage.
    pub max_median_speed_m_s: f64,
    /// ...and trajectories shorter than this (s) whose 95th-percentile speed is above it.
    pub short_trajectory_s: f64,
    /// A track that begins after another went quiet continues it if the two, run on
    /// along their end / first velocities for up to this long (ms), come within
    /// `rejoin_radius_mod` (the end of a landing and the start of a take-off are not
    /// seen: an insect is seen while it moves fast enough).
    pub unseen_motion_ms: f64,
    /// Those velocities are taken as at most this fast (mod units per ms), which bounds
    /// how far the paths reach.
    pub unseen_max_speed_mod_per_ms: f64,
}

/// Counters of what the segmentation dropped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Drops {
    /// Points older than the slices already linked.
    pub late_points: u64,
    /// Points with a NaN or infinite coordinate.
    pub non_finite_points: u64,
    /// Points of tracks below `min_points` / `min_duration_ms`.
    pub small_track_points: u64,
    /// Points of still, sparse tracks (`still_extent_m`, `still_min_points_per_s`).
    pub still_track_points: u64,
    /// Points of side blobs of unsplit clusters (outliers beside the track).
    pub side_blob_points: u64,
    /// Clusters closed at `max_trajectory_s`.
    pub tracks_cut_at_max_length: u64,
    /// Points of trajectories whose curve's median speed is above
    /// `max_median_speed_m_s`: clutter linked across the scene.
    pub fast_track_points: u64,
}

impl Drops {
    /// Adds `other` to these counters.
    pub fn add(&mut self, other: &Drops) {
        self.late_points += other.late_points;
        self.non_finite_points += other.non_finite_points;
        self.small_track_points += other.small_track_points;
        self.still_track_points += other.still_track_points;
        self.side_blob_points += other.side_blob_points;
        self.tracks_cut_at_max_length += other.tracks_cut_at_max_length;
        self.fast_track_points += other.fast_track_points;
    }
}

/// A 4D cell: (time slice, x, y, z) indices.
pub(crate) type CellKey = (i64, i64, i64, i64);

/// The points of one 4D cube, summed.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Cube {
    pub key: CellKey,
    pub count: u64,
    pub sum_t_ns: i128,
    pub min_t_ns: i64,
    pub max_t_ns: i64,
    pub sum_position_m: [f64; 3],
    pub sum_mod: [f64; 3],
}

impl Cube {
    fn new(key: CellKey) -> Self {
        Cube {
            key,
            count: 0,
            sum_t_ns: 0,
            min_t_ns: i64::MAX,
            max_t_ns: i64::MIN,
            sum_position_m: [0.0; 3],
            sum_mod: [0.0; 3],
        }
    }

    fn add(&mut self, p: &DepthSample) {
        self.count += 1;
        self.sum_t_ns += i128::from(p.t_ns);
        self.min_t_ns = self.min_t_ns.min(p.t_ns);
        self.max_t_ns = self.max_t_ns.max(p.t_ns);
        for axis in 0..3 {
            self.sum_position_m[axis] += p.position_m[axis];
            self.sum_mod[axis] += p.mod_coords[axis];
        }
    }

    pub fn mean_mod(&self) -> [f64; 3] {
        let n = self.count.max(1) as f64;
        [
            self.sum_mod[0] / n,
            self.sum_mod[1] / n,
            self.sum_mod[2] / n,
        ]
    }

    pub fn mean_t_ns(&self) -> f64 {
        self.sum_t_ns as f64 / self.count.max(1) as f64
    }
}

/// A finalized cube as the neighbour search sees it.
#[derive(Debug, Clone, Copy)]
struct RecentCube {
    /// (x_mod, y_mod, z_mod, scaled time) centroid.
    centroid: [f64; 4],
    node: u64,
}

/// A cluster being built.
#[derive(Debug, Clone)]
struct Cluster {
    first_t_ns: i64,
    last_t_ns: i64,
    last_mod: [f64; 3],
    /// Bounding box of its cube centroids (mod units).
    min_mod: [f64; 3],
    max_mod: [f64; 3],
    point_count: u64,
    /// The quiet cluster this one continues once it holds `min_points` points (a node
    /// of it; resolve with `find`).
    predecessor: Option<u64>,
    cubes: Vec<Cube>,
    nodes: Vec<u64>,
}

/// Squared Euclidean distance.
fn distance2<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// The streaming segmenter. Feed it points in time order with [`Segmenter::push`].
#[derive(Debug)]
pub struct Segmenter {
    params: SegmentParams,
    slice_ns: i64,
    /// Cells the link distance can span, in each axis.
    reach_cells: i64,
    reach_ns: i64,
    gap_ns: i64,
    max_ns: i64,
    /// Cubes of slices not linked yet.
    open: BTreeMap<CellKey, Cube>,
    /// The first slice not linked yet.
    next_slice: Option<i64>,
    watermark_ns: i64,
    /// Linked cubes of the last slices, for the neighbour search.
    recent: BTreeMap<CellKey, RecentCube>,
    /// Union-find over cube nodes.
    parent: BTreeMap<u64, u64>,
    /// Open clusters by root node.
    clusters: BTreeMap<u64, Cluster>,
    next_node: u64,
    drops: Drops,
}

impl Segmenter {
    /// A segmenter for `params` (validated by the config).
    pub fn new(params: SegmentParams) -> Self {
        let slice_ms = params.cube_edge_mod / params.time_scale_mod_per_ms;
        let slice_ns = ((slice_ms * 1e6).round() as i64).max(1);
        let reach_cells = (params.link_distance_mod / params.cube_edge_mod).floor() as i64 + 1;
        let reach_ns =
            (params.link_distance_mod / params.time_scale_mod_per_ms * 1e6).ceil() as i64;
        Segmenter {
            slice_ns,
            reach_cells,
            reach_ns,
            gap_ns: (params.gap_ms * 1e6).round() as i64,
            max_ns: (params.max_trajectory_s * 1e9).round() as i64,
            params,
            open: BTreeMap::new(),
            next_slice: None,
            watermark_ns: i64::MIN,
            recent: BTreeMap::new(),
            parent: BTreeMap::new(),
            clusters: BTreeMap::new(),
            next_node: 0,
            drops: Drops::default(),
        }
    }

    /// Duration of one time slice (ns).
    pub fn slice_ns(&self) -> i64 {
        self.slice_ns
    }

    /// Takes the drop counters, leaving them at zero.
    pub fn take_drops(&mut self) -> Drops {
        std::mem::take(&mut self.drops)
    }

    /// A lower bound on the start of every track not yet returned.
    pub fn earliest_open_start_ns(&self) -> i64 {
        let open_clusters = self.clusters.values().map(|c| c.first_t_ns).min();
        let open_cubes = self.open.values().map(|c| c.min_t_ns).min();
        let boundary = self.next_slice.map(|s| s.saturating_mul(self.slice_ns));
        [open_clusters, open_cubes, boundary]
            .into_iter()
            .flatten()
            .min()
            .unwrap_or(i64::MIN)
    }

    /// Whether a cluster that begins after `after_ns`, at most at `until_ns`, within
    /// `radius_mod` of `at_mod` may still be open or come: the watermark has not passed
    /// `until_ns`, or such an open cluster reaches that close (its bounding box).
    pub fn may_start_within(
        &self,
        after_ns: i64,
        until_ns: i64,
        at_mod: &[f64; 3],
        radius_mod: f64,
    ) -> bool {
        let boundary = self
            .next_slice
            .map_or(i64::MIN, |s| s.saturating_mul(self.slice_ns));
        boundary <= until_ns
            || self.clusters.values().any(|c| {
                let gap2: f64 = (0..3)
                    .map(|k| {
                        let outside = (c.min_mod[k] - at_mod[k]).max(at_mod[k] - c.max_mod[k]);
                        outside.max(0.0).powi(2)
                    })
                    .sum();
                c.first_t_ns > after_ns && c.first_t_ns <= until_ns && gap2 <= radius_mod.powi(2)
            })
    }

    /// Open clusters and cubes held (for memory checks).
    pub fn held(&self) -> (usize, usize) {
        let cubes: usize = self.clusters.values().map(|c| c.cubes.len()).sum();
        (
            self.clusters.len(),
            cubes + self.open.len() + self.recent.len(),
        )
    }

    /// Adds `points` (in any order within the slices not yet linked) and declares that
    /// every point before `watermark_ns` has arrived; returns the tracks of the clusters
    /// that closed.
    pub fn push(&mut self, points: &[DepthSample], watermark_ns: i64) -> Vec<RawTrack> {
        for p in points {
            let finite = p
                .position_m
                .iter()
                .chain(&p.mod_coords)
                .all(|v| v.is_finite());
            if !finite {
                self.drops.non_finite_points += 1;
                continue;
            }
            let slice = p.t_ns.div_euclid(self.slice_ns);
            if self.next_slice.is_some_and(|next| slice < next) {
                self.drops.late_points += 1;
                continue;
            }
            let edge = self.params.cube_edge_mod;
            let cell = |v: f64| (v / edge).floor() as i64;
            let key = (
                slice,
                cell(p.mod_coords[0]),
                cell(p.mod_coords[1]),
                cell(p.mod_coords[2]),
            );
            self.open
                .entry(key)
                .or_insert_with(|| Cube::new(key))
                .add(p);
        }
        self.watermark_ns = self.watermark_ns.max(watermark_ns);
        let complete_before = self.watermark_ns.div_euclid(self.slice_ns);
        self.link_slices_before(complete_before);
        self.close(false)
    }

    /// All input has ended: links every slice and closes every cluster.
    pub fn finish(&mut self) -> Vec<RawTrack> {
        if let Some(last) = self.open.keys().next_back().map(|k| k.0) {
            self.link_slices_before(last + 1);
        }
        self.close(true)
    }

    fn link_slices_before(&mut self, end_slice: i64) {
        while let Some(entry) = self.open.first_entry() {
            let slice = entry.key().0;
            if slice >= end_slice {
                break;
            }
            let mut cubes = Vec::new();
            while let Some(entry) = self.open.first_entry() {
                if entry.key().0 != slice {
                    break;
                }
                cubes.push(entry.remove());
            }
            for cube in cubes {
                self.link_cube(cube);
            }
            let keep_from = (slice - self.reach_cells, i64::MIN, i64::MIN, i64::MIN);
            self.recent = self.recent.split_off(&keep_from);
        }
        let next = self.next_slice.map_or(end_slice, |n| n.max(end_slice));
        self.next_slice = Some(next);
    }

    fn find(&mut self, node: u64) -> Option<u64> {
        let mut root = node;
        loop {
            let up = *self.parent.get(&root)?;
            if up == root {
                break;
            }
            root = up;
        }
        // Path compression.
        let mut current = node;
        while current != root {
            let up = self.parent.insert(current, root).unwrap_or(root);
            current = up;
        }
        Some(root)
    }

    fn union(&mut self, a: u64, b: u64) {
        let (Some(ra), Some(rb)) = (self.find(a), self.find(b)) else {
            return;
        };
        if ra == rb {
            return;
        }
        let size = |r: &u64| self.clusters.get(r).map_or(0, |c| c.nodes.len());
        let (keep, absorb) =
            if (size(&ra), std::cmp::Reverse(ra)) >= (size(&rb), std::cmp::Reverse(rb)) {
                (ra, rb)
            } else {
                (rb, ra)
            };
        self.parent.insert(absorb, keep);
        let Some(absorbed) = self.clusters.remove(&absorb) else {
            return;
        };
        if let Some(kept) = self.clusters.get_mut(&keep) {
            // Only the claim of a cluster that began first (within the link reach in
            // time: cubes of one slice link in spatial order) stands: the start of a
            // flight may continue a quiet one, a stray point that a flight passes may not.
            let (earlier, later) = if (absorbed.first_t_ns, absorb) < (kept.first_t_ns, keep) {
                (absorbed.predecessor, kept.predecessor)
            } else {
                (kept.predecessor, absorbed.predecessor)
            };
            let started_together = (absorbed.first_t_ns - kept.first_t_ns).abs() <= self.reach_ns;
            kept.predecessor = if started_together {
                earlier.or(later)
            } else {
                earlier
            };
            kept.first_t_ns = kept.first_t_ns.min(absorbed.first_t_ns);
            if absorbed.last_t_ns > kept.last_t_ns {
                kept.last_t_ns = absorbed.last_t_ns;
                kept.last_mod = absorbed.last_mod;
            }
            for axis in 0..3 {
                kept.min_mod[axis] = kept.min_mod[axis].min(absorbed.min_mod[axis]);
                kept.max_mod[axis] = kept.max_mod[axis].max(absorbed.max_mod[axis]);
            }
            kept.point_count += absorbed.point_count;
            kept.cubes.extend(absorbed.cubes);
            kept.nodes.extend(absorbed.nodes);
        }
    }

    fn link_cube(&mut self, cube: Cube) {
        let node = self.next_node;
        self.next_node += 1;
        self.parent.insert(node, node);
        let mean_mod = cube.mean_mod();
        let scaled_t = cube.mean_t_ns() * 1e-6 * self.params.time_scale_mod_per_ms;
        let centroid = [mean_mod[0], mean_mod[1], mean_mod[2], scaled_t];
        let (key, min_t_ns) = (cube.key, cube.min_t_ns);
        self.clusters.insert(
            node,
            Cluster {
                first_t_ns: cube.min_t_ns,
                last_t_ns: cube.max_t_ns,
                last_mod: mean_mod,
                min_mod: mean_mod,
                max_mod: mean_mod,
                point_count: cube.count,
                predecessor: None,
                cubes: vec![cube],
                nodes: vec![node],
            },
        );
        let link2 = self.params.link_distance_mod.powi(2);
        let r = self.reach_cells;
        let mut neighbours = Vec::new();
        for slice in key.0 - r..=key.0 {
            for ix in key.1 - r..=key.1 + r {
                let range = (slice, ix, key.2 - r, i64::MIN)..=(slice, ix, key.2 + r, i64::MAX);
                for (k, recent) in self.recent.range(range) {
                    if (k.3 - key.3).abs() <= r && distance2(&recent.centroid, &centroid) <= link2 {
                        neighbours.push(recent.node);
                    }
                }
            }
        }
        let linked = !neighbours.is_empty();
        for other in neighbours {
            self.union(node, other);
        }
        if !linked {
            self.choose_predecessor(node, min_t_ns, mean_mod);
        }
        self.continue_predecessor(node);
        self.recent.insert(key, RecentCube { centroid, node });
    }

    /// A cube that starts a new cluster names as its predecessor the nearest quiet
    /// cluster (silent for longer than the link reach, at most the gap, and already
    /// `min_points` large) whose last position is within `rejoin_radius_mod`.
    fn choose_predecessor(&mut self, node: u64, t_ns: i64, mean_mod: [f64; 3]) {
        let radius2 = self.params.rejoin_radius_mod.powi(2);
        let best = self
            .clusters
            .iter()
            .filter(|(root, c)| {
                **root != node
                    && c.point_count >= self.params.min_points
                    && t_ns - c.last_t_ns > self.reach_ns
                    && t_ns - c.last_t_ns <= self.gap_ns
            })
            .map(|(root, c)| (distance2(&c.last_mod, &mean_mod), *root))
            .filter(|(d2, _)| *d2 <= radius2)
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        if let (Some((_, root)), Some(cluster)) = (best, self.clusters.get_mut(&node)) {
            cluster.predecessor = Some(root);
        }
    }

    /// The cluster of `node` joins its predecessor once it holds `min_points` points, so
    /// stray clutter near where a trajectory went quiet never extends it.
    fn continue_predecessor(&mut self, node: u64) {
        let Some(root) = self.find(node) else {
            return;
        };
        let Some(cluster) = self.clusters.get(&root) else {
            return;
        };
        let Some(predecessor) = cluster.predecessor else {
            return;
        };
        if cluster.point_count < self.params.min_points {
            return;
        }
        if let Some(c) = self.clusters.get_mut(&root) {
            c.predecessor = None;
        }
        if let Some(p) = self.find(predecessor) {
            if let Some(c) = self.clusters.get_mut(&p) {
                c.predecessor = None;
            }
            self.union(root, p);
        }
    }

    fn close(&mut self, all: bool) -> Vec<RawTrack> {
        let boundary_ns = self
            .next_slice
            .map_or(i64::MIN, |s| s.saturating_mul(self.slice_ns));
        // A quiet cluster that a young one may still continue stays open.
        let named: Vec<u64> = self
            .clusters
            .values()
            .filter_map(|c| c.predecessor)
            .collect();
        let mut awaited = std::collections::BTreeSet::new();
        for node in named {
            if let Some(root) = self.find(node) {
                awaited.insert(root);
            }
        }
        let closing: Vec<u64> = self
            .clusters
            .iter()
            .filter(|(root, c)| {
                let quiet = boundary_ns.saturating_sub(c.last_t_ns) > self.gap_ns;
                all || (quiet && !awaited.contains(*root))
                    || c.last_t_ns - c.first_t_ns >= self.max_ns
            })
            .map(|(root, _)| *root)
            .collect();
        let mut tracks = Vec::new();
        for root in closing {
            let Some(cluster) = self.clusters.remove(&root) else {
                continue;
            };
            let quiet = boundary_ns.saturating_sub(cluster.last_t_ns) > self.gap_ns;
            if !all && !quiet {
                self.drops.tracks_cut_at_max_length += 1;
            }
            for n in &cluster.nodes {
                self.parent.remove(n);
            }
            tracks.extend(tracks_of_cluster(
                cluster.cubes,
                &self.params,
                &mut self.drops,
            ));
        }
        tracks
    }
}
