//! MCAP bag reader: any bytes, written to a file on tmpfs (the reader works on files),
//! give a bag or an error, never a panic. Every message of an opened bag is read and its
//! topic index is in range. (The reader's message counts come from the file's summary
//! when it has one, which a damaged file may state wrongly: they are not checked.)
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
    for message in reader.messages() {
        let Ok(message) = message else {
            break;
        };
        assert!(message.topic < topics, "topic {} of {topics}", message.topic);
    }
    let _ = reader.summary();
});
