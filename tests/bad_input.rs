//! The bad input campaign (TESTING.md): the real `beeline` binary on corrupted copies of
//! one small simulated session. Every bad input either stops the run with an error that
//! names the file, field or parameter and what was expected, or is skipped and counted;
//! nothing panics.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (house rules)

mod common;

use beeline_runtime::bag::{BagWriter, BagWriterOptions, TopicQos, TopicSpec};
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

/// The simulated session every case starts from (and a bag of its measurement).
struct Fixture {
    _dir: tempfile::TempDir,
    session: PathBuf,
    meas_bag: PathBuf,
    cases: PathBuf,
}

fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let session = dir.path().join("session");
        common::simulate_short_session(&session);
        let meas_bag = dir.path().join("meas_bag");
        common::beeline(&[
            "bag",
            "from-raw",
            "--left",
            session.join("meas/left.raw").to_str().unwrap(),
            "--right",
            session.join("meas/right.raw").to_str().unwrap(),
            "--out",
            meas_bag.to_str().unwrap(),
        ]);
        let cases = dir.path().join("cases");
        std::fs::create_dir_all(&cases).unwrap();
        Fixture {
            _dir: dir,
            session,
            meas_bag,
            cases,
        }
    })
}

/// Mirrors `from` into `to`: directories are created, files are symbolic links to the
/// originals (so a case costs no copy); [`put`] replaces a link by a file of its own.
fn mirror(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let path = entry.unwrap().path();
        let target = to.join(path.file_name().unwrap());
        if path.is_dir() {
            mirror(&path, &target);
        } else {
            std::os::unix::fs::symlink(&path, &target).unwrap();
        }
    }
}

/// A fresh copy of the session (links) under its own name.
fn case(name: &str) -> PathBuf {
    let dir = fixture().cases.join(name);
    assert!(!dir.exists(), "case {name} is made twice");
    mirror(&fixture().session, &dir);
    dir
}

/// The bytes of `relative` in the original session.
fn original(relative: &str) -> Vec<u8> {
    std::fs::read(fixture().session.join(relative)).unwrap()
}

/// Replaces the file (or link) at `path` by a file holding `bytes`; never writes through
/// a link into the original session.
fn put(path: &Path, bytes: impl AsRef<[u8]>) {
    if path.symlink_metadata().is_ok() {
        std::fs::remove_file(path).unwrap();
    }
    std::fs::write(path, bytes).unwrap();
}

/// Edits the text of `relative` in case `dir`: `edit` gets the original text.
fn edit(dir: &Path, relative: &str, edit: impl FnOnce(String) -> String) {
    let text = String::from_utf8(original(relative)).unwrap();
    put(&dir.join(relative), edit(text));
}

/// The measurement of case `dir` given as a copy of the fixture's bag (at meas/bag).
fn with_measurement_bag(dir: &Path) -> PathBuf {
    let bag = dir.join("meas/bag");
    std::fs::create_dir_all(&bag).unwrap();
    for entry in std::fs::read_dir(&fixture().meas_bag).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, bag.join(path.file_name().unwrap())).unwrap();
    }
    edit(dir, "session.yaml", |t| {
        t.replace(
            "measurement: {left: meas/left.raw, right: meas/right.raw}",
            "measurement: {bag: meas/bag}",
        )
    });
    bag
}

fn run(dir: &Path, extra: &[&str]) -> Output {
    let session = dir.join("session.yaml");
    let out = dir.join("out");
    let mut args = vec![
        "run",
        session.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    common::beeline_unchecked(&args, &[])
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// Runs `beeline run` on case `dir`: it must fail, without a panic, with one error line
/// holding every one of `expected`. Returns that line.
fn fails_with(dir: &Path, extra: &[&str], expected: &[&str]) -> String {
    let output = run(dir, extra);
    let stderr = text(&output.stderr);
    assert!(!output.status.success(), "expected a failure:\n{stderr}");
    assert!(!stderr.contains("panicked"), "a panic:\n{stderr}");
    let line = stderr
        .lines()
        .find(|l| l.starts_with("beeline: error: "))
        .unwrap_or_else(|| panic!("no error line:\n{stderr}"))
        .to_owned();
    for e in expected {
        assert!(line.contains(e), "{e:?} missing from\n{line}");
    }
    line
}

/// Runs `beeline run` on case `dir`: it must succeed without a panic. Returns (stdout,
/// stderr, run.json).
fn succeeds(dir: &Path) -> (String, String, serde_json::Value) {
    let output = run(dir, &[]);
    let stderr = text(&output.stderr);
    assert!(output.status.success(), "expected success:\n{stderr}");
    assert!(!stderr.contains("panicked"), "a panic:\n{stderr}");
    let run_json = std::fs::read_to_string(dir.join("out/run.json")).unwrap();
    (
        text(&output.stdout),
        stderr,
        serde_json::from_str(&run_json).unwrap(),
    )
}

/// No message is repeated within an error line (causes printed twice by `{:#}`).
fn assert_said_once(line: &str, part: &str) {
    assert_eq!(
        line.matches(part).count(),
        1,
        "{part:?} repeated in\n{line}"
    );
}

/// A case of a table test: its name, how the file's text is changed, and what the error
/// line must hold.
type Case = (&'static str, fn(String) -> String, &'static [&'static str]);
/// The same, for one of several files: name, the file (relative to the session), change,
/// expected.
type FileCase = (
    &'static str,
    &'static str,
    fn(String) -> String,
    &'static [&'static str],
);

/// A deterministic byte scrambler (xorshift), for corrupting files the same way every run.
fn scramble(bytes: &mut [u8], from: usize, count: usize, seed: u64) {
    let mut state = seed;
    for _ in 0..count {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let at = from + (state as usize) % (bytes.len() - from);
        bytes[at] = (state >> 32) as u8;
    }
}

/// Length of the RAW header (the `%` lines) of `bytes`.
fn raw_header_len(bytes: &[u8]) -> usize {
    let mut at = 0;
    while bytes.get(at) == Some(&b'%') {
        at += bytes[at..].iter().position(|&b| b == b'\n').unwrap() + 1;
    }
    at
}

// ---- RAW event files ---------------------------------------------------------------

#[test]
fn raw_cut_inside_a_word_names_the_file_and_the_cut() {
    let dir = case("raw_cut_inside_a_word");
    let mut bytes = original("meas/left.raw");
    let header = raw_header_len(&bytes);
    // An odd body length: the last EVT 3.0 word (2 bytes) is cut in half.
    let keep = header + 2 * ((bytes.len() - header) / 4) + 1;
    bytes.truncate(keep);
    put(&dir.join("meas/left.raw"), &bytes);
    let line = fails_with(
        &dir,
        &[],
        &["meas/left.raw", "ends inside a word", "1 trailing byte"],
    );
    assert_said_once(&line, "ends inside a word");
}

#[test]
fn raw_cut_at_a_word_boundary_is_a_shorter_recording() {
    let dir = case("raw_cut_at_a_word");
    let mut bytes = original("meas/right.raw");
    let header = raw_header_len(&bytes);
    bytes.truncate(header + 2 * ((bytes.len() - header) / 4));
    put(&dir.join("meas/right.raw"), &bytes);
    let (_, _, run_json) = succeeds(&dir);
    assert!(run_json["messages_per_topic"]["/right/events"].as_u64() > Some(0));
}

#[test]
fn raw_header_without_events_is_an_error_naming_the_file() {
    let dir = case("raw_header_only");
    let bytes = original("meas/left.raw");
    put(&dir.join("meas/left.raw"), &bytes[..raw_header_len(&bytes)]);
    fails_with(&dir, &[], &["meas/left.raw", "holds no event time"]);
}

#[test]
fn empty_and_random_raw_files_have_no_event_format() {
    for (name, bytes) in [
        ("raw_empty", Vec::new()),
        ("raw_random", {
            let mut b = vec![0u8; 100_000];
            scramble(&mut b, 0, 400_000, 7);
            b
        }),
    ] {
        let dir = case(name);
        put(&dir.join("calib/left.raw"), &bytes);
        let line = fails_with(
            &dir,
            &[],
            &["calib/left.raw", "names no event format", "% format EVT3"],
        );
        assert_said_once(&line, "names no event format");
    }
}

#[test]
fn unsupported_raw_format_is_named_with_its_header_line() {
    let dir = case("raw_evt9");
    let mut bytes = original("calib/right.raw");
    let header = raw_header_len(&bytes);
    let head = String::from_utf8(bytes[..header].to_vec()).unwrap();
    let head = head
        .replace("% evt 3.0", "% evt 9.0")
        .replace("EVT3", "EVT9");
    bytes.splice(..header, head.into_bytes());
    put(&dir.join("calib/right.raw"), &bytes);
    fails_with(
        &dir,
        &[],
        &[
            "calib/right.raw",
            "unsupported event format",
            "expected EVT 3.0 or EVT 2.0",
        ],
    );
}

#[test]
fn corrupted_raw_words_are_counted_not_fatal() {
    let dir = case("raw_corrupted");
    let mut bytes = original("meas/left.raw");
    let header = raw_header_len(&bytes);
    // 1 byte in ~100 of the body.
    let count = (bytes.len() - header) / 100;
    scramble(&mut bytes, header, count, 11);
    put(&dir.join("meas/left.raw"), &bytes);
    let (stdout, _, run_json) = succeeds(&dir);
    let dropped = run_json["dropped"]["/left/segmentation"]["events outside the geometry"]
        .as_u64()
        .unwrap_or(0);
    assert!(dropped > 0, "no counted drop:\n{stdout}\n{run_json:#}");
    assert!(
        stdout.contains("dropped by /left/segmentation"),
        "the drop is not reported:\n{stdout}"
    );
}

// ---- bags ------------------------------------------------------------------------

#[test]
fn a_measurement_bag_runs_like_its_raw_files() {
    let dir = case("bag_plain");
    with_measurement_bag(&dir);
    let (_, _, run_json) = succeeds(&dir);
    assert!(run_json["messages_per_topic"]["/left/events"].as_u64() > Some(0));
}

#[test]
fn unknown_message_types_in_a_bag_are_ignored() {
    let dir = case("bag_unknown_types");
    let bag = dir.join("meas/bag");
    std::fs::create_dir_all(dir.join("meas")).unwrap();
    // The fixture bag's topics plus one of a type nobody knows, with garbage bytes.
    let reader = beeline_runtime::bag::BagReader::open(&fixture().meas_bag).unwrap();
    let mut writer = BagWriter::create(&bag, BagWriterOptions::default()).unwrap();
    let mut handles = Vec::new();
    for topic in reader.topics() {
        let spec = TopicSpec::new(
            &topic.name,
            &topic.type_name,
            &topic.schema_text,
            topic.qos.unwrap_or(TopicQos::ReliableVolatile),
        );
        handles.push(writer.add_topic(&spec).unwrap());
    }
    let mystery = writer
        .add_topic(&TopicSpec::new(
            "/mystery",
            "mystery_msgs/msg/Unknown",
            "uint8[] blob\n",
            TopicQos::ReliableVolatile,
        ))
        .unwrap();
    for (i, message) in reader.messages().enumerate() {
        let message = message.unwrap();
        writer
            .write(handles[message.topic], message.log_time_ns, &message.data)
            .unwrap();
        if i % 50 == 0 {
            writer
                .write(mystery, message.log_time_ns, &[0xde, 0xad, 0xbe, 0xef])
                .unwrap();
        }
    }
    writer.finish().unwrap();
    edit(&dir, "session.yaml", |t| {
        t.replace(
            "measurement: {left: meas/left.raw, right: meas/right.raw}",
            "measurement: {bag: meas/bag}",
        )
    });
    let (_, _, run_json) = succeeds(&dir);
    assert!(run_json["messages_per_topic"]["/left/events"].as_u64() > Some(0));
    assert!(
        run_json["messages_per_topic"].get("/mystery").is_none(),
        "{run_json:#}"
    );
}

#[test]
fn event_topics_of_the_wrong_type_are_an_error_naming_topic_and_types() {
    let dir = case("bag_wrong_event_type");
    let bag = dir.join("meas/bag");
    std::fs::create_dir_all(dir.join("meas")).unwrap();
    let mut writer = BagWriter::create(&bag, BagWriterOptions::default()).unwrap();
    for name in ["/left/events", "/right/events"] {
        let h = writer
            .add_topic(&TopicSpec::new(
                name,
                "std_msgs/msg/String",
                "string data\n",
                TopicQos::ReliableVolatile,
            ))
            .unwrap();
        writer
            .write(h, 1_000, &[0, 1, 0, 0, 1, 0, 0, 0, 0])
            .unwrap();
    }
    writer.finish().unwrap();
    edit(&dir, "session.yaml", |t| {
        t.replace(
            "measurement: {left: meas/left.raw, right: meas/right.raw}",
            "measurement: {bag: meas/bag}",
        )
    });
    fails_with(
        &dir,
        &[],
        &["/left/events", "std_msgs/msg/String", "EventPacket"],
    );
}

#[test]
fn garbage_event_messages_in_a_bag_stop_the_run_naming_the_type() {
    let dir = case("bag_garbage_cdr");
    let bag = dir.join("meas/bag");
    std::fs::create_dir_all(dir.join("meas")).unwrap();
    let reader = beeline_runtime::bag::BagReader::open(&fixture().meas_bag).unwrap();
    let mut writer = BagWriter::create(&bag, BagWriterOptions::default()).unwrap();
    let handles: Vec<_> = reader
        .topics()
        .iter()
        .map(|t| {
            writer
                .add_topic(&TopicSpec::new(
                    &t.name,
                    &t.type_name,
                    &t.schema_text,
                    TopicQos::ReliableVolatile,
                ))
                .unwrap()
        })
        .collect();
    for (i, message) in reader.messages().enumerate() {
        let message = message.unwrap();
        // Every 10th message of the bag cut to its first 20 bytes: the CDR ends early.
        let data = if i % 10 == 5 {
            &message.data[..20]
        } else {
            &message.data[..]
        };
        writer
            .write(handles[message.topic], message.log_time_ns, data)
            .unwrap();
    }
    writer.finish().unwrap();
    edit(&dir, "session.yaml", |t| {
        t.replace(
            "measurement: {left: meas/left.raw, right: meas/right.raw}",
            "measurement: {bag: meas/bag}",
        )
    });
    // The run reads the bag's packets to restamp them: a packet that does not decode
    // stops it, naming the type and the problem (not a per-message skip: see TESTING.md).
    fails_with(
        &dir,
        &[],
        &["event_camera_msgs/msg/EventPacket", "does not decode"],
    );
}

#[test]
fn a_bag_without_metadata_yaml_reads_its_mcap_file() {
    let dir = case("bag_no_metadata");
    let bag = with_measurement_bag(&dir);
    std::fs::remove_file(bag.join("metadata.yaml")).unwrap();
    let (_, _, run_json) = succeeds(&dir);
    assert!(run_json["messages_per_topic"]["/left/events"].as_u64() > Some(0));
}

#[test]
fn wrong_qos_in_metadata_yaml_does_not_change_the_run() {
    let dir = case("bag_wrong_qos");
    let bag = with_measurement_bag(&dir);
    let path = bag.join("metadata.yaml");
    let yaml = std::fs::read_to_string(&path).unwrap();
    let yaml = yaml
        .replace("reliability: reliable", "reliability: sometimes")
        .replace("depth: 10", "depth: -3")
        .replace("history: keep_last", "history: 17");
    put(&path, yaml);
    let (_, _, run_json) = succeeds(&dir);
    assert!(run_json["messages_per_topic"]["/left/events"].as_u64() > Some(0));
}

#[test]
fn a_truncated_mcap_file_is_read_up_to_its_last_chunk() {
    // The fixture bag rewritten in 64 KiB chunks (the default 4 MiB holds this short
    // measurement in one chunk), then cut at two thirds.
    let dir = case("bag_truncated");
    let bag = dir.join("meas/bag");
    std::fs::create_dir_all(dir.join("meas")).unwrap();
    let reader = beeline_runtime::bag::BagReader::open(&fixture().meas_bag).unwrap();
    let options = BagWriterOptions {
        chunk_size_bytes: 64 * 1024,
        ..BagWriterOptions::default()
    };
    let mut writer = BagWriter::create(&bag, options).unwrap();
    let handles: Vec<_> = reader
        .topics()
        .iter()
        .map(|t| {
            let spec = TopicSpec::new(
                &t.name,
                &t.type_name,
                &t.schema_text,
                TopicQos::ReliableVolatile,
            );
            writer.add_topic(&spec).unwrap()
        })
        .collect();
    for message in reader.messages() {
        let message = message.unwrap();
        writer
            .write(handles[message.topic], message.log_time_ns, &message.data)
            .unwrap();
    }
    let mcap = writer.mcap_path().to_path_buf();
    writer.finish().unwrap();
    edit(&dir, "session.yaml", |t| {
        t.replace(
            "measurement: {left: meas/left.raw, right: meas/right.raw}",
            "measurement: {bag: meas/bag}",
        )
    });
    let bytes = std::fs::read(&mcap).unwrap();
    put(&mcap, &bytes[..bytes.len() * 2 / 3]);
    let (_, _, run_json) = succeeds(&dir);
    let full = reader.topic("/left/events").unwrap().1.message_count;
    let kept = run_json["messages_per_topic"]["/left/events"]
        .as_u64()
        .unwrap();
    assert!(kept > 0 && kept < full, "kept {kept} of {full}");

    // Cut inside the first chunk: nothing is left to run.
    std::fs::remove_dir_all(dir.join("out")).unwrap();
    put(&mcap, &bytes[..bytes.len() / 100]);
    fails_with(&dir, &[], &["meas/bag", "the bag holds no messages"]);
}

#[test]
fn broken_metadata_yaml_is_an_error_naming_it() {
    let cases: [Case; 3] = [
        (
            "bag_metadata_garbage",
            |_| "rosbag2_bagfile_information: [\n".to_owned(),
            &["metadata.yaml", "bad rosbag2 metadata"],
        ),
        (
            "bag_metadata_sqlite",
            |t| t.replace("storage_identifier: mcap", "storage_identifier: sqlite3"),
            &["metadata.yaml", "\"sqlite3\"", "only \"mcap\""],
        ),
        (
            "bag_metadata_missing_file",
            |t| {
                t.replace("- measbag_0.mcap", "- other_0.mcap")
                    .replace("- meas_bag_0.mcap", "- other_0.mcap")
            },
            &["metadata.yaml lists", "other_0.mcap", "does not exist"],
        ),
    ];
    for (name, change, expected) in cases {
        let dir = case(name);
        let bag = with_measurement_bag(&dir);
        let path = bag.join("metadata.yaml");
        let yaml = std::fs::read_to_string(&path).unwrap();
        put(&path, change(yaml));
        fails_with(&dir, &[], expected);
    }
}

#[test]
fn an_empty_bag_directory_is_not_a_bag() {
    let dir = case("bag_empty_dir");
    let bag = with_measurement_bag(&dir);
    for entry in std::fs::read_dir(&bag).unwrap() {
        std::fs::remove_file(entry.unwrap().path()).unwrap();
    }
    fails_with(
        &dir,
        &[],
        &["meas/bag", "neither metadata.yaml nor .mcap files"],
    );
}

// ---- COLMAP model and SfM images ----------------------------------------------------

#[test]
fn corrupt_colmap_files_name_file_line_and_field() {
    let cases: [FileCase; 4] = [
        (
            "colmap_camera_model",
            "sfm/sparse/cameras.txt",
            |t| t.replace("SIMPLE_RADIAL", "SUPER_RADIAL"),
            &[
                "cameras.txt",
                "line 4",
                "MODEL",
                "SUPER_RADIAL",
                "expected one of",
            ],
        ),
        (
            "colmap_image_quaternion",
            "sfm/sparse/images.txt",
            |t| {
                let mut lines: Vec<String> = t.lines().map(str::to_owned).collect();
                let first = lines.iter().position(|l| !l.starts_with('#')).unwrap();
                let mut fields: Vec<&str> = lines[first].split(' ').collect();
                fields[1] = "abc";
                lines[first] = fields.join(" ");
                lines.join("\n") + "\n"
            },
            &["images.txt", "line 5", "QW", "\"abc\"", "finite number"],
        ),
        (
            "colmap_point_cut",
            "sfm/sparse/points3D.txt",
            |t| {
                let mut lines: Vec<String> = t.lines().map(str::to_owned).collect();
                let first = lines.iter().position(|l| !l.starts_with('#')).unwrap();
                lines[first] = "1 0.5 0.5".to_owned();
                lines.join("\n") + "\n"
            },
            &[
                "points3D.txt",
                "line 4",
                "field Z",
                "expected a finite number",
            ],
        ),
        (
            "colmap_image_unknown_camera",
            "sfm/sparse/images.txt",
            |t| {
                let mut lines: Vec<String> = t.lines().map(str::to_owned).collect();
                let first = lines.iter().position(|l| !l.starts_with('#')).unwrap();
                let mut fields: Vec<&str> = lines[first].split(' ').collect();
                fields[8] = "77";
                lines[first] = fields.join(" ");
                lines.join("\n") + "\n"
            },
            &["images.txt", "77"],
        ),
    ];
    for (name, file, change, expected) in cases {
        let dir = case(name);
        edit(&dir, file, change);
        let line = fails_with(&dir, &[], expected);
        assert!(line.contains("/registration"), "the node is named: {line}");
    }
}

#[test]
fn a_missing_colmap_file_says_which_files_were_found() {
    let dir = case("colmap_missing_cameras");
    std::fs::remove_file(dir.join("sfm/sparse/cameras.txt")).unwrap();
    fails_with(
        &dir,
        &[],
        &[
            "sfm/sparse",
            "no COLMAP model",
            "found [images.txt, points3D.txt]",
        ],
    );
}

#[test]
fn missing_or_undecodable_sfm_images_name_the_image() {
    let dir = case("images_one_missing");
    std::fs::remove_file(dir.join("sfm/images/frame_0003.png")).unwrap();
    fails_with(
        &dir,
        &[],
        &["sfm/images", "no photo file", "frame_0003.png"],
    );

    let dir = case("images_empty");
    for entry in std::fs::read_dir(dir.join("sfm/images")).unwrap() {
        std::fs::remove_file(entry.unwrap().path()).unwrap();
    }
    fails_with(
        &dir,
        &[],
        &["sfm/images", "no photo file", "frame_0001.png"],
    );

    let dir = case("images_not_png");
    put(&dir.join("sfm/images/frame_0005.png"), b"not a PNG at all");
    fails_with(
        &dir,
        &[],
        &["frame_0005.png", "cannot decode the image", "PNG signature"],
    );
}

// ---- calibration and camera_info YAML -----------------------------------------------

#[test]
fn a_zero_baseline_calibration_stops_the_run_at_its_start() {
    // The left camera_info given for both sides: P_right[0,3] = 0, no baseline.
    let dir = case("calib_zero_baseline");
    put(&dir.join("right.yaml"), original("left.yaml"));
    fails_with(
        &dir,
        &[],
        &[
            "session.yaml",
            "right.yaml",
            "not the left and right halves of one rectified stereo pair",
            "right P[0,3] = 0 gives baseline",
        ],
    );
    // A right camera to the left (P[0,3] > 0).
    let dir = case("calib_negative_baseline");
    edit(&dir, "right.yaml", |t| {
        let mut lines: Vec<String> = t.lines().map(str::to_owned).collect();
        let p = lines
            .iter()
            .position(|l| l.starts_with("projection_matrix"))
            .unwrap();
        // data: starts 3 lines below; the 4th value is P[0,3] = -f*b.
        let at = p + 3 + 4;
        let value: f64 = lines[at].trim_start_matches("  - ").parse().unwrap();
        lines[at] = format!("  - {}", -value);
        lines.join("\n") + "\n"
    });
    fails_with(&dir, &[], &["right.yaml", "P[0,3]", "-f*b < 0"]);
}

#[test]
fn malformed_camera_info_names_the_session_field_the_file_and_the_problem() {
    let cases: [FileCase; 5] = [
        (
            "camera_info_not_yaml",
            "left.yaml",
            |_| "image_width: [\n".to_owned(),
            &[
                "camera_info.left",
                "left.yaml",
                "not a ROS camera_info YAML file",
            ],
        ),
        (
            "camera_info_short_matrix",
            "left.yaml",
            |t| t.replacen("  - 1.0\ndistortion_model", "distortion_model", 1),
            &["left.yaml", "camera_matrix has 8 values", "expected 9"],
        ),
        (
            "camera_info_nan",
            "left.yaml",
            |t| t.replacen("  - 1030.0", "  - .nan", 1),
            &["left.yaml", "camera_matrix", "NaN", "not a finite number"],
        ),
        (
            "camera_info_distortion_model",
            "right.yaml",
            |t| t.replace("plumb_bob", "fisheye9"),
            &[
                "camera_info.right",
                "right.yaml",
                "\"fisheye9\"",
                "plumb_bob",
            ],
        ),
        (
            "camera_info_missing_field",
            "right.yaml",
            |t| {
                let cut = t.find("projection_matrix").unwrap();
                t[..cut].to_owned()
            },
            &["right.yaml", "projection_matrix"],
        ),
    ];
    for (name, file, change, expected) in cases {
        let dir = case(name);
        edit(&dir, file, change);
        let line = fails_with(&dir, &[], expected);
        assert!(
            line.contains("session.yaml"),
            "the session is named: {line}"
        );
    }
    let dir = case("camera_info_binary");
    put(&dir.join("right.yaml"), [0xff, 0xfe, 0x00, 0x9c, 0x80]);
    fails_with(
        &dir,
        &[],
        &["camera_info.right", "right.yaml", "cannot read"],
    );
}

// ---- parameters ---------------------------------------------------------------------

/// A copy of launch_yaml/ whose params file `params` is changed by `change`.
fn launch_copy(dir: &Path, params: &str, change: impl Fn(String) -> String) -> PathBuf {
    let to = dir.join("launch_yaml");
    let from = common::repo_root().join("launch_yaml");
    for entry in std::fs::read_dir(&from).unwrap() {
        let path = entry.unwrap().path();
        if path.is_file() {
            std::fs::create_dir_all(&to).unwrap();
            std::fs::copy(&path, to.join(path.file_name().unwrap())).unwrap();
        }
    }
    std::fs::create_dir_all(to.join("params")).unwrap();
    for entry in std::fs::read_dir(from.join("params")).unwrap() {
        let path = entry.unwrap().path();
        let target = to.join("params").join(path.file_name().unwrap());
        let text = std::fs::read_to_string(&path).unwrap();
        let text = if path.file_name().unwrap() == params {
            change(text)
        } else {
            text
        };
        std::fs::write(target, text).unwrap();
    }
    to.join("pipeline.launch.yaml")
}

#[test]
fn nan_and_unknown_parameters_in_a_params_file_name_node_parameter_and_range() {
    let dir = case("params_nan");
    let launch = launch_copy(&dir, "stereo_depth.yaml", |t| {
        t.replace("window_ms: 1024.0", "window_ms: .nan")
    });
    fails_with(
        &dir,
        &["--launch", launch.to_str().unwrap()],
        &[
            "/stereo_depth",
            "window_ms",
            ".nan",
            "out of range",
            "[10, 60000] ms",
        ],
    );

    let dir = case("params_unknown");
    let launch = launch_copy(&dir, "tracker.yaml", |t| {
        t.replacen("ros__parameters:", "ros__parameters:\n    gap_mss: 3.0", 1)
    });
    fails_with(
        &dir,
        &["--launch", launch.to_str().unwrap()],
        &["/tracker", "unknown parameter `gap_mss`", "gap_ms"],
    );
}

#[test]
fn nan_parameters_on_the_command_line_stop_the_node_before_it_starts() {
    for (value, expected) in [
        ("nan", "is a string, expected double"),
        (".nan", "out of range, allowed: [10, 60000] ms"),
        ("inf", "is a string, expected double"),
        (".inf", "out of range"),
    ] {
        let arg = format!("window_ms:={value}");
        let output = common::beeline_unchecked(
            &[
                "node",
                "stereo_depth",
                "stereo_depth",
                "--ros-args",
                "-p",
                &arg,
            ],
            &[],
        );
        let stderr = text(&output.stderr);
        assert!(!output.status.success(), "{value}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        for e in ["/stereo_depth", "window_ms", expected] {
            assert!(stderr.contains(e), "{value}: {e:?} missing from {stderr}");
        }
    }
}

// ---- session.yaml -------------------------------------------------------------------

#[test]
fn session_files_pointing_nowhere_or_malformed_name_the_field() {
    let cases: [Case; 6] = [
        (
            "session_nowhere",
            |t| t.replace("meas/left.raw", "nowhere/left.raw"),
            &[
                "measurement.left",
                "nowhere/left.raw",
                "does not exist",
                "relative to the session file",
            ],
        ),
        (
            "session_missing_field",
            |t| {
                t.lines()
                    .filter(|l| !l.starts_with("sfm"))
                    .collect::<Vec<_>>()
                    .join("\n")
            },
            &[
                "session.yaml",
                "not a beeline session",
                "missing field `sfm`",
            ],
        ),
        (
            "session_unknown_field",
            |t| t + "colour: red\n",
            &[
                "session.yaml",
                "unknown field `colour`",
                "expected one of `calibration`",
            ],
        ),
        (
            "session_both_raw_and_bag",
            |t| t.replace("measurement: {left:", "measurement: {bag: meas, left:"),
            &[
                "measurement needs either left and right",
                "not both or neither",
            ],
        ),
        (
            "session_not_yaml",
            |_| "{{{ [\n".to_owned(),
            &["session.yaml", "not a beeline session"],
        ),
        (
            "session_empty",
            |_| String::new(),
            &["session.yaml", "missing field `calibration`"],
        ),
    ];
    for (name, change, expected) in cases {
        let dir = case(name);
        edit(&dir, "session.yaml", change);
        fails_with(&dir, &[], expected);
    }
    let dir = fixture().cases.join("session_absent");
    std::fs::create_dir_all(&dir).unwrap();
    fails_with(
        &dir,
        &[],
        &["cannot read session file", "session.yaml", "No such file"],
    );
}

// ---- flowers.yaml -------------------------------------------------------------------

#[test]
fn malformed_flowers_files_name_the_file_and_the_flower() {
    let cases: [Case; 6] = [
        (
            "flowers_not_yaml",
            |_| "- {id: 1, position: [\n".to_owned(),
            &[
                "flowers.yaml",
                "expected a list of {id, position: [x, y, z], species}",
            ],
        ),
        (
            "flowers_nan",
            |t| t.replacen("position:\n  - ", "position:\n  - .nan #", 1),
            &["flowers.yaml", "flower 0", "NaN", "is not finite"],
        ),
        (
            "flowers_duplicate_id",
            |t| t.replace("- id: 1\n", "- id: 0\n"),
            &["flowers.yaml", "flower id 0 appears twice"],
        ),
        (
            "flowers_units",
            |_| "units: feet\nflowers: []\n".to_owned(),
            &["flowers.yaml", "units: \"feet\"", "\"m\", \"sfm\""],
        ),
        (
            "flowers_empty",
            |_| String::new(),
            &["flowers.yaml", "the file is empty"],
        ),
        (
            "flowers_short_position",
            |_| "- {id: 1, position: [0.5, 0.5]}\n".to_owned(),
            &["flowers.yaml", "invalid length 2"],
        ),
    ];
    for (name, change, expected) in cases {
        let dir = case(name);
        edit(&dir, "flowers.yaml", change);
        let line = fails_with(&dir, &[], expected);
        assert!(line.contains("/flower_visits"), "the node is named: {line}");
        assert!(!line.contains("untagged"), "{line}");
    }
}

// ---- service requests ---------------------------------------------------------------

/// The flower-visit node with two flowers (in metres, so it answers at once) and no
/// trajectories, as `query_visits` reaches it over DDS: CDR bytes in, CDR bytes out.
fn visits_node() -> flower_visits::FlowerVisits {
    use beeline_runtime::node::NodeConfig;
    let config = NodeConfig {
        name: "flower_visits".into(),
        namespace: "/".into(),
        params: beeline_runtime::params::ParamSet::new(),
    };
    let (config, _) = flower_visits::VisitsConfig::from_node_config(&config).unwrap();
    let flowers = flower_visits::core::flowers::parse_flowers(
        "units: m\nflowers:\n- {id: 5, position: [1.0, 0.0, 0.0]}\n- {id: 8, position: [-1.0, 0.0, 0.0]}\n",
    )
    .unwrap();
    flower_visits::FlowerVisits::with_scene(config, Some(flowers), Vec::new())
}

#[test]
fn every_field_of_a_visit_query_is_validated() {
    use beeline_msgs::ros::Point;
    use beeline_msgs::visits::{QueryVisitsRequest, QueryVisitsResponse};
    use beeline_runtime::node::Node;
    let mut node = visits_node();
    let mut ask = |request: &QueryVisitsRequest| -> QueryVisitsResponse {
        let reply = node
            .on_request(0, &beeline_msgs::to_cdr(request).unwrap())
            .unwrap();
        beeline_msgs::from_cdr(&reply).unwrap()
    };
    let flower = |flower_id| QueryVisitsRequest {
        kind: QueryVisitsRequest::FLOWER,
        flower_id,
        ..QueryVisitsRequest::default()
    };
    let good = ask(&flower(5));
    assert!(good.ok, "{good:?}");
    let bad: Vec<(QueryVisitsRequest, &str)> = vec![
        (
            QueryVisitsRequest {
                kind: 7,
                ..flower(5)
            },
            "7",
        ),
        (flower(99), "99"),
        (
            QueryVisitsRequest {
                kind: QueryVisitsRequest::TRAJECTORY,
                trajectory_id: 42,
                ..QueryVisitsRequest::default()
            },
            "42",
        ),
        (
            QueryVisitsRequest {
                kind: QueryVisitsRequest::POSITION,
                position: Point {
                    x: f64::NAN,
                    y: 0.0,
                    z: 0.0,
                },
                ..QueryVisitsRequest::default()
            },
            "NaN",
        ),
        (
            QueryVisitsRequest {
                kind: QueryVisitsRequest::POSITION,
                position: Point {
                    x: 0.0,
                    y: f64::INFINITY,
                    z: 0.0,
                },
                ..QueryVisitsRequest::default()
            },
            "inf",
        ),
        (
            QueryVisitsRequest {
                radius_m: f64::NAN,
                ..flower(5)
            },
            "radius_m",
        ),
        (
            QueryVisitsRequest {
                radius_m: -1.0,
                ..flower(5)
            },
            "radius_m",
        ),
        (
            QueryVisitsRequest {
                has_time_window: true,
                from_s: f64::NAN,
                to_s: 1.0,
                ..flower(5)
            },
            "NaN",
        ),
        (
            QueryVisitsRequest {
                has_time_window: true,
                from_s: 2.0,
                to_s: 1.0,
                ..flower(5)
            },
            "is empty",
        ),
    ];
    for (request, named) in bad {
        let answer = ask(&request);
        assert!(!answer.ok, "{request:?} was accepted: {answer:?}");
        assert!(
            answer.error.contains(named),
            "{request:?}: {:?} does not name {named:?}",
            answer.error
        );
        assert!(answer.visits.is_empty());
    }
    // Without a window, from_s/to_s are not read (ROS 2 clients leave them 0 or garbage).
    let ignored = ask(&QueryVisitsRequest {
        from_s: f64::NAN,
        to_s: -5.0,
        ..flower(5)
    });
    assert!(ignored.ok, "{ignored:?}");
    // Bytes that are no request, and a service the node does not have, are errors (the
    // live shell counts them and sends no reply).
    for bytes in [&[][..], &[0, 1, 0, 0, 3][..], &[9, 9, 9, 9, 0, 0, 0, 0][..]] {
        let error = node.on_request(0, bytes).unwrap_err();
        assert_eq!(error.reason, "undecodable request", "{bytes:?}");
    }
    let error = node
        .on_request(1, &beeline_msgs::to_cdr(&flower(5)).unwrap())
        .unwrap_err();
    assert_eq!(error.reason, "unknown service");
}
