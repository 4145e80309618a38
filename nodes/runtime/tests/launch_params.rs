//! Launch files, parameter files, the parameter taking API, ROS names and
//! `--ros-args`: good inputs give the expected plan, bad inputs give an error that
//! names what is wrong (asserted by substring).
// Tests may unwrap: a panic is the failure report.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use beeline_runtime::launch::{
    dds_service_names, dds_topic_name, dds_type_name, parse_ros_args, resolve_topic,
    LaunchEnvironment, LaunchPlan, NodeSpec, Remap,
};
use beeline_runtime::params::{ParamKind, ParamSet, ParamValue, ParamsFile};
use beeline_runtime::RuntimeError;

/// Decimal literals are rounded correctly both by the YAML reader and by rustc, so the
/// two sides are the same f64; the tolerance only absorbs a print/re-parse round trip
/// (`{:?}` prints the shortest text that reads back exactly, so 1e-12 is generous).
const PARSED_LITERAL_TOL: f64 = 1e-12;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/launch")
}

fn env_from(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
    let map: BTreeMap<String, String> = pairs
        .iter()
        .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
        .collect();
    move |name: &str| map.get(name).cloned()
}

fn args(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
    pairs
        .iter()
        .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
        .collect()
}

fn load(
    file: &str,
    cli: &[(&str, &str)],
    env: &[(&str, &str)],
) -> Result<LaunchPlan, RuntimeError> {
    LaunchPlan::load(&fixtures().join(file), &args(cli), &env_from(env))
}

fn load_err(file: &str, cli: &[(&str, &str)], env: &[(&str, &str)]) -> String {
    match load(file, cli, env) {
        Ok(plan) => panic!("{file} loaded but should fail: {plan:?}"),
        Err(e) => e.to_string(),
    }
}

fn assert_contains(message: &str, parts: &[&str]) {
    for part in parts {
        assert!(message.contains(part), "message lacks `{part}`:\n{message}");
    }
}

fn assert_params_eq(actual: &ParamSet, expected: &[(&str, ParamValue)]) {
    let names: Vec<&str> = actual.iter().map(|(k, _)| k).collect();
    let mut expected_names: Vec<&str> = expected.iter().map(|(k, _)| *k).collect();
    expected_names.sort_unstable();
    assert_eq!(names, expected_names, "parameter names");
    for (name, want) in expected {
        let got = actual.get(name).unwrap();
        match (got, want) {
            (ParamValue::Double(a), ParamValue::Double(b)) => {
                assert!((a - b).abs() <= PARSED_LITERAL_TOL, "{name}: {a} != {b}")
            }
            _ => assert_eq!(got, want, "{name}"),
        }
    }
}

fn node<'p>(plan: &'p LaunchPlan, fqn: &str) -> &'p NodeSpec {
    plan.nodes
        .iter()
        .find(|n| n.fully_qualified_name() == fqn)
        .unwrap_or_else(|| {
            panic!(
                "no node {fqn} in {:?}",
                plan.nodes
                    .iter()
                    .map(NodeSpec::fully_qualified_name)
                    .collect::<Vec<_>>()
            )
        })
}

fn s(text: &str) -> ParamValue {
    ParamValue::String(text.to_owned())
}

// ---------------------------------------------------------------------------------
// Launch files: the good case
// ---------------------------------------------------------------------------------

#[test]
fn pipeline_resolves_includes_groups_substitutions_and_params() {
    let plan = load(
        "pipeline.launch.yaml",
        &[("session", "/data/s1"), ("window_ms", "2")],
        &[("BEELINE_RIGHT_DEVICE", "/dev/cam1")],
    )
    .unwrap();
    let names: Vec<String> = plan
        .nodes
        .iter()
        .map(NodeSpec::fully_qualified_name)
        .collect();
    assert_eq!(
        names,
        [
            "/left/driver",
            "/right/driver",
            "/left/marker_detector",
            "/stereo/depth"
        ]
    );

    let left = node(&plan, "/left/driver");
    assert_eq!(
        (left.pkg.as_str(), left.exec.as_str()),
        ("beeline_event_driver", "event_driver")
    );
    assert_eq!(left.origin.file, fixtures().join("camera.launch.yaml"));
    assert_eq!(left.origin.index, 1);
    // driver.yaml: `/**/driver` (wildcard) plus the nested `left: driver:` section.
    assert_params_eq(
        &left.params,
        &[
            ("bias_diff_on", ParamValue::Integer(12)),
            ("packet_us", ParamValue::Integer(1000)),
            ("flip", ParamValue::Bool(false)),
            ("device", s("sim:left")),
            ("frame_id", s("left_optical")),
        ],
    );

    let right = node(&plan, "/right/driver");
    assert_params_eq(
        &right.params,
        &[
            ("packet_us", ParamValue::Integer(1000)),
            ("flip", ParamValue::Bool(false)),
            ("device", s("/dev/cam1")),
            ("frame_id", s("right_optical")),
        ],
    );

    let detector = node(&plan, "/left/marker_detector");
    assert_eq!(detector.name, "marker_detector", "name defaults to exec");
    assert_eq!(
        detector.origin.file,
        fixtures().join("pipeline.launch.yaml")
    );
    assert_eq!(detector.origin.index, 1);
    assert_eq!(detector.output.as_deref(), Some("screen"));
    // File: wildcard then exact section (min_neighbours 4 → 6, window_ms 9.0); the
    // root-namespace `marker_detector:` section does not apply; inline wins (2).
    assert_params_eq(
        &detector.params,
        &[
            ("frame_id", s("from_wildcard")),
            ("min_neighbours", ParamValue::Integer(6)),
            ("window_ms", ParamValue::Integer(2)),
            ("ring.count", ParamValue::Integer(24)),
            ("ring.delay_ms", ParamValue::Integer(55)),
            (
                "ring.colours",
                ParamValue::StringArray(vec!["RED".into(), "BLUE".into()]),
            ),
        ],
    );
    assert_eq!(
        detector.remaps,
        [
            Remap {
                from: "events".into(),
                to: "/left/events_filtered".into()
            },
            Remap {
                from: "markers".into(),
                to: "~/markers".into()
            },
        ]
    );
    assert_eq!(
        resolve_topic(
            "markers",
            &detector.namespace,
            &detector.name,
            &detector.remaps
        )
        .unwrap(),
        "/left/marker_detector/markers"
    );
    assert_eq!(
        resolve_topic(
            "events",
            &detector.namespace,
            &detector.name,
            &detector.remaps
        )
        .unwrap(),
        "/left/events_filtered"
    );

    let depth = node(&plan, "/stereo/depth");
    assert_eq!(depth.origin.index, 2);
    assert_eq!(depth.args, ["--threads", "2"]);
    assert!(
        depth.remaps.is_empty(),
        "set_remap inside the group must not leak out"
    );
    assert_params_eq(
        &depth.params,
        &[
            ("window_ms", ParamValue::Integer(1024)),
            ("session", s("/data/s1")),
            ("home", s("/nowhere")),
        ],
    );

    let declared: Vec<(&str, &str)> = plan
        .args
        .iter()
        .map(|a| (a.name.as_str(), a.value.as_str()))
        .collect();
    assert_eq!(
        declared,
        [
            ("session", "/data/s1"),
            ("window_ms", "2"),
            ("side", "left"),
            ("device", "sim:left"),
            ("side", "right"),
            ("device", "/dev/cam1"),
        ]
    );
}

#[test]
fn arg_default_is_used_and_env_overrides_env_default() {
    let plan = load(
        "pipeline.launch.yaml",
        &[("session", "x")],
        &[
            ("BEELINE_RIGHT_DEVICE", "d"),
            ("BEELINE_TEST_HOME", "/home/bee"),
        ],
    )
    .unwrap();
    let detector = node(&plan, "/left/marker_detector");
    match detector.params.get("window_ms") {
        Some(ParamValue::Double(w)) => {
            assert!((w - 0.5).abs() <= PARSED_LITERAL_TOL, "window_ms {w}")
        }
        other => panic!("window_ms should be the double default, got {other:?}"),
    }
    assert_eq!(
        node(&plan, "/stereo/depth").params.get("home"),
        Some(&s("/home/bee"))
    );
}

#[test]
fn node_spec_round_trips_through_ros_args() {
    let plan = load(
        "pipeline.launch.yaml",
        &[("session", "/data/s 1")],
        &[("BEELINE_RIGHT_DEVICE", "7")],
    )
    .unwrap();
    for spec in &plan.nodes {
        let parsed = parse_ros_args(&spec.to_ros_args()).unwrap();
        assert_eq!(parsed.node_name.as_deref(), Some(spec.name.as_str()));
        assert_eq!(parsed.namespace.as_deref(), Some(spec.namespace.as_str()));
        assert_eq!(parsed.remaps, spec.remaps);
        let expected: Vec<(&str, ParamValue)> =
            spec.params.iter().map(|(k, v)| (k, v.clone())).collect();
        assert_params_eq(&parsed.params, &expected);
    }
    // The device "7" came in as text but was read as YAML, like launch_ros does.
    assert_eq!(
        node(&plan, "/right/driver").params.get("device"),
        Some(&ParamValue::Integer(7))
    );
}

#[test]
fn find_pkg_share_and_in_memory_files_go_through_the_environment() {
    let files: BTreeMap<PathBuf, &str> = [
        (
            PathBuf::from("/ws/top.launch.yaml"),
            "launch:\n- include: {file: \"$(find-pkg-share beeline)/launch/inner.launch.yaml\"}\n",
        ),
        (
            PathBuf::from("/opt/share/beeline/launch/inner.launch.yaml"),
            "launch:\n- node: {pkg: beeline, exec: tracker, param: [{from: p.yaml}]}\n",
        ),
        (
            PathBuf::from("/opt/share/beeline/launch/p.yaml"),
            "/tracker:\n  ros__parameters: {gap_ms: 40}\n",
        ),
    ]
    .into_iter()
    .collect();
    let read_file = |p: &Path| {
        files.get(p).map(|t| (*t).to_owned()).ok_or_else(|| {
            std::io::Error::new(std::io::ErrorKind::NotFound, "not in the test file system")
        })
    };
    let package_share = |pkg: &str| (pkg == "beeline").then(|| PathBuf::from("/opt/share/beeline"));
    let no_env = |_: &str| None;
    let world = LaunchEnvironment {
        args: &[],
        env: &no_env,
        package_share: &package_share,
        read_file: &read_file,
    };
    let plan = LaunchPlan::load_with(Path::new("/ws/top.launch.yaml"), &world).unwrap();
    assert_eq!(plan.nodes.len(), 1);
    assert_eq!(
        plan.nodes[0].params.get("gap_ms"),
        Some(&ParamValue::Integer(40))
    );

    let missing_pkg = |_: &str| None;
    let world = LaunchEnvironment {
        package_share: &missing_pkg,
        ..world
    };
    let message = LaunchPlan::load_with(Path::new("/ws/top.launch.yaml"), &world)
        .unwrap_err()
        .to_string();
    assert_contains(
        &message,
        &[
            "/ws/top.launch.yaml",
            "package `beeline` not found",
            "find-pkg-share",
        ],
    );
}

// ---------------------------------------------------------------------------------
// Launch files: the bad cases
// ---------------------------------------------------------------------------------

#[test]
fn unknown_action_names_file_place_and_action() {
    let message = load_err("bad/unknown_action.launch.yaml", &[], &[]);
    assert_contains(
        &message,
        &[
            "unknown_action.launch.yaml",
            "launch[1]",
            "unknown action `nodes`",
            "node, include",
        ],
    );
}

#[test]
fn missing_include_names_including_file_and_missing_file() {
    let message = load_err("bad/missing_include.launch.yaml", &[], &[]);
    assert_contains(
        &message,
        &[
            "missing_include.launch.yaml",
            "launch[0].include",
            "included launch file",
            "does_not_exist.launch.yaml",
        ],
    );
}

#[test]
fn missing_params_file_names_node_and_file() {
    let message = load_err("bad/missing_params.launch.yaml", &[], &[]);
    assert_contains(
        &message,
        &[
            "missing_params.launch.yaml",
            "node #1 `tracker`",
            "param[0].from",
            "params file",
            "no_such_params.yaml",
        ],
    );
}

#[test]
fn bad_remaps_name_the_rule_and_the_problem() {
    let message = load_err("bad/bad_remap.launch.yaml", &[], &[]);
    assert_contains(
        &message,
        &[
            "bad_remap.launch.yaml",
            "node #1 `tracker`",
            "remap[1].from",
            "bad remap",
            "`2points`",
            "starts with a digit",
        ],
    );
    let message = load_err("bad/empty_remap.launch.yaml", &[], &[]);
    assert_contains(&message, &["remap[0].to", "bad remap", "is empty"]);
}

#[test]
fn missing_exec_names_the_second_node() {
    let message = load_err("bad/missing_exec.launch.yaml", &[], &[]);
    assert_contains(
        &message,
        &[
            "missing_exec.launch.yaml",
            "node #2",
            "field `exec`",
            "missing",
        ],
    );
}

#[test]
fn missing_required_arg_names_file_and_arg() {
    let message = load_err("bad/missing_arg.launch.yaml", &[], &[]);
    assert_contains(
        &message,
        &[
            "missing_arg.launch.yaml",
            "argument `bag_dir` (input bag) has no default",
            "bag_dir:=VALUE",
        ],
    );
    assert!(load("bad/missing_arg.launch.yaml", &[("bag_dir", "/b")], &[]).is_ok());
    let message = load_err("pipeline.launch.yaml", &[("session", "s")], &[]);
    assert_contains(
        &message,
        &["pipeline.launch.yaml", "BEELINE_RIGHT_DEVICE", "is not set"],
    );
}

#[test]
fn undeclared_command_line_arg_is_rejected() {
    let message = load_err(
        "bad/missing_arg.launch.yaml",
        &[("bag_dir", "/b"), ("bagdir", "/c")],
        &[],
    );
    assert_contains(
        &message,
        &["argument `bagdir`", "not declared", "declared: bag_dir"],
    );
}

#[test]
fn unknown_substitution_unset_env_and_unknown_field_are_errors() {
    let message = load_err("bad/unknown_substitution.launch.yaml", &[], &[]);
    assert_contains(
        &message,
        &[
            "unknown_substitution.launch.yaml",
            "$(anon talker)",
            "unknown substitution `anon`",
            "var, env",
        ],
    );
    let message = load_err("bad/unset_env.launch.yaml", &[], &[]);
    assert_contains(
        &message,
        &[
            "unset_env.launch.yaml",
            "BEELINE_UNSET_FOR_TEST",
            "is not set",
        ],
    );
    let message = load_err("bad/unknown_field.launch.yaml", &[], &[]);
    assert_contains(
        &message,
        &[
            "unknown_field.launch.yaml",
            "field `respawn`",
            "unknown field",
            "pkg, exec",
        ],
    );
}

#[test]
fn include_cycle_is_reported_with_the_chain() {
    let message = load_err("bad/cycle_a.launch.yaml", &[], &[]);
    assert_contains(
        &message,
        &[
            "include each other",
            "cycle_a.launch.yaml -> ",
            "cycle_b.launch.yaml -> ",
        ],
    );
}

#[test]
fn malformed_params_file_names_file_and_key() {
    let message = load_err("bad/bad_params.launch.yaml", &[], &[]);
    assert_contains(
        &message,
        &[
            "bad_params_layout.yaml",
            "tracker/window_ms",
            "ros__parameters",
        ],
    );
}

#[test]
fn missing_top_level_file_is_an_io_error_with_the_path() {
    let message = load_err("bad/nowhere.launch.yaml", &[], &[]);
    assert_contains(&message, &["nowhere.launch.yaml"]);
}

// ---------------------------------------------------------------------------------
// Parameter values and files
// ---------------------------------------------------------------------------------

#[test]
fn values_parse_with_yaml_scalar_rules() {
    let cases = [
        ("true", ParamValue::Bool(true)),
        ("3", ParamValue::Integer(3)),
        ("-7", ParamValue::Integer(-7)),
        ("[1, 2]", ParamValue::IntegerArray(vec![1, 2])),
        ("[1, 2.5]", ParamValue::DoubleArray(vec![1.0, 2.5])),
        ("[true, false]", ParamValue::BoolArray(vec![true, false])),
        (
            "[a, 'b c']",
            ParamValue::StringArray(vec!["a".into(), "b c".into()]),
        ),
        ("[]", ParamValue::StringArray(vec![])),
        ("left", s("left")),
        ("yes", s("yes")),
        ("'3'", s("3")),
        ("", s("")),
        ("a: b", s("a: b")),
    ];
    for (text, expected) in cases {
        assert_eq!(ParamValue::parse("p", text).unwrap(), expected, "`{text}`");
    }
    match ParamValue::parse("p", "3.0").unwrap() {
        ParamValue::Double(d) => assert!((d - 3.0).abs() <= PARSED_LITERAL_TOL),
        other => panic!("3.0 read as {other:?}"),
    }
    let message = ParamValue::parse("gains", "[1, x]")
        .unwrap_err()
        .to_string();
    assert_contains(&message, &["`gains`", "element 1", "'x'"]);
}

#[test]
fn values_print_back_to_themselves() {
    let values = [
        ParamValue::Bool(false),
        ParamValue::Integer(-3),
        ParamValue::Double(1e-7),
        ParamValue::Double(2.0),
        s("true"),
        s("12"),
        s("it's"),
        s(""),
        s("plain_text"),
        ParamValue::DoubleArray(vec![0.5, 3.0]),
        ParamValue::StringArray(vec!["1".into(), "x, y".into()]),
        // Line breaks and other control characters (fuzz/params_yaml: YAML folded the
        // line break of a quoted string into a space).
        s("0.5\nmin_mi"),
        s("tab\there \"quoted\" back\\slash\r\u{1}"),
        ParamValue::StringArray(vec!["a\nb".into(), "it's".into()]),
        // What YAML 1.1 also reads as a line break (fuzz/params_yaml: the space before an
        // unescaped U+2028 was folded away), and a byte-order mark.
        s("rt: |1\n \u{2028}"),
        s("a \u{2029} b\u{feff}"),
        ParamValue::StringArray(vec!["x \u{2028}y".into()]),
    ];
    for value in values {
        let text = value.to_arg_string();
        let back = ParamValue::parse("p", &text).unwrap();
        match (&value, &back) {
            (ParamValue::Double(a), ParamValue::Double(b)) => {
                assert!((a - b).abs() <= PARSED_LITERAL_TOL, "{text}")
            }
            (ParamValue::DoubleArray(a), ParamValue::DoubleArray(b)) => {
                assert_eq!(a.len(), b.len(), "{text}");
                assert!(
                    a.iter()
                        .zip(b)
                        .all(|(x, y)| (x - y).abs() <= PARSED_LITERAL_TOL),
                    "{text}"
                );
            }
            _ => assert_eq!(back, value, "`{text}`"),
        }
    }
}

#[test]
fn params_file_sections_match_by_fully_qualified_name() {
    let file = ParamsFile::load(&fixtures().join("params/detector.yaml")).unwrap();
    let root = file.params_for("/marker_detector");
    assert_eq!(root.get("min_neighbours"), Some(&ParamValue::Integer(99)));
    let other = file.params_for("/right/marker_detector");
    assert_params_eq(
        &other,
        &[
            ("frame_id", s("from_wildcard")),
            ("min_neighbours", ParamValue::Integer(4)),
        ],
    );
    let text = "/*/seg_*:\n  ros__parameters: {a: 1}\n";
    let glob = ParamsFile::parse(text, Path::new("inline.yaml")).unwrap();
    assert_eq!(
        glob.params_for("/left/seg_u_net").get("a"),
        Some(&ParamValue::Integer(1))
    );
    assert!(glob.params_for("/seg_u_net").is_empty());
    assert!(glob.params_for("/left/tracker").is_empty());
}

#[test]
fn params_file_rejects_null_values_and_non_maps() {
    let message = ParamsFile::parse("n:\n  ros__parameters: {gap_ms: }\n", Path::new("p.yaml"))
        .unwrap_err()
        .to_string();
    assert_contains(&message, &["p.yaml", "gap_ms", "null"]);
    let message = ParamsFile::parse("- 1\n", Path::new("q.yaml"))
        .unwrap_err()
        .to_string();
    assert_contains(&message, &["q.yaml", "expected a map"]);
}

// ---------------------------------------------------------------------------------
// The taking API
// ---------------------------------------------------------------------------------

fn given(pairs: &[(&str, &str)]) -> ParamSet {
    pairs
        .iter()
        .map(|(k, v)| ((*k).to_owned(), ParamValue::parse(k, v).unwrap()))
        .collect()
}

#[test]
fn reader_takes_typed_values_and_records_declarations() {
    let params = given(&[
        ("window_ms", "1"),
        ("frame_id", "right"),
        ("min_neighbours", "6"),
        ("mode", "fast"),
        ("gains", "[1, 2]"),
    ]);
    let mut p = params.reader("marker_detector");
    let window_ms = p
        .doc("coincidence window")
        .f64_in("window_ms", 0.5, 0.01..=100.0)
        .unwrap();
    assert!(
        (window_ms - 1.0).abs() <= PARSED_LITERAL_TOL,
        "an integer is accepted for a double"
    );
    assert_eq!(p.string_or("frame_id", "left").unwrap(), "right");
    assert_eq!(p.u32_in("min_neighbours", 6, 1..=8).unwrap(), 6);
    assert!(p.bool_or("debug", false).is_ok_and(|b| !b));
    assert_eq!(
        p.string_one_of("mode", "exact", &["exact", "fast"])
            .unwrap(),
        "fast"
    );
    let gains = p.f64_array_or("gains", &[]).unwrap();
    assert_eq!(gains.len(), 2);
    assert!((gains[1] - 2.0).abs() <= PARSED_LITERAL_TOL);
    let radius_m = p.f64_or("radius_m", 0.1).unwrap();
    assert!((radius_m - 0.1).abs() <= PARSED_LITERAL_TOL);
    let table = p.finish().unwrap();
    let first = &table.params[0];
    assert_eq!(
        (first.name.as_str(), first.kind, first.unit),
        ("window_ms", ParamKind::Double, Some("ms"))
    );
    assert_eq!(first.allowed.as_deref(), Some("[0.01, 100]"));
    assert_eq!(first.doc.as_deref(), Some("coincidence window"));
    assert_eq!(
        table.params[1].doc, None,
        "a doc applies to one parameter only"
    );
    let markdown = table.to_markdown();
    assert_contains(
        &markdown,
        &[
            "| `window_ms` | double | `0.5` | [0.01, 100] | ms | coincidence window |",
            "| `radius_m` | double | `0.1` |  | m |",
            "one of: exact, fast",
        ],
    );
}

#[test]
fn unknown_parameter_names_node_value_known_list_and_closest() {
    let params = given(&[("windw_ms", "3.5")]);
    let mut p = params.reader("marker_detector");
    p.f64_in("window_ms", 0.5, 0.01..=100.0).unwrap();
    p.bool_or("debug", false).unwrap();
    let message = p.finish().unwrap_err().to_string();
    assert_contains(
        &message,
        &[
            "node `marker_detector`",
            "unknown parameter `windw_ms` = 3.5",
            "did you mean `window_ms`",
            "known parameters: window_ms, debug",
        ],
    );
}

#[test]
fn wrong_type_names_node_parameter_value_and_expected_type() {
    let params = given(&[("window_ms", "wide"), ("count", "2.5"), ("flag", "1")]);
    let mut p = params.reader("tracker");
    let message = p
        .f64_in("window_ms", 0.5, 0.01..=100.0)
        .unwrap_err()
        .to_string();
    assert_contains(
        &message,
        &[
            "node `tracker`",
            "parameter `window_ms` = wide",
            "is a string",
            "expected double (an integer is accepted)",
        ],
    );
    let message = p.u32_in("count", 1, 1..=10).unwrap_err().to_string();
    assert_contains(
        &message,
        &["parameter `count` = 2.5", "is a double", "expected integer"],
    );
    let message = p.bool_or("flag", true).unwrap_err().to_string();
    assert_contains(&message, &["`flag` = 1", "expected bool"]);
}

#[test]
fn out_of_range_names_value_range_and_unit() {
    let params = given(&[
        ("window_ms", "500.0"),
        ("min_neighbours", "-1"),
        ("mode", "slow"),
        ("gap_ms", ".nan"),
    ]);
    let mut p = params.reader("marker_detector");
    let message = p
        .f64_in("window_ms", 0.5, 0.01..=100.0)
        .unwrap_err()
        .to_string();
    assert_contains(
        &message,
        &[
            "node `marker_detector`",
            "parameter `window_ms` = 500.0 ms is out of range",
            "allowed: [0.01, 100] ms",
        ],
    );
    let message = p
        .u32_in("min_neighbours", 6, 0..=8)
        .unwrap_err()
        .to_string();
    assert_contains(
        &message,
        &["`min_neighbours` = -1 is out of range", "[0, 8]"],
    );
    let message = p
        .string_one_of("mode", "exact", &["exact", "fast"])
        .unwrap_err()
        .to_string();
    assert_contains(&message, &["`mode` = 'slow'", "one of: exact, fast"]);
    let message = p.f64_in("gap_ms", 1.0, 0.0..=10.0).unwrap_err().to_string();
    assert_contains(&message, &["`gap_ms` = .nan ms is out of range"]);
}

#[test]
fn required_parameter_missing_is_an_error_and_declarations_survive() {
    let params = ParamSet::new();
    let mut p = params.reader("registration");
    let message = p.string_required("colmap_dir").unwrap_err().to_string();
    assert_contains(
        &message,
        &[
            "node `registration`",
            "required parameter `colmap_dir` (string)",
        ],
    );
    let message = p
        .f64_required_in("scale", 0.0..=1e6)
        .unwrap_err()
        .to_string();
    assert_contains(&message, &["required parameter `scale` (double)"]);
    assert_eq!(p.declarations().len(), 2);
    assert_eq!(p.declarations()[0].default, None);
}

// ---------------------------------------------------------------------------------
// --ros-args
// ---------------------------------------------------------------------------------

fn strings(items: &[&str]) -> Vec<String> {
    items.iter().map(|s| (*s).to_owned()).collect()
}

#[test]
fn ros_args_give_params_remaps_name_namespace_and_files() {
    let parsed = parse_ros_args(&strings(&[
        "--verbose",
        "--ros-args",
        "-p",
        "window_ms:=0.5",
        "--param",
        "frame_id:=left",
        "-r",
        "events:=/left/events",
        "--remap",
        "__node:=det",
        "-r",
        "__ns:=/left",
        "--params-file",
        "p.yaml",
        "--log-level",
        "debug",
        "--disable-stdout-logs",
        "--",
        "input.raw",
        "--ros-args",
        "-p",
        "gains:=[1,2]",
        "--ros-args",
    ]))
    .unwrap();
    assert_eq!(parsed.user_args, ["--verbose", "input.raw"]);
    assert_eq!(parsed.node_name.as_deref(), Some("det"));
    assert_eq!(parsed.namespace.as_deref(), Some("/left"));
    assert_eq!(
        parsed.remaps,
        [Remap {
            from: "events".into(),
            to: "/left/events".into()
        }]
    );
    assert_eq!(parsed.params_files, [PathBuf::from("p.yaml")]);
    assert_eq!(parsed.log_levels, ["debug"]);
    assert_eq!(parsed.ignored, ["--disable-stdout-logs"]);
    assert_params_eq(
        &parsed.params,
        &[
            ("window_ms", ParamValue::Double(0.5)),
            ("frame_id", s("left")),
            ("gains", ParamValue::IntegerArray(vec![1, 2])),
        ],
    );
}

#[test]
fn ros_args_params_files_then_cli_params() {
    let path = fixtures().join("params/detector.yaml");
    let path_text = path.display().to_string();
    let parsed = parse_ros_args(&strings(&[
        "--ros-args",
        "--params-file",
        &path_text,
        "-p",
        "min_neighbours:=5",
    ]))
    .unwrap();
    let read = |p: &Path| std::fs::read_to_string(p);
    let params = parsed.node_params("/left/marker_detector", &read).unwrap();
    assert_eq!(params.get("min_neighbours"), Some(&ParamValue::Integer(5)));
    assert_eq!(params.get("ring.count"), Some(&ParamValue::Integer(24)));
}

#[test]
fn bad_ros_args_name_the_argument() {
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["--ros-args", "-p", "window_ms"],
            &["argument 2 `window_ms`", "name:=value"],
        ),
        (
            &["--ros-args", "-p"],
            &["argument 1 `-p`", "expects a value"],
        ),
        (
            &["--ros-args", "-r", "__ns:=left"],
            &["`__ns:=left`", "must be absolute"],
        ),
        (&["--ros-args", "-r", "a:=b//c"], &["bad remap", "`b//c`"]),
        (&["--ros-args", "-r", "talker:a:=b"], &["node-targeted"]),
        (
            &["--ros-args", "--frobnicate"],
            &["unknown ROS argument `--frobnicate`"],
        ),
        (
            &["--ros-args", "-r", "__node:=2x"],
            &["`2x`", "starts with a digit"],
        ),
    ];
    for (argv, parts) in cases {
        let message = parse_ros_args(&strings(argv)).unwrap_err().to_string();
        assert_contains(&message, parts);
    }
}

// ---------------------------------------------------------------------------------
// Names
// ---------------------------------------------------------------------------------

#[test]
fn topic_names_resolve_with_ros2_rules() {
    let none: &[Remap] = &[];
    let cases = [
        ("/x", "/ns", "n", "/x"),
        ("x", "/ns", "n", "/ns/x"),
        ("x/y", "/", "n", "/x/y"),
        ("~/x", "/ns", "n", "/ns/n/x"),
        ("~", "/a/b", "n", "/a/b/n"),
        ("~/x", "/", "n", "/n/x"),
        ("{node}/out", "/ns", "det", "/ns/det/out"),
        ("/{ns}/out", "/", "det", "/out"),
    ];
    for (name, ns, node_name, expected) in cases {
        assert_eq!(
            resolve_topic(name, ns, node_name, none).unwrap(),
            expected,
            "{name} in {ns} for {node_name}"
        );
    }
    let remaps = [
        Remap {
            from: "/ns/x".into(),
            to: "y".into(),
        },
        Remap {
            from: "x".into(),
            to: "/never".into(),
        },
        Remap {
            from: "~/priv".into(),
            to: "/pub".into(),
        },
    ];
    assert_eq!(
        resolve_topic("x", "/ns", "n", &remaps).unwrap(),
        "/ns/y",
        "first matching rule wins, `to` resolved too"
    );
    assert_eq!(
        resolve_topic("~/priv", "/ns", "n", &remaps).unwrap(),
        "/pub"
    );
    assert_eq!(resolve_topic("z", "/ns", "n", &remaps).unwrap(), "/ns/z");
}

#[test]
fn invalid_names_are_rejected_with_the_name() {
    let cases = [
        ("", "is empty"),
        ("a//b", "empty token"),
        ("a/", "must not end with `/`"),
        ("3d/points", "starts with a digit"),
        ("a-b", "character `-`"),
        ("~x", "`~` must be followed by `/`"),
        ("a/~/b", "only allowed as the first character"),
        ("{bogus}/x", "unknown substitution"),
    ];
    for (name, problem) in cases {
        let message = resolve_topic(name, "/ns", "n", &[])
            .unwrap_err()
            .to_string();
        assert_contains(&message, &[&format!("`{name}`"), problem]);
    }
    let message = resolve_topic("x", "ns", "n", &[]).unwrap_err().to_string();
    assert_contains(&message, &["namespace `ns`", "absolute"]);
    let message = resolve_topic("x", "/ns", "my-node", &[])
        .unwrap_err()
        .to_string();
    assert_contains(&message, &["node name `my-node`"]);
}

#[test]
fn dds_names_follow_the_ros2_mapping() {
    assert_eq!(dds_topic_name("/left/events").unwrap(), "rt/left/events");
    assert!(dds_topic_name("left/events").is_err());
    assert_eq!(
        dds_type_name("event_camera_msgs/msg/EventPacket").unwrap(),
        "event_camera_msgs::msg::dds_::EventPacket_"
    );
    let message = dds_type_name("sensor_msgs/CameraInfo")
        .unwrap_err()
        .to_string();
    assert_contains(&message, &["`sensor_msgs/CameraInfo`", "package/msg/Name"]);
    let srv = dds_service_names("/flower_visits", "beeline_msgs/srv/QueryVisits").unwrap();
    assert_eq!(srv.request_topic, "rq/flower_visitsRequest");
    assert_eq!(srv.reply_topic, "rr/flower_visitsReply");
    assert_eq!(
        srv.request_type,
        "beeline_msgs::srv::dds_::QueryVisits_Request_"
    );
    assert_eq!(
        srv.response_type,
        "beeline_msgs::srv::dds_::QueryVisits_Response_"
    );
    assert!(dds_service_names("/x", "beeline_msgs/msg/QueryVisits").is_err());
}

#[test]
fn a_node_name_key_with_ninety_stars_is_matched_at_once() {
    // The fuzz input that made the recursive wildcard matcher run for minutes (libFuzzer
    // timeout): a key `/*//**r***…***g*)#n` with 90 stars in one token. It matches no
    // real node name, and asking must not take exponential time.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/fuzz/params_yaml_many_stars.yaml");
    let text = std::fs::read_to_string(&path).unwrap();
    let file = ParamsFile::parse(&text, &path).unwrap();
    for node in ["/node", "/left/marker_detector", "/a/b/c"] {
        assert!(file.params_for(node).is_empty(), "{node}");
    }
}
