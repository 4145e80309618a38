//! rosbag2 MCAP bags: [`BagWriter`] and [`BagReader`].
//!
//! # The format we write
//! A bag is a rosbag2 directory `<dir>/` holding `metadata.yaml` and one MCAP file
//! `<dir>/<dirname>_0.mcap` (rosbag2's naming). The MCAP file has profile `ros2`; every
//! topic is a schema (name `pkg/msg/Name`, encoding `ros2msg`, data the `.msg` text with
//! its dependencies after a line of 80 `=` and `MSG: pkg/Name`, as ROS 2 records it) and a
//! channel (message encoding `cdr`). Messages are CDR bytes including their 4-byte
//! encapsulation header; log time = publish time = the message's header stamp in ns, and
//! the sequence number counts the messages of each channel from 0.
//!
//! What readers need, and how we meet it:
//! - **rosbags** opens a directory through `metadata.yaml` and matches each MCAP channel
//!   to a metadata topic by name, type, serialization format *and* offered QoS: a channel
//!   whose `offered_qos_profiles` metadata parses to other values than the topic's entry in
//!   `metadata.yaml` is silently skipped (0 messages). We write the same text in both
//!   places: the channel metadata holds the profile list as rosbag2 jazzy
//!   (`yaml-cpp`'s `Dump`, metadata version 9, policies by name) writes it, and
//!   `metadata.yaml` holds exactly those lines, indented under `offered_qos_profiles:`.
//!   `topic_type_hash` / `type_description_hash` are written (empty unless the caller
//!   knows the RIHS01 hash: both tools skip the check for an empty hash).
//! - **rosbag2** (jazzy, `ros2 bag info/play`) needs metadata version 9 with
//!   `storage_identifier: mcap`, `relative_file_paths`, `files`, `custom_data`,
//!   `ros_distro`; chunk compression is storage-internal, so `compression_format` and
//!   `compression_mode` stay empty (as with rosbag2's own `zstd_small` preset).
//! - **Seeking readers** (Foxglove, rosbag2, our reader) use the summary section: chunk
//!   indexes, message indexes, statistics and summary offsets are all written.
//!
//! QoS is one of two kinds ([`TopicQos`]): reliable/volatile/keep-last-10 for data and
//! reliable/transient-local/keep-last-1 for latched topics (`/tf_static`, camera_info).
//!
//! # Chunking and determinism
//! Messages go into zstd-compressed chunks of [`BagWriterOptions::chunk_size_bytes`]
//! (default 4 MiB uncompressed, zstd level 3). Nothing reads a clock: `metadata.yaml`'s
//! `starting_time` and `duration` come from the message stamps, the MCAP header's library
//! string has no version in it, and zstd runs single-threaded (multithreaded zstd frames
//! differ), so the same sequence of writes gives byte-identical files — the replay
//! executor relies on this. [`BagWriter::finish`] writes the summary and then
//! `metadata.yaml`. A writer dropped without `finish` still closes the MCAP file (the
//! `mcap` crate writes its summary on drop) but leaves no `metadata.yaml`; a process
//! killed mid-write leaves the chunks already written.
//!
//! # Reading and truncation
//! [`BagReader::open`] accepts a bag directory (files from `metadata.yaml`; without it,
//! the `.mcap` files present, ordered by their `_N` suffix, with a
//! [`BagWarning::MissingMetadata`]), a single `.mcap` file, or a `metadata.yaml` path.
//! Files from rosbag2 (schemas and channels in chunks) and rosbags (one file named after
//! the directory) read the same way. A file with a summary is opened from its indexes
//! only. A file without one (its writer was killed, or it has messages outside chunks) is
//! scanned once, record by record, to find its schemas, channels and chunks; the scan
//! stops at the first record the file cuts short or that does not decode, and reports
//! [`BagWarning::Truncated`] with the byte offset: every message of the complete chunks
//! before it stays readable.
//!
//! [`BagReader::messages`] yields messages in (log time, file, position) order. It loads
//! chunks in order of their first log time and holds only those whose time ranges
//! overlap the next message to yield: one chunk (≤ chunk size) at a time for a bag
//! written in time order, so memory does not grow with the bag.

mod metadata;
mod qos;
mod reader;
mod summary;
mod writer;

pub use metadata::{parse_metadata_yaml, BagFileInformation, METADATA_FILE_NAME, METADATA_VERSION};
pub use qos::TopicQos;
pub use reader::{BagMessage, BagMessages, BagReader, BagWarning, TopicInfo};
pub use summary::{BagFileSummary, BagSummary, TopicSummary};
pub use writer::{
    BagWriter, BagWriterOptions, TopicHandle, TopicSpec, CDR_MESSAGE_ENCODING,
    ROS2MSG_SCHEMA_ENCODING, ROS2_PROFILE,
};
