//! BagWriter -> BagReader: contents, order, byte-identical rewrites, truncated files,
//! a missing metadata.yaml and paths that are not bags.
#![allow(clippy::unwrap_used)] // tests may unwrap (house rules)

use std::path::{Path, PathBuf};

use beeline_runtime::bag::{
    BagMessage, BagReader, BagWarning, BagWriter, BagWriterOptions, TopicQos, TopicSpec,
};
use beeline_runtime::RuntimeError;
use mcap::records::Record;

/// A small chunk size so that a few hundred messages make many chunks.
const SMALL_CHUNK_BYTES: u64 = 4096;
const EVENTS_SCHEMA: &str = "uint8[] events\n";
const INFO_SCHEMA: &str = "string frame\n";

struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Scratch {
        let dir = std::env::temp_dir().join(format!(
            "beeline_bag_roundtrip_{}_{name}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A message of `len` pseudo-random bytes (CDR header first), distinct per (topic, i).
fn payload(topic: u8, i: u64, len: usize) -> Vec<u8> {
    let mut state = i.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ u64::from(topic);
    let mut data = vec![0u8, 1, 0, 0];
    while data.len() < len {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        data.push(state as u8);
    }
    data
}

/// What was written: (topic name, stamp, bytes) in write order.
type Written = Vec<(String, u64, Vec<u8>)>;

/// Two topics: 300 event packets 1 ms apart (written in time order) and a latched info
/// topic with 3 messages, one of them sharing a stamp with an event packet.
fn write_bag(dir: &Path, chunk_size_bytes: u64) -> Written {
    let options = BagWriterOptions {
        chunk_size_bytes,
        ..BagWriterOptions::default()
    };
    let mut writer = BagWriter::create(dir, options).unwrap();
    let events = writer
        .add_topic(&TopicSpec::new(
            "/left/events",
            "event_camera_msgs/msg/EventPacket",
            EVENTS_SCHEMA,
            TopicQos::ReliableVolatile,
        ))
        .unwrap();
    let info = writer
        .add_topic(&TopicSpec::new(
            "/left/camera_info",
            "sensor_msgs/msg/CameraInfo",
            INFO_SCHEMA,
            TopicQos::ReliableTransientLocal,
        ))
        .unwrap();
    let mut written = Vec::new();
    for i in 0..300u64 {
        let stamp = 1_000_000_000 + i * 1_000_000;
        if i % 100 == 0 {
            let data = payload(2, i, 40);
            writer.write(info, stamp, &data).unwrap();
            written.push(("/left/camera_info".to_owned(), stamp, data));
        }
        let data = payload(1, i, 200 + (i as usize % 50));
        writer.write(events, stamp, &data).unwrap();
        written.push(("/left/events".to_owned(), stamp, data));
    }
    writer.finish().unwrap();
    written
}

fn read_all(reader: &BagReader) -> Vec<BagMessage> {
    reader.messages().collect::<Result<Vec<_>, _>>().unwrap()
}

fn mcap_path(dir: &Path) -> PathBuf {
    let name = dir.file_name().unwrap().to_string_lossy().into_owned();
    dir.join(format!("{name}_0.mcap"))
}

#[test]
fn written_messages_read_back_in_order_with_their_topics() {
    let scratch = Scratch::new("roundtrip");
    let dir = scratch.0.join("session");
    let written = write_bag(&dir, SMALL_CHUNK_BYTES);
    assert!(dir.join("metadata.yaml").is_file());
    assert!(mcap_path(&dir).is_file());

    let reader = BagReader::open(&dir).unwrap();
    assert!(reader.warnings().is_empty(), "{:?}", reader.warnings());
    let topics = reader.topics();
    assert_eq!(topics.len(), 2);
    assert_eq!(topics[0].name, "/left/events");
    assert_eq!(topics[0].type_name, "event_camera_msgs/msg/EventPacket");
    assert_eq!(topics[0].schema_text, EVENTS_SCHEMA);
    assert_eq!(topics[0].schema_encoding, "ros2msg");
    assert_eq!(topics[0].message_encoding, "cdr");
    assert_eq!(topics[0].message_count, 300);
    assert_eq!(topics[0].qos, Some(TopicQos::ReliableVolatile));
    assert_eq!(topics[1].message_count, 3);
    assert_eq!(topics[1].qos, Some(TopicQos::ReliableTransientLocal));
    assert_eq!(reader.start_time_ns(), Some(1_000_000_000));
    assert_eq!(reader.end_time_ns(), Some(1_000_000_000 + 299 * 1_000_000));

    let read = read_all(&reader);
    assert_eq!(read.len(), written.len());
    for (got, (topic, stamp, data)) in read.iter().zip(&written) {
        assert_eq!(&*got.topic_name, topic.as_str());
        assert_eq!(reader.topics()[got.topic].name, *topic);
        assert_eq!(got.log_time_ns, *stamp);
        assert_eq!(got.publish_time_ns, *stamp);
        assert_eq!(&got.data, data);
    }
    // Per-channel sequence numbers count from 0.
    let info_sequences: Vec<u32> = read
        .iter()
        .filter(|m| &*m.topic_name == "/left/camera_info")
        .map(|m| m.sequence)
        .collect();
    assert_eq!(info_sequences, vec![0, 1, 2]);

    let summary = reader.summary();
    assert_eq!(summary.message_count, 303);
    assert_eq!(summary.duration_ns(), 299 * 1_000_000);
    assert_eq!(summary.files.len(), 1);
    assert_eq!(summary.files[0].compression, vec!["zstd".to_owned()]);
    assert!(summary.files[0].indexed);
    let table = summary.to_string();
    assert!(table.contains("/left/events"), "{table}");
    assert!(
        table.contains("event_camera_msgs/msg/EventPacket"),
        "{table}"
    );
    assert!(table.contains("300"), "{table}");
    assert!(table.contains("duration:  0.299000000 s"), "{table}");
}

#[test]
fn metadata_yaml_agrees_with_the_mcap_channels() {
    let scratch = Scratch::new("metadata");
    let dir = scratch.0.join("bag");
    write_bag(&dir, SMALL_CHUNK_BYTES);
    let text = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    let yaml: serde_yaml::Value = serde_yaml::from_str(&text).unwrap();
    let info = &yaml["rosbag2_bagfile_information"];
    assert_eq!(info["version"].as_u64(), Some(9));
    assert_eq!(info["storage_identifier"].as_str(), Some("mcap"));
    assert_eq!(info["message_count"].as_u64(), Some(303));
    assert_eq!(
        info["starting_time"]["nanoseconds_since_epoch"].as_u64(),
        Some(1_000_000_000)
    );
    assert_eq!(info["duration"]["nanoseconds"].as_u64(), Some(299_000_000));
    assert_eq!(info["relative_file_paths"][0].as_str(), Some("bag_0.mcap"));
    let reader = BagReader::open(&dir).unwrap();
    for (i, topic) in reader.topics().iter().enumerate() {
        let entry = &info["topics_with_message_count"][i];
        assert_eq!(
            entry["topic_metadata"]["name"].as_str(),
            Some(topic.name.as_str())
        );
        assert_eq!(entry["message_count"].as_u64(), Some(topic.message_count));
        // The channel's text and the metadata entry must be the same profiles.
        let from_channel: serde_yaml::Value =
            serde_yaml::from_str(&topic.offered_qos_profiles_yaml).unwrap();
        assert_eq!(
            entry["topic_metadata"]["offered_qos_profiles"],
            from_channel
        );
        // ...and literally the same lines.
        for line in topic.offered_qos_profiles_yaml.lines() {
            assert!(text.contains(&format!("\n          {line}\n")), "{line}");
        }
    }
}

#[test]
fn the_same_writes_give_byte_identical_files() {
    let scratch = Scratch::new("determinism");
    let first = scratch.0.join("a").join("bag");
    let second = scratch.0.join("b").join("bag");
    write_bag(&first, SMALL_CHUNK_BYTES);
    write_bag(&second, SMALL_CHUNK_BYTES);
    for name in ["metadata.yaml", "bag_0.mcap"] {
        let a = std::fs::read(first.join(name)).unwrap();
        let b = std::fs::read(second.join(name)).unwrap();
        let first_difference = a.iter().zip(&b).position(|(x, y)| x != y);
        assert_eq!(first_difference, None, "{name} differs");
        assert_eq!(a.len(), b.len(), "{name} lengths differ");
    }
}

/// (offset, length) of each chunk record, walking the file's top-level records.
fn chunk_records(mcap: &[u8]) -> Vec<(usize, usize)> {
    let mut chunks = Vec::new();
    let mut at = 8;
    while at + 9 <= mcap.len() {
        let opcode = mcap[at];
        let len = u64::from_le_bytes(mcap[at + 1..at + 9].try_into().unwrap()) as usize;
        if opcode == 0x06 {
            chunks.push((at, 9 + len));
        }
        if opcode == 0x0f {
            break;
        }
        at += 9 + len;
    }
    chunks
}

/// Messages in one chunk record, counted with the mcap crate's own chunk reader.
fn messages_in_chunk(record: &[u8]) -> usize {
    let Record::Chunk { header, data } = mcap::read::parse_record(0x06, &record[9..]).unwrap()
    else {
        panic!("not a chunk record");
    };
    mcap::read::ChunkReader::new(header, &data)
        .unwrap()
        .filter(|r| matches!(r, Ok(Record::Message { .. })))
        .count()
}

#[test]
fn a_truncated_file_reads_up_to_its_last_complete_chunk() {
    let scratch = Scratch::new("truncated");
    let dir = scratch.0.join("full");
    let written = write_bag(&dir, SMALL_CHUNK_BYTES);
    let full = std::fs::read(mcap_path(&dir)).unwrap();
    let chunks = chunk_records(&full);
    assert!(chunks.len() >= 10, "want many chunks, got {}", chunks.len());

    // Cut inside the magic, inside the first chunk, exactly after a chunk, a few bytes into
    // a chunk, in the middle of chunks, and inside the summary.
    let (third_offset, third_len) = chunks[3];
    let (last_offset, last_len) = *chunks.last().unwrap();
    let cuts = [
        3,
        chunks[0].0 + 20,
        third_offset + third_len,
        third_offset + third_len + 5,
        chunks[chunks.len() / 2].0 + chunks[chunks.len() / 2].1 / 2,
        last_offset + last_len - 1,
        full.len() - 10,
    ];
    for cut in cuts {
        let cut_dir = scratch.0.join(format!("cut_{cut}"));
        std::fs::create_dir_all(&cut_dir).unwrap();
        let cut_file = cut_dir.join("cut.mcap");
        std::fs::write(&cut_file, &full[..cut]).unwrap();

        // What the complete chunks before the cut hold, counted from the writes: chunks
        // are filled in write order.
        let complete_chunks = chunks.iter().filter(|(o, l)| o + l <= cut).count();
        let reader = BagReader::open(&cut_file).unwrap();
        let read = read_all(&reader);
        let expected_count: usize = chunks
            .iter()
            .take(complete_chunks)
            .map(|&(offset, len)| messages_in_chunk(&full[offset..offset + len]))
            .sum();
        assert_eq!(read.len(), expected_count, "cut at {cut}");
        if complete_chunks > 0 {
            assert!(!read.is_empty(), "cut at {cut}");
        }
        // What is read is a prefix of what was written.
        for (got, (topic, stamp, data)) in read.iter().zip(&written) {
            assert_eq!(
                (&*got.topic_name, got.log_time_ns),
                (topic.as_str(), *stamp)
            );
            assert_eq!(&got.data, data, "cut at {cut}");
        }
        assert_eq!(reader.message_count(), read.len() as u64, "cut at {cut}");
        let truncation = reader
            .warnings()
            .iter()
            .find_map(|w| match w {
                BagWarning::Truncated {
                    offset,
                    file_size_bytes,
                    ..
                } => Some((*offset, *file_size_bytes)),
                BagWarning::MissingMetadata { .. } => None,
            })
            .unwrap_or_else(|| panic!("cut at {cut}: no truncation warning"));
        assert_eq!(truncation.1, cut as u64);
        assert!(truncation.0 <= cut as u64);
        assert!(reader.summary().to_string().contains("truncated at byte"));
    }
}

#[test]
fn a_bag_without_metadata_yaml_reads_its_mcap_files() {
    let scratch = Scratch::new("no_metadata");
    let dir = scratch.0.join("killed");
    let written = write_bag(&dir, SMALL_CHUNK_BYTES);
    std::fs::remove_file(dir.join("metadata.yaml")).unwrap();
    let reader = BagReader::open(&dir).unwrap();
    assert_eq!(
        reader.warnings(),
        &[BagWarning::MissingMetadata { dir: dir.clone() }]
    );
    assert_eq!(read_all(&reader).len(), written.len());
}

#[test]
fn a_writer_dropped_without_finish_leaves_a_readable_file() {
    let scratch = Scratch::new("dropped");
    let dir = scratch.0.join("dropped");
    let mut writer = BagWriter::create(
        &dir,
        BagWriterOptions {
            chunk_size_bytes: SMALL_CHUNK_BYTES,
            ..BagWriterOptions::default()
        },
    )
    .unwrap();
    let topic = writer
        .add_topic(&TopicSpec::new(
            "/x",
            "pkg/msg/X",
            "uint8 x\n",
            TopicQos::ReliableVolatile,
        ))
        .unwrap();
    for i in 0..50u64 {
        writer.write(topic, i, &payload(0, i, 300)).unwrap();
    }
    drop(writer);
    assert!(!dir.join("metadata.yaml").exists());
    let reader = BagReader::open(&dir).unwrap();
    assert_eq!(read_all(&reader).len(), 50);
}

#[test]
fn out_of_order_stamps_are_read_in_log_time_order() {
    let scratch = Scratch::new("order");
    let dir = scratch.0.join("order");
    let mut writer = BagWriter::create(
        &dir,
        BagWriterOptions {
            chunk_size_bytes: SMALL_CHUNK_BYTES,
            ..BagWriterOptions::default()
        },
    )
    .unwrap();
    let topic = writer
        .add_topic(&TopicSpec::new(
            "/x",
            "pkg/msg/X",
            "uint8 x\n",
            TopicQos::ReliableVolatile,
        ))
        .unwrap();
    // Stamps that jump back and forth across chunk boundaries; equal stamps keep write order.
    let stamps: Vec<u64> = (0..200u64).map(|i| (i * 37) % 101).collect();
    for (i, &stamp) in stamps.iter().enumerate() {
        writer
            .write(topic, stamp, &payload(0, i as u64, 250))
            .unwrap();
    }
    writer.finish().unwrap();
    let read = read_all(&BagReader::open(&dir).unwrap());
    let mut expected: Vec<(u64, usize)> = stamps.iter().copied().zip(0..).collect();
    expected.sort();
    let got: Vec<(u64, Vec<u8>)> = read.into_iter().map(|m| (m.log_time_ns, m.data)).collect();
    let want: Vec<(u64, Vec<u8>)> = expected
        .iter()
        .map(|&(stamp, i)| (stamp, payload(0, i as u64, 250)))
        .collect();
    assert_eq!(got, want);
}

#[test]
fn paths_that_are_not_bags_give_errors_naming_them() {
    let scratch = Scratch::new("bad");
    let missing = scratch.0.join("nope");
    let err = BagReader::open(&missing).unwrap_err();
    assert!(matches!(err, RuntimeError::BagNotABag { .. }));
    assert!(
        err.to_string().contains(&missing.display().to_string()),
        "{err}"
    );

    let empty = scratch.0.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let err = BagReader::open(&empty).unwrap_err();
    assert!(
        err.to_string().contains(&empty.display().to_string()),
        "{err}"
    );

    let not_mcap = scratch.0.join("notes.mcap");
    std::fs::write(&not_mcap, b"hello, this is not an MCAP file").unwrap();
    let err = BagReader::open(&not_mcap).unwrap_err();
    assert!(err.to_string().contains("notes.mcap"), "{err}");

    let listed_missing = scratch.0.join("listed");
    write_bag(&listed_missing, SMALL_CHUNK_BYTES);
    std::fs::remove_file(mcap_path(&listed_missing)).unwrap();
    let err = BagReader::open(&listed_missing).unwrap_err();
    assert!(matches!(err, RuntimeError::BagFileMissing { .. }), "{err}");
    assert!(err.to_string().contains("listed_0.mcap"), "{err}");

    let bad_yaml = scratch.0.join("bad_yaml");
    std::fs::create_dir_all(&bad_yaml).unwrap();
    std::fs::write(
        bad_yaml.join("metadata.yaml"),
        "rosbag2_bagfile_information: [",
    )
    .unwrap();
    let err = BagReader::open(&bad_yaml).unwrap_err();
    assert!(err.to_string().contains("metadata.yaml"), "{err}");

    let err = BagWriter::create(&listed_missing, BagWriterOptions::default()).unwrap_err();
    assert!(matches!(err, RuntimeError::BagExists { .. }), "{err}");
}

#[test]
fn a_corrupt_record_length_inside_a_chunk_is_an_error_not_a_panic() {
    // fuzz/mcap_bag found this: a tiny bag (`beeline bag from-raw` of 3000 bytes of
    // events) with a few bytes changed. The mcap crate's ChunkReader trusted a record
    // length inside the chunk and panicked with a capacity overflow.
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/fuzz/mcap_bag_crash_b466fe8e.mcap");
    let reader = match BagReader::open(&file) {
        Ok(reader) => reader,
        Err(e) => {
            assert!(e.to_string().contains("mcap_bag_crash_b466fe8e"), "{e}");
            return;
        }
    };
    let mut failed = None;
    for message in reader.messages() {
        if let Err(e) = message {
            failed = Some(e.to_string());
        }
    }
    let reason = failed
        .or_else(|| reader.warnings().first().map(ToString::to_string))
        .expect("the damage is reported as an error or a warning");
    assert!(reason.contains("mcap_bag_crash_b466fe8e"), "{reason}");
}

#[test]
fn message_counts_of_a_damaged_summary_do_not_overflow() {
    // fuzz/mcap_bag: a summary whose per-channel counts add past u64::MAX made the
    // reader's count addition overflow (a panic in debug builds).
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/fuzz/mcap_bag_count_overflow.mcap");
    if let Ok(reader) = BagReader::open(&file) {
        let total = reader.message_count();
        assert!(reader.topics().iter().all(|t| t.message_count <= total));
        for message in reader.messages() {
            if message.is_err() {
                break;
            }
        }
        let _ = reader.summary();
    }
}
