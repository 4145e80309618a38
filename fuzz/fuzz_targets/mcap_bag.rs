//! MCAP bag reader: any bytes, written to a file on tmpfs (the reader works on files),
//! give a bag or an error, never a panic. Every message of an opened bag is read: its
//! topic index is in range, and the reader yields no more messages than it counted.
#![no_main]

use beeline_runtime::bag::BagReader;
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;
use std::sync::OnceLock;

/// One scratch file per fuzzing process (libFuzzer runs inputs one at a time).
fn scratch() -> &'static PathBuf {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let dir = if std::path::Path::new("/dev/shm").is_dir() {
            PathBuf::from("/dev/shm")
        } else {
            std::env::temp_dir()
        };
        dir.join(format!("beeline-fuzz-mcap-{}.mcap", std::process::id()))
    })
}

fuzz_target!(|data: &[u8]| {
    let path = scratch();
    if std::fs::write(path, data).is_err() {
        return;
    }
    let Ok(reader) = BagReader::open(path) else {
        return;
    };
    let topics = reader.topics().len();
    let counted = reader.message_count();
    let mut read = 0u64;
    for message in reader.messages() {
        let Ok(message) = message else {
            break;
        };
        assert!(message.topic < topics, "topic {} of {topics}", message.topic);
        read += 1;
    }
    assert!(read <= counted, "read {read} messages, the index counted {counted}");
    let _ = reader.summary();
});
