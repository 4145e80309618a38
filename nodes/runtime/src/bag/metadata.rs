//! rosbag2's `metadata.yaml`: written by hand (so that the bytes are ours and stable,
//! and the QoS lines are the channel metadata text verbatim), read with serde.

use std::path::Path;

use serde::Deserialize;

use crate::RuntimeError;

/// rosbag2 metadata version written: 9 is jazzy's (QoS policies as names).
pub const METADATA_VERSION: u32 = 9;
/// The name of the metadata file in a bag directory.
pub const METADATA_FILE_NAME: &str = "metadata.yaml";

/// One topic line of `topics_with_message_count`.
#[derive(Debug, Clone)]
pub struct MetadataTopic<'a> {
    pub name: &'a str,
    pub type_name: &'a str,
    pub offered_qos_profiles_yaml: &'a str,
    pub type_description_hash: &'a str,
    pub message_count: u64,
}

/// One storage file of the bag.
#[derive(Debug, Clone)]
pub struct MetadataFile<'a> {
    pub relative_path: &'a str,
    pub starting_time_ns: u64,
    pub duration_ns: u64,
    pub message_count: u64,
}

/// Renders a scalar as YAML: plain when that is unambiguous, double-quoted otherwise.
fn yaml_scalar(text: &str) -> String {
    let plain = !text.is_empty()
        && text
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '/' | '_' | '.' | '-'))
        && !text.starts_with('-')
        && !matches!(
            text,
            "true" | "false" | "null" | "yes" | "no" | "on" | "off" | "~"
        )
        && text.parse::<f64>().is_err();
    if plain {
        return text.to_owned();
    }
    let mut quoted = String::with_capacity(text.len() + 2);
    quoted.push('"');
    for c in text.chars() {
        match c {
            '"' => quoted.push_str("\\\""),
            '\\' => quoted.push_str("\\\\"),
            '\n' => quoted.push_str("\\n"),
            '\t' => quoted.push_str("\\t"),
            c if c.is_control() => quoted.push_str(&format!("\\u{:04x}", c as u32)),
            c => quoted.push(c),
        }
    }
    quoted.push('"');
    quoted
}

/// The whole `metadata.yaml` text, in the layout rosbag2 (jazzy) writes.
pub fn render_metadata_yaml(
    topics: &[MetadataTopic<'_>],
    files: &[MetadataFile<'_>],
    starting_time_ns: u64,
    duration_ns: u64,
) -> String {
    let message_count: u64 = topics.iter().map(|t| t.message_count).sum();
    let mut y = String::new();
    y.push_str("rosbag2_bagfile_information:\n");
    y.push_str(&format!("  version: {METADATA_VERSION}\n"));
    y.push_str("  storage_identifier: mcap\n");
    y.push_str(&format!("  duration:\n    nanoseconds: {duration_ns}\n"));
    y.push_str(&format!(
        "  starting_time:\n    nanoseconds_since_epoch: {starting_time_ns}\n"
    ));
    y.push_str(&format!("  message_count: {message_count}\n"));
    y.push_str("  topics_with_message_count:\n");
    for topic in topics {
        y.push_str("    - topic_metadata:\n");
        y.push_str(&format!("        name: {}\n", yaml_scalar(topic.name)));
        y.push_str(&format!("        type: {}\n", yaml_scalar(topic.type_name)));
        y.push_str("        serialization_format: cdr\n");
        if topic.offered_qos_profiles_yaml.is_empty() {
            y.push_str("        offered_qos_profiles: []\n");
        } else {
            y.push_str("        offered_qos_profiles:\n");
            for line in topic.offered_qos_profiles_yaml.lines() {
                y.push_str("          ");
                y.push_str(line);
                y.push('\n');
            }
        }
        y.push_str(&format!(
            "        type_description_hash: {}\n",
            yaml_scalar(topic.type_description_hash)
        ));
        y.push_str(&format!("      message_count: {}\n", topic.message_count));
    }
    y.push_str("  compression_format: \"\"\n");
    y.push_str("  compression_mode: \"\"\n");
    y.push_str("  relative_file_paths:\n");
    for file in files {
        y.push_str(&format!("    - {}\n", yaml_scalar(file.relative_path)));
    }
    y.push_str("  files:\n");
    for file in files {
        y.push_str(&format!(
            "    - path: {}\n",
            yaml_scalar(file.relative_path)
        ));
        y.push_str(&format!(
            "      starting_time:\n        nanoseconds_since_epoch: {}\n",
            file.starting_time_ns
        ));
        y.push_str(&format!(
            "      duration:\n        nanoseconds: {}\n",
            file.duration_ns
        ));
        y.push_str(&format!("      message_count: {}\n", file.message_count));
    }
    y.push_str("  custom_data: {}\n");
    y.push_str("  ros_distro: jazzy\n");
    y
}

/// The parts of `metadata.yaml` the reader needs.
#[derive(Debug, Clone, Deserialize)]
pub struct BagMetadataFile {
    pub rosbag2_bagfile_information: BagFileInformation,
}

/// `rosbag2_bagfile_information`.
#[derive(Debug, Clone, Deserialize)]
pub struct BagFileInformation {
    pub storage_identifier: String,
    pub relative_file_paths: Vec<String>,
    #[serde(default)]
    pub compression_mode: Option<String>,
}

/// Reads and checks `path` (a `metadata.yaml`).
pub fn read_metadata_yaml(path: &Path) -> Result<BagFileInformation, RuntimeError> {
    let text = std::fs::read_to_string(path).map_err(|e| RuntimeError::io(path, e))?;
    parse_metadata_yaml(&text, path)
}

/// Parses and checks the text of a `metadata.yaml`; `path` names it in errors.
pub fn parse_metadata_yaml(text: &str, path: &Path) -> Result<BagFileInformation, RuntimeError> {
    let parsed: BagMetadataFile =
        serde_yaml::from_str(text).map_err(|e| RuntimeError::BagMetadata {
            path: path.to_owned(),
            reason: e.to_string(),
        })?;
    let info = parsed.rosbag2_bagfile_information;
    if info.storage_identifier != "mcap" {
        return Err(RuntimeError::BagMetadata {
            path: path.to_owned(),
            reason: format!(
                "storage_identifier is {:?}, only \"mcap\" bags are supported",
                info.storage_identifier
            ),
        });
    }
    if let Some(mode) = info.compression_mode.as_deref() {
        if !mode.is_empty() && !mode.eq_ignore_ascii_case("none") {
            return Err(RuntimeError::BagMetadata {
                path: path.to_owned(),
                reason: format!(
                    "compression_mode is {mode:?}; only storage-level (MCAP chunk) compression \
                     is supported, not rosbag2 file or message compression"
                ),
            });
        }
    }
    Ok(info)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalars_that_yaml_would_reinterpret_are_quoted() {
        assert_eq!(yaml_scalar("/left/events"), "/left/events");
        assert_eq!(yaml_scalar(""), "\"\"");
        assert_eq!(yaml_scalar("true"), "\"true\"");
        assert_eq!(yaml_scalar("12"), "\"12\"");
        assert_eq!(yaml_scalar("a: b"), "\"a: b\"");
    }

    #[test]
    fn rendered_metadata_parses_back() -> Result<(), serde_yaml::Error> {
        let qos = crate::bag::TopicQos::ReliableTransientLocal.offered_qos_profiles_yaml();
        let topics = [MetadataTopic {
            name: "/tf_static",
            type_name: "tf2_msgs/msg/TFMessage",
            offered_qos_profiles_yaml: &qos,
            type_description_hash: "",
            message_count: 3,
        }];
        let files = [MetadataFile {
            relative_path: "run_0.mcap",
            starting_time_ns: 5,
            duration_ns: 7,
            message_count: 3,
        }];
        let text = render_metadata_yaml(&topics, &files, 5, 7);
        let parsed: serde_yaml::Value = serde_yaml::from_str(&text)?;
        let info = &parsed["rosbag2_bagfile_information"];
        assert_eq!(info["message_count"].as_u64(), Some(3));
        let profiles =
            &info["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"];
        let from_channel: serde_yaml::Value = serde_yaml::from_str(&qos)?;
        assert_eq!(profiles, &from_channel);
        assert_eq!(info["relative_file_paths"][0].as_str(), Some("run_0.mcap"));
        Ok(())
    }
}
