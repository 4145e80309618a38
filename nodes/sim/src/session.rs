//! Writes a session directory (DESIGN.md §2.6) with its truth under `truth/`.

use crate::error::{Result, SimError};
use crate::params::SceneParams;
use crate::render::{render_recording, EventSink, Label, Recording, RenderStats, SourceClass};
use crate::rig::Camera;
use crate::scene::Scene;
use event_codec::{EventColumns, Evt3Encoder, TriggerColumns};
use nalgebra::{Matrix3, Point3};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// First bytes of a label file.
pub const LABEL_MAGIC: &[u8; 8] = b"BLLABEL2";
/// Bytes per palette entry of a label file (u8 class, u32 little-endian source id).
pub const LABEL_RECORD_BYTES: usize = 5;

/// Every label a scene's events can carry: noise, each marker, each stem, each insect.
pub fn label_palette(scene: &Scene) -> Vec<Label> {
    let mut palette = vec![Label {
        class: SourceClass::Noise,
        source_id: 0,
    }];
    palette.extend((0..scene.world.markers.len() as u32).map(|m| Label {
        class: SourceClass::Marker,
        source_id: m,
    }));
    palette.extend(scene.plants.iter().map(|p| Label {
        class: SourceClass::Plant,
        source_id: p.stem_id,
    }));
    palette.extend(scene.insects.iter().map(|i| Label {
        class: SourceClass::Insect,
        source_id: i.id,
    }));
    palette
}

/// Bytes of a label file's header for `palette`: magic, u8 index width (1 or 2 bytes),
/// u32 LE palette length, the palette entries. One index per event follows (LE).
pub fn label_header(palette: &[Label]) -> Vec<u8> {
    let mut out = LABEL_MAGIC.to_vec();
    out.push(label_index_bytes(palette.len()));
    out.extend_from_slice(&(palette.len() as u32).to_le_bytes());
    for label in palette {
        out.push(label.class as u8);
        out.extend_from_slice(&label.source_id.to_le_bytes());
    }
    out
}

fn label_index_bytes(palette_len: usize) -> u8 {
    if palette_len <= 256 {
        1
    } else {
        2
    }
}

/// Decodes a label file (`file` names it in errors): one label per event of the
/// matching `.raw`, in the same order.
pub fn read_labels(bytes: &[u8], file: &str) -> Result<Vec<Label>> {
    let bad = |offset: usize, message: String| SimError::LabelFile {
        file: file.to_string(),
        offset,
        message,
    };
    if bytes.len() < 13 || &bytes[..8] != LABEL_MAGIC {
        return Err(bad(
            0,
            format!(
                "expected magic {:?} and a 5-byte header, found {} bytes starting {:?}",
                String::from_utf8_lossy(LABEL_MAGIC),
                bytes.len(),
                String::from_utf8_lossy(&bytes[..bytes.len().min(8)])
            ),
        ));
    }
    let width = usize::from(bytes[8]);
    let count = u32::from_le_bytes([bytes[9], bytes[10], bytes[11], bytes[12]]) as usize;
    if width != 1 && width != 2 {
        return Err(bad(8, format!("index width {width}, expected 1 or 2")));
    }
    let body = 13 + count * LABEL_RECORD_BYTES;
    if bytes.len() < body || !(bytes.len() - body).is_multiple_of(width) {
        return Err(bad(
            bytes.len(),
            format!(
                "palette of {count} entries and {width}-byte indices do not fit {} bytes",
                bytes.len()
            ),
        ));
    }
    let mut palette = Vec::with_capacity(count);
    for k in 0..count {
        let r = &bytes[13 + k * LABEL_RECORD_BYTES..13 + (k + 1) * LABEL_RECORD_BYTES];
        let class = SourceClass::ALL
            .get(usize::from(r[0]))
            .copied()
            .ok_or_else(|| {
                bad(
                    13 + k * LABEL_RECORD_BYTES,
                    format!("class {}, expected 0..=3", r[0]),
                )
            })?;
        palette.push(Label {
            class,
            source_id: u32::from_le_bytes([r[1], r[2], r[3], r[4]]),
        });
    }
    bytes[body..]
        .chunks_exact(width)
        .enumerate()
        .map(|(i, chunk)| {
            let index = if width == 1 {
                usize::from(chunk[0])
            } else {
                usize::from(u16::from_le_bytes([chunk[0], chunk[1]]))
            };
            palette.get(index).copied().ok_or_else(|| {
                bad(
                    body + i * width,
                    format!("index {index} beyond the palette of {count}"),
                )
            })
        })
        .collect()
}

/// What was written.
#[derive(Debug, Clone, Serialize)]
pub struct SessionSummary {
    /// Seed of the session.
    pub seed: u64,
    /// Per recording and camera (`calib/left`, …): events per class (noise, marker, plant, insect).
    pub recordings: Vec<RecordingSummary>,
    /// The SfM side (photos, COLMAP model).
    pub sfm: crate::sfm::SfmSummary,
}

/// Counts of one written `.raw` file.
#[derive(Debug, Clone, Serialize)]
pub struct RecordingSummary {
    /// `calib/left` etc.
    pub name: String,
    /// Duration, microseconds.
    pub duration_us: i64,
    /// Events per class: noise, marker, plant, insect.
    pub events_per_class: [u64; 4],
    /// Bytes of the .raw file.
    pub raw_bytes: u64,
}

/// The RAW header the sim writes (1280×720 unless the rig says otherwise).
pub fn raw_header(width_px: u32, height_px: u32) -> String {
    format!(
        "% evt 3.0\n% format EVT3;height={height_px};width={width_px}\n% geometry {width_px}x{height_px}\n% generator beeline_sim\n% end\n"
    )
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(io_error(path))
}

fn create_dir(path: &Path) -> Result<()> {
    std::fs::create_dir_all(path).map_err(io_error(path))
}

fn json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut text = serde_json::to_string_pretty(value).map_err(|e| SimError::Serialise {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    text.push('\n');
    write_file(path, text.as_bytes())
}

/// Streams blocks into a `.raw` file and its label file.
struct FileSink {
    raw_path: PathBuf,
    label_path: PathBuf,
    raw: std::io::BufWriter<std::fs::File>,
    labels: std::io::BufWriter<std::fs::File>,
    encoder: Evt3Encoder,
    bytes: Vec<u8>,
    label_bytes: Vec<u8>,
    written: u64,
    recording: String,
    palette: HashMap<Label, u16>,
    index_bytes: u8,
}

impl FileSink {
    fn create(
        raw_path: PathBuf,
        label_path: PathBuf,
        header: &str,
        recording: String,
        palette: &[Label],
    ) -> Result<Self> {
        let raw_file = std::fs::File::create(&raw_path).map_err(io_error(&raw_path))?;
        let label_file = std::fs::File::create(&label_path).map_err(io_error(&label_path))?;
        let mut sink = Self {
            raw: std::io::BufWriter::with_capacity(1 << 20, raw_file),
            labels: std::io::BufWriter::with_capacity(1 << 20, label_file),
            raw_path,
            label_path,
            encoder: Evt3Encoder::new(),
            bytes: Vec::new(),
            label_bytes: Vec::new(),
            written: header.len() as u64,
            recording,
            palette: palette
                .iter()
                .enumerate()
                .map(|(i, &label)| (label, i as u16))
                .collect(),
            index_bytes: label_index_bytes(palette.len()),
        };
        sink.raw
            .write_all(header.as_bytes())
            .map_err(io_error(&sink.raw_path))?;
        sink.labels
            .write_all(&label_header(palette))
            .map_err(io_error(&sink.label_path))?;
        Ok(sink)
    }

    fn finish(mut self) -> Result<u64> {
        self.raw.flush().map_err(io_error(&self.raw_path))?;
        self.labels.flush().map_err(io_error(&self.label_path))?;
        Ok(self.written)
    }
}

impl EventSink for FileSink {
    fn write_block(&mut self, events: &EventColumns, labels: &[Label]) -> Result<()> {
        self.bytes.clear();
        self.encoder
            .encode(events, &TriggerColumns::default(), &mut self.bytes)
            .map_err(|source| SimError::Encode {
                recording: self.recording.clone(),
                source,
            })?;
        self.raw
            .write_all(&self.bytes)
            .map_err(io_error(&self.raw_path))?;
        self.written += self.bytes.len() as u64;
        self.label_bytes.clear();
        for label in labels {
            let index = *self
                .palette
                .get(label)
                .ok_or_else(|| SimError::UnknownLabel {
                    recording: self.recording.clone(),
                    class: label.class as u8,
                    source_id: label.source_id,
                })?;
            if self.index_bytes == 1 {
                self.label_bytes.push(index as u8);
            } else {
                self.label_bytes.extend_from_slice(&index.to_le_bytes());
            }
        }
        self.labels
            .write_all(&self.label_bytes)
            .map_err(io_error(&self.label_path))?;
        Ok(())
    }
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

fn xyz(p: &Point3<f64>) -> [f64; 3] {
    [p.x, p.y, p.z]
}

#[derive(Serialize)]
struct RigTruth {
    width_px: u32,
    height_px: u32,
    left_camera_matrix: [[f64; 3]; 3],
    left_distortion: Vec<f64>,
    right_camera_matrix: [[f64; 3]; 3],
    right_distortion: Vec<f64>,
    /// X_right = R · X_left + T.
    rotation_right_from_left: [[f64; 3]; 3],
    translation_right_m: [f64; 3],
    rectified_focal_px: f64,
    baseline_m: f64,
}

#[derive(Serialize)]
struct MarkerTruth {
    colour: &'static str,
    centre_event_m: [f64; 3],
    centre_world_m: [f64; 3],
    centre_sfm: [f64; 3],
    pixel_left: [f64; 2],
    pixel_right: [f64; 2],
    half_period_ms: f64,
    ring_delay_ms: f64,
    onset_ms: f64,
}

#[derive(Serialize)]
struct SimilarityTruth {
    /// X_sfm = scale · rotation · X_event + translation_sfm.
    scale: f64,
    rotation: [[f64; 3]; 3],
    translation_sfm: [f64; 3],
    /// X_world_m = rotation · X_event + translation_world_m (the metric world frame).
    translation_world_m: [f64; 3],
}

#[derive(Serialize)]
struct FlowerEntry {
    id: u32,
    position: [f64; 3],
    species: String,
}

/// One visit of the truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Visit {
    /// `FlowerHead::id`.
    pub flower_id: u32,
    /// Trajectory id.
    pub trajectory_id: u32,
    /// First sample within the radius, seconds.
    pub t_enter_s: f64,
    /// Last sample within the radius, seconds.
    pub t_exit_s: f64,
}

/// The visits of a scene: maximal runs of trajectory samples within `radius_m` of a
/// flower's rest centre, sorted by (t_enter, trajectory, flower).
pub fn visits(scene: &Scene, radius_m: f64) -> Vec<Visit> {
    let mut out = Vec::new();
    for insect in &scene.insects {
        for flower in &scene.world.flowers {
            let mut enter: Option<usize> = None;
            for (i, p) in insect.positions_m.iter().enumerate() {
                let inside = (p - flower.centre_m).norm() <= radius_m;
                match (inside, enter) {
                    (true, None) => enter = Some(i),
                    (false, Some(e)) => {
                        out.push(Visit {
                            flower_id: flower.id,
                            trajectory_id: insect.id,
                            t_enter_s: insect.time_s(e),
                            t_exit_s: insect.time_s(i - 1),
                        });
                        enter = None;
                    }
                    _ => {}
                }
            }
            if let Some(e) = enter {
                let last = insect.positions_m.len() - 1;
                out.push(Visit {
                    flower_id: flower.id,
                    trajectory_id: insect.id,
                    t_enter_s: insect.time_s(e),
                    t_exit_s: insect.time_s(last),
                });
            }
        }
    }
    out.sort_by(|a, b| {
        a.t_enter_s
            .total_cmp(&b.t_enter_s)
            .then(a.trajectory_id.cmp(&b.trajectory_id))
            .then(a.flower_id.cmp(&b.flower_id))
    });
    out
}

/// Writes the whole session for `params` and `seed` into `out_dir`.
pub fn write_session(
    params: &SceneParams,
    sfm_params: &crate::sfm::SfmParams,
    seed: u64,
    out_dir: &Path,
) -> Result<SessionSummary> {
    let scene = Scene::build(params, seed)?;
    for sub in ["calib", "meas", "truth/labels"] {
        create_dir(&out_dir.join(sub))?;
    }
    let rig = &scene.rig;
    write_file(&out_dir.join("left.yaml"), rig.left.to_yaml().as_bytes())?;
    write_file(&out_dir.join("right.yaml"), rig.right.to_yaml().as_bytes())?;
    write_file(
        &out_dir.join("session.yaml"),
        b"calibration: {left: calib/left.raw, right: calib/right.raw}\n\
measurement: {left: meas/left.raw, right: meas/right.raw}\n\
camera_info: {left: left.yaml, right: right.yaml}\n\
sfm: {colmap: sfm/sparse, images: sfm/images}\n\
flowers: flowers.yaml\n",
    )?;
    let world = &scene.world;
    let flowers: Vec<FlowerEntry> = world
        .flowers
        .iter()
        .map(|f| FlowerEntry {
            id: f.id,
            position: xyz(&world.world_to_sfm(&f.centre_m)),
            species: f.species.clone(),
        })
        .collect();
    let flowers_text = serde_yaml::to_string(&flowers).map_err(|e| SimError::Serialise {
        path: out_dir.join("flowers.yaml"),
        message: e.to_string(),
    })?;
    write_file(&out_dir.join("flowers.yaml"), flowers_text.as_bytes())?;

    let header = raw_header(params.rig.width_px, params.rig.height_px);
    let palette = label_palette(&scene);
    if palette.len() > usize::from(u16::MAX) + 1 {
        return Err(SimError::Parameter {
            field: "plants.*_count + insects.count",
            value: palette.len().to_string(),
            expected: "at most 65536 event sources (label index width)",
        });
    }
    let jobs: Vec<(Recording, Camera)> = Recording::BOTH
        .iter()
        .flat_map(|&r| Camera::BOTH.iter().map(move |&c| (r, c)))
        .collect();
    let run_job = |(recording, camera): (Recording, Camera)| -> Result<(RenderStats, u64)> {
        let name = format!("{}/{}", recording.folder(), camera.name());
        let mut sink = FileSink::create(
            out_dir.join(format!("{name}.raw")),
            out_dir.join(format!(
                "truth/labels/{}_{}.bin",
                recording.folder(),
                camera.name()
            )),
            &header,
            format!("{name}.raw"),
            &palette,
        )?;
        let stats = render_recording(&scene, params, recording, camera, seed, &mut sink)?;
        Ok((stats, sink.finish()?))
    };
    // Run order: longest recordings first, the two longest in different halves of the
    // list (rayon splits it in halves, one per thread on two cores), so that each
    // thread gets one long and one short recording instead of one thread all but one.
    // The output does not depend on the order (each job writes its own files).
    let mut by_length: Vec<usize> = (0..jobs.len()).collect();
    by_length.sort_by(|&a, &b| {
        jobs[b]
            .0
            .duration_s(params)
            .total_cmp(&jobs[a].0.duration_s(params))
    });
    let half = by_length.len().div_ceil(2);
    let run_order: Vec<usize> = (0..half)
        .flat_map(|i| [Some(by_length[i]), by_length.get(half + i).copied()])
        .flatten()
        .collect();
    let mut ran: Vec<(usize, Result<(RenderStats, u64)>)> = run_order
        .par_iter()
        .map(|&job| (job, run_job(jobs[job])))
        .collect();
    ran.sort_by_key(|&(job, _)| job);
    let results: Vec<Result<(RenderStats, u64)>> = ran.into_iter().map(|(_, r)| r).collect();
    let sfm = crate::sfm::write_sfm(world, sfm_params, seed, out_dir)?;
    let mut summary = SessionSummary {
        seed,
        recordings: Vec::new(),
        sfm,
    };
    for (&(recording, camera), result) in jobs.iter().zip(results) {
        let (stats, raw_bytes) = result?;
        summary.recordings.push(RecordingSummary {
            name: format!("{}/{}", recording.folder(), camera.name()),
            duration_us: stats.duration_us,
            events_per_class: stats.per_class,
            raw_bytes,
        });
    }

    let truth = out_dir.join("truth");
    json(
        &truth.join("rig.json"),
        &RigTruth {
            width_px: rig.left.width_px,
            height_px: rig.left.height_px,
            left_camera_matrix: rows(&rig.left.lens.intrinsics()),
            left_distortion: rig.left.lens.distortion().to_vec(),
            right_camera_matrix: rows(&rig.right.lens.intrinsics()),
            right_distortion: rig.right.lens.distortion().to_vec(),
            rotation_right_from_left: rows(&rig.rotation_right_from_left),
            translation_right_m: rig.translation_right_m.into(),
            rectified_focal_px: rig.rectified_focal_px,
            baseline_m: rig.baseline_m,
        },
    )?;
    let markers: Vec<MarkerTruth> = world
        .markers
        .iter()
        .zip(&scene.marker_timing)
        .map(|(m, timing)| {
            let centre_event = world.world_to_event(&m.face_centre_m);
            let pixel = |c: Camera| {
                rig.project(c, &centre_event)
                    .map_or([f64::NAN; 2], |p| [p.x, p.y])
            };
            MarkerTruth {
                colour: m.colour.name(),
                centre_event_m: xyz(&centre_event),
                centre_world_m: xyz(&m.face_centre_m),
                centre_sfm: xyz(&world.world_to_sfm(&m.face_centre_m)),
                pixel_left: pixel(Camera::Left),
                pixel_right: pixel(Camera::Right),
                half_period_ms: timing.half_period_ms,
                ring_delay_ms: timing.ring_delay_ms,
                onset_ms: timing.onset_ms,
            }
        })
        .collect();
    json(&truth.join("markers.json"), &markers)?;
    let s = world.sfm_units_per_m;
    json(
        &truth.join("similarity.json"),
        &SimilarityTruth {
            scale: s,
            rotation: rows(&world.rotation_world_from_event),
            translation_sfm: (world.translation_world_m * s).into(),
            translation_world_m: world.translation_world_m.into(),
        },
    )?;
    json(&truth.join("world.json"), world)?;
    let mut world_csv = String::from("trajectory_id,t_s,x_m,y_m,z_m\n");
    let mut event_csv = world_csv.clone();
    for insect in &scene.insects {
        for (i, p) in insect.positions_m.iter().enumerate() {
            let t = insect.time_s(i);
            let e = world.world_to_event(p);
            // Writing to a String cannot fail.
            let _ = writeln!(
                world_csv,
                "{},{:.6},{:.6},{:.6},{:.6}",
                insect.id, t, p.x, p.y, p.z
            );
            let _ = writeln!(
                event_csv,
                "{},{:.6},{:.6},{:.6},{:.6}",
                insect.id, t, e.x, e.y, e.z
            );
        }
    }
    write_file(&truth.join("trajectories_world.csv"), world_csv.as_bytes())?;
    write_file(&truth.join("trajectories_event.csv"), event_csv.as_bytes())?;
    let mut visits_csv = String::from("flower_id,trajectory_id,t_enter_s,t_exit_s,duration_s\n");
    for v in visits(&scene, params.visit_radius_m) {
        let _ = writeln!(
            visits_csv,
            "{},{},{:.6},{:.6},{:.6}",
            v.flower_id,
            v.trajectory_id,
            v.t_enter_s,
            v.t_exit_s,
            v.t_exit_s - v.t_enter_s
        );
    }
    write_file(&truth.join("visits.csv"), visits_csv.as_bytes())?;
    let mut stays_csv = String::from("trajectory_id,flower_id,kind,t_start_s,t_end_s\n");
    for insect in &scene.insects {
        for stay in insect.stays() {
            let _ = writeln!(
                stays_csv,
                "{},{},{},{:.6},{:.6}",
                insect.id,
                world.flowers[stay.flower].id,
                if stay.landed { "landed" } else { "hover" },
                stay.start_s,
                stay.end_s
            );
        }
    }
    write_file(&truth.join("stays.csv"), stays_csv.as_bytes())?;
    let scene_text = serde_yaml::to_string(params).map_err(|e| SimError::Serialise {
        path: truth.join("scene.yaml"),
        message: e.to_string(),
    })?;
    write_file(
        &truth.join("scene.yaml"),
        format!("# seed: {seed}\n{scene_text}").as_bytes(),
    )?;
    json(&truth.join("summary.json"), &summary)?;
    Ok(summary)
}
