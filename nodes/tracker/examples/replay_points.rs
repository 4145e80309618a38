//! Replays only the tracker over the `/insect_points` of a finished `beeline run`, for
//! quick experiments with its parameters on recorded input:
//!
//! ```text
//! cargo run --release -p tracker --example replay_points -- RUN_DIR OUT_DIR [name=value ...]
//! beeline score OUT_DIR --truth SESSION/truth     # the "traj. event frame:" block
//! ```
//!
//! `RUN_DIR` is a `beeline run` output (its `bag/` and `run.json`); `OUT_DIR/trajectories.csv`
//! is written in the event frame (its header says so, which `beeline score` reads), times
//! from the start of the measurement recording. `name=value` overrides a launch parameter
//! of the tracker (the names of `launch_yaml/params/tracker.yaml`); `--points` also writes
//! the input points to `OUT_DIR/points.csv` (`t_s,x_m,y_m,z_m`, event frame).

use beeline_msgs::depth::InsectPoints;
use beeline_runtime::bag::BagReader;
use std::fmt::Write as _;
use std::path::PathBuf;
use tracker::core::segment::DepthSample;
use tracker::core::{FinishedTrajectory, Tracker};
use tracker::TrackerConfig;

type Failure = Box<dyn std::error::Error>;

fn set(config: &mut TrackerConfig, name: &str, value: &str) -> Result<(), Failure> {
    let s = &mut config.segment;
    let c = &mut config.curve;
    match name {
        "time_scale_mod_per_ms" => s.time_scale_mod_per_ms = value.parse()?,
        "cube_edge_mod" => s.cube_edge_mod = value.parse()?,
        "link_distance_mod" => s.link_distance_mod = value.parse()?,
        "gap_ms" => s.gap_ms = value.parse()?,
        "rejoin_radius_mod" => s.rejoin_radius_mod = value.parse()?,
        "max_trajectory_s" => s.max_trajectory_s = value.parse()?,
        "split_min_slices" => s.split_min_slices = value.parse()?,
        "split_min_blob_points" => s.split_min_blob_points = value.parse()?,
        "split_gate_mod" => s.split_gate_mod = value.parse()?,
        "split_coast_ms" => s.split_coast_ms = value.parse()?,
        "min_points" => s.min_points = value.parse()?,
        "min_duration_ms" => s.min_duration_ms = value.parse()?,
        "median_window" => c.median_window = value.parse()?,
        "average_window" => c.average_window = value.parse()?,
        "savgol_window" => c.savgol_window = value.parse()?,
        "savgol_order" => c.savgol_order = value.parse()?,
        "spacing_m" => c.spacing_m = value.parse()?,
        _ => return Err(format!("unknown tracker parameter {name:?}").into()),
    }
    Ok(())
}

fn main() -> Result<(), Failure> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [run_dir, out_dir, overrides @ ..] = args.as_slice() else {
        return Err("usage: replay_points RUN_DIR OUT_DIR [name=value ...]".into());
    };
    let (run_dir, out_dir) = (PathBuf::from(run_dir), PathBuf::from(out_dir));
    let mut config = TrackerConfig::default();
    let mut dump_points = false;
    for o in overrides {
        if o == "--points" {
            dump_points = true;
            continue;
        }
        let (name, value) = o
            .split_once('=')
            .ok_or_else(|| format!("expected name=value, got {o:?}"))?;
        set(&mut config, name, value)?;
    }
    config.validate()?;
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("run.json"))?)?;
    let offset_ns = run["measurement_offset_ns"].as_i64().unwrap_or(0);
    let mut tracker = Tracker::new(config.segment.clone(), config.curve.clone())?;
    let reader = BagReader::open(run_dir.join("bag"))?;
    let mut finished: Vec<FinishedTrajectory> = Vec::new();
    let mut points_csv = String::from("t_s,x_m,y_m,z_m\n");
    for message in reader.messages() {
        let message = message?;
        if message.topic_name.as_ref() != "/insect_points" {
            continue;
        }
        let m: InsectPoints = beeline_msgs::from_cdr(&message.data)?;
        let points: Vec<DepthSample> = m
            .points
            .iter()
            .map(|p| DepthSample {
                t_ns: p.t_ns,
                position_m: [f64::from(p.x_m), f64::from(p.y_m), f64::from(p.z_m)],
                mod_coords: [f64::from(p.x_mod), f64::from(p.y_mod), f64::from(p.z_mod)],
            })
            .collect();
        let watermark = m.span_end_ns.max(
            points
                .iter()
                .map(|p| p.t_ns.saturating_add(1))
                .max()
                .unwrap_or(i64::MIN),
        );
        if dump_points {
            for p in &points {
                let [x, y, z] = p.position_m;
                let t_s = (p.t_ns - offset_ns) as f64 * 1e-9;
                writeln!(points_csv, "{t_s:.6},{x:.4},{y:.4},{z:.4}")?;
            }
        }
        finished.extend(tracker.push(&points, watermark));
    }
    finished.extend(tracker.finish());
    let mut csv = String::from(
        "# tracker replay: EVENT FRAME (left camera, metres); t_s from the start of the measurement recording\ntrajectory_id,t_s,x_m,y_m,z_m\n",
    );
    for t in &finished {
        for p in &t.points {
            let [x, y, z] = p.position_m;
            let t_s = (p.t_ns - offset_ns) as f64 * 1e-9;
            writeln!(csv, "{},{t_s:.6},{x:.6},{y:.6},{z:.6}", t.id)?;
        }
        eprintln!(
            "trajectory {}: {:.3}-{:.3} s, {} points, {} curve points",
            t.id,
            (t.start_ns - offset_ns) as f64 * 1e-9,
            (t.end_ns - offset_ns) as f64 * 1e-9,
            t.raw_point_count,
            t.points.len()
        );
    }
    eprintln!("dropped: {:?}", tracker.take_drops());
    std::fs::create_dir_all(&out_dir)?;
    std::fs::write(out_dir.join("trajectories.csv"), csv)?;
    if dump_points {
        std::fs::write(out_dir.join("points.csv"), points_csv)?;
    }
    Ok(())
}
