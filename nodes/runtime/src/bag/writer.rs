//! [`BagWriter`]: one rosbag2 directory with one chunked, zstd-compressed MCAP file.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::metadata::{render_metadata_yaml, MetadataFile, MetadataTopic, METADATA_FILE_NAME};
use super::TopicQos;
use crate::RuntimeError;

/// MCAP profile of ROS 2 bags.
pub const ROS2_PROFILE: &str = "ros2";
/// MCAP schema encoding of `.msg` text schemas.
pub const ROS2MSG_SCHEMA_ENCODING: &str = "ros2msg";
/// MCAP message encoding of CDR messages.
pub const CDR_MESSAGE_ENCODING: &str = "cdr";
/// The library string written into the MCAP header. Fixed (no version) so that a bag's bytes
/// do not change when only a dependency version does.
const LIBRARY_IDENTIFIER: &str = "beeline_runtime";
/// The smallest chunk size accepted: below this the per-chunk overhead (headers, indexes,
/// zstd frame) dominates.
const MIN_CHUNK_SIZE_BYTES: u64 = 4 * 1024;
/// The largest chunk size accepted: a reader holds about one chunk per file in memory.
const MAX_CHUNK_SIZE_BYTES: u64 = 256 * 1024 * 1024;
/// zstd accepts levels 1 to 22.
const MAX_ZSTD_LEVEL: u32 = 22;

/// How a [`BagWriter`] lays out its MCAP file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BagWriterOptions {
    /// A chunk is closed once its uncompressed records exceed this many bytes. Larger chunks
    /// compress better; a crash loses at most the chunk being written.
    pub chunk_size_bytes: u64,
    /// zstd level of each chunk (1 fastest .. 22 smallest).
    pub zstd_level: u32,
}

impl Default for BagWriterOptions {
    /// 4 MiB chunks (rosbag2's `zstd_small` preset size: EVT3 packets compress well at
    /// this size, and at most one chunk is lost in a crash), zstd level 3 (zstd's default,
    /// fast enough to keep up with two cameras on one core).
    fn default() -> Self {
        BagWriterOptions {
            chunk_size_bytes: 4 * 1024 * 1024,
            zstd_level: 3,
        }
    }
}

/// What a topic is, for [`BagWriter::add_topic`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicSpec {
    /// Topic name, e.g. `/left/events`.
    pub name: String,
    /// ROS 2 type name, `pkg/msg/Name`.
    pub type_name: String,
    /// The MCAP `ros2msg` schema: the `.msg` text and its dependencies.
    pub schema_text: String,
    /// The QoS the topic is offered with.
    pub qos: TopicQos,
    /// RIHS01 type hash, or empty when unknown (rosbag2 and rosbags then skip the check).
    pub type_description_hash: String,
}

impl TopicSpec {
    /// A topic without a type hash.
    pub fn new(
        name: impl Into<String>,
        type_name: impl Into<String>,
        schema_text: impl Into<String>,
        qos: TopicQos,
    ) -> Self {
        TopicSpec {
            name: name.into(),
            type_name: type_name.into(),
            schema_text: schema_text.into(),
            qos,
            type_description_hash: String::new(),
        }
    }
}

/// A handle to a topic added to a [`BagWriter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TopicHandle(usize);

#[derive(Debug)]
struct WrittenTopic {
    spec: TopicSpec,
    qos_yaml: String,
    channel_id: u16,
    message_count: u64,
}

/// Writes a rosbag2 bag: `<dir>/metadata.yaml` and `<dir>/<dirname>_0.mcap`.
///
/// Messages are CDR bytes (with their 4-byte encapsulation header); each one's log and
/// publish time are the stamp passed in. Nothing here reads a clock, so the same calls
/// give the same bytes.
pub struct BagWriter {
    dir: PathBuf,
    mcap_path: PathBuf,
    mcap_file_name: String,
    /// `None` only inside [`BagWriter::finish`].
    mcap: Option<mcap::Writer<BufWriter<File>>>,
    topics: Vec<WrittenTopic>,
    topic_by_name: BTreeMap<String, usize>,
    time_range_ns: Option<(u64, u64)>,
}

impl std::fmt::Debug for BagWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BagWriter")
            .field("dir", &self.dir)
            .field("topics", &self.topics)
            .field("time_range_ns", &self.time_range_ns)
            .finish_non_exhaustive()
    }
}

impl BagWriter {
    /// Creates the bag directory `dir` (it must not exist, or be empty) and its MCAP file.
    pub fn create(dir: impl AsRef<Path>, options: BagWriterOptions) -> Result<Self, RuntimeError> {
        let dir = dir.as_ref().to_owned();
        if !(MIN_CHUNK_SIZE_BYTES..=MAX_CHUNK_SIZE_BYTES).contains(&options.chunk_size_bytes) {
            return Err(RuntimeError::BagOption {
                option: "chunk_size_bytes",
                value: options.chunk_size_bytes,
                expected: "4096 ..= 268435456",
            });
        }
        if !(1..=MAX_ZSTD_LEVEL).contains(&options.zstd_level) {
            return Err(RuntimeError::BagOption {
                option: "zstd_level",
                value: u64::from(options.zstd_level),
                expected: "1 ..= 22",
            });
        }
        if dir.exists() {
            let empty_dir = dir.is_dir()
                && std::fs::read_dir(&dir)
                    .map_err(|e| RuntimeError::io(&dir, e))?
                    .next()
                    .is_none();
            if !empty_dir {
                return Err(RuntimeError::BagExists { path: dir });
            }
        }
        std::fs::create_dir_all(&dir).map_err(|e| RuntimeError::io(&dir, e))?;
        let dir_name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .filter(|n| !n.is_empty() && n != "..")
            .ok_or_else(|| RuntimeError::BagNotABag {
                path: dir.clone(),
                reason: "a bag directory needs a name (its MCAP file is named after it)".into(),
            })?;
        let mcap_file_name = format!("{dir_name}_0.mcap");
        let mcap_path = dir.join(&mcap_file_name);
        let file = File::create(&mcap_path).map_err(|e| RuntimeError::io(&mcap_path, e))?;
        let mcap = mcap::WriteOptions::new()
            .profile(ROS2_PROFILE)
            .library(LIBRARY_IDENTIFIER)
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(options.zstd_level)
            // Single-threaded zstd: multithreaded zstd frames differ from single-threaded
            // ones, and the bytes must not depend on the machine's core count.
            .compression_threads(0)
            .chunk_size(Some(options.chunk_size_bytes))
            .use_chunks(true)
            .emit_message_indexes(true)
            .emit_chunk_indexes(true)
            .emit_statistics(true)
            .emit_summary_offsets(true)
            .create(BufWriter::new(file))
            .map_err(|source| RuntimeError::BagMcap {
                path: mcap_path.clone(),
                offset: 0,
                source,
            })?;
        Ok(BagWriter {
            dir,
            mcap_path,
            mcap_file_name,
            mcap: Some(mcap),
            topics: Vec::new(),
            topic_by_name: BTreeMap::new(),
            time_range_ns: None,
        })
    }

    /// The bag directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The MCAP file being written.
    pub fn mcap_path(&self) -> &Path {
        &self.mcap_path
    }

    fn mcap_writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, RuntimeError> {
        let path = &self.mcap_path;
        self.mcap.as_mut().ok_or_else(|| RuntimeError::BagMcap {
            path: path.clone(),
            offset: 0,
            source: mcap::McapError::AttemptedWriteAfterFailure,
        })
    }

    fn mcap_error(&self, source: mcap::McapError) -> RuntimeError {
        RuntimeError::BagMcap {
            path: self.mcap_path.clone(),
            offset: 0,
            source,
        }
    }

    /// Adds a topic (an MCAP schema + channel). Adding the same topic again returns the
    /// same handle; the same name with another type or schema is an error.
    pub fn add_topic(&mut self, spec: &TopicSpec) -> Result<TopicHandle, RuntimeError> {
        if let Some(&index) = self.topic_by_name.get(&spec.name) {
            let existing = &self.topics[index].spec;
            if existing == spec {
                return Ok(TopicHandle(index));
            }
            return Err(RuntimeError::BagTopicConflict {
                topic: spec.name.clone(),
                existing_type: existing.type_name.clone(),
                new_type: spec.type_name.clone(),
            });
        }
        let schema_id = self
            .mcap_writer()?
            .add_schema(
                &spec.type_name,
                ROS2MSG_SCHEMA_ENCODING,
                spec.schema_text.as_bytes(),
            )
            .map_err(|e| self.mcap_error(e))?;
        let qos_yaml = spec.qos.offered_qos_profiles_yaml();
        let mut metadata = BTreeMap::new();
        metadata.insert("offered_qos_profiles".to_owned(), qos_yaml.clone());
        metadata.insert(
            "topic_type_hash".to_owned(),
            spec.type_description_hash.clone(),
        );
        let channel_id = self
            .mcap_writer()?
            .add_channel(schema_id, &spec.name, CDR_MESSAGE_ENCODING, &metadata)
            .map_err(|e| self.mcap_error(e))?;
        let index = self.topics.len();
        self.topics.push(WrittenTopic {
            spec: spec.clone(),
            qos_yaml,
            channel_id,
            message_count: 0,
        });
        self.topic_by_name.insert(spec.name.clone(), index);
        Ok(TopicHandle(index))
    }

    /// Writes one message: `cdr` are its CDR bytes, `stamp_ns` its header stamp (ns), used
    /// as the MCAP log and publish time.
    pub fn write(
        &mut self,
        topic: TopicHandle,
        stamp_ns: u64,
        cdr: &[u8],
    ) -> Result<(), RuntimeError> {
        let topic_count = self.topics.len();
        let Some(written) = self.topics.get_mut(topic.0) else {
            return Err(RuntimeError::BagUnknownTopic {
                handle: topic.0,
                topic_count,
            });
        };
        // MCAP sequence numbers are 32 bits; they wrap on topics with more messages.
        let sequence = (written.message_count % (u64::from(u32::MAX) + 1)) as u32;
        let header = mcap::records::MessageHeader {
            channel_id: written.channel_id,
            sequence,
            log_time: stamp_ns,
            publish_time: stamp_ns,
        };
        written.message_count += 1;
        self.time_range_ns = Some(match self.time_range_ns {
            None => (stamp_ns, stamp_ns),
            Some((start, end)) => (start.min(stamp_ns), end.max(stamp_ns)),
        });
        let result = self.mcap_writer()?.write_to_known_channel(&header, cdr);
        result.map_err(|e| self.mcap_error(e))
    }

    /// Messages written so far on `topic` (0 for an unknown handle).
    pub fn message_count(&self, topic: TopicHandle) -> u64 {
        self.topics.get(topic.0).map_or(0, |t| t.message_count)
    }

    /// Closes the open chunk so that everything written so far survives a crash.
    pub fn flush(&mut self) -> Result<(), RuntimeError> {
        let result = self.mcap_writer()?.flush();
        result.map_err(|e| self.mcap_error(e))
    }

    /// Writes `metadata.yaml` for what was written so far. After [`BagWriter::flush`]
    /// its counts are exactly the messages in closed chunks, so a writer killed later
    /// leaves a bag whose metadata matches what a reader finds up to its last chunk.
    pub fn write_metadata(&self) -> Result<(), RuntimeError> {
        let (start_ns, end_ns) = self.time_range_ns.unwrap_or((0, 0));
        let duration_ns = end_ns - start_ns;
        let topics: Vec<MetadataTopic<'_>> = self
            .topics
            .iter()
            .map(|t| MetadataTopic {
                name: &t.spec.name,
                type_name: &t.spec.type_name,
                offered_qos_profiles_yaml: &t.qos_yaml,
                type_description_hash: &t.spec.type_description_hash,
                message_count: t.message_count,
            })
            .collect();
        let message_count = topics.iter().map(|t| t.message_count).sum();
        let files = [MetadataFile {
            relative_path: &self.mcap_file_name,
            starting_time_ns: start_ns,
            duration_ns,
            message_count,
        }];
        let yaml = render_metadata_yaml(&topics, &files, start_ns, duration_ns);
        let metadata_path = self.dir.join(METADATA_FILE_NAME);
        // Written aside and renamed: a process killed meanwhile leaves the previous
        // metadata.yaml whole, never half of one.
        let partial_path = self.dir.join(format!("{METADATA_FILE_NAME}.partial"));
        std::fs::write(&partial_path, yaml).map_err(|e| RuntimeError::io(&partial_path, e))?;
        std::fs::rename(&partial_path, &metadata_path)
            .map_err(|e| RuntimeError::io(&metadata_path, e))?;
        Ok(())
    }

    /// Writes the MCAP summary (indexes and statistics) and `metadata.yaml`; returns the
    /// bag directory.
    pub fn finish(mut self) -> Result<PathBuf, RuntimeError> {
        let Some(mut mcap) = self.mcap.take() else {
            return Err(self.mcap_error(mcap::McapError::AttemptedWriteAfterFailure));
        };
        mcap.finish().map_err(|e| self.mcap_error(e))?;
        // finish() wrote the summary into the BufWriter; flush it to the file.
        let mut buffered = mcap.into_inner();
        std::io::Write::flush(&mut buffered).map_err(|e| RuntimeError::io(&self.mcap_path, e))?;
        let file = buffered
            .into_inner()
            .map_err(|e| RuntimeError::io(&self.mcap_path, e.into_error()))?;
        file.sync_all()
            .map_err(|e| RuntimeError::io(&self.mcap_path, e))?;

        self.write_metadata()?;
        Ok(self.dir.clone())
    }
}
