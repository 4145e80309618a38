//! rosbag2 metadata.yaml: any text gives the file information or an error, never a panic;
//! accepted metadata is an MCAP bag without rosbag2-level compression.
#![no_main]

use beeline_runtime::bag::parse_metadata_yaml;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(info) = parse_metadata_yaml(text, Path::new("metadata.yaml")) {
        assert_eq!(info.storage_identifier, "mcap");
        let mode = info.compression_mode.unwrap_or_default();
        assert!(mode.is_empty() || mode.eq_ignore_ascii_case("none"), "{mode}");
    }
});
