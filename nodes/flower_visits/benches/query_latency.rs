//! Query latency of the flower-visit index on 10 minutes of synthetic tracks (2 M
//! world-frame points), side by side with scipy.spatial.cKDTree answering the same
//! single radius queries in the same run.
//!
//! `cargo bench -p flower_visits --bench query_latency` (Python: `BEELINE_PYTHON`, or
//! the repository's `.venv/bin/python`, with numpy and scipy).
#![allow(clippy::unwrap_used, clippy::expect_used)] // a bench binary may unwrap

use beeline_msgs::ros::{Header, Point, Time};
use beeline_msgs::to_cdr;
use beeline_msgs::tracks::{Trajectory, TrajectoryPoint};
use beeline_msgs::visits::QueryVisitsRequest;
use beeline_runtime::node::{Input, Node, NodeConfig, Outbox};
use beeline_runtime::params::ParamSet;
use flower_visits::core::grid::{GridIndex, GRID_CELL_M};
use flower_visits::core::index::PointIndex;
use flower_visits::core::tracks::{TrackPoint, TrackStore};
use flower_visits::{FlowerVisits, VisitsConfig};
use std::io::Write as _;
use std::path::PathBuf;
use std::time::Instant;

const TRAJECTORIES: usize = 200;
const POINTS_PER_TRAJECTORY: usize = 10_000;
/// Sampling interval: every flight spans the 10 minutes (one point per 60 ms).
const DT_S: f64 = 600.0 / POINTS_PER_TRAJECTORY as f64;
const BOX_M: f64 = 2.1;
const RADIUS_M: f64 = 0.10;
const QUERIES: usize = 2000;

struct Rng(u64);
impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Smooth random flights (velocity random walk, reflected at the box walls).
fn flights() -> Vec<Vec<TrackPoint>> {
    let mut rng = Rng(0x5EED);
    (0..TRAJECTORIES)
        .map(|_| {
            let mut p = [rng.unit() * BOX_M, rng.unit() * BOX_M, rng.unit() * BOX_M];
            let mut v = [0.0f64; 3];
            (0..POINTS_PER_TRAJECTORY)
                .map(|i| {
                    for k in 0..3 {
                        v[k] = (v[k] + (rng.unit() - 0.5) * 0.004).clamp(-0.01, 0.01);
                        p[k] += v[k];
                        if !(0.0..=BOX_M).contains(&p[k]) {
                            v[k] = -v[k];
                            p[k] = p[k].clamp(0.0, BOX_M);
                        }
                    }
                    TrackPoint {
                        t_s: i as f64 * DT_S,
                        position_m: p,
                        speed_m_s: f64::NAN,
                    }
                })
                .collect()
        })
        .collect()
}

/// Nanoseconds this thread has been on a core (Linux scheduler account): on the shared,
/// busy machine the wall clock also counts time the core spent on other jobs.
fn thread_cpu_ns() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    text.split_whitespace().next()?.parse().ok()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn python() -> PathBuf {
    std::env::var_os("BEELINE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python"))
}

fn main() {
    let flights = flights();
    let mut rng = Rng(42);
    let centres: Vec<[f64; 3]> = (0..QUERIES)
        .map(|_| {
            let t = (rng.unit() * TRAJECTORIES as f64) as usize % TRAJECTORIES;
            let i = (rng.unit() * POINTS_PER_TRAJECTORY as f64) as usize % POINTS_PER_TRAJECTORY;
            flights[t][i].position_m
        })
        .collect();

    // Build: the store (index + trajectory arrays), as trajectories arrive, each followed
    // by a query's sorting of the new points.
    let start = Instant::now();
    let mut store = TrackStore::new();
    for (id, points) in flights.iter().enumerate() {
        store.add(id as u32, points).unwrap();
        // As if a query came after every arrival: the worst case of the lazy sorting.
        store.prepare_index();
    }
    let build_s = start.elapsed().as_secs_f64();
    let grid_with = |cell_m: f64| {
        let start = Instant::now();
        let mut grid = GridIndex::with_cell_m(cell_m).unwrap();
        for flight in &flights {
            for p in flight {
                grid.add(p.position_m);
            }
            grid.prepare();
        }
        (grid, start.elapsed().as_secs_f64())
    };
    let start = Instant::now();
    let mut kiddo = PointIndex::new();
    for p in flights.iter().flatten() {
        kiddo.add(p.position_m);
    }
    let kiddo_build_s = start.elapsed().as_secs_f64();

    // Single radius queries on each index alone (what cKDTree does), each structure in a
    // loop of its own so that none finds its memory evicted by another's.
    let mut hits = Vec::new();
    let time_queries = |within: &dyn Fn(&[f64; 3], &mut Vec<u32>), hits: &mut Vec<u32>| {
        let mut us = Vec::with_capacity(QUERIES);
        let mut found = 0usize;
        let cpu_before = thread_cpu_ns();
        for c in &centres {
            hits.clear();
            let start = Instant::now();
            within(c, hits);
            us.push(start.elapsed().as_secs_f64() * 1e6);
            found += hits.len();
        }
        let cpu_us = match (cpu_before, thread_cpu_ns()) {
            (Some(a), Some(b)) if b > a => (b - a) as f64 * 1e-3 / QUERIES as f64,
            _ => f64::NAN,
        };
        (median(us), cpu_us, found)
    };
    let (median_kiddo_us, cpu_kiddo_us, _) =
        time_queries(&|c, out| kiddo.within(c, RADIUS_M, out), &mut hits);
    // cell edge → (build s, median µs); the grid of GRID_CELL_M first.
    let mut grids = Vec::new();
    let mut neighbours = 0usize;
    for cell_m in [GRID_CELL_M, GRID_CELL_M / 2.0, GRID_CELL_M * 2.0] {
        let (grid, build_s) = grid_with(cell_m);
        let (us, cpu_us, found) = time_queries(&|c, out| grid.within(c, RADIUS_M, out), &mut hits);
        // Untimed: the grid's answers are the KD-tree's.
        let mut kiddo_hits = Vec::new();
        for c in centres.iter().step_by(10) {
            hits.clear();
            kiddo_hits.clear();
            grid.within(c, RADIUS_M, &mut hits);
            kiddo.within(c, RADIUS_M, &mut kiddo_hits);
            hits.sort_unstable();
            kiddo_hits.sort_unstable();
            assert_eq!(
                hits, kiddo_hits,
                "the grid and the KD-tree disagree at {c:?}"
            );
        }
        neighbours = found;
        grids.push((cell_m, build_s, us, cpu_us));
    }
    drop(kiddo);
    let (_, grid_build_s, median_query_us, cpu_query_us) = grids[0];

    // Whole service requests: CDR request → query → visit segmentation → CDR response.
    let config = VisitsConfig::from_node_config(&NodeConfig {
        name: "flower_visits".into(),
        namespace: "/".into(),
        params: ParamSet::new(),
    })
    .unwrap()
    .0;
    let mut node = FlowerVisits::with_scene(config, None, Vec::new());
    let mut out = Outbox::new();
    for (id, points) in flights.iter().enumerate() {
        let trajectory = Trajectory {
            header: Header {
                stamp: Time::from_nanos(600_000_000_000),
                frame_id: "world".into(),
            },
            id: id as u32,
            start_ns: 0,
            end_ns: 600_000_000_000,
            raw_point_count: points.len() as u32,
            points: points
                .iter()
                .map(|p| TrajectoryPoint {
                    t_ns: (p.t_s * 1e9) as i64,
                    x: p.position_m[0],
                    y: p.position_m[1],
                    z: p.position_m[2],
                    speed_m_s: f64::NAN,
                    curvature_per_m: 0.0,
                })
                .collect(),
        };
        let cdr = to_cdr(&trajectory).unwrap();
        node.on_input(
            Input {
                port: 0,
                stamp_ns: 600_000_000_000,
                cdr: &cdr,
            },
            &mut out,
        )
        .unwrap();
        out.take_published();
    }
    let mut request_us = Vec::with_capacity(QUERIES);
    let mut visits = 0usize;
    let cpu_before = thread_cpu_ns();
    for c in &centres {
        let request = QueryVisitsRequest {
            kind: QueryVisitsRequest::POSITION,
            position: Point {
                x: c[0],
                y: c[1],
                z: c[2],
            },
            radius_m: RADIUS_M,
            ..Default::default()
        };
        let start = Instant::now();
        let cdr = to_cdr(&request).unwrap();
        let response = node.on_request(0, &cdr).unwrap();
        request_us.push(start.elapsed().as_secs_f64() * 1e6);
        let response: beeline_msgs::visits::QueryVisitsResponse =
            beeline_msgs::from_cdr(&response).unwrap();
        visits += response.visits.len();
    }
    let cpu_request_us = match (cpu_before, thread_cpu_ns()) {
        (Some(a), Some(b)) if b > a => (b - a) as f64 * 1e-3 / QUERIES as f64,
        _ => f64::NAN,
    };
    let median_request_us = median(request_us);

    // scipy on the same points and centres.
    let dir = std::env::temp_dir().join(format!("flower_visits_bench_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let write = |name: &str, xyz: &mut dyn Iterator<Item = [f64; 3]>| {
        let path = dir.join(name);
        let mut file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        for p in xyz {
            for c in p {
                file.write_all(&c.to_le_bytes()).unwrap();
            }
        }
        path
    };
    let points_path = write(
        "points.f64",
        &mut flights.iter().flatten().map(|p| p.position_m),
    );
    let centres_path = write("centres.f64", &mut centres.iter().copied());
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/ckdtree_peer.py");
    let output = std::process::Command::new(python())
        .arg(&script)
        .arg(&points_path)
        .arg(&centres_path)
        .arg(RADIUS_M.to_string())
        .output();
    let _ = std::fs::remove_dir_all(&dir);
    let scipy: Option<serde_json::Value> = output
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| serde_json::from_slice(&o.stdout).ok());

    println!(
        "flower_visits query latency: {} points ({TRAJECTORIES} trajectories × {POINTS_PER_TRAJECTORY}), r = {RADIUS_M} m, {QUERIES} single queries, {:.0} neighbours/query, {:.2} visits/request",
        store.point_count(),
        neighbours as f64 / QUERIES as f64,
        visits as f64 / QUERIES as f64
    );
    println!("| what | build (s) | median per query, wall (µs) | mean per query, CPU time of the thread (µs) |");
    println!("|---|---|---|---|");
    println!("| grid index (GridIndex, {GRID_CELL_M} m cells, the node's; sorted after every trajectory) | {grid_build_s:.3} | {median_query_us:.1} | {cpu_query_us:.1} |");
    for (cell_m, build_s, us, cpu_us) in &grids[1..] {
        println!("| grid index with {cell_m} m cells | {build_s:.3} | {us:.1} | {cpu_us:.1} |");
    }
    println!("| kiddo 5 KD-tree (PointIndex) | {kiddo_build_s:.3} | {median_kiddo_us:.1} | {cpu_kiddo_us:.1} |");
    println!("| TrackStore (index + trajectory arrays) | {build_s:.3} | | |");
    println!("| whole QueryVisits request (CDR in, query, segmentation, CDR out) | | {median_request_us:.1} | {cpu_request_us:.1} |");
    match scipy {
        Some(s) => {
            let scipy_query = s["median_query_us"].as_f64().unwrap_or(f64::NAN);
            let scipy_cpu = s["mean_query_cpu_us"].as_f64().unwrap_or(f64::NAN);
            println!(
                "| scipy cKDTree query_ball_point ({:.0} neighbours/query) | {:.3} | {scipy_query:.1} | {scipy_cpu:.1} |",
                s["mean_neighbours"].as_f64().unwrap_or(f64::NAN),
                s["build_s"].as_f64().unwrap_or(f64::NAN),
            );
            println!(
                "speed-up over scipy (single query): grid {:.2}× wall (median), {:.2}× CPU (mean); kiddo {:.2}× wall, {:.2}× CPU",
                scipy_query / median_query_us,
                scipy_cpu / cpu_query_us,
                scipy_query / median_kiddo_us,
                scipy_cpu / cpu_kiddo_us
            );
        }
        None => println!(
            "| scipy cKDTree | (not run: {} cannot import numpy and scipy) | | |",
            python().display()
        ),
    }
}
