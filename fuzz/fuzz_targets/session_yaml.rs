//! session.yaml (the parser of `beeline run`, included from the CLI crate, which has no
//! library): any text gives a session or an error, never a panic. Paths are resolved
//! against /session; those whose text holds "missing" do not exist.
#![no_main]

#[path = "../../nodes/beeline/src/session.rs"]
#[allow(dead_code)] // `load` and the types' other fields are for the CLI
mod session;

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let exists = |p: &Path| !p.to_string_lossy().contains("missing");
    if let Ok(s) = session::Session::parse(text, Path::new("/session/session.yaml"), &exists) {
        for path in [&s.left_camera_info, &s.right_camera_info, &s.colmap, &s.images] {
            assert!(exists(path), "{} was accepted but does not exist", path.display());
        }
    }
});
