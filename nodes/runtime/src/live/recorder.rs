//! `beeline_runtime/recorder`: the live graph's `ros2 bag record`. It subscribes to a
//! configured list of topics and writes every message it gets into a rosbag2 MCAP bag
//! (the layout of [`crate::bag`]), with the message's header stamp as log time.
//!
//! | parameter | default | meaning |
//! |---|---|---|
//! | `bag_dir` | (required) | the bag directory to create (must not exist, or be empty) |
//! | `topics` | (required) | absolute topic names to record |
//! | `types` | (required) | `pkg/msg/Name` of each topic, in the order of `topics` |
//! | `latched_topics` | `[]` | the topics of `topics` published transient-local (latched) |
//! | `flush_period_ms` | 1000.0 | stamp time between chunk flushes (1 .. 3 600 000) |
//! | `chunk_size_bytes` | 4194304 | a chunk closes past this many uncompressed bytes |
//!
//! Crash safety: the open chunk is closed, written to the file, and `metadata.yaml`
//! rewritten (atomically, by rename) whenever the stamps have advanced
//! `flush_period_ms` past the last flush, and when the node finishes. A recorder killed
//! at any moment therefore leaves a bag that [`crate::bag::BagReader`] reads up to the
//! last flush, with a `metadata.yaml` whose counts are exactly those messages; the
//! MCAP summary and footer are written only by a clean finish.
//!
//! The QoS of each subscription must match its publishers: a latched topic read as
//! volatile would miss what was published before the recorder matched, and a volatile
//! one read as transient-local would not match at all, so `latched_topics` is required
//! to be right (the live launcher fills it from the graph).

use crate::bag::{BagWriter, BagWriterOptions, TopicHandle, TopicQos, TopicSpec};
use crate::node::{Durability, Input, Node, NodeConfig, NodeError, NodeRegistry, Outbox, Port};
use crate::RuntimeError;
use beeline_msgs::MsgDefinition;

/// The package the recorder is registered under.
pub const RECORDER_PACKAGE: &str = "beeline_runtime";
/// Its executable name.
pub const RECORDER_EXEC: &str = "recorder";

/// The longest accepted flush period: an hour of stamps.
const MAX_FLUSH_PERIOD_MS: f64 = 3_600_000.0;

/// Registers `beeline_runtime/recorder`.
pub fn register(registry: &mut NodeRegistry) {
    registry.register(RECORDER_PACKAGE, RECORDER_EXEC, |config| {
        Ok(Box::new(Recorder::from_config(config)?) as Box<dyn Node>)
    });
}

/// One recorded topic.
#[derive(Debug)]
struct RecordedTopic {
    port: Port,
    handle: TopicHandle,
}

/// Writes what it receives to a bag (see the module docs).
pub struct Recorder {
    topics: Vec<RecordedTopic>,
    /// `None` once finished.
    writer: Option<BagWriter>,
    flush_period_ns: i64,
    /// Stamp of the last flush (the first message's stamp starts the clock).
    last_flush_ns: Option<i64>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("topics", &self.topics)
            .field("flush_period_ns", &self.flush_period_ns)
            .finish_non_exhaustive()
    }
}

/// The message definition of `type_name` (`pkg/msg/Name`) among beeline's.
fn definition(type_name: &str) -> Option<&'static MsgDefinition> {
    beeline_msgs::all_definitions()
        .into_iter()
        .find(|d| d.type_name == type_name)
}

impl Recorder {
    /// Reads the parameters, creates the bag and adds every topic to it.
    pub fn from_config(config: &NodeConfig) -> Result<Self, RuntimeError> {
        let node = config.full_name();
        let mut p = config.params.reader(&node);
        let bag_dir = p
            .doc("the bag directory to create (must not exist, or be empty)")
            .string_required("bag_dir")?;
        let topics = p
            .doc("absolute topic names to record")
            .string_array_or("topics", &[])?;
        let types = p
            .doc("pkg/msg/Name of each topic, in the order of topics")
            .string_array_or("types", &[])?;
        let latched = p
            .doc("the topics of `topics` that are published transient-local (latched)")
            .string_array_or("latched_topics", &[])?;
        let flush_period_ms = p
            .doc("stamp time between chunk flushes (what a killed recorder may lose)")
            .f64_in("flush_period_ms", 1000.0, 1.0..=MAX_FLUSH_PERIOD_MS)?;
        let default_chunk = BagWriterOptions::default().chunk_size_bytes;
        let chunk_size_bytes = p
            .doc("a chunk closes once its uncompressed records exceed this")
            .i64_in(
                "chunk_size_bytes",
                i64::try_from(default_chunk).unwrap_or(i64::MAX),
                4096..=(256 << 20),
            )?;
        p.finish()?;

        let out_of_range =
            |name: &str, value: String, allowed: String| RuntimeError::ParamOutOfRange {
                node: node.clone(),
                name: name.to_string(),
                value,
                allowed,
                unit: String::new(),
            };
        if topics.is_empty() {
            return Err(out_of_range(
                "topics",
                "[]".into(),
                "at least one absolute topic name".into(),
            ));
        }
        if types.len() != topics.len() {
            return Err(out_of_range(
                "types",
                format!("{} entries", types.len()),
                format!("one type per topic ({} topics)", topics.len()),
            ));
        }
        let mut seen = std::collections::BTreeSet::new();
        let mut ports = Vec::new();
        for (topic, type_name) in topics.iter().zip(&types) {
            crate::launch::resolve_topic(topic, "/", "recorder", &[])
                .ok()
                .filter(|resolved| resolved == topic)
                .ok_or_else(|| {
                    out_of_range("topics", topic.clone(), "absolute ROS 2 topic names".into())
                })?;
            if !seen.insert(topic.as_str()) {
                return Err(out_of_range(
                    "topics",
                    topic.clone(),
                    "each topic once".into(),
                ));
            }
            let message = definition(type_name).ok_or_else(|| {
                out_of_range(
                    "types",
                    type_name.clone(),
                    format!(
                        "a message type beeline knows: {}",
                        beeline_msgs::all_definitions()
                            .iter()
                            .map(|d| d.type_name)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })?;
            let durability = if latched.contains(topic) {
                Durability::TransientLocal
            } else {
                Durability::Volatile
            };
            // Ports name their topic with a `&'static str`; a recorder is built once per
            // process, so its few topic names live as long as the process anyway.
            let name: &'static str = Box::leak(topic.clone().into_boxed_str());
            ports.push(Port {
                topic: name,
                message,
                durability,
            });
        }

        if let Some(stray) = latched.iter().find(|l| !topics.contains(l)) {
            return Err(out_of_range(
                "latched_topics",
                stray.clone(),
                "names listed in `topics`".into(),
            ));
        }

        let options = BagWriterOptions {
            chunk_size_bytes: u64::try_from(chunk_size_bytes).unwrap_or(u64::MAX),
            ..BagWriterOptions::default()
        };
        let mut writer = BagWriter::create(&bag_dir, options)?;
        let mut recorded = Vec::new();
        for port in ports {
            let qos = match port.durability {
                Durability::Volatile => TopicQos::ReliableVolatile,
                Durability::TransientLocal => TopicQos::ReliableTransientLocal,
            };
            let spec = TopicSpec::new(
                port.topic,
                port.message.type_name,
                beeline_msgs::schema_text(port.message),
                qos,
            );
            let handle = writer.add_topic(&spec)?;
            recorded.push(RecordedTopic { port, handle });
        }
        // The schemas and channels reach the file (and metadata.yaml names the topics)
        // before the first message: a bag killed early still says what it records.
        writer.flush()?;
        writer.write_metadata()?;
        Ok(Recorder {
            topics: recorded,
            writer: Some(writer),
            flush_period_ns: (flush_period_ms * 1e6).round() as i64,
            last_flush_ns: None,
        })
    }

    /// The bag directory.
    pub fn bag_dir(&self) -> Option<&std::path::Path> {
        self.writer.as_ref().map(BagWriter::dir)
    }

    /// Messages recorded on input `port` so far.
    pub fn recorded(&self, port: usize) -> u64 {
        match (self.writer.as_ref(), self.topics.get(port)) {
            (Some(writer), Some(topic)) => writer.message_count(topic.handle),
            _ => 0,
        }
    }

    fn flush(writer: &mut BagWriter) -> Result<(), NodeError> {
        writer
            .flush()
            .and_then(|()| writer.write_metadata())
            .map_err(|e| NodeError::new("bag flush failed", e))
    }
}

impl Node for Recorder {
    fn inputs(&self) -> Vec<Port> {
        self.topics.iter().map(|t| t.port).collect()
    }

    fn outputs(&self) -> Vec<Port> {
        Vec::new()
    }

    fn on_input(&mut self, input: Input<'_>, _out: &mut Outbox) -> Result<(), NodeError> {
        let Some(writer) = self.writer.as_mut() else {
            return Err(NodeError::new(
                "recorder finished",
                format!("a message on port {} came after finish", input.port),
            ));
        };
        let Some(topic) = self.topics.get(input.port) else {
            return Err(NodeError::new(
                "unknown input port",
                format!("port {} of {}", input.port, self.topics.len()),
            ));
        };
        let stamp_ns = u64::try_from(input.stamp_ns).unwrap_or(0);
        writer
            .write(topic.handle, stamp_ns, input.cdr)
            .map_err(|e| NodeError::new("bag write failed", e))?;
        let last = *self.last_flush_ns.get_or_insert(input.stamp_ns);
        if input.stamp_ns.saturating_sub(last) >= self.flush_period_ns {
            self.last_flush_ns = Some(input.stamp_ns);
            Self::flush(writer)?;
        }
        Ok(())
    }

    fn finish(&mut self, _out: &mut Outbox) -> Result<(), NodeError> {
        match self.writer.take() {
            Some(writer) => writer
                .finish()
                .map(|_| ())
                .map_err(|e| NodeError::new("bag finish failed", e)),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (house rules)
mod tests {
    use super::*;
    use crate::bag::{BagReader, BagWarning};
    use crate::params::{ParamSet, ParamValue};
    use crate::probe::probe_packet;
    use beeline_msgs::to_cdr;

    fn config(bag: &std::path::Path, extra: &[(&str, ParamValue)]) -> NodeConfig {
        let mut params = ParamSet::new();
        params.insert("bag_dir", ParamValue::String(bag.display().to_string()));
        params.insert(
            "topics",
            ParamValue::StringArray(vec!["/left/events".into(), "/left/camera_info".into()]),
        );
        params.insert(
            "types",
            ParamValue::StringArray(vec![
                "event_camera_msgs/msg/EventPacket".into(),
                "sensor_msgs/msg/CameraInfo".into(),
            ]),
        );
        params.insert(
            "latched_topics",
            ParamValue::StringArray(vec!["/left/camera_info".into()]),
        );
        for (name, value) in extra {
            params.insert(*name, value.clone());
        }
        NodeConfig {
            name: "recorder".into(),
            namespace: "/".into(),
            params,
        }
    }

    /// Feeds `count` 8 KiB probe packets stamped 10 ms apart.
    fn feed(recorder: &mut Recorder, count: u64) {
        for seq in 0..count {
            let packet = probe_packet(seq, 8192, 10_000_000);
            let cdr = to_cdr(&packet).unwrap();
            let input = Input {
                port: 0,
                stamp_ns: seq as i64 * 10_000_000,
                cdr: &cdr,
            };
            recorder.on_input(input, &mut Outbox::new()).unwrap();
        }
    }

    #[test]
    fn ports_follow_the_configured_topics_and_qos() {
        let dir = tempfile::tempdir().unwrap();
        let recorder = Recorder::from_config(&config(&dir.path().join("bag"), &[])).unwrap();
        let inputs = recorder.inputs();
        assert_eq!(inputs.len(), 2);
        assert_eq!(inputs[0].topic, "/left/events");
        assert_eq!(inputs[0].durability, Durability::Volatile);
        assert_eq!(inputs[1].message.type_name, "sensor_msgs/msg/CameraInfo");
        assert_eq!(inputs[1].durability, Durability::TransientLocal);
    }

    #[test]
    fn a_finished_recording_reads_back_whole() {
        let dir = tempfile::tempdir().unwrap();
        let bag = dir.path().join("bag");
        let mut recorder = Recorder::from_config(&config(&bag, &[])).unwrap();
        feed(&mut recorder, 250);
        recorder.finish(&mut Outbox::new()).unwrap();
        let reader = BagReader::open(&bag).unwrap();
        assert!(reader.warnings().is_empty(), "{:?}", reader.warnings());
        let stamps: Vec<u64> = reader.messages().map(|m| m.unwrap().log_time_ns).collect();
        let expected: Vec<u64> = (0..250).map(|s| s * 10_000_000).collect();
        assert_eq!(stamps, expected);
        let (_, events) = reader.topic("/left/events").unwrap();
        assert_eq!(events.message_count, 250);
    }

    #[test]
    fn a_killed_recorder_leaves_the_flushed_chunks_and_matching_metadata() {
        let dir = tempfile::tempdir().unwrap();
        let bag = dir.path().join("bag");
        // Flush every 500 ms of stamps; big chunks so that only flushes close them.
        let extra = [
            ("flush_period_ms", ParamValue::Double(500.0)),
            ("chunk_size_bytes", ParamValue::Integer(64 << 20)),
        ];
        let mut recorder = Recorder::from_config(&config(&bag, &extra)).unwrap();
        // Stamps 0 .. 1.23 s: flushes after the messages at 0.5 s and 1.0 s (101 messages).
        feed(&mut recorder, 124);
        // A SIGKILL: no destructor runs, so the open chunk never reaches the file.
        std::mem::forget(recorder);
        let reader = BagReader::open(&bag).unwrap();
        assert!(
            reader
                .warnings()
                .iter()
                .any(|w| matches!(w, BagWarning::Truncated { .. })),
            "{:?}",
            reader.warnings()
        );
        let messages: Vec<_> = reader.messages().collect::<Result<_, _>>().unwrap();
        let count = messages.len();
        assert_eq!(count, 101);
        let metadata = std::fs::read_to_string(bag.join("metadata.yaml")).unwrap();
        assert!(metadata.contains("message_count: 101"), "{metadata}");
    }

    #[test]
    fn bad_parameters_name_the_parameter_and_value() {
        let dir = tempfile::tempdir().unwrap();
        let bag = dir.path().join("bag");
        let cases = [
            (
                (
                    "types",
                    ParamValue::StringArray(vec!["x/msg/Y".into(), "a".into()]),
                ),
                "x/msg/Y",
            ),
            (
                (
                    "topics",
                    ParamValue::StringArray(vec!["rel".into(), "/b".into()]),
                ),
                "rel",
            ),
            (
                (
                    "latched_topics",
                    ParamValue::StringArray(vec!["/nope".into()]),
                ),
                "/nope",
            ),
            (
                ("flush_period_ms", ParamValue::Double(0.0)),
                "flush_period_ms",
            ),
            (
                (
                    "types",
                    ParamValue::StringArray(vec!["sensor_msgs/msg/CameraInfo".into()]),
                ),
                "1 entries",
            ),
        ];
        for ((name, value), needle) in cases {
            let error = Recorder::from_config(&config(&bag, &[(name, value)])).unwrap_err();
            let text = error.to_string();
            assert!(text.contains(needle) && text.contains(name), "{text}");
        }
    }
}
