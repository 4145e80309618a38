//! `beeline score`: accuracy of a `beeline run` result against the simulator's truth.
//!
//! Pure metric functions over parsed inputs, plus text parsers for the result and truth
//! files (formats: /tmp/contracts/outputs.md, nodes/sim/README.md "Truth files"). A part
//! whose inputs are missing is `Part::NotProduced`, never a made-up number.

use crate::error::{Result, SimError};
use crate::params::SceneParams;
use crate::render::{Label, SourceClass};
use crate::rig::Rig;
use nalgebra::Point3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// Distance within which an output trajectory point covers a true one (issue 8), m.
pub const TRAJECTORY_MATCH_RADIUS_M: f64 = 0.03;
/// Share of a true trajectory's duration one output trajectory must cover (issue 8).
pub const TRAJECTORY_MATCH_COVERAGE: f64 = 0.8;
/// Output samples further apart in time than this are not interpolated across, s.
pub const TRAJECTORY_MAX_GAP_S: f64 = 0.2;
/// A true trajectory seen by both cameras for less than this is not scored in the event
/// frame (no tracker can follow a flight it saw for a few frames), s.
pub const TRAJECTORY_MIN_OBSERVABLE_S: f64 = 0.2;
/// A true sample is observable when its raw pixel lies at least this far inside both
/// images, px (0: the insect's centre is on the sensor).
pub const OBSERVABLE_MARGIN_PX: f64 = 0.0;
/// Time bin for "fraction of true flight time covered by points", s.
pub const DEPTH_COVERAGE_BIN_S: f64 = 0.01;
/// A depth point is attributed to the nearest true insect only within this distance, m.
pub const DEPTH_ATTRIBUTION_RADIUS_M: f64 = 0.1;

/// One scored part, or why it could not be scored.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Part<T> {
    /// Scored.
    Scored(T),
    /// Its inputs are missing from the result directory.
    NotProduced {
        /// What was missing.
        missing: String,
    },
}

/// Sorted-sample statistics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stats {
    /// Number of samples.
    pub count: usize,
    /// Median.
    pub median: f64,
    /// 90th percentile (nearest rank).
    pub p90: f64,
    /// Largest.
    pub max: f64,
}

impl Stats {
    /// Of `values` (NaN-free); `None` when empty.
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let rank = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        let median = if v.len() % 2 == 1 {
            v[v.len() / 2]
        } else {
            0.5 * (v[v.len() / 2 - 1] + v[v.len() / 2])
        };
        Some(Self {
            count: v.len(),
            median,
            p90: rank(0.9),
            max: v[v.len() - 1],
        })
    }
}

// ----- inputs -------------------------------------------------------------------------

/// A truth marker (`truth/markers.json`), the fields scoring needs.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct TruthMarker {
    /// RED, BLUE, YELLOW, WHITE.
    pub colour: String,
    /// Centre in the event frame, m.
    pub centre_event_m: [f64; 3],
    /// Centre in the SfM frame, SfM units.
    pub centre_sfm: [f64; 3],
    /// Raw pixel centre, left camera.
    pub pixel_left: [f64; 2],
    /// Raw pixel centre, right camera.
    pub pixel_right: [f64; 2],
}

/// A marker of `DIR/markers.json`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ResultMarker {
    /// Colour name.
    pub colour: String,
    /// `found` or `missing`.
    pub status: String,
    /// Left raw pixel centre.
    pub left_px: Option<[f64; 2]>,
    /// Right raw pixel centre.
    pub right_px: Option<[f64; 2]>,
    /// Event-frame centre, m.
    pub event_m: Option<[f64; 3]>,
    /// SfM-frame centre, SfM units.
    pub sfm: Option<[f64; 3]>,
    /// Residual after registration, m.
    pub residual_m: Option<f64>,
}

/// `DIR/markers.json`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ResultMarkers {
    /// One per configured colour.
    pub markers: Vec<ResultMarker>,
}

/// `truth/similarity.json`: `X_sfm = scale·rotation·X_event + translation_sfm`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct TruthSimilarity {
    /// SfM units per event-frame metre.
    pub scale: f64,
    /// Row-major rotation event → SfM.
    pub rotation: [[f64; 3]; 3],
    /// SfM units.
    pub translation_sfm: [f64; 3],
}

/// `DIR/registration.json`, the fields scoring needs.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ResultRegistration {
    /// SfM units per event-frame metre.
    pub scale: f64,
    /// Row-major rotation event → SfM.
    pub rotation: [[f64; 3]; 3],
    /// SfM units.
    pub translation: [f64; 3],
    /// Residual per marker colour, m.
    #[serde(default)]
    pub residuals_m: BTreeMap<String, f64>,
    /// RMS residual, m.
    pub rms_residual_m: Option<f64>,
}

/// One trajectory: samples sorted by time.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Track {
    /// Times, s.
    pub t_s: Vec<f64>,
    /// Positions, m.
    pub xyz_m: Vec<[f64; 3]>,
}

impl Track {
    /// Position at `t` by linear interpolation; `None` outside the samples or across a gap
    /// longer than `TRAJECTORY_MAX_GAP_S`.
    pub fn at(&self, t: f64) -> Option<[f64; 3]> {
        let n = self.t_s.len();
        if n == 0 || t < self.t_s[0] || t > self.t_s[n - 1] {
            return None;
        }
        let i = self.t_s.partition_point(|&s| s < t);
        if i < n && self.t_s[i] == t {
            return Some(self.xyz_m[i]);
        }
        let (a, b) = (i.checked_sub(1)?, i.min(n - 1));
        let (ta, tb) = (self.t_s[a], self.t_s[b]);
        if tb - ta > TRAJECTORY_MAX_GAP_S {
            return None;
        }
        let w = if tb > ta { (t - ta) / (tb - ta) } else { 0.0 };
        let (pa, pb) = (self.xyz_m[a], self.xyz_m[b]);
        Some([0, 1, 2].map(|k| pa[k] + w * (pb[k] - pa[k])))
    }

    /// Duration, s.
    pub fn duration_s(&self) -> f64 {
        match (self.t_s.first(), self.t_s.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }
}

/// Trajectories by id.
pub type Tracks = BTreeMap<u32, Track>;

fn parse_error(file: &str, line: usize, message: String) -> SimError {
    SimError::Read {
        path: file.into(),
        message: format!("line {line}: {message}"),
    }
}

fn csv_rows<'a>(
    text: &'a str,
    file: &'a str,
    header: &'a str,
) -> Result<impl Iterator<Item = (usize, Vec<&'a str>)> + 'a> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    match lines.next() {
        Some((_, first)) if first == header => {}
        other => {
            return Err(parse_error(
                file,
                other.map_or(0, |(n, _)| n),
                format!(
                    "header {:?}, expected {header:?}",
                    other.map_or("", |(_, l)| l)
                ),
            ))
        }
    }
    Ok(lines.map(|(n, l)| (n, l.split(',').map(str::trim).collect())))
}

fn field<T: std::str::FromStr>(
    row: &[&str],
    k: usize,
    name: &str,
    file: &str,
    line: usize,
) -> Result<T> {
    let text = row.get(k).copied().unwrap_or("");
    text.parse().map_err(|_| {
        parse_error(
            file,
            line,
            format!("field {name} = {text:?} is not a number"),
        )
    })
}

/// Parses `trajectory_id,t_s,x_m,y_m,z_m` (result or truth); samples sorted by time.
pub fn parse_trajectories(text: &str, file: &str) -> Result<Tracks> {
    let mut tracks = Tracks::new();
    for (line, row) in csv_rows(text, file, "trajectory_id,t_s,x_m,y_m,z_m")? {
        let id: u32 = field(&row, 0, "trajectory_id", file, line)?;
        let t: f64 = field(&row, 1, "t_s", file, line)?;
        let p = [
            field(&row, 2, "x_m", file, line)?,
            field(&row, 3, "y_m", file, line)?,
            field(&row, 4, "z_m", file, line)?,
        ];
        let track = tracks.entry(id).or_default();
        track.t_s.push(t);
        track.xyz_m.push(p);
    }
    for track in tracks.values_mut() {
        let mut order: Vec<usize> = (0..track.t_s.len()).collect();
        order.sort_by(|&a, &b| track.t_s[a].total_cmp(&track.t_s[b]));
        *track = Track {
            t_s: order.iter().map(|&i| track.t_s[i]).collect(),
            xyz_m: order.iter().map(|&i| track.xyz_m[i]).collect(),
        };
    }
    Ok(tracks)
}

/// One visit (result or truth).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisitRow {
    /// Flower id (flowers.yaml).
    pub flower_id: u32,
    /// Entry time, s.
    pub t_enter_s: f64,
    /// Exit time, s.
    pub t_exit_s: f64,
}

/// Parses `flower_id,trajectory_id,t_enter_s,t_exit_s,duration_s`.
pub fn parse_visits(text: &str, file: &str) -> Result<Vec<VisitRow>> {
    csv_rows(
        text,
        file,
        "flower_id,trajectory_id,t_enter_s,t_exit_s,duration_s",
    )?
    .map(|(line, row)| {
        Ok(VisitRow {
            flower_id: field(&row, 0, "flower_id", file, line)?,
            t_enter_s: field(&row, 2, "t_enter_s", file, line)?,
            t_exit_s: field(&row, 3, "t_exit_s", file, line)?,
        })
    })
    .collect()
}

/// One stay of an insect at a flower (`truth/stays.csv`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StayRow {
    /// Trajectory id.
    pub trajectory_id: u32,
    /// Flower id (flowers.yaml).
    pub flower_id: u32,
    /// Sitting on the flower (`landed`) rather than hovering above it (`hover`).
    pub landed: bool,
    /// First and last sample of the stay, s.
    pub t_start_s: f64,
    pub t_end_s: f64,
}

/// Parses `trajectory_id,flower_id,kind,t_start_s,t_end_s` (kind `landed` or `hover`).
pub fn parse_stays(text: &str, file: &str) -> Result<Vec<StayRow>> {
    csv_rows(text, file, "trajectory_id,flower_id,kind,t_start_s,t_end_s")?
        .map(|(line, row)| {
            let landed = match row.get(2).copied().unwrap_or("") {
                "landed" => true,
                "hover" => false,
                other => {
                    return Err(parse_error(
                        file,
                        line,
                        format!("field kind = {other:?} is neither \"landed\" nor \"hover\""),
                    ))
                }
            };
            Ok(StayRow {
                trajectory_id: field(&row, 0, "trajectory_id", file, line)?,
                flower_id: field(&row, 1, "flower_id", file, line)?,
                landed,
                t_start_s: field(&row, 3, "t_start_s", file, line)?,
                t_end_s: field(&row, 4, "t_end_s", file, line)?,
            })
        })
        .collect()
}

/// The stay of insect `id` in which the middle of coverage bin `bin`
/// (`DEPTH_COVERAGE_BIN_S`) falls, if any.
pub fn stay_at(stays: &[StayRow], id: u32, bin: i64) -> Option<&StayRow> {
    let mid = (bin as f64 + 0.5) * DEPTH_COVERAGE_BIN_S;
    stays
        .iter()
        .find(|s| s.trajectory_id == id && s.t_start_s <= mid && mid <= s.t_end_s)
}

/// `visible` without the coverage bins (`DEPTH_COVERAGE_BIN_S`) whose middle falls in a
/// landed stay of that insect: sitting on a flower is not flight time. Returns the bins
/// left and how many were taken out.
pub fn flight_bins(
    visible: &BTreeMap<u32, Vec<i64>>,
    stays: &[StayRow],
) -> (BTreeMap<u32, Vec<i64>>, usize) {
    let mut removed = 0;
    let flight = visible
        .iter()
        .map(|(&id, bins)| {
            let kept: Vec<i64> = bins
                .iter()
                .copied()
                .filter(|&b| !stay_at(stays, id, b).is_some_and(|s| s.landed))
                .collect();
            removed += bins.len() - kept.len();
            (id, kept)
        })
        .collect();
    (flight, removed)
}

/// Parses a JSON file's text.
pub fn parse_json<T: for<'de> Deserialize<'de>>(text: &str, file: &str) -> Result<T> {
    serde_json::from_str(text).map_err(|e| SimError::Read {
        path: file.into(),
        message: e.to_string(),
    })
}

/// Reads a file to text; `Ok(None)` when it does not exist.
pub fn read_optional(path: &Path) -> Result<Option<String>> {
    match std::fs::read_to_string(path) {
        Ok(text) => Ok(Some(text)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(SimError::Read {
            path: path.to_path_buf(),
            message: e.to_string(),
        }),
    }
}

// ----- markers ------------------------------------------------------------------------

/// Per-marker errors.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MarkerScore {
    /// Colour.
    pub colour: String,
    /// Found by the run.
    pub found: bool,
    /// Left pixel centre error, px.
    pub left_px_error: Option<f64>,
    /// Right pixel centre error, px.
    pub right_px_error: Option<f64>,
    /// Event-frame 3D centre error, m.
    pub event_error_m: Option<f64>,
    /// SfM-frame centre error, SfM units.
    pub sfm_error: Option<f64>,
}

/// Marker part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MarkersScore {
    /// Every truth marker found.
    pub all_found: bool,
    /// Per truth marker.
    pub markers: Vec<MarkerScore>,
    /// Over both cameras and all found markers, px.
    pub pixel_error: Option<Stats>,
    /// Over found markers, m.
    pub event_error_m: Option<Stats>,
}

fn dist<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Compares the run's markers with the truth, by colour.
pub fn score_markers(truth: &[TruthMarker], result: &ResultMarkers) -> MarkersScore {
    let mut pixels = Vec::new();
    let mut depths = Vec::new();
    let markers: Vec<MarkerScore> = truth
        .iter()
        .map(|t| {
            let r = result
                .markers
                .iter()
                .find(|m| m.colour.eq_ignore_ascii_case(&t.colour) && m.status == "found");
            let left = r.and_then(|r| r.left_px).map(|p| dist(&p, &t.pixel_left));
            let right = r.and_then(|r| r.right_px).map(|p| dist(&p, &t.pixel_right));
            let event = r
                .and_then(|r| r.event_m)
                .map(|p| dist(&p, &t.centre_event_m));
            let sfm = r.and_then(|r| r.sfm).map(|p| dist(&p, &t.centre_sfm));
            pixels.extend(left.into_iter().chain(right));
            depths.extend(event);
            MarkerScore {
                colour: t.colour.clone(),
                found: r.is_some(),
                left_px_error: left,
                right_px_error: right,
                event_error_m: event,
                sfm_error: sfm,
            }
        })
        .collect();
    MarkersScore {
        all_found: markers.iter().all(|m| m.found),
        markers,
        pixel_error: Stats::of(&pixels),
        event_error_m: Stats::of(&depths),
    }
}

// ----- registration -------------------------------------------------------------------

/// Registration part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegistrationScore {
    /// Angle of `R_est·R_trueᵀ`, degrees.
    pub rotation_error_deg: f64,
    /// `|t_est − t_true|`, SfM units.
    pub translation_error_sfm: f64,
    /// The same in metres (divided by the true scale).
    pub translation_error_m: f64,
    /// `s_est / s_true − 1`.
    pub scale_error_rel: f64,
    /// The run's residuals per marker, m.
    pub residuals_m: BTreeMap<String, f64>,
    /// The run's RMS residual, m.
    pub rms_residual_m: Option<f64>,
}

/// Compares the estimated similarity with the truth.
pub fn score_registration(
    truth: &TruthSimilarity,
    result: &ResultRegistration,
) -> RegistrationScore {
    let (a, b) = (&result.rotation, &truth.rotation);
    // trace(A·Bᵀ) = Σ_ij A_ij B_ij.
    let trace: f64 = (0..3)
        .flat_map(|i| (0..3).map(move |j| (i, j)))
        .map(|(i, j)| a[i][j] * b[i][j])
        .sum();
    let translation = dist(&result.translation, &truth.translation_sfm);
    RegistrationScore {
        rotation_error_deg: ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees(),
        translation_error_sfm: translation,
        translation_error_m: translation / truth.scale,
        scale_error_rel: result.scale / truth.scale - 1.0,
        residuals_m: result.residuals_m.clone(),
        rms_residual_m: result.rms_residual_m,
    }
}

// ----- segmentation -------------------------------------------------------------------

/// Segmentation part (insect events), over both cameras.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SegmentationScore {
    /// Kept events that are insect events.
    pub true_positives: u64,
    /// Kept events that are not.
    pub false_positives: u64,
    /// Insect events not kept.
    pub false_negatives: u64,
    /// TP / (TP + FP).
    pub precision: f64,
    /// TP / (TP + FN).
    pub recall: f64,
    /// Harmonic mean.
    pub f1: f64,
}

/// An event key for matching: (t_us, x, y).
pub type EventKey = (i64, u16, u16);

/// Counts for one camera: `truth` events (keys with labels) against the `kept` keys, as
/// multisets (an event of the truth matches at most one kept event).
pub fn count_segmentation(truth: &[(EventKey, Label)], kept: &[EventKey]) -> (u64, u64, u64) {
    let mut insect: Vec<EventKey> = truth
        .iter()
        .filter(|(_, l)| l.class == SourceClass::Insect)
        .map(|(k, _)| *k)
        .collect();
    insect.sort_unstable();
    let mut kept = kept.to_vec();
    kept.sort_unstable();
    let (mut i, mut j, mut tp) = (0, 0, 0u64);
    while i < insect.len() && j < kept.len() {
        match insect[i].cmp(&kept[j]) {
            std::cmp::Ordering::Equal => {
                tp += 1;
                i += 1;
                j += 1;
            }
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
        }
    }
    (tp, kept.len() as u64 - tp, insect.len() as u64 - tp)
}

/// Precision, recall and F1 from summed counts.
pub fn segmentation_score(tp: u64, fp: u64, fn_: u64) -> SegmentationScore {
    let ratio = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let precision = ratio(tp, tp + fp);
    let recall = ratio(tp, tp + fn_);
    let f1 = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    SegmentationScore {
        true_positives: tp,
        false_positives: fp,
        false_negatives: fn_,
        precision,
        recall,
        f1,
    }
}

// ----- depth --------------------------------------------------------------------------

/// Depth part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DepthScore {
    /// Points scored (attributed to an insect within `DEPTH_ATTRIBUTION_RADIUS_M`).
    pub points: usize,
    /// Points with no insect near them.
    pub unattributed_points: usize,
    /// |z − z_true|, m.
    pub depth_error_m: Option<Stats>,
    /// |f·b/z − f·b/z_true|, disparity steps (px).
    pub disparity_error_steps: Option<Stats>,
    /// Share of the `visible` flight time bins (`DEPTH_COVERAGE_BIN_S`) with at least one
    /// point of that insect (`beeline score`: bins in which both cameras saw it, less the
    /// insect's landed stays of `truth/stays.csv`).
    pub flight_time_covered: f64,
}

/// One 3D point of `/insect_points` in the event frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthSample {
    /// Seconds from the measurement start.
    pub t_s: f64,
    /// Event frame, m.
    pub xyz_m: [f64; 3],
}

/// The true insect a depth point belongs to, with its true position at the point's time:
/// the nearest one within `DEPTH_ATTRIBUTION_RADIUS_M`, both in front of the camera.
pub fn attribute_depth_point(p: &DepthSample, truth_event: &Tracks) -> Option<(u32, [f64; 3])> {
    let (id, q, d) = truth_event
        .iter()
        .filter_map(|(&id, track)| track.at(p.t_s).map(|q| (id, q, dist(&q, &p.xyz_m))))
        .min_by(|a, b| a.2.total_cmp(&b.2))?;
    (d <= DEPTH_ATTRIBUTION_RADIUS_M && q[2] > 0.0 && p.xyz_m[2] > 0.0).then_some((id, q))
}

/// Scores depth points against the truth trajectories in the event frame. `visible`
/// holds, per trajectory id, the sorted, distinct time bins that should have points (for
/// `beeline score`: the insect produced events in both cameras, so stereo can see it);
/// `focal_px·baseline_m` converts depth to disparity.
pub fn score_depth(
    points: &[DepthSample],
    truth_event: &Tracks,
    visible: &BTreeMap<u32, Vec<i64>>,
    focal_px: f64,
    baseline_m: f64,
) -> DepthScore {
    let fb = focal_px * baseline_m;
    let mut depth = Vec::new();
    let mut steps = Vec::new();
    let mut covered: BTreeMap<u32, std::collections::BTreeSet<i64>> = BTreeMap::new();
    let mut unattributed = 0;
    for p in points {
        match attribute_depth_point(p, truth_event) {
            Some((id, q)) => {
                depth.push((p.xyz_m[2] - q[2]).abs());
                steps.push((fb / p.xyz_m[2] - fb / q[2]).abs());
                covered
                    .entry(id)
                    .or_default()
                    .insert((p.t_s / DEPTH_COVERAGE_BIN_S).floor() as i64);
            }
            _ => unattributed += 1,
        }
    }
    let total: usize = visible.values().map(Vec::len).sum();
    let hit: usize = visible
        .iter()
        .map(|(id, bins)| {
            covered
                .get(id)
                .map_or(0, |c| bins.iter().filter(|b| c.contains(b)).count())
        })
        .sum();
    DepthScore {
        points: depth.len(),
        unattributed_points: unattributed,
        depth_error_m: Stats::of(&depth),
        disparity_error_steps: Stats::of(&steps),
        flight_time_covered: if total == 0 {
            0.0
        } else {
            hit as f64 / total as f64
        },
    }
}

// ----- trajectories -------------------------------------------------------------------

/// Trajectory part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrajectoriesScore {
    /// True trajectories.
    pub true_count: usize,
    /// Output trajectories.
    pub output_count: usize,
    /// True trajectories matched: one output lies within 3 cm of it over ≥ 80 % of its
    /// (observable) duration, the definition.
    pub matched: usize,
    /// True trajectories whose *nearest* output within 3 cm is one and the same over ≥ 80 %
    /// of their duration (stricter: where two insects are within 3 cm of each other, an
    /// output near both covers only the one it is nearer to).
    pub matched_nearest: usize,
    /// matched / true_count.
    pub match_rate: f64,
    /// True trajectories whose covering output id changes along the way.
    pub identity_switches: usize,
    /// Output trajectories that are the best cover of more than one true trajectory.
    pub merges: usize,
    /// Output trajectories with under half of their samples within 3 cm of any truth.
    pub spurious: usize,
    /// spurious / output_count.
    pub spurious_rate: f64,
    /// Non-spurious outputs that are the best cover of no true trajectory (pieces of a
    /// flight that another output covers better).
    pub fragments: usize,
    /// True trajectories left out: observable (seen by both cameras) for less than
    /// `TRAJECTORY_MIN_OBSERVABLE_S` (always 0 in the world frame, where every sample
    /// counts).
    pub unobservable: usize,
    /// Distance of the samples of non-spurious outputs to the nearest truth at their
    /// time, m.
    pub error_m: Option<Stats>,
}

/// Scores output trajectories against true ones (same frame), every true sample counted.
pub fn score_trajectories(truth: &Tracks, output: &Tracks) -> TrajectoriesScore {
    let all: BTreeMap<u32, Vec<bool>> = truth
        .iter()
        .map(|(&id, t)| (id, vec![true; t.t_s.len()]))
        .collect();
    score_trajectories_observed(truth, &all, 0.0, output)
}

/// Scores output trajectories against true ones (same frame) over the true samples that
/// `observable` marks (per id, one flag per sample; a missing id: none). A truth with fewer
/// observable samples than `min_observable` of its sampling is left out (`unobservable`);
/// matches, coverage and switches count observable samples only, spurious outputs and
/// the error compare with every true sample.
pub fn score_trajectories_observed(
    truth: &Tracks,
    observable: &BTreeMap<u32, Vec<bool>>,
    min_observable_s: f64,
    output: &Tracks,
) -> TrajectoriesScore {
    let mut matched = 0;
    let mut matched_nearest = 0;
    let mut switches = 0;
    let mut scored = 0;
    let mut best_of: Vec<u32> = Vec::new();
    for (tid, track) in truth {
        let mask = observable.get(tid);
        let seen = |i: usize| mask.is_some_and(|m| m.get(i).copied().unwrap_or(false));
        let n = (0..track.t_s.len()).filter(|&i| seen(i)).count();
        let period_s = if track.t_s.len() > 1 {
            track.duration_s() / (track.t_s.len() - 1) as f64
        } else {
            0.0
        };
        if n == 0 || (n as f64) * period_s < min_observable_s {
            continue;
        }
        scored += 1;
        let mut covered_by: BTreeMap<u32, usize> = BTreeMap::new();
        let mut within: BTreeMap<u32, usize> = BTreeMap::new();
        let mut last_id: Option<u32> = None;
        let mut switched = false;
        for (i, (t, p)) in track.t_s.iter().zip(&track.xyz_m).enumerate() {
            if !seen(i) {
                continue;
            }
            let near: Vec<(u32, f64)> = output
                .iter()
                .filter_map(|(&id, o)| o.at(*t).map(|q| (id, dist(&q, p))))
                .filter(|&(_, d)| d <= TRAJECTORY_MATCH_RADIUS_M)
                .collect();
            for &(id, _) in &near {
                *within.entry(id).or_default() += 1;
            }
            let nearest = near.into_iter().min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((id, _)) = nearest {
                *covered_by.entry(id).or_default() += 1;
                if last_id.is_some_and(|l| l != id) {
                    switched = true;
                }
                last_id = Some(id);
            }
        }
        // The first of equal counts (lowest id), so ties do not depend on map order.
        let best = covered_by
            .iter()
            .fold(None, |acc: Option<(u32, usize)>, (&id, &c)| match acc {
                Some((_, b)) if b >= c => acc,
                _ => Some((id, c)),
            });
        if let Some((id, c)) = best {
            if c as f64 >= TRAJECTORY_MATCH_COVERAGE * n as f64 {
                matched_nearest += 1;
            }
            best_of.push(id);
        }
        if within
            .values()
            .any(|&c| c as f64 >= TRAJECTORY_MATCH_COVERAGE * n as f64)
        {
            matched += 1;
        }
        if switched {
            switches += 1;
        }
    }
    best_of.sort_unstable();
    let merges = best_of
        .chunk_by(|a, b| a == b)
        .filter(|run| run.len() > 1)
        .count();
    let mut spurious = 0;
    let mut fragments = 0;
    let mut errors = Vec::new();
    for (oid, o) in output {
        let nearest: Vec<Option<f64>> = o
            .t_s
            .iter()
            .zip(&o.xyz_m)
            .map(|(t, p)| {
                truth
                    .values()
                    .filter_map(|tr| tr.at(*t).map(|q| dist(&q, p)))
                    .min_by(f64::total_cmp)
            })
            .collect();
        let near = nearest
            .iter()
            .filter(|d| d.is_some_and(|d| d <= TRAJECTORY_MATCH_RADIUS_M))
            .count();
        if 2 * near < o.t_s.len() {
            spurious += 1;
        } else {
            if best_of.binary_search(oid).is_err() {
                fragments += 1;
            }
            errors.extend(nearest.into_iter().flatten());
        }
    }
    let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    TrajectoriesScore {
        true_count: scored,
        output_count: output.len(),
        matched,
        matched_nearest,
        match_rate: ratio(matched, scored),
        identity_switches: switches,
        merges,
        spurious,
        spurious_rate: ratio(spurious, output.len()),
        fragments,
        unobservable: truth.len() - scored,
        error_m: Stats::of(&errors),
    }
}

/// Per true trajectory, whether each sample is seen by both cameras of `rig` (its centre
/// at least `OBSERVABLE_MARGIN_PX` inside both images): the flight a tracker can follow.
pub fn observable_samples(truth_event: &Tracks, rig: &Rig) -> BTreeMap<u32, Vec<bool>> {
    truth_event
        .iter()
        .map(|(&id, t)| {
            let flags = t
                .xyz_m
                .iter()
                .map(|p| rig.seen_by_both(&Point3::new(p[0], p[1], p[2]), OBSERVABLE_MARGIN_PX))
                .collect();
            (id, flags)
        })
        .collect()
}

/// The header comment `beeline run` writes when trajectories.csv is in the event frame.
pub const EVENT_FRAME_MARK: &str = "EVENT FRAME";

/// The output trajectories back in the event frame, as the tracker published them:
/// trajectories.csv as written when its header comment says `EVENT_FRAME_MARK`, else
/// mapped back through the run's own registration (`X_world = R·X_event + t/scale`, so
/// `X_event = Rᵀ·(X_world − t/scale)`); `None` when neither applies.
pub fn event_frame_tracks(
    csv_text: &str,
    file: &str,
    registration: Option<&ResultRegistration>,
) -> Result<Option<Tracks>> {
    let mut tracks = parse_trajectories(csv_text, file)?;
    let event_frame = csv_text
        .lines()
        .take_while(|l| l.trim_start().starts_with('#') || l.trim().is_empty())
        .any(|l| l.contains(EVENT_FRAME_MARK));
    if event_frame {
        return Ok(Some(tracks));
    }
    let Some(reg) = registration else {
        return Ok(None);
    };
    if !(reg.scale.is_finite() && reg.scale > 0.0) {
        return Err(SimError::Read {
            path: "registration.json".into(),
            message: format!("scale {} is not a positive number", reg.scale),
        });
    }
    let r = &reg.rotation;
    let t = reg.translation.map(|v| v / reg.scale);
    for track in tracks.values_mut() {
        for p in &mut track.xyz_m {
            let d = [p[0] - t[0], p[1] - t[1], p[2] - t[2]];
            *p = [0, 1, 2].map(|k| r[0][k] * d[0] + r[1][k] * d[1] + r[2][k] * d[2]);
        }
    }
    Ok(Some(tracks))
}

// ----- visits -------------------------------------------------------------------------

/// Visit part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VisitsScore {
    /// True visits.
    pub true_count: usize,
    /// Output visits.
    pub output_count: usize,
    /// One-to-one matches (same flower, overlapping intervals).
    pub matched: usize,
    /// matched / output_count.
    pub precision: f64,
    /// matched / true_count.
    pub recall: f64,
    /// |Δ t_enter| of matches, s.
    pub entry_error_s: Option<Stats>,
    /// |Δ t_exit| of matches, s.
    pub exit_error_s: Option<Stats>,
}

/// Matches output visits to true visits of the same flower whose intervals overlap, the
/// largest overlaps first, one to one.
pub fn score_visits(truth: &[VisitRow], output: &[VisitRow]) -> VisitsScore {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, t) in truth.iter().enumerate() {
        for (j, o) in output.iter().enumerate() {
            let overlap = t.t_exit_s.min(o.t_exit_s) - t.t_enter_s.max(o.t_enter_s);
            if t.flower_id == o.flower_id && overlap >= 0.0 {
                pairs.push((overlap, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let (mut used_t, mut used_o) = (vec![false; truth.len()], vec![false; output.len()]);
    let (mut entry, mut exit) = (Vec::new(), Vec::new());
    for (_, i, j) in pairs {
        if used_t[i] || used_o[j] {
            continue;
        }
        used_t[i] = true;
        used_o[j] = true;
        entry.push((truth[i].t_enter_s - output[j].t_enter_s).abs());
        exit.push((truth[i].t_exit_s - output[j].t_exit_s).abs());
    }
    let matched = entry.len();
    let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    VisitsScore {
        true_count: truth.len(),
        output_count: output.len(),
        matched,
        precision: ratio(matched, output.len()),
        recall: ratio(matched, truth.len()),
        entry_error_s: Stats::of(&entry),
        exit_error_s: Stats::of(&exit),
    }
}

// ----- report -------------------------------------------------------------------------

/// Everything `beeline score` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScoreReport {
    /// Marker detection and stereo.
    pub markers: Part<MarkersScore>,
    /// Registration.
    pub registration: Part<RegistrationScore>,
    /// Segmentation of insect events.
    pub segmentation: Part<SegmentationScore>,
    /// Depth of insect points.
    pub depth: Part<DepthScore>,
    /// Trajectories (world frame: includes the registration's error).
    pub trajectories: Part<TrajectoriesScore>,
    /// Trajectories in the event frame, as the tracker published them, against the truth
    /// where both cameras see the insect (the tracker's own accuracy).
    pub trajectories_event: Part<TrajectoriesScore>,
    /// Flower visits.
    pub visits: Part<VisitsScore>,
}

fn stats_text(s: &Option<Stats>, scale: f64, unit: &str) -> String {
    s.map_or("-".to_string(), |s| {
        format!(
            "median {:.3} {unit}, p90 {:.3}, max {:.3} (n={})",
            s.median * scale,
            s.p90 * scale,
            s.max * scale,
            s.count
        )
    })
}

impl ScoreReport {
    /// The table `beeline score` prints.
    pub fn table(&self) -> String {
        let mut out = String::new();
        let mut row = |name: &str, value: String| {
            let _ = writeln!(out, "{name:<34} {value}");
        };
        let missing = |m: &str| format!("not produced (missing {m})");
        match &self.markers {
            Part::Scored(m) => {
                row("markers: all found", m.all_found.to_string());
                for k in &m.markers {
                    let px = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.3}"));
                    row(
                        &format!("  {} px error L/R, 3D (cm)", k.colour),
                        format!(
                            "{} / {}, {}",
                            px(k.left_px_error),
                            px(k.right_px_error),
                            k.event_error_m
                                .map_or("-".into(), |v| format!("{:.2}", v * 100.0))
                        ),
                    );
                }
                row(
                    "markers: pixel error",
                    stats_text(&m.pixel_error, 1.0, "px"),
                );
                row(
                    "markers: 3D error",
                    stats_text(&m.event_error_m, 100.0, "cm"),
                );
            }
            Part::NotProduced { missing: m } => row("markers", missing(m)),
        }
        match &self.registration {
            Part::Scored(r) => {
                row(
                    "registration: rotation error",
                    format!("{:.3} deg", r.rotation_error_deg),
                );
                row(
                    "registration: translation error",
                    format!("{:.2} cm", r.translation_error_m * 100.0),
                );
                row(
                    "registration: scale error",
                    format!("{:.3} %", r.scale_error_rel * 100.0),
                );
                row(
                    "registration: rms residual",
                    r.rms_residual_m
                        .map_or("-".into(), |v| format!("{:.2} cm", v * 100.0)),
                );
            }
            Part::NotProduced { missing: m } => row("registration", missing(m)),
        }
        match &self.segmentation {
            Part::Scored(s) => row(
                "segmentation: precision/recall/F1",
                format!("{:.4} / {:.4} / {:.4}", s.precision, s.recall, s.f1),
            ),
            Part::NotProduced { missing: m } => row("segmentation", missing(m)),
        }
        match &self.depth {
            Part::Scored(d) => {
                row("depth: error", stats_text(&d.depth_error_m, 100.0, "cm"));
                row(
                    "depth: error (disparity steps)",
                    stats_text(&d.disparity_error_steps, 1.0, "steps"),
                );
                row(
                    "depth: flight time covered",
                    format!("{:.1} %", d.flight_time_covered * 100.0),
                );
            }
            Part::NotProduced { missing: m } => row("depth", missing(m)),
        }
        for (prefix, part) in [
            ("trajectories", &self.trajectories),
            ("traj. event frame", &self.trajectories_event),
        ] {
            match part {
                Part::Scored(t) => {
                    row(
                        &format!("{prefix}: matched"),
                        format!(
                            "{}/{} ({:.1} %; nearest output: {}){}",
                            t.matched,
                            t.true_count,
                            t.match_rate * 100.0,
                            t.matched_nearest,
                            if t.unobservable > 0 {
                                format!(", {} not observable", t.unobservable)
                            } else {
                                String::new()
                            }
                        ),
                    );
                    row(
                        &format!("{prefix}: switches/merges"),
                        format!("{} / {}", t.identity_switches, t.merges),
                    );
                    row(
                        &format!("{prefix}: spurious"),
                        format!(
                            "{}/{} ({:.1} %), {} fragments",
                            t.spurious,
                            t.output_count,
                            t.spurious_rate * 100.0,
                            t.fragments
                        ),
                    );
                    row(
                        &format!("{prefix}: 3D error"),
                        stats_text(&t.error_m, 100.0, "cm"),
                    );
                }
                Part::NotProduced { missing: m } => row(prefix, missing(m)),
            }
        }
        match &self.visits {
            Part::Scored(v) => {
                row(
                    "visits: precision/recall",
                    format!(
                        "{:.3} / {:.3} ({} of {} true, {} output)",
                        v.precision, v.recall, v.matched, v.true_count, v.output_count
                    ),
                );
                row(
                    "visits: entry error",
                    stats_text(&v.entry_error_s, 1.0, "s"),
                );
                row("visits: exit error", stats_text(&v.exit_error_s, 1.0, "s"));
            }
            Part::NotProduced { missing: m } => row("visits", missing(m)),
        }
        out
    }
}

fn not_produced<T>(name: &str) -> Part<T> {
    Part::NotProduced {
        missing: name.to_string(),
    }
}

/// Scores the file-based parts of a result directory (markers, registration,
/// trajectories, visits) against `truth_dir`; segmentation and depth (which need the
/// bag) are left `NotProduced` for the caller to fill in.
pub fn score_files(result_dir: &Path, truth_dir: &Path) -> Result<ScoreReport> {
    let read_truth = |name: &str| -> Result<String> {
        let path = truth_dir.join(name);
        std::fs::read_to_string(&path).map_err(|e| SimError::Read {
            path,
            message: e.to_string(),
        })
    };
    let show = |p: &Path| p.display().to_string();
    let markers_path = result_dir.join("markers.json");
    let markers = match read_optional(&markers_path)? {
        Some(text) => {
            let truth: Vec<TruthMarker> =
                parse_json(&read_truth("markers.json")?, "truth/markers.json")?;
            Part::Scored(score_markers(
                &truth,
                &parse_json(&text, &show(&markers_path))?,
            ))
        }
        None => not_produced("markers.json"),
    };
    let reg_path = result_dir.join("registration.json");
    let registration = match read_optional(&reg_path)? {
        Some(text) => {
            let truth: TruthSimilarity =
                parse_json(&read_truth("similarity.json")?, "truth/similarity.json")?;
            Part::Scored(score_registration(
                &truth,
                &parse_json(&text, &show(&reg_path))?,
            ))
        }
        None => not_produced("registration.json"),
    };
    let traj_path = result_dir.join("trajectories.csv");
    let traj_text = read_optional(&traj_path)?;
    let trajectories = match &traj_text {
        Some(text) => {
            let truth = parse_trajectories(
                &read_truth("trajectories_world.csv")?,
                "truth/trajectories_world.csv",
            )?;
            Part::Scored(score_trajectories(
                &truth,
                &parse_trajectories(text, &show(&traj_path))?,
            ))
        }
        None => not_produced("trajectories.csv"),
    };
    let result_registration: Option<ResultRegistration> = match read_optional(&reg_path)? {
        Some(text) => Some(parse_json(&text, &show(&reg_path))?),
        None => None,
    };
    let trajectories_event = match &traj_text {
        Some(text) => {
            match event_frame_tracks(text, &show(&traj_path), result_registration.as_ref())? {
                Some(output) => {
                    let truth = parse_trajectories(
                        &read_truth("trajectories_event.csv")?,
                        "truth/trajectories_event.csv",
                    )?;
                    let scene =
                        SceneParams::from_yaml(&read_truth("scene.yaml")?, "truth/scene.yaml")?;
                    let rig = Rig::new(&scene.rig)?;
                    Part::Scored(score_trajectories_observed(
                        &truth,
                        &observable_samples(&truth, &rig),
                        TRAJECTORY_MIN_OBSERVABLE_S,
                        &output,
                    ))
                }
                None => not_produced("registration.json (trajectories.csv is in the world frame)"),
            }
        }
        None => not_produced("trajectories.csv"),
    };
    let visits_path = result_dir.join("visits.csv");
    let visits = match read_optional(&visits_path)? {
        Some(text) => {
            let truth = parse_visits(&read_truth("visits.csv")?, "truth/visits.csv")?;
            Part::Scored(score_visits(
                &truth,
                &parse_visits(&text, &show(&visits_path))?,
            ))
        }
        None => not_produced("visits.csv"),
    };
    Ok(ScoreReport {
        markers,
        registration,
        segmentation: not_produced("bag/ (/left|right/insect_events)"),
        depth: not_produced("bag/ (/insect_points)"),
        trajectories,
        trajectories_event,
        visits,
    })
}
