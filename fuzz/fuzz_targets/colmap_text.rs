//! COLMAP text model: the input is cut at its first two NUL bytes into cameras.txt,
//! images.txt and points3D.txt. Any text gives a model or an error, never a panic; a
//! parsed model written back with `to_text` parses to the same model.
#![no_main]

use beeline_colmap::{parse_text, to_text, FileSet, Named};
use libfuzzer_sys::fuzz_target;

fn files(text: &str) -> (&str, &str, &str) {
    let mut parts = text.splitn(3, '\0');
    let cameras = parts.next().unwrap_or("");
    let images = parts.next().unwrap_or("");
    let points = parts.next().unwrap_or("");
    (cameras, images, points)
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let (cameras, images, points) = files(text);
    let set = FileSet {
        cameras: Named { name: "cameras.txt", content: cameras },
        images: Named { name: "images.txt", content: images },
        points3d: Named { name: "points3D.txt", content: points },
    };
    let Ok(model) = parse_text(set) else {
        return;
    };
    // to_text may refuse what it cannot write (an image name with spaces); what it
    // writes must read back unchanged.
    if let Ok(written) = to_text(&model) {
        let again = parse_text(FileSet {
            cameras: Named { name: "cameras.txt", content: written.cameras.as_str() },
            images: Named { name: "images.txt", content: written.images.as_str() },
            points3d: Named { name: "points3D.txt", content: written.points3d.as_str() },
        })
        .unwrap_or_else(|e| panic!("written model does not parse: {e}"));
        assert_eq!(again, model);
    }
});
