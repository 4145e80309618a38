//! `beeline score RESULT_DIR --truth SESSION/truth [--json OUT]`: accuracy of a
//! `beeline run` result against the simulator's truth (metrics: beeline_sim::score).

use anyhow::Context;
use beeline_msgs::ros::EventPacket;
use beeline_runtime::bag::BagReader;
use beeline_sim::score::{
    attribute_depth_point, count_segmentation, flight_bins, parse_stays, read_optional,
    score_depth, score_files, segmentation_score, stay_at, DepthSample, EventKey, Part,
    ScoreReport, StayRow, Tracks, DEPTH_COVERAGE_BIN_S,
};
use beeline_sim::{Label, SourceClass};
use clap::Args;
use event_codec::{EventColumns, Evt3Decoder, Geometry, RawHeader, TriggerColumns};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet, HashSet};
use std::path::{Path, PathBuf};

/// Per insect id, coverage bins (`DEPTH_COVERAGE_BIN_S`).
type InsectBins = BTreeMap<u32, BTreeSet<i64>>;

/// An insect is "slow" in a bin below this true speed, m/s: above the sway of a flower it
/// sits on (1.2 cm at up to 1.2 Hz in the simulator, ≤ 0.09 m/s) and below the slowest
/// cruise (0.5 m/s); only for the breakdown of uncovered time.
const SLOW_SPEED_MPS: f64 = 0.2;

/// Arguments of `beeline score`.
#[derive(Debug, Args)]
pub struct ScoreArgs {
    /// Output directory of `beeline run`.
    pub result_dir: PathBuf,
    /// The session's `truth/` directory (written by `beeline sim`).
    #[arg(long)]
    pub truth: PathBuf,
    /// Also write the scores as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Runs `beeline score`.
pub fn run_score(args: &ScoreArgs) -> anyhow::Result<()> {
    let (report, coverage) = score_with_coverage(&args.result_dir, &args.truth)?;
    print!("{}", report.table());
    if let Some(c) = &coverage {
        print!("{}", c.table());
    }
    if let Some(path) = &args.json {
        let mut value = serde_json::to_value(&report)?;
        if let (Some(c), Some(object)) = (&coverage, value.as_object_mut()) {
            object.insert("depth_coverage".into(), serde_json::to_value(c)?);
        }
        let text = serde_json::to_string_pretty(&value)?;
        std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// Where the flight time lies that depth points do (not) cover, in coverage bins
/// (`DEPTH_COVERAGE_BIN_S`) of one insect each. The score's "flight time covered" counts
/// the bins in which both cameras saw the insect (stereo needs both views); a bin the left
/// camera alone saw (the insect outside the right image or hidden from it) cannot have a
/// point from any stereo method.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DepthCoverage {
    /// Bins with events of the insect in the left camera (the denominator before the
    /// both-camera definition).
    pub bins_seen_left: usize,
    /// Bins with events of the insect in both cameras (the score's denominator).
    pub bins_seen_both: usize,
    /// Bins seen by the left camera only.
    pub bins_left_only: usize,
    /// Share of `bins_seen_left` with points (the figure before the both-camera
    /// definition).
    pub covered_of_seen_left: f64,
    /// Bins seen by both without a point, where segmentation kept none of the insect's
    /// events of that bin in one camera (0 when the run has no insect_events).
    pub uncovered_segmented_out_one: usize,
    /// Bins seen by both without a point, where segmentation kept none of the insect's
    /// events of that bin in either camera.
    pub uncovered_segmented_out_both: usize,
    /// Bins seen by both, with kept insect events in both cameras, without a point.
    pub uncovered_unmatched: usize,
    /// Of the bins seen by both without a point, those in which the true insect moved
    /// slower than `SLOW_SPEED_MPS` (landed or hovering).
    pub uncovered_slow: usize,
    /// Of the bins seen by both without a point, those in a landed and in a hovering stay
    /// (`truth/stays.csv`; `None` without it).
    pub uncovered_stays: Option<(usize, usize)>,
    /// Bins seen by both that lie in a landed stay (`truth/stays.csv`), left out of the
    /// flight time (`None`: the session has no stays.csv, nothing left out).
    pub landed_bins: Option<usize>,
    /// Share of all the bins seen by both with a point, landed stays included (the
    /// headline figure before stays.csv).
    pub covered_with_landed: f64,
}

impl DepthCoverage {
    /// Lines in the style of `ScoreReport::table`.
    pub fn table(&self) -> String {
        let share = |n: usize| 100.0 * n as f64 / self.bins_seen_both.max(1) as f64;
        [
            (
                "depth: covered of left-seen time",
                format!(
                    "{:.1} % ({} bins, {} seen by the left camera only)",
                    self.covered_of_seen_left * 100.0,
                    self.bins_seen_left,
                    self.bins_left_only
                ),
            ),
            (
                "depth: uncovered, both saw it",
                format!(
                    "{:.1} % segmented out in one camera, {:.1} % in both, {:.1} % kept but \
                     unmatched (of {} bins)",
                    share(self.uncovered_segmented_out_one),
                    share(self.uncovered_segmented_out_both),
                    share(self.uncovered_unmatched),
                    self.bins_seen_both
                ),
            ),
            (
                "depth: uncovered, insect slow",
                format!(
                    "{:.1} % (under {SLOW_SPEED_MPS} m/s: landed or hovering)",
                    share(self.uncovered_slow)
                ),
            ),
            (
                "depth: uncovered, at flowers",
                match self.uncovered_stays {
                    Some((landed, hovering)) => format!(
                        "{:.1} % landed, {:.1} % hovering",
                        share(landed),
                        share(hovering)
                    ),
                    None => "no truth/stays.csv".to_string(),
                },
            ),
            (
                "depth: covered incl. landed stays",
                match self.landed_bins {
                    Some(n) => format!(
                        "{:.1} % ({n} bins of landed stays, left out of the flight time)",
                        self.covered_with_landed * 100.0
                    ),
                    None => "no truth/stays.csv: nothing left out".to_string(),
                },
            ),
        ]
        .iter()
        .map(|(name, value)| format!("{name:<34} {value}\n"))
        .collect()
    }
}

/// All parts: the file-based ones from the library, segmentation and depth from the bag.
#[allow(dead_code)] // the binary calls `score_with_coverage`; tests/score_metrics.rs this
pub fn score(result_dir: &Path, truth_dir: &Path) -> anyhow::Result<ScoreReport> {
    Ok(score_with_coverage(result_dir, truth_dir)?.0)
}

/// The bin of a time in µs from the measurement start.
fn coverage_bin(t_us: i64) -> i64 {
    (t_us as f64 * 1e-6 / DEPTH_COVERAGE_BIN_S).floor() as i64
}

/// Per insect, the bins of its truth events for which `keep` holds.
fn insect_bins(truth: &[(EventKey, Label)], keep: impl Fn(&EventKey) -> bool) -> InsectBins {
    let mut bins = InsectBins::new();
    for (key, label) in truth {
        if label.class == SourceClass::Insect && keep(key) {
            bins.entry(label.source_id)
                .or_default()
                .insert(coverage_bin(key.0));
        }
    }
    bins
}

/// The bins of `a` that are also in `b`, per insect.
fn intersect(a: &InsectBins, b: &InsectBins) -> InsectBins {
    a.iter()
        .filter_map(|(id, bins)| {
            let other = b.get(id)?;
            Some((*id, bins.intersection(other).copied().collect()))
        })
        .collect()
}

fn as_lists(bins: &InsectBins) -> BTreeMap<u32, Vec<i64>> {
    bins.iter()
        .map(|(id, b)| (*id, b.iter().copied().collect()))
        .collect()
}

fn count(bins: &InsectBins) -> usize {
    bins.values().map(BTreeSet::len).sum()
}

/// The coverage breakdown: `seen` and `kept` per camera (left, right), `kept` `None`
/// without segmentation output.
fn depth_coverage(
    points: &[DepthSample],
    truth_event: &Tracks,
    seen: &[InsectBins; 2],
    kept: &[Option<InsectBins>; 2],
    stays: Option<&[StayRow]>,
) -> DepthCoverage {
    let mut covered = InsectBins::new();
    for p in points {
        if let Some((id, _)) = attribute_depth_point(p, truth_event) {
            covered
                .entry(id)
                .or_default()
                .insert((p.t_s / DEPTH_COVERAGE_BIN_S).floor() as i64);
        }
    }
    let both = intersect(&seen[0], &seen[1]);
    let (mut out_one, mut out_both, mut unmatched, mut slow) = (0, 0, 0, 0);
    let (mut landed, mut hovering) = (0, 0);
    for (id, bins) in &both {
        for bin in bins {
            if covered.get(id).is_some_and(|c| c.contains(bin)) {
                continue;
            }
            let kept_by = |k: &Option<InsectBins>| {
                k.as_ref()
                    .is_none_or(|k| k.get(id).is_some_and(|b| b.contains(bin)))
            };
            if bin_speed_mps(truth_event, *id, *bin).is_some_and(|v| v < SLOW_SPEED_MPS) {
                slow += 1;
            }
            if let Some(stay) = stays.and_then(|s| stay_at(s, *id, *bin)) {
                if stay.landed {
                    landed += 1;
                } else {
                    hovering += 1;
                }
            }
            match kept.iter().filter(|k| kept_by(k)).count() {
                2 => unmatched += 1,
                1 => out_one += 1,
                _ => out_both += 1,
            }
        }
    }
    let covered_left = count(&intersect(&seen[0], &covered));
    DepthCoverage {
        bins_seen_left: count(&seen[0]),
        bins_seen_both: count(&both),
        bins_left_only: count(&seen[0]) - count(&both),
        covered_of_seen_left: covered_left as f64 / count(&seen[0]).max(1) as f64,
        uncovered_segmented_out_one: out_one,
        uncovered_segmented_out_both: out_both,
        uncovered_slow: slow,
        uncovered_unmatched: unmatched,
        uncovered_stays: stays.map(|_| (landed, hovering)),
        landed_bins: None,
        covered_with_landed: 0.0,
    }
}

/// The true mean speed of insect `id` over coverage bin `bin`, m/s.
fn bin_speed_mps(truth_event: &Tracks, id: u32, bin: i64) -> Option<f64> {
    let track = truth_event.get(&id)?;
    let (t0, t1) = (
        bin as f64 * DEPTH_COVERAGE_BIN_S,
        (bin + 1) as f64 * DEPTH_COVERAGE_BIN_S,
    );
    let (a, b) = (track.at(t0)?, track.at(t1)?);
    let d = [0, 1, 2].map(|k| b[k] - a[k]);
    Some((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() / DEPTH_COVERAGE_BIN_S)
}

/// `score`, with the depth coverage breakdown when the run has depth points.
pub fn score_with_coverage(
    result_dir: &Path,
    truth_dir: &Path,
) -> anyhow::Result<(ScoreReport, Option<DepthCoverage>)> {
    let mut report = score_files(result_dir, truth_dir)?;
    let bag = result_dir.join("bag");
    if !bag.exists() {
        return Ok((report, None));
    }
    let offset_ns = measurement_offset_ns(result_dir)?;
    let session = truth_dir.join("..");
    let bag_events = read_bag(&bag)?;
    let (mut tp, mut fp, mut fn_) = (0, 0, 0);
    let mut seen: [InsectBins; 2] = Default::default();
    let mut kept_bins: [Option<InsectBins>; 2] = [None, None];
    let mut any_topic = false;
    for (c, camera) in ["left", "right"].into_iter().enumerate() {
        let truth = truth_events(&session, truth_dir, camera)?;
        seen[c] = insect_bins(&truth, |_| true);
        if let Some(kept) = bag_events.insect_events.get(camera) {
            any_topic = true;
            // Packets carry measurement stamps (offset by `measurement_offset_ns`); the
            // truth counts from the recording start. Shift only when the decoded times
            // are on the stamp clock.
            let offset_us = offset_ns.map_or(0, |o| o / 1000);
            let on_stamp_clock = kept
                .iter()
                .map(|k| k.0)
                .min()
                .is_some_and(|t| t >= offset_us);
            let shift_us = if on_stamp_clock { offset_us } else { 0 };
            let kept: Vec<EventKey> = kept.iter().map(|&(t, x, y)| (t - shift_us, x, y)).collect();
            let (a, b, c_) = count_segmentation(&truth, &kept);
            tp += a;
            fp += b;
            fn_ += c_;
            let kept: HashSet<EventKey> = kept.into_iter().collect();
            kept_bins[c] = Some(insect_bins(&truth, |k| kept.contains(k)));
        }
    }
    if any_topic {
        report.segmentation = Part::Scored(segmentation_score(tp, fp, fn_));
    }
    let mut coverage = None;
    if let Some(rig) = bag_events.rig {
        let truth_event = beeline_sim::score::parse_trajectories(
            &std::fs::read_to_string(truth_dir.join("trajectories_event.csv")).with_context(
                || format!("reading {}/trajectories_event.csv", truth_dir.display()),
            )?,
            "truth/trajectories_event.csv",
        )?;
        let offset_s = offset_ns.unwrap_or(0) as f64 * 1e-9;
        let points: Vec<_> = bag_events
            .points
            .iter()
            .map(|p| DepthSample {
                t_s: p.t_s - offset_s,
                xyz_m: p.xyz_m,
            })
            .collect();
        // Flight time stereo can cover: bins in which both cameras saw the insect, less
        // its landed stays (sessions written before truth/stays.csv existed: all of them).
        let both = as_lists(&intersect(&seen[0], &seen[1]));
        let stays = match read_optional(&truth_dir.join("stays.csv"))? {
            Some(text) => Some(parse_stays(&text, "truth/stays.csv")?),
            None => None,
        };
        let (flight, landed_bins) = match &stays {
            Some(stays) => flight_bins(&both, stays),
            None => (both.clone(), 0),
        };
        let depth = score_depth(&points, &truth_event, &flight, rig.0, rig.1);
        let with_landed = if stays.is_some() {
            score_depth(&points, &truth_event, &both, rig.0, rig.1).flight_time_covered
        } else {
            depth.flight_time_covered
        };
        report.depth = Part::Scored(depth);
        let mut c = depth_coverage(&points, &truth_event, &seen, &kept_bins, stays.as_deref());
        c.landed_bins = stays.is_some().then_some(landed_bins);
        c.covered_with_landed = with_landed;
        coverage = Some(c);
    }
    Ok((report, coverage))
}

fn measurement_offset_ns(result_dir: &Path) -> anyhow::Result<Option<i64>> {
    let path = result_dir.join("run.json");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(None);
    };
    let value: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    Ok(value
        .get("measurement_offset_ns")
        .and_then(serde_json::Value::as_i64))
}

/// The truth events of `meas/{camera}.raw` with their labels.
fn truth_events(
    session: &Path,
    truth_dir: &Path,
    camera: &str,
) -> anyhow::Result<Vec<(EventKey, beeline_sim::Label)>> {
    let raw_path = session.join(format!("meas/{camera}.raw"));
    let bytes =
        std::fs::read(&raw_path).with_context(|| format!("reading {}", raw_path.display()))?;
    let (header, offset) = RawHeader::parse(&bytes)
        .with_context(|| format!("parsing the header of {}", raw_path.display()))?;
    let mut decoder = Evt3Decoder::new(header.geometry);
    let (mut events, mut triggers) = (EventColumns::default(), TriggerColumns::default());
    decoder.decode(&bytes[offset..], &mut events, &mut triggers);
    let label_name = format!("labels/meas_{camera}.bin");
    let label_path = truth_dir.join(&label_name);
    let label_bytes =
        std::fs::read(&label_path).with_context(|| format!("reading {}", label_path.display()))?;
    let labels = beeline_sim::session::read_labels(&label_bytes, &label_name)?;
    anyhow::ensure!(
        labels.len() == events.len(),
        "{}: {} labels for {} events of {}",
        label_path.display(),
        labels.len(),
        events.len(),
        raw_path.display()
    );
    Ok((0..events.len())
        .map(|i| ((events.t_us[i], events.x[i], events.y[i]), labels[i]))
        .collect())
}

struct BagPoint {
    t_s: f64,
    xyz_m: [f64; 3],
}

#[derive(Default)]
struct BagEvents {
    /// Per camera, (t_us as decoded, x, y) of the kept insect events.
    insect_events: BTreeMap<&'static str, Vec<EventKey>>,
    points: Vec<BagPoint>,
    /// (focal_px, baseline_m) of the depth node, when it published points.
    rig: Option<(f64, f64)>,
}

fn read_bag(bag: &Path) -> anyhow::Result<BagEvents> {
    let reader = BagReader::open(bag).with_context(|| format!("opening bag {}", bag.display()))?;
    let mut out = BagEvents::default();
    let mut decoders: BTreeMap<&'static str, Evt3Decoder> = BTreeMap::new();
    let (mut events, mut triggers) = (EventColumns::default(), TriggerColumns::default());
    for message in reader.messages() {
        let message = message.with_context(|| format!("reading bag {}", bag.display()))?;
        let camera = match message.topic_name.as_ref() {
            "/left/insect_events" => "left",
            "/right/insect_events" => "right",
            "/insect_points" => {
                let points: beeline_msgs::depth::InsectPoints =
                    beeline_msgs::from_cdr(&message.data)
                        .with_context(|| format!("/insect_points at {} ns", message.log_time_ns))?;
                out.rig = Some((points.focal_px, points.baseline_m));
                out.points.extend(points.points.iter().map(|p| BagPoint {
                    t_s: p.t_ns as f64 * 1e-9,
                    xyz_m: [f64::from(p.x_m), f64::from(p.y_m), f64::from(p.z_m)],
                }));
                continue;
            }
            _ => continue,
        };
        let packet: EventPacket = beeline_msgs::from_cdr(&message.data)
            .with_context(|| format!("{} at {} ns", message.topic_name, message.log_time_ns))?;
        let decoder = decoders
            .entry(camera)
            .or_insert_with(|| Evt3Decoder::new(Geometry::new(packet.width, packet.height).ok()));
        events.clear();
        triggers.clear();
        decoder.decode(&packet.events, &mut events, &mut triggers);
        let kept = out.insect_events.entry(camera).or_default();
        kept.extend((0..events.len()).map(|i| (events.t_us[i], events.x[i], events.y[i])));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests may unwrap (house rules)
    use super::*;
    use beeline_sim::score::Track;

    /// Exact: the shares below are ratios of small bin counts.
    const EXACT_TOLERANCE: f64 = 1e-12;

    fn bins(list: &[i64]) -> InsectBins {
        BTreeMap::from([(0, list.iter().copied().collect())])
    }

    /// One insect sitting still at (0, 0, 1) m for the first 30 ms, then flying off along
    /// x at 1 m/s; points at its true position in the given bins.
    fn scene(point_bins: &[i64]) -> (Tracks, Vec<DepthSample>) {
        let t_s: Vec<f64> = (0..=80).map(|i| f64::from(i) * 1e-3).collect();
        let xyz_m = t_s
            .iter()
            .map(|&t| [(t - 0.03).max(0.0), 0.0, 1.0])
            .collect();
        let points = point_bins
            .iter()
            .map(|&b| {
                let t = (b as f64 + 0.5) * DEPTH_COVERAGE_BIN_S;
                DepthSample {
                    t_s: t,
                    xyz_m: [(t - 0.03).max(0.0), 0.0, 1.0],
                }
            })
            .collect();
        (BTreeMap::from([(0, Track { t_s, xyz_m })]), points)
    }

    #[test]
    fn uncovered_bins_are_split_by_cause() {
        let (truth, points) = scene(&[1, 5]);
        // Left sees bins 0..=6, right 1..=6: bin 0 is left-only.
        let seen = [bins(&[0, 1, 2, 3, 4, 5, 6]), bins(&[1, 2, 3, 4, 5, 6])];
        // Segmentation: bin 2 kept in neither camera, bin 3 in the left only, bins 4
        // and 6 kept in both but without points.
        let kept = [Some(bins(&[0, 1, 3, 4, 5, 6])), Some(bins(&[1, 4, 5, 6]))];
        let c = depth_coverage(&points, &truth, &seen, &kept, None);
        assert_eq!(c.bins_seen_left, 7);
        assert_eq!(c.bins_seen_both, 6);
        assert_eq!(c.bins_left_only, 1);
        assert!((c.covered_of_seen_left - 2.0 / 7.0).abs() < EXACT_TOLERANCE);
        assert_eq!(c.uncovered_segmented_out_both, 1);
        assert_eq!(c.uncovered_segmented_out_one, 1);
        assert_eq!(c.uncovered_unmatched, 2);
        // Bins 2 (20-30 ms) is still; bins 3, 4, 6 are at 1 m/s.
        assert_eq!(c.uncovered_slow, 1);
        assert_eq!(c.uncovered_stays, None);
        // Landed over bin 2, hovering over bins 3-4 (middles 35 and 45 ms), another
        // insect landed over bin 6: uncovered, one bin landed and two hovering.
        let stay = |trajectory_id, landed, t_start_s, t_end_s| StayRow {
            trajectory_id,
            flower_id: 0,
            landed,
            t_start_s,
            t_end_s,
        };
        let stays = [
            stay(0, true, 0.02, 0.03),
            stay(0, false, 0.031, 0.049),
            stay(7, true, 0.06, 0.07),
        ];
        let c = depth_coverage(&points, &truth, &seen, &kept, Some(&stays));
        assert_eq!(c.uncovered_stays, Some((1, 2)));
        // Without segmentation output every uncovered bin counts as unmatched.
        let c = depth_coverage(&points, &truth, &seen, &[None, None], None);
        assert_eq!(c.uncovered_unmatched, 4);
        assert_eq!(
            c.uncovered_segmented_out_one + c.uncovered_segmented_out_both,
            0
        );
    }

    #[test]
    fn a_point_far_from_the_insect_covers_nothing() {
        let (truth, mut points) = scene(&[1]);
        points[0].xyz_m[0] += 2.0 * beeline_sim::score::DEPTH_ATTRIBUTION_RADIUS_M;
        let seen = [bins(&[1]), bins(&[1])];
        let c = depth_coverage(&points, &truth, &seen, &[None, None], None);
        assert!(c.covered_of_seen_left.abs() < EXACT_TOLERANCE);
        assert_eq!(c.uncovered_unmatched, 1);
    }
}
