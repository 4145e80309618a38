//! [`BagReader`]: opens rosbag2 MCAP bags (ours, rosbag2's, rosbags') and bare `.mcap`
//! files, and streams their messages in log-time order, one chunk at a time.

use std::cmp::Ordering;
use std::collections::{BTreeMap, BTreeSet, BinaryHeap, HashMap};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::{op, Record};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

use super::metadata::{read_metadata_yaml, METADATA_FILE_NAME};
use super::summary::{BagFileSummary, BagSummary, TopicSummary};
use super::TopicQos;
use crate::RuntimeError;

/// MCAP records start with an opcode (1 byte) and a little-endian u64 length.
const RECORD_PREFIX_LEN: u64 = 9;
/// Runs of messages written outside chunks are read back in blocks of about this size, so
/// that an unchunked file is still streamed, not loaded whole.
const LOOSE_BLOCK_BYTES: u64 = 4 * 1024 * 1024;

/// Something wrong with a bag that still leaves messages to read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BagWarning {
    /// The bag directory has no `metadata.yaml` (its writer was killed); the `.mcap`
    /// files present were read instead.
    MissingMetadata { dir: PathBuf },
    /// An MCAP file ends early (its writer was killed) or is damaged from `offset` on:
    /// the messages of every complete chunk before `offset` are read, nothing after.
    Truncated {
        file: PathBuf,
        offset: u64,
        file_size_bytes: u64,
        reason: String,
    },
}

impl std::fmt::Display for BagWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BagWarning::MissingMetadata { dir } => write!(
                f,
                "{}: no {METADATA_FILE_NAME}; read the .mcap files present",
                dir.display()
            ),
            BagWarning::Truncated {
                file,
                offset,
                file_size_bytes,
                reason,
            } => write!(
                f,
                "{}: truncated at byte {offset} of {file_size_bytes}: {reason}; \
                 messages up to the last complete chunk were kept",
                file.display()
            ),
        }
    }
}

/// One topic of a bag (the union of its channels in all files).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    pub name: String,
    /// ROS 2 type name (`pkg/msg/Name`), the MCAP schema name.
    pub type_name: String,
    /// MCAP schema encoding, `ros2msg` for `.msg` text.
    pub schema_encoding: String,
    /// The schema text (`.msg` text and dependencies).
    pub schema_text: String,
    /// MCAP message encoding, `cdr` for ROS 2.
    pub message_encoding: String,
    /// The channel's `offered_qos_profiles` metadata, verbatim.
    pub offered_qos_profiles_yaml: String,
    /// The QoS kind, when it is one beeline uses.
    pub qos: Option<TopicQos>,
    /// Readable messages on this topic.
    pub message_count: u64,
}

/// One message read from a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagMessage {
    /// Index into [`BagReader::topics`].
    pub topic: usize,
    pub topic_name: Arc<str>,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    pub sequence: u32,
    /// CDR bytes, encapsulation header included.
    pub data: Vec<u8>,
}

/// A byte range of an MCAP file holding messages: one chunk record, or a run of
/// messages outside chunks.
#[derive(Debug, Clone)]
struct Block {
    file: usize,
    offset: u64,
    length: u64,
    start_ns: u64,
}

#[derive(Debug)]
struct ChannelRecord {
    topic: String,
    schema_id: u16,
    message_encoding: String,
    offered_qos_profiles_yaml: String,
}

#[derive(Debug)]
struct SchemaRecord {
    name: String,
    encoding: String,
    text: String,
}

/// What opening one MCAP file found.
#[derive(Debug, Default)]
struct FileContents {
    schemas: BTreeMap<u16, SchemaRecord>,
    channels: BTreeMap<u16, ChannelRecord>,
    counts: BTreeMap<u16, u64>,
    blocks: Vec<(u64, u64, u64)>,
    time_range_ns: Option<(u64, u64)>,
    compression: BTreeSet<String>,
    indexed: bool,
    warning: Option<BagWarning>,
}

impl FileContents {
    fn note_time(&mut self, log_time: u64) {
        self.time_range_ns = Some(match self.time_range_ns {
            None => (log_time, log_time),
            Some((s, e)) => (s.min(log_time), e.max(log_time)),
        });
    }

    fn add_record(&mut self, record: Record<'_>) {
        match record {
            Record::Schema { header, data } => {
                self.schemas.insert(
                    header.id,
                    SchemaRecord {
                        name: header.name,
                        encoding: header.encoding,
                        text: String::from_utf8_lossy(&data).into_owned(),
                    },
                );
            }
            Record::Channel(channel) => {
                self.channels.insert(
                    channel.id,
                    ChannelRecord {
                        offered_qos_profiles_yaml: channel
                            .metadata
                            .get("offered_qos_profiles")
                            .cloned()
                            .unwrap_or_default(),
                        topic: channel.topic,
                        schema_id: channel.schema_id,
                        message_encoding: channel.message_encoding,
                    },
                );
            }
            _ => {}
        }
    }
}

fn mcap_error(path: &Path, offset: u64, source: mcap::McapError) -> RuntimeError {
    RuntimeError::BagMcap {
        path: path.to_owned(),
        offset,
        source,
    }
}

/// Reads the summary section; `None` when the file has none (or an unreadable one).
fn read_summary(path: &Path, file_size: u64) -> Result<Option<mcap::Summary>, RuntimeError> {
    let mut file = File::open(path).map_err(|e| RuntimeError::io(path, e))?;
    let mut reader =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(file_size));
    while let Some(event) = reader.next_event() {
        match event {
            Ok(SummaryReadEvent::ReadRequest(need)) => {
                let read = file
                    .read(reader.insert(need))
                    .map_err(|e| RuntimeError::io(path, e))?;
                reader.notify_read(read);
            }
            Ok(SummaryReadEvent::SeekRequest(to)) => {
                let at = file.seek(to).map_err(|e| RuntimeError::io(path, e))?;
                reader.notify_seeked(at);
            }
            // A missing or damaged footer/summary: the caller falls back to scanning.
            Err(_) => return Ok(None),
        }
    }
    Ok(reader.finish())
}

fn contents_from_summary(summary: &mcap::Summary) -> Option<FileContents> {
    let stats = summary.stats.as_ref()?;
    if summary.chunk_indexes.is_empty() && stats.message_count > 0 {
        // Messages outside chunks: no index to stream them by.
        return None;
    }
    let mut contents = FileContents {
        indexed: true,
        counts: stats.channel_message_counts.clone(),
        ..FileContents::default()
    };
    if stats.message_count > 0 {
        contents.time_range_ns = Some((stats.message_start_time, stats.message_end_time));
    }
    for schema in summary.schemas.values() {
        contents.schemas.insert(
            schema.id,
            SchemaRecord {
                name: schema.name.clone(),
                encoding: schema.encoding.clone(),
                text: String::from_utf8_lossy(&schema.data).into_owned(),
            },
        );
    }
    for channel in summary.channels.values() {
        contents.channels.insert(
            channel.id,
            ChannelRecord {
                topic: channel.topic.clone(),
                schema_id: channel.schema.as_ref().map_or(0, |s| s.id),
                message_encoding: channel.message_encoding.clone(),
                offered_qos_profiles_yaml: channel
                    .metadata
                    .get("offered_qos_profiles")
                    .cloned()
                    .unwrap_or_default(),
            },
        );
    }
    for index in &summary.chunk_indexes {
        contents
            .compression
            .insert(compression_name(&index.compression));
        contents.blocks.push((
            index.chunk_start_offset,
            index.chunk_length,
            index.message_start_time,
        ));
    }
    Some(contents)
}

/// The records of a chunk, decompressed and parsed. For uncompressed and zstd chunks
/// (what beeline and rosbag2 write) every length is checked against the bytes there are:
/// the `mcap` crate's `ChunkReader` trusts a record length inside a chunk and panics
/// (capacity overflow) on a corrupt one (found by fuzz/mcap_bag). Other compressions
/// (lz4) still go through `ChunkReader`.
fn chunk_records(
    header: mcap::records::ChunkHeader,
    data: &[u8],
) -> Result<Vec<Record<'static>>, mcap::McapError> {
    let size = header.uncompressed_size;
    let content: std::borrow::Cow<'_, [u8]> = match header.compression.as_str() {
        "" => std::borrow::Cow::Borrowed(data),
        "zstd" => {
            let mut out = Vec::new();
            zstd::stream::read::Decoder::new(data)?
                .take(size)
                .read_to_end(&mut out)?;
            std::borrow::Cow::Owned(out)
        }
        _ => {
            return mcap::read::ChunkReader::new(header, data)?
                .map(|r| r.map(Record::into_owned))
                .collect()
        }
    };
    if content.len() as u64 != size {
        return Err(mcap::McapError::BadChunkLength {
            header: size,
            available: content.len() as u64,
        });
    }
    let mut records = Vec::new();
    let mut at = 0usize;
    while at < content.len() {
        let prefix_end = at + RECORD_PREFIX_LEN as usize;
        let Some(prefix) = content.get(at..prefix_end) else {
            return Err(mcap::McapError::UnexpectedEoc);
        };
        let mut length_bytes = [0u8; 8];
        length_bytes.copy_from_slice(&prefix[1..]);
        let end = usize::try_from(u64::from_le_bytes(length_bytes))
            .ok()
            .and_then(|l| prefix_end.checked_add(l))
            .filter(|&end| end <= content.len())
            .ok_or(mcap::McapError::UnexpectedEoc)?;
        records.push(mcap::read::parse_record(prefix[0], &content[prefix_end..end])?.into_owned());
        at = end;
    }
    Ok(records)
}

fn compression_name(compression: &str) -> String {
    if compression.is_empty() {
        "none".to_owned()
    } else {
        compression.to_owned()
    }
}

/// Reads a file front to back (no usable summary: a killed writer, or messages outside
/// chunks), one record at a time, stopping at the first record that the file cuts short.
/// `has_summary`: the file's summary was read (so reaching DataEnd is a normal end).
fn scan_file(path: &Path, file_size: u64, has_summary: bool) -> Result<FileContents, RuntimeError> {
    let file = File::open(path).map_err(|e| RuntimeError::io(path, e))?;
    let mut reader = BufReader::with_capacity(1 << 16, file);
    let mut contents = FileContents::default();
    let truncated = |offset: u64, reason: String| BagWarning::Truncated {
        file: path.to_owned(),
        offset,
        file_size_bytes: file_size,
        reason,
    };

    let mut magic = Vec::with_capacity(mcap::MAGIC.len());
    (&mut reader)
        .take(mcap::MAGIC.len() as u64)
        .read_to_end(&mut magic)
        .map_err(|e| RuntimeError::io(path, e))?;
    if !mcap::MAGIC.starts_with(&magic) {
        return Err(RuntimeError::BagNotABag {
            path: path.to_owned(),
            reason: "does not start with the MCAP magic bytes".into(),
        });
    }
    if magic.len() < mcap::MAGIC.len() {
        contents.warning = Some(truncated(
            magic.len() as u64,
            "the file ends inside the MCAP magic bytes".into(),
        ));
        return Ok(contents);
    }

    let mut position = mcap::MAGIC.len() as u64;
    let mut body = Vec::new();
    // The loose-message block being extended: (offset, length, first log time).
    let mut loose: Option<(u64, u64, u64)> = None;
    loop {
        let mut prefix = Vec::with_capacity(RECORD_PREFIX_LEN as usize);
        (&mut reader)
            .take(RECORD_PREFIX_LEN)
            .read_to_end(&mut prefix)
            .map_err(|e| RuntimeError::io(path, e))?;
        if prefix.len() < RECORD_PREFIX_LEN as usize {
            let reason = if prefix.is_empty() {
                "the file ends after a complete record, without its summary and footer"
            } else {
                "the file ends inside a record header"
            };
            contents.warning = Some(truncated(position, reason.into()));
            break;
        }
        let opcode = prefix[0];
        let mut length_bytes = [0u8; 8];
        length_bytes.copy_from_slice(&prefix[1..]);
        let length = u64::from_le_bytes(length_bytes);
        let record_end = position
            .checked_add(RECORD_PREFIX_LEN)
            .and_then(|p| p.checked_add(length));
        if record_end.is_none_or(|end| end > file_size) {
            contents.warning = Some(truncated(
                position,
                format!(
                    "record (opcode {opcode:#04x}) of {length} bytes runs past the end of the file"
                ),
            ));
            break;
        }
        let record_len = RECORD_PREFIX_LEN + length;
        if matches!(opcode, op::DATA_END | op::FOOTER) {
            if !has_summary {
                contents.warning = Some(truncated(
                    position + record_len,
                    "the summary section after the data is cut short or damaged \
                     (every message is intact)"
                        .into(),
                ));
            }
            break;
        }
        if !matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE | op::CHUNK) {
            reader
                .seek_relative(length as i64)
                .map_err(|e| RuntimeError::io(path, e))?;
            position += record_len;
            continue;
        }
        body.clear();
        (&mut reader)
            .take(length)
            .read_to_end(&mut body)
            .map_err(|e| RuntimeError::io(path, e))?;
        let record = match mcap::read::parse_record(opcode, &body) {
            Ok(record) => record,
            Err(e) => {
                contents.warning = Some(truncated(position, format!("damaged record: {e}")));
                break;
            }
        };
        match record {
            Record::Message { header, .. } => {
                *contents.counts.entry(header.channel_id).or_insert(0) += 1;
                contents.note_time(header.log_time);
                loose = match loose {
                    Some((offset, len, start))
                        if offset + len == position && len < LOOSE_BLOCK_BYTES =>
                    {
                        Some((offset, len + record_len, start.min(header.log_time)))
                    }
                    other => {
                        if let Some(block) = other {
                            contents.blocks.push(block);
                        }
                        Some((position, record_len, header.log_time))
                    }
                };
            }
            Record::Chunk { header, data } => {
                let compression = compression_name(&header.compression);
                let mut chunk_counts: BTreeMap<u16, u64> = BTreeMap::new();
                let mut chunk_range: Option<(u64, u64)> = None;
                let mut records = Vec::new();
                let mut damaged = None;
                match chunk_records(header, &data) {
                    Ok(chunk) => {
                        for item in chunk {
                            match item {
                                Record::Message { header, .. } => {
                                    *chunk_counts.entry(header.channel_id).or_insert(0) += 1;
                                    let t = header.log_time;
                                    chunk_range = Some(
                                        chunk_range.map_or((t, t), |(s, e)| (s.min(t), e.max(t))),
                                    );
                                }
                                other => records.push(other),
                            }
                        }
                    }
                    Err(e) => damaged = Some(e),
                }
                if let Some(e) = damaged {
                    contents.warning =
                        Some(truncated(position, format!("chunk cannot be decoded: {e}")));
                    break;
                }
                for record in records {
                    contents.add_record(record);
                }
                for (channel, count) in chunk_counts {
                    *contents.counts.entry(channel).or_insert(0) += count;
                }
                if let Some((start, end)) = chunk_range {
                    contents.note_time(start);
                    contents.note_time(end);
                    contents.blocks.push((position, record_len, start));
                }
                contents.compression.insert(compression);
            }
            other => contents.add_record(other.into_owned()),
        }
        position += record_len;
    }
    if let Some(block) = loose {
        contents.blocks.push(block);
    }
    Ok(contents)
}

fn open_mcap_file(path: &Path) -> Result<(FileContents, u64), RuntimeError> {
    let file_size = std::fs::metadata(path)
        .map_err(|e| RuntimeError::io(path, e))?
        .len();
    let summary = read_summary(path, file_size)?;
    if let Some(contents) = summary.as_ref().and_then(contents_from_summary) {
        return Ok((contents, file_size));
    }
    Ok((scan_file(path, file_size, summary.is_some())?, file_size))
}

/// The `_N` split index rosbag2 appends to its file names, for ordering files.
fn split_index(path: &Path) -> (u64, String) {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let index = stem
        .rsplit_once('_')
        .and_then(|(_, n)| n.parse::<u64>().ok())
        .unwrap_or(0);
    (index, stem)
}

/// A rosbag2 MCAP bag opened for reading. Opening reads only indexes (or, for a file
/// without a usable summary, scans it once); messages are read later, chunk by chunk.
#[derive(Debug)]
pub struct BagReader {
    path: PathBuf,
    files: Vec<BagFileSummary>,
    /// Per file: MCAP channel id -> topic index.
    channel_topics: Vec<HashMap<u16, usize>>,
    topics: Vec<TopicInfo>,
    topic_names: Vec<Arc<str>>,
    blocks: Vec<Block>,
    time_range_ns: Option<(u64, u64)>,
    warnings: Vec<BagWarning>,
}

impl BagReader {
    /// Opens a rosbag2 directory (with or without `metadata.yaml`) or one `.mcap` file.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, RuntimeError> {
        let path = path.as_ref().to_owned();
        let mut warnings = Vec::new();
        let file_paths: Vec<PathBuf> = if path.is_dir() {
            let metadata_path = path.join(METADATA_FILE_NAME);
            if metadata_path.is_file() {
                let info = read_metadata_yaml(&metadata_path)?;
                let mut listed = Vec::new();
                for relative in &info.relative_file_paths {
                    // rosbag2 and rosbags resolve listed files by name inside the bag.
                    let name = Path::new(relative).file_name().ok_or_else(|| {
                        RuntimeError::BagMetadata {
                            path: metadata_path.clone(),
                            reason: format!(
                                "relative_file_paths entry {relative:?} has no file name"
                            ),
                        }
                    })?;
                    let file = path.join(name);
                    if !file.is_file() {
                        return Err(RuntimeError::BagFileMissing {
                            bag: path.clone(),
                            file,
                        });
                    }
                    listed.push(file);
                }
                listed
            } else {
                let entries = std::fs::read_dir(&path).map_err(|e| RuntimeError::io(&path, e))?;
                let mut found = Vec::new();
                for entry in entries {
                    let entry = entry.map_err(|e| RuntimeError::io(&path, e))?;
                    let file = entry.path();
                    if file.is_file() && file.extension().is_some_and(|e| e == "mcap") {
                        found.push(file);
                    }
                }
                if found.is_empty() {
                    return Err(RuntimeError::BagNotABag {
                        path,
                        reason: format!(
                            "a directory with neither {METADATA_FILE_NAME} nor .mcap files"
                        ),
                    });
                }
                found.sort_by_key(|f| split_index(f));
                warnings.push(BagWarning::MissingMetadata { dir: path.clone() });
                found
            }
        } else if path.is_file() {
            if path.file_name().is_some_and(|n| n == METADATA_FILE_NAME) {
                let dir = path.parent().map(Path::to_owned).unwrap_or_default();
                return BagReader::open(dir);
            }
            vec![path.clone()]
        } else {
            return Err(RuntimeError::BagNotABag {
                path,
                reason: "no such file or directory".into(),
            });
        };

        let mut reader = BagReader {
            path,
            files: Vec::new(),
            channel_topics: Vec::new(),
            topics: Vec::new(),
            topic_names: Vec::new(),
            blocks: Vec::new(),
            time_range_ns: None,
            warnings,
        };
        let mut topic_index: HashMap<(String, String), usize> = HashMap::new();
        for (file_index, file_path) in file_paths.iter().enumerate() {
            let (contents, size_bytes) = open_mcap_file(file_path)?;
            let mut channel_topics = HashMap::new();
            let mut file_messages = 0;
            for (&channel_id, channel) in &contents.channels {
                let schema = contents.schemas.get(&channel.schema_id);
                let type_name = schema.map(|s| s.name.clone()).unwrap_or_default();
                let key = (channel.topic.clone(), type_name.clone());
                let index = *topic_index.entry(key).or_insert_with(|| {
                    reader.topics.push(TopicInfo {
                        name: channel.topic.clone(),
                        type_name,
                        schema_encoding: schema.map(|s| s.encoding.clone()).unwrap_or_default(),
                        schema_text: schema.map(|s| s.text.clone()).unwrap_or_default(),
                        message_encoding: channel.message_encoding.clone(),
                        qos: TopicQos::from_offered_qos_profiles_yaml(
                            &channel.offered_qos_profiles_yaml,
                        ),
                        offered_qos_profiles_yaml: channel.offered_qos_profiles_yaml.clone(),
                        message_count: 0,
                    });
                    reader.topic_names.push(Arc::from(channel.topic.as_str()));
                    reader.topics.len() - 1
                });
                // Counts may come from a damaged summary: they must not overflow
                // (fuzz/mcap_bag).
                let count = contents.counts.get(&channel_id).copied().unwrap_or(0);
                let topic = &mut reader.topics[index];
                topic.message_count = topic.message_count.saturating_add(count);
                file_messages = u64::saturating_add(file_messages, count);
                channel_topics.insert(channel_id, index);
            }
            if let Some((start, end)) = contents.time_range_ns {
                reader.time_range_ns = Some(match reader.time_range_ns {
                    None => (start, end),
                    Some((s, e)) => (s.min(start), e.max(end)),
                });
            }
            for &(offset, length, start_ns) in &contents.blocks {
                reader.blocks.push(Block {
                    file: file_index,
                    offset,
                    length,
                    start_ns,
                });
            }
            reader.files.push(BagFileSummary {
                path: file_path.clone(),
                size_bytes,
                message_count: file_messages,
                compression: contents.compression.iter().cloned().collect(),
                indexed: contents.indexed,
            });
            reader.channel_topics.push(channel_topics);
            if let Some(warning) = contents.warning {
                reader.warnings.push(warning);
            }
        }
        Ok(reader)
    }

    /// The path the bag was opened from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The topics, in the order their channels first appear (file, then channel id).
    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    /// The topic called `name`, if any.
    pub fn topic(&self, name: &str) -> Option<(usize, &TopicInfo)> {
        self.topics.iter().enumerate().find(|(_, t)| t.name == name)
    }

    /// Readable messages in the whole bag.
    pub fn message_count(&self) -> u64 {
        self.topics
            .iter()
            .fold(0u64, |sum, t| sum.saturating_add(t.message_count))
    }

    /// Log time of the first message (ns), `None` for an empty bag.
    pub fn start_time_ns(&self) -> Option<u64> {
        self.time_range_ns.map(|(s, _)| s)
    }

    /// Log time of the last message (ns), `None` for an empty bag.
    pub fn end_time_ns(&self) -> Option<u64> {
        self.time_range_ns.map(|(_, e)| e)
    }

    /// What was wrong with the bag but still left messages to read.
    pub fn warnings(&self) -> &[BagWarning] {
        &self.warnings
    }

    /// The storage files, in read order.
    pub fn files(&self) -> &[BagFileSummary] {
        &self.files
    }

    /// Everything `beeline bag info` shows.
    pub fn summary(&self) -> BagSummary {
        BagSummary {
            path: self.path.clone(),
            topics: self
                .topics
                .iter()
                .map(|t| TopicSummary {
                    name: t.name.clone(),
                    type_name: t.type_name.clone(),
                    message_count: t.message_count,
                    qos: t.qos,
                })
                .collect(),
            message_count: self.message_count(),
            start_time_ns: self.start_time_ns(),
            end_time_ns: self.end_time_ns(),
            files: self.files.clone(),
            warnings: self.warnings.clone(),
        }
    }

    /// Streams every message in (log time, file order) order. At most the chunks whose
    /// time ranges overlap are held in memory at once.
    pub fn messages(&self) -> BagMessages<'_> {
        let mut order: Vec<usize> = (0..self.blocks.len()).collect();
        order.sort_by_key(|&i| {
            let b = &self.blocks[i];
            (b.start_ns, b.file, b.offset)
        });
        BagMessages {
            reader: self,
            order,
            next_block: 0,
            pending: BinaryHeap::new(),
            files: (0..self.files.len()).map(|_| None).collect(),
            buffer: Vec::new(),
            failed: false,
        }
    }
}

/// A message waiting in [`BagMessages`], ordered by log time then position in the bag.
#[derive(Debug)]
struct Pending {
    key: (u64, usize, u64, u64),
    message: BagMessage,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    // Reversed: BinaryHeap is a max-heap and we pop the earliest.
    fn cmp(&self, other: &Self) -> Ordering {
        other.key.cmp(&self.key)
    }
}

/// The iterator of [`BagReader::messages`].
#[derive(Debug)]
pub struct BagMessages<'a> {
    reader: &'a BagReader,
    /// Block indices sorted by (first log time, file, offset).
    order: Vec<usize>,
    next_block: usize,
    pending: BinaryHeap<Pending>,
    files: Vec<Option<File>>,
    buffer: Vec<u8>,
    failed: bool,
}

impl BagMessages<'_> {
    fn load_block(&mut self, block_index: usize) -> Result<(), RuntimeError> {
        let block = &self.reader.blocks[block_index];
        let path = &self.reader.files[block.file].path;
        let file = match &mut self.files[block.file] {
            Some(file) => file,
            slot => slot.insert(File::open(path).map_err(|e| RuntimeError::io(path, e))?),
        };
        file.seek(SeekFrom::Start(block.offset))
            .map_err(|e| RuntimeError::io(path, e))?;
        self.buffer.clear();
        file.take(block.length)
            .read_to_end(&mut self.buffer)
            .map_err(|e| RuntimeError::io(path, e))?;
        if (self.buffer.len() as u64) < block.length {
            return Err(mcap_error(
                path,
                block.offset,
                mcap::McapError::UnexpectedEof,
            ));
        }
        let channels = &self.reader.channel_topics[block.file];
        let mut sequence_in_block = 0u64;
        let mut at = 0usize;
        let buffer = &self.buffer;
        let mut push = |header: mcap::records::MessageHeader,
                        data: &[u8],
                        record_offset: u64|
         -> Result<(), RuntimeError> {
            let Some(&topic) = channels.get(&header.channel_id) else {
                return Err(RuntimeError::BagUnknownChannel {
                    path: path.clone(),
                    offset: record_offset,
                    channel_id: header.channel_id,
                });
            };
            self.pending.push(Pending {
                key: (header.log_time, block.file, block.offset, sequence_in_block),
                message: BagMessage {
                    topic,
                    topic_name: self.reader.topic_names[topic].clone(),
                    log_time_ns: header.log_time,
                    publish_time_ns: header.publish_time,
                    sequence: header.sequence,
                    data: data.to_vec(),
                },
            });
            sequence_in_block += 1;
            Ok(())
        };
        while at + RECORD_PREFIX_LEN as usize <= buffer.len() {
            let record_offset = block.offset + at as u64;
            let opcode = buffer[at];
            let mut length_bytes = [0u8; 8];
            length_bytes.copy_from_slice(&buffer[at + 1..at + RECORD_PREFIX_LEN as usize]);
            let length = u64::from_le_bytes(length_bytes);
            let body_start = at + RECORD_PREFIX_LEN as usize;
            let body_end = usize::try_from(length)
                .ok()
                .and_then(|l| body_start.checked_add(l))
                .filter(|&end| end <= buffer.len())
                .ok_or_else(|| mcap_error(path, record_offset, mcap::McapError::UnexpectedEof))?;
            let body = &buffer[body_start..body_end];
            match opcode {
                op::MESSAGE | op::CHUNK => {
                    match mcap::read::parse_record(opcode, body)
                        .map_err(|e| mcap_error(path, record_offset, e))?
                    {
                        Record::Message { header, data } => push(header, &data, record_offset)?,
                        Record::Chunk { header, data } => {
                            let chunk = chunk_records(header, &data)
                                .map_err(|e| mcap_error(path, record_offset, e))?;
                            for item in chunk {
                                if let Record::Message { header, data } = item {
                                    push(header, &data, record_offset)?;
                                }
                            }
                        }
                        _ => {}
                    }
                }
                _ => {}
            }
            at = body_end;
        }
        Ok(())
    }
}

impl Iterator for BagMessages<'_> {
    type Item = Result<BagMessage, RuntimeError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        loop {
            let earliest_pending = self.pending.peek().map(|p| p.key.0);
            if let Some(&block_index) = self.order.get(self.next_block) {
                let block_start = self.reader.blocks[block_index].start_ns;
                if earliest_pending.is_none_or(|t| block_start <= t) {
                    self.next_block += 1;
                    if let Err(e) = self.load_block(block_index) {
                        self.failed = true;
                        return Some(Err(e));
                    }
                    continue;
                }
            }
            return self.pending.pop().map(|p| Ok(p.message));
        }
    }
}
