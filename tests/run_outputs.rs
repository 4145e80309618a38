//! `beeline run` result directory: byte-identical across two runs in different places,
//! and every file parses as the contract (DESIGN.md §2.6) says: rosbags reads the bag and
//! every topic a viewer shows has its standard type and the world frame, the Foxglove
//! layout names only topics of the bag, the figures are real pictures.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Every figure a run writes (the README's Outputs table).
const FIGURES: [&str; 10] = [
    "figures/fig13a_points_top.png",
    "figures/fig13a_points_oblique.png",
    "figures/fig13b_curves_top.png",
    "figures/fig13b_curves_oblique.png",
    "figures/fig14_sequence_top.png",
    "figures/fig14_sequence_oblique.png",
    "figures/fig16_visitors_top.png",
    "figures/fig16_visitors_oblique.png",
    "figures/altitude.png",
    "figures/speed.png",
];

/// One short synthetic session and two runs of it, shared by the tests of this file.
struct Runs {
    _dir: tempfile::TempDir,
    first: PathBuf,
    second: PathBuf,
}

fn runs() -> &'static Runs {
    static RUNS: OnceLock<Runs> = OnceLock::new();
    RUNS.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let session = dir.path().join("session");
        common::simulate_short_session(&session);
        let yaml = session.join("session.yaml");
        let first = dir.path().join("a");
        let second = dir.path().join("b/deeper/c");
        // The two runs in parallel: the replay is one thread each.
        std::thread::scope(|scope| {
            for out in [&first, &second] {
                let yaml = &yaml;
                scope.spawn(move || {
                    common::beeline(&[
                        "run",
                        yaml.to_str().unwrap(),
                        "--out",
                        out.to_str().unwrap(),
                    ])
                });
            }
        });
        Runs {
            _dir: dir,
            first,
            second,
        }
    })
}

#[test]
fn two_runs_in_different_places_write_identical_directories() {
    let runs = runs();
    let a = common::tree_bytes(&runs.first);
    let b = common::tree_bytes(&runs.second);
    let names = |t: &[(PathBuf, Vec<u8>)]| t.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b));
    for ((path, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{} differs between the two runs", path.display());
    }
    for expected in [
        "markers.json",
        "trajectories.csv",
        "run.json",
        "scene.ply",
        "scene_points.ply",
        "report.html",
        "bag/metadata.yaml",
    ]
    .into_iter()
    .chain(FIGURES)
    {
        assert!(
            a.iter().any(|(p, _)| p == Path::new(expected)),
            "{expected} missing"
        );
    }
}

/// The header lines of a PLY file and its body.
fn ply_parts(bytes: &[u8]) -> (Vec<String>, usize) {
    let marker = b"end_header\n";
    let end = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .expect("no end_header")
        + marker.len();
    let header = String::from_utf8(bytes[..end].to_vec()).unwrap();
    (
        header.lines().map(str::to_string).collect(),
        bytes.len() - end,
    )
}

fn element_count(header: &[String], element: &str) -> Option<usize> {
    header.iter().find_map(|l| {
        l.strip_prefix(&format!("element {element} "))
            .map(|n| n.parse().unwrap())
    })
}

#[test]
fn ply_headers_match_their_bodies() {
    let runs = runs();
    let csv = std::fs::read_to_string(runs.first.join("trajectories.csv")).unwrap();
    let track_points = csv.lines().filter(|l| !l.starts_with('#')).skip(1).count();
    let ids: std::collections::BTreeSet<&str> = csv
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();

    let points = std::fs::read(runs.first.join("scene_points.ply")).unwrap();
    let (header, body) = ply_parts(&points);
    assert_eq!(header[0], "ply");
    assert_eq!(header[1], "format binary_little_endian 1.0");
    let cloud = element_count(&header, "vertex").unwrap();
    assert!(cloud > 0, "the SfM cloud is empty");
    assert_eq!(element_count(&header, "edge"), None);
    // x, y, z float32 + r, g, b uchar.
    assert_eq!(body, cloud * 15);

    let scene = std::fs::read(runs.first.join("scene.ply")).unwrap();
    let (header, body) = ply_parts(&scene);
    let vertices = element_count(&header, "vertex").unwrap();
    let edges = element_count(&header, "edge").unwrap();
    assert_eq!(vertices, cloud + track_points);
    assert_eq!(edges, track_points - ids.len());
    assert_eq!(body, vertices * 15 + edges * 8);
}

/// Reads both PLY files with the `plyfile` package and prints, per file, each element's
/// count and property names, the first vertex and the largest edge index.
const PLYFILE_SUMMARY: &str = r#"
import json, sys
from plyfile import PlyData
out = {}
for path in sys.argv[1:]:
    ply = PlyData.read(path)
    info = {"elements": {e.name: [e.count, [p.name for p in e.properties]] for e in ply.elements}}
    v = ply["vertex"]
    info["first"] = [float(v["x"][0]), float(v["y"][0]), float(v["z"][0]),
                     int(v["red"][0]), int(v["green"][0]), int(v["blue"][0])]
    if "edge" in ply:
        e = ply["edge"]
        info["max_edge_index"] = int(max(e["vertex1"].max(), e["vertex2"].max()))
    out[path] = info
print(json.dumps(out))
"#;

#[test]
fn a_ply_reader_reads_both_point_files() {
    let Some(python) = common::python("a_ply_reader_reads_both_point_files", "plyfile") else {
        return;
    };
    let runs = runs();
    let scene = runs.first.join("scene.ply");
    let points = runs.first.join("scene_points.ply");
    let output = std::process::Command::new(python)
        .args(["-c", PLYFILE_SUMMARY])
        .arg(&scene)
        .arg(&points)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "plyfile cannot read the PLY files:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let scene = &summary[scene.to_str().unwrap()];
    let points = &summary[points.to_str().unwrap()];
    let props = |info: &serde_json::Value, element: &str| -> Vec<String> {
        info["elements"][element][1]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p.as_str().unwrap().to_string())
            .collect()
    };
    let count = |info: &serde_json::Value, element: &str| info["elements"][element][0].as_u64();
    for info in [scene, points] {
        assert_eq!(
            props(info, "vertex"),
            ["x", "y", "z", "red", "green", "blue"]
        );
        let first = info["first"].as_array().unwrap();
        assert!(first[..3].iter().all(|c| c.as_f64().unwrap().is_finite()));
    }
    assert_eq!(
        count(points, "edge"),
        None,
        "scene_points.ply has points only"
    );
    assert_eq!(props(scene, "edge"), ["vertex1", "vertex2"]);
    let vertices = count(scene, "vertex").unwrap();
    let cloud = count(points, "vertex").unwrap();
    assert!(
        vertices > cloud,
        "scene.ply holds the cloud and the trajectory vertices"
    );
    assert!(
        count(scene, "edge").unwrap() > 0,
        "the trajectories are edges"
    );
    assert!(scene["max_edge_index"].as_u64().unwrap() < vertices);
    // The trajectory polylines start after the cloud.
    assert!(scene["max_edge_index"].as_u64().unwrap() >= cloud);
}

#[test]
fn tables_and_json_have_the_contract_columns_and_keys() {
    let runs = runs();
    let csv = std::fs::read_to_string(runs.first.join("trajectories.csv")).unwrap();
    let mut rows = csv.lines().filter(|l| !l.starts_with('#'));
    assert_eq!(rows.next(), Some("trajectory_id,t_s,x_m,y_m,z_m"));
    for row in rows {
        let fields: Vec<&str> = row.split(',').collect();
        assert_eq!(fields.len(), 5, "{row}");
        fields[0].parse::<u32>().unwrap();
        for f in &fields[1..] {
            assert!(f.parse::<f64>().unwrap().is_finite(), "{row}");
        }
    }
    for (file, header) in [
        (
            "visits.csv",
            "flower_id,trajectory_id,t_enter_s,t_exit_s,duration_s",
        ),
        (
            "flowers.csv",
            "flower_id,species,x_m,y_m,z_m,source,height_above_ground_m,visit_count,visitor_count,total_visit_s,mean_visit_s",
        ),
    ] {
        // Written only when the visit service published a summary (it needs the registration).
        if let Ok(text) = std::fs::read_to_string(runs.first.join(file)) {
            assert_eq!(text.lines().next(), Some(header), "{file}");
        }
    }

    let markers: serde_json::Value =
        serde_json::from_slice(&std::fs::read(runs.first.join("markers.json")).unwrap()).unwrap();
    let markers = markers["markers"].as_array().unwrap();
    let colours: Vec<&str> = markers
        .iter()
        .map(|m| m["colour"].as_str().unwrap())
        .collect();
    for colour in ["RED", "BLUE", "YELLOW", "WHITE"] {
        assert!(
            colours.contains(&colour),
            "{colour} missing from {colours:?}"
        );
    }
    for m in markers {
        for key in [
            "status",
            "left_px",
            "right_px",
            "event_m",
            "sfm",
            "world_m",
            "residual_m",
        ] {
            assert!(m.get(key).is_some(), "marker {m} lacks {key}");
        }
        let status = m["status"].as_str().unwrap();
        assert!(status == "found" || m.get("reason").is_some(), "{m}");
    }
    if let Ok(bytes) = std::fs::read(runs.first.join("registration.json")) {
        let r: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        for key in [
            "scale",
            "rotation",
            "translation",
            "world_scale",
            "rms_residual_m",
        ] {
            assert!(r.get(key).is_some(), "registration.json lacks {key}");
        }
        assert_eq!(r["rotation"].as_array().unwrap().len(), 3);
    }

    let run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(runs.first.join("run.json")).unwrap()).unwrap();
    assert!(run["measurement_offset_ns"].as_i64().unwrap() > 0);
    let session = run["session"].as_str().unwrap();
    assert!(
        !Path::new(session).is_absolute(),
        "run.json names the session by an absolute path: {session}"
    );

    let html = std::fs::read_to_string(runs.first.join("report.html")).unwrap();
    assert_eq!(
        html.matches("data:image/png;base64,").count(),
        FIGURES.len()
    );
    assert!(html.contains("<h2>Markers</h2>"));
}

/// Reads every message of the bag but the event streams with rosbags (from the MCAP
/// schemas, as a viewer does) and prints, per topic, its type and what a viewer relies
/// on: frame ids, marker shapes, transforms, point fields.
const ROSBAGS_SUMMARY: &str = r#"
import json, sys
from pathlib import Path
from rosbags.highlevel import AnyReader

out = {}
with AnyReader([Path(sys.argv[1])]) as reader:
    wanted = [c for c in reader.connections if c.msgtype != "event_camera_msgs/msg/EventPacket"]
    for c in reader.connections:
        out.setdefault(c.topic, {"type": c.msgtype, "frames": [], "markers": [], "tf": [], "fields": []})
    for c, _, raw in reader.messages(connections=wanted):
        m = reader.deserialize(raw, c.msgtype)
        t = out[c.topic]
        if hasattr(m, "header"):
            t["frames"].append(m.header.frame_id)
        if c.msgtype == "visualization_msgs/msg/MarkerArray":
            t["markers"] += [[x.header.frame_id, x.ns, int(x.id), int(x.type), len(x.points), len(x.colors), x.text] for x in m.markers]
        if c.msgtype == "tf2_msgs/msg/TFMessage":
            t["tf"] += [[x.header.frame_id, x.child_frame_id] for x in m.transforms]
        if c.msgtype == "sensor_msgs/msg/PointCloud2":
            t["fields"] = [[f.name, int(f.offset), int(f.datatype)] for f in m.fields]
            t["points"] = int(m.width) * int(m.height)
print(json.dumps(out))
"#;

fn rosbags_summary(bag: &Path) -> Option<serde_json::Value> {
    let python = common::python("run_outputs", "rosbags")?;
    let output = std::process::Command::new(python)
        .args(["-c", ROSBAGS_SUMMARY, bag.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "rosbags cannot read {}:\n{}",
        bag.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    Some(serde_json::from_slice(&output.stdout).unwrap())
}

/// visualization_msgs/Marker type codes.
const LINE_STRIP: i64 = 4;
const CUBE: i64 = 1;
const SPHERE: i64 = 2;
const TEXT_VIEW_FACING: i64 = 9;
/// sensor_msgs/PointField FLOAT32.
const FLOAT32: i64 = 7;

/// The data rows of a CSV file of the run (without comment and header lines).
fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn rosbags_reads_every_viewer_topic_with_its_standard_type_and_frame() {
    let runs = runs();
    let Some(bag) = rosbags_summary(&runs.first.join("bag")) else {
        return;
    };
    let registered = runs.first.join("registration.json").exists();
    assert!(
        registered,
        "the small sim session must register (the viewer topics need it)"
    );
    for (topic, type_name) in [
        ("/world/cloud", "sensor_msgs/msg/PointCloud2"),
        (
            "/world/trajectories/markers",
            "visualization_msgs/msg/MarkerArray",
        ),
        ("/world/flowers", "visualization_msgs/msg/MarkerArray"),
        ("/world/markers", "visualization_msgs/msg/MarkerArray"),
        ("/tf_static", "tf2_msgs/msg/TFMessage"),
        ("/registration/cloud", "sensor_msgs/msg/PointCloud2"),
        (
            "/trajectories/markers",
            "visualization_msgs/msg/MarkerArray",
        ),
        ("/insect_points/cloud", "sensor_msgs/msg/PointCloud2"),
        ("/left/camera_info", "sensor_msgs/msg/CameraInfo"),
        ("/right/camera_info", "sensor_msgs/msg/CameraInfo"),
        ("/left/events", "event_camera_msgs/msg/EventPacket"),
        ("/right/events", "event_camera_msgs/msg/EventPacket"),
    ] {
        assert_eq!(bag[topic]["type"], type_name, "{topic}: {}", bag[topic]);
    }

    // The coloured cloud: x, y, z and the packed rgb float32, in the world frame.
    let cloud = &bag["/world/cloud"];
    assert_eq!(cloud["frames"], serde_json::json!(["world"]));
    assert_eq!(
        cloud["fields"],
        serde_json::json!([
            ["x", 0, FLOAT32],
            ["y", 4, FLOAT32],
            ["z", 8, FLOAT32],
            ["rgb", 12, FLOAT32]
        ])
    );
    let points = std::fs::read(runs.first.join("scene_points.ply")).unwrap();
    let (header, _) = ply_parts(&points);
    assert_eq!(
        cloud["points"].as_u64().unwrap() as usize,
        element_count(&header, "vertex").unwrap()
    );

    let markers = |topic: &str| -> Vec<serde_json::Value> {
        let list = bag[topic]["markers"].as_array().unwrap().clone();
        for m in &list {
            assert_eq!(m[0], "world", "{topic}: {m}");
        }
        list
    };
    let of_type = |list: &[serde_json::Value], t: i64| -> Vec<serde_json::Value> {
        list.iter().filter(|m| m[3] == t).cloned().collect()
    };

    // One time-coloured line strip per trajectory (ids of trajectories.csv), each labelled.
    let trajectories = markers("/world/trajectories/markers");
    let strips = of_type(&trajectories, LINE_STRIP);
    let mut ids: Vec<i64> = csv_rows(&runs.first.join("trajectories.csv"))
        .iter()
        .map(|r| r[0].parse().unwrap())
        .collect();
    ids.dedup();
    let strip_ids: Vec<i64> = strips.iter().map(|m| m[2].as_i64().unwrap()).collect();
    assert_eq!(strip_ids, ids);
    for m in &strips {
        assert_eq!(m[1], "trajectories");
        assert_eq!(m[4], m[5], "a colour per point: {m}");
    }
    assert_eq!(of_type(&trajectories, TEXT_VIEW_FACING).len(), strips.len());

    // A sphere and a label per flower of flowers.csv.
    if runs.first.join("flowers.csv").exists() {
        let flowers = markers("/world/flowers");
        let count = csv_rows(&runs.first.join("flowers.csv")).len();
        assert_eq!(of_type(&flowers, SPHERE).len(), count);
        assert_eq!(of_type(&flowers, TEXT_VIEW_FACING).len(), count);
    }

    // A cube per marker box found, labelled with its colour.
    let boxes = markers("/world/markers");
    let cubes = of_type(&boxes, CUBE);
    let markers_json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(runs.first.join("markers.json")).unwrap()).unwrap();
    let found: Vec<&str> = markers_json["markers"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["status"] == "found")
        .map(|m| m["colour"].as_str().unwrap())
        .collect();
    assert_eq!(cubes.len(), found.len());
    let labels = of_type(&boxes, TEXT_VIEW_FACING);
    for colour in found {
        assert!(
            labels
                .iter()
                .any(|l| l[6].as_str().unwrap().starts_with(colour)),
            "no label for {colour}: {labels:?}"
        );
    }

    // The frames: world → left camera (the registration) → right camera (camera_info).
    let tf = bag["/tf_static"]["tf"].as_array().unwrap();
    for pair in [["world", "left_camera"], ["left_camera", "right_camera"]] {
        assert!(
            tf.iter().any(|t| t == &serde_json::json!(pair)),
            "{pair:?} missing from /tf_static: {tf:?}"
        );
    }
}

#[test]
fn the_foxglove_layout_shows_topics_of_the_bag_in_the_world_frame() {
    let runs = runs();
    let layout_path = common::repo_root().join("launch_yaml/foxglove/beeline.layout.json");
    let layout: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&layout_path).unwrap()).unwrap();
    let reader = beeline_runtime::bag::BagReader::open(runs.first.join("bag")).unwrap();
    let in_bag: Vec<&str> = reader.topics().iter().map(|t| t.name.as_str()).collect();
    let panels = layout["configById"].as_object().unwrap();
    let three_d: Vec<&serde_json::Value> = panels
        .iter()
        .filter(|(id, _)| id.starts_with("3D!"))
        .map(|(_, c)| c)
        .collect();
    assert_eq!(three_d.len(), 1, "one 3D panel");
    assert_eq!(three_d[0]["followTf"], "world");
    let mut named: Vec<String> = three_d[0]["topics"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect();
    for config in panels.values() {
        if let Some(path) = config["topicPath"].as_str() {
            named.push(path.split('.').next().unwrap().to_string());
        }
    }
    for topic in &named {
        assert!(
            in_bag.contains(&topic.as_str()),
            "the layout names {topic}, which the bag lacks ({in_bag:?})"
        );
    }
    for viewer_topic in [
        "/world/cloud",
        "/world/trajectories/markers",
        "/world/flowers",
        "/world/markers",
    ] {
        assert!(
            named.iter().any(|t| t == viewer_topic),
            "the layout does not show {viewer_topic}"
        );
    }
}

#[test]
fn every_figure_is_a_non_trivial_picture() {
    let runs = runs();
    // A scene figure holds the faded cloud (one shade per SfM colour), the data and the
    // time colour bar (> 100 shades alone): 32 distinct colours rules out a blank or
    // one-colour canvas with a wide margin.
    const MIN_SCENE_COLOURS: usize = 32;
    // Ink (non-white pixels) on at least 1 % of the canvas (10 800 px): a blank canvas has
    // none; the figures of this session measured 1.4 % (altitude) to 5.5 % (13a oblique).
    const MIN_INK_FRACTION: f64 = 0.01;
    let trajectories = {
        let mut ids: Vec<String> = csv_rows(&runs.first.join("trajectories.csv"))
            .into_iter()
            .map(|r| r[0].clone())
            .collect();
        ids.dedup();
        ids.len()
    };
    assert!(
        trajectories > 0,
        "the small sim session must give a trajectory"
    );
    for name in FIGURES {
        let png = std::fs::read(runs.first.join(name)).unwrap();
        let image = image::load_from_memory(&png)
            .unwrap_or_else(|e| panic!("{name}: not a PNG: {e}"))
            .to_rgb8();
        assert_eq!(image.dimensions(), (1200, 900), "{name}");
        let mut colours: Vec<[u8; 3]> = image.pixels().map(|p| p.0).collect();
        let ink = colours.iter().filter(|c| **c != [255, 255, 255]).count();
        colours.sort_unstable();
        colours.dedup();
        // A time series: white, black axes and text, the grey grid, and one palette colour
        // per trajectory (8 in the palette).
        let min_colours = if name.contains("/fig") {
            MIN_SCENE_COLOURS
        } else {
            3 + trajectories.min(8)
        };
        let fraction = ink as f64 / (1200.0 * 900.0);
        eprintln!("{name}: {} colours, ink {fraction:.4}", colours.len());
        assert!(
            colours.len() >= min_colours,
            "{name}: only {} colours (expected >= {min_colours})",
            colours.len()
        );
        assert!(fraction >= MIN_INK_FRACTION, "{name}: ink {fraction:.4}");
    }
}
