//! `session.yaml`: what a user has on disk for one session (DESIGN.md §2.6). Paths are
//! relative to the file.

use anyhow::{bail, Context};
use beeline_calib::{CameraCalibration, StereoRig};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A recording: the two cameras' RAW files, or a bag with /left/events and /right/events.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Recording {
    /// Prophesee RAW files, one per camera.
    Raw { left: PathBuf, right: PathBuf },
    /// A rosbag2 bag of event_camera_msgs/EventPacket.
    Bag(PathBuf),
}

/// A session, with every path resolved against the directory of session.yaml and
/// checked to exist.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Session {
    /// The session file itself.
    pub file: PathBuf,
    /// The marker calibration recording.
    pub calibration: Recording,
    /// The insect recording.
    pub measurement: Recording,
    /// camera_info YAML of the left camera.
    pub left_camera_info: PathBuf,
    /// camera_info YAML of the right camera.
    pub right_camera_info: PathBuf,
    /// The COLMAP model directory (text or binary).
    pub colmap: PathBuf,
    /// The SfM images directory.
    pub images: PathBuf,
    /// The manual flower annotation, if any.
    pub flowers: Option<PathBuf>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RecordingYaml {
    left: Option<String>,
    right: Option<String>,
    bag: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PairYaml {
    left: String,
    right: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SfmYaml {
    colmap: String,
    images: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SessionYaml {
    calibration: RecordingYaml,
    measurement: RecordingYaml,
    camera_info: PairYaml,
    sfm: SfmYaml,
    flowers: Option<String>,
}

impl Session {
    /// Reads and checks `session.yaml`.
    pub fn load(file: &Path) -> anyhow::Result<Session> {
        let text = std::fs::read_to_string(file)
            .with_context(|| format!("cannot read session file {}", file.display()))?;
        let session = Session::parse(&text, file, &|p: &Path| p.exists())?;
        session.check_stereo_pair()?;
        Ok(session)
    }

    /// Reads both camera_info files and checks that they are the two halves of one
    /// rectified stereo pair, so that a wrong pair (a zero baseline, the left file given
    /// twice) stops the run at its start instead of leaving every output empty.
    pub fn check_stereo_pair(&self) -> anyhow::Result<()> {
        let read = |field: &str, path: &Path| -> anyhow::Result<CameraCalibration> {
            let name = path.display().to_string();
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("{}: {field}: cannot read {name}", self.file.display()))?;
            CameraCalibration::from_yaml(&text, &name)
                .with_context(|| format!("{}: {field}", self.file.display()))
        };
        let left = read("camera_info.left", &self.left_camera_info)?;
        let right = read("camera_info.right", &self.right_camera_info)?;
        StereoRig::new(left, right).with_context(|| {
            format!(
                "{}: camera_info: {} and {} are not the left and right halves of one rectified stereo pair",
                self.file.display(),
                self.left_camera_info.display(),
                self.right_camera_info.display()
            )
        })?;
        Ok(())
    }

    /// Parses the text of the session file `file` and resolves its paths against the
    /// file's directory; `exists` says whether a resolved path is there (the file
    /// system for [`Session::load`], anything for tests and the fuzz target).
    pub fn parse(
        text: &str,
        file: &Path,
        exists: &dyn Fn(&Path) -> bool,
    ) -> anyhow::Result<Session> {
        let yaml: SessionYaml = serde_yaml::from_str(text).with_context(|| {
            format!(
                "{}: not a beeline session (expected calibration, measurement, camera_info, sfm and optional flowers; see DESIGN.md §2.6)",
                file.display()
            )
        })?;
        let base = file.parent().unwrap_or(Path::new("."));
        let path = |field: &str, relative: &str| -> anyhow::Result<PathBuf> {
            let resolved = base.join(relative);
            if !exists(&resolved) {
                bail!(
                    "{}: {field}: {} does not exist (paths are relative to the session file)",
                    file.display(),
                    resolved.display()
                );
            }
            Ok(resolved)
        };
        let recording = |field: &str, r: &RecordingYaml| -> anyhow::Result<Recording> {
            match (&r.left, &r.right, &r.bag) {
                (Some(left), Some(right), None) => Ok(Recording::Raw {
                    left: path(&format!("{field}.left"), left)?,
                    right: path(&format!("{field}.right"), right)?,
                }),
                (None, None, Some(bag)) => Ok(Recording::Bag(path(&format!("{field}.bag"), bag)?)),
                _ => bail!(
                    "{}: {field} needs either left and right (RAW files) or bag (a rosbag2 directory), not both or neither",
                    file.display()
                ),
            }
        };
        Ok(Session {
            file: file.to_path_buf(),
            calibration: recording("calibration", &yaml.calibration)?,
            measurement: recording("measurement", &yaml.measurement)?,
            left_camera_info: path("camera_info.left", &yaml.camera_info.left)?,
            right_camera_info: path("camera_info.right", &yaml.camera_info.right)?,
            colmap: path("sfm.colmap", &yaml.sfm.colmap)?,
            images: path("sfm.images", &yaml.sfm.images)?,
            flowers: yaml
                .flowers
                .as_deref()
                .map(|f| path("flowers", f))
                .transpose()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(dir: &Path, relative: &str) {
        let path = dir.join(relative);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, b"").unwrap();
    }

    const GOOD: &str = "calibration: {left: calib/left.raw, right: calib/right.raw}
measurement: {bag: meas_bag}
camera_info: {left: left.yaml, right: right.yaml}
sfm: {colmap: sfm/sparse, images: sfm/images}
flowers: flowers.yaml
";

    #[test]
    fn resolves_paths_against_the_session_file() {
        let dir = tempfile::tempdir().unwrap();
        for f in [
            "calib/left.raw",
            "calib/right.raw",
            "left.yaml",
            "right.yaml",
            "flowers.yaml",
        ] {
            touch(dir.path(), f);
        }
        for d in ["meas_bag", "sfm/sparse", "sfm/images"] {
            std::fs::create_dir_all(dir.path().join(d)).unwrap();
        }
        let file = dir.path().join("session.yaml");
        std::fs::write(&file, GOOD).unwrap();
        // The files are empty: resolution only (load would also read the camera_info).
        let session = Session::parse(GOOD, &file, &|p: &Path| p.exists()).unwrap();
        assert_eq!(
            session.calibration,
            Recording::Raw {
                left: dir.path().join("calib/left.raw"),
                right: dir.path().join("calib/right.raw")
            }
        );
        assert_eq!(
            session.measurement,
            Recording::Bag(dir.path().join("meas_bag"))
        );
        assert_eq!(session.flowers, Some(dir.path().join("flowers.yaml")));
    }

    #[test]
    fn errors_name_the_field_and_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("session.yaml");
        std::fs::write(&file, GOOD).unwrap();
        let error = format!("{:#}", Session::load(&file).unwrap_err());
        assert!(
            error.contains("calibration.left") && error.contains("calib/left.raw"),
            "{error}"
        );

        std::fs::write(
            &file,
            GOOD.replace("measurement: {bag: meas_bag}", "measurement: {}"),
        )
        .unwrap();
        for f in ["calib/left.raw", "calib/right.raw"] {
            touch(dir.path(), f);
        }
        let error = format!("{:#}", Session::load(&file).unwrap_err());
        assert!(error.contains("measurement needs either"), "{error}");

        std::fs::write(&file, format!("{GOOD}colour: red\n")).unwrap();
        let error = format!("{:#}", Session::load(&file).unwrap_err());
        assert!(error.contains("colour"), "{error}");
    }
}
