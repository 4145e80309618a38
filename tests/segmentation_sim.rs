//! The segmentation classifier on simulated measurement recordings: precision and
//! recall of insect events against the simulator's per-event labels.
//!
//! `insect_events_are_found_with_stated_precision_and_recall` is the short regression
//! guard (one seed, one camera). `robustness_table` (ignored: minutes) prints the
//! per-camera table of the node README:
//!
//! ```text
//! cargo test -p beeline --test segmentation_sim -- --ignored --nocapture
//! ```
//!
//! Environment: `SEGMENTATION_SEEDS` (default `1,2,3,4,5`), `SEGMENTATION_PRESETS`
//! (default `small`; `small,default` for both), `SEGMENTATION_PARAMS` (parameter sets
//! separated by `;`, each `name=value,name=value`, scored side by side on the same
//! renders; default: the node's defaults), `SEGMENTATION_SCENES` (default
//! `base,strong,noise`), `SEGMENTATION_CACHE` (a directory where renders are stored and
//! read back, so that comparing parameter sets does not render again).
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (house rules)

use beeline_runtime::node::NodeConfig;
use beeline_runtime::params::{ParamSet, ParamValue};
use beeline_sim::render::{render_recording, EventSink, Label, Recording, SourceClass};
use beeline_sim::rig::Camera;
use beeline_sim::{Scene, SceneParams, WindLevel};
use event_codec::EventColumns;
use segmentation::core::{Classifier, ClassifierSettings, EventClass};

/// The classifier before the speed-ups, frozen (test-only).
#[path = "../nodes/segmentation/tests/reference/mod.rs"]
mod reference;

/// Measured on the small preset, left camera, seed 1, default parameters: see
/// `SEED_1_*`. The guard allows 0.02 below each measured figure: enough for
/// floating-point differences across platforms (the classifier is deterministic), small
/// enough to catch a real regression.
const SEED_1_PRECISION: f64 = 0.987;
const SEED_1_RECALL: f64 = 0.968;
/// Slack under the measured figures (see above).
const REGRESSION_SLACK: f64 = 0.02;

fn settings(params: ParamSet) -> ClassifierSettings {
    let config = NodeConfig {
        name: "segmentation".into(),
        namespace: "/left".into(),
        params,
    };
    segmentation::config::from_node_config(&config).unwrap().0
}

/// True/false positives and false negatives of the insect class.
#[derive(Debug, Default, Clone, Copy)]
struct Score {
    tp: u64,
    fp: u64,
    fn_: u64,
    /// False positives that were plant events (the rest were noise or markers).
    fp_plant: u64,
    /// False negatives taken for noise (the rest were taken for plant).
    fn_noise: u64,
    /// False positives labelled plant within `TRAILING_EDGE_PX` and `TRAILING_EDGE_US`
    /// after a true insect event: most likely the insect uncovering the plant (the
    /// simulator labels an event with what the pixel shows after the change).
    fp_plant_after_insect: u64,
    /// False positives in tracks where most insect events are false (the classifier took
    /// a plant for an insect), the rest were in tracks of real insects (what is next to
    /// an insect).
    fp_in_plant_tracks: u64,
}

/// Neighbourhood radius (px) and age (µs) of the trailing-edge diagnostic: an insect a
/// few pixels wide crosses a pixel in a few milliseconds at the speeds of the presets.
const TRAILING_EDGE_PX: usize = 2;
const TRAILING_EDGE_US: i64 = 10_000;

impl Score {
    fn add(&mut self, other: Score) {
        self.tp += other.tp;
        self.fp += other.fp;
        self.fn_ += other.fn_;
        self.fp_plant += other.fp_plant;
        self.fn_noise += other.fn_noise;
        self.fp_plant_after_insect += other.fp_plant_after_insect;
        self.fp_in_plant_tracks += other.fp_in_plant_tracks;
    }
    fn precision(&self) -> f64 {
        self.tp as f64 / (self.tp + self.fp).max(1) as f64
    }
    fn recall(&self) -> f64 {
        self.tp as f64 / (self.tp + self.fn_).max(1) as f64
    }
    fn f1(&self) -> f64 {
        let (p, r) = (self.precision(), self.recall());
        if p + r > 0.0 {
            2.0 * p * r / (p + r)
        } else {
            0.0
        }
    }
}

/// One camera of a rendered measurement recording: the events and their truth classes.
#[derive(Debug, Default)]
struct Rendered {
    width: usize,
    height: usize,
    t_us: Vec<i64>,
    x: Vec<u16>,
    y: Vec<u16>,
    class: Vec<SourceClass>,
}

/// Collects the rendered blocks.
struct CollectingSink<'a>(&'a mut Rendered);

impl EventSink for CollectingSink<'_> {
    fn write_block(
        &mut self,
        events: &EventColumns,
        labels: &[Label],
    ) -> beeline_sim::error::Result<()> {
        let n = events.len().min(labels.len());
        self.0.t_us.extend_from_slice(&events.t_us[..n]);
        self.0.x.extend_from_slice(&events.x[..n]);
        self.0.y.extend_from_slice(&events.y[..n]);
        self.0.class.extend(labels[..n].iter().map(|l| l.class));
        Ok(())
    }
}

/// FNV-1a of the scene parameters' debug text: the cache key of a render, so a change of
/// a preset renders again.
fn params_key(params: &SceneParams) -> u64 {
    format!("{params:?}")
        .bytes()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        })
}

/// Renders one camera of the measurement recording, or reads it back from the directory
/// `SEGMENTATION_CACHE` names (when set) where an earlier run stored it: rendering
/// dominates the time of the table, and the classifier is what is being compared.
fn render(params: &SceneParams, seed: u64, camera: Camera) -> Rendered {
    let cache = std::env::var_os("SEGMENTATION_CACHE").map(|dir| {
        std::path::PathBuf::from(dir).join(format!(
            "{:016x}-{seed}-{}.bin",
            params_key(params),
            camera.name()
        ))
    });
    let width = usize::try_from(params.rig.width_px).unwrap();
    let height = usize::try_from(params.rig.height_px).unwrap();
    if let Some(bytes) = cache.as_ref().and_then(|path| std::fs::read(path).ok()) {
        // Records of 13 bytes: t_us (i64 LE), x, y (u16 LE), class code.
        let mut r = Rendered {
            width,
            height,
            ..Rendered::default()
        };
        for rec in bytes.chunks_exact(13) {
            r.t_us
                .push(i64::from_le_bytes(rec[0..8].try_into().unwrap()));
            r.x.push(u16::from_le_bytes(rec[8..10].try_into().unwrap()));
            r.y.push(u16::from_le_bytes(rec[10..12].try_into().unwrap()));
            r.class.push(SourceClass::ALL[usize::from(rec[12])]);
        }
        return r;
    }
    let scene = Scene::build(params, seed).unwrap();
    let mut r = Rendered {
        width,
        height,
        ..Rendered::default()
    };
    render_recording(
        &scene,
        params,
        Recording::Measurement,
        camera,
        seed,
        &mut CollectingSink(&mut r),
    )
    .unwrap();
    if let Some(path) = cache {
        let mut bytes = Vec::with_capacity(r.t_us.len() * 13);
        for i in 0..r.t_us.len() {
            bytes.extend_from_slice(&r.t_us[i].to_le_bytes());
            bytes.extend_from_slice(&r.x[i].to_le_bytes());
            bytes.extend_from_slice(&r.y[i].to_le_bytes());
            bytes.push(r.class[i] as u8);
        }
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, bytes).unwrap();
    }
    r
}

/// Renders one camera of the measurement recording and scores every settings set on it.
fn score_recording(
    params: &SceneParams,
    seed: u64,
    camera: Camera,
    settings: &[ClassifierSettings],
) -> Vec<Score> {
    let r = render(params, seed, camera);
    let (width, height) = (r.width, r.height);
    // Last true insect event per pixel, µs (the trailing-edge diagnostic).
    let mut last_insect_us = vec![i64::MIN / 4; width * height];
    let insect_just_before = |last: &[i64], t_us: i64, x: usize, y: usize| {
        (y.saturating_sub(TRAILING_EDGE_PX)..=(y + TRAILING_EDGE_PX).min(height - 1)).any(|ny| {
            (x.saturating_sub(TRAILING_EDGE_PX)..=(x + TRAILING_EDGE_PX).min(width - 1))
                .any(|nx| t_us - last[ny * width + nx] <= TRAILING_EDGE_US)
        })
    };
    let (w16, h16) = (
        u16::try_from(width).unwrap(),
        u16::try_from(height).unwrap(),
    );
    let mut classifiers: Vec<Classifier> = settings
        .iter()
        .map(|s| Classifier::new(*s, w16, h16))
        .collect();
    let mut scores = vec![Score::default(); settings.len()];
    // Per classifier: (true, false) insect events per track.
    let mut per_track: Vec<std::collections::HashMap<u64, (u64, u64)>> =
        vec![Default::default(); settings.len()];
    for i in 0..r.t_us.len() {
        let (t_us, truth_class) = (r.t_us[i], r.class[i]);
        let (x, y) = (usize::from(r.x[i]), usize::from(r.y[i]));
        let after_insect =
            truth_class == SourceClass::Plant && insect_just_before(&last_insect_us, t_us, x, y);
        if truth_class == SourceClass::Insect {
            last_insect_us[y * width + x] = t_us;
        }
        let truth = truth_class == SourceClass::Insect;
        for ((classifier, score), tracks) in
            classifiers.iter_mut().zip(&mut scores).zip(&mut per_track)
        {
            let class = classifier.classify(t_us, r.x[i], r.y[i]);
            if class == EventClass::Insect {
                if let Some(track) = classifier.last_track() {
                    let entry = tracks.entry(track).or_default();
                    if truth {
                        entry.0 += 1;
                    } else {
                        entry.1 += 1;
                    }
                }
            }
            match (class == EventClass::Insect, truth) {
                (true, true) => score.tp += 1,
                (true, false) => {
                    score.fp += 1;
                    score.fp_plant += u64::from(truth_class == SourceClass::Plant);
                    score.fp_plant_after_insect += u64::from(after_insect);
                }
                (false, true) => {
                    score.fn_ += 1;
                    score.fn_noise += u64::from(class == EventClass::Noise);
                }
                _ => {}
            }
        }
    }
    for (score, tracks) in scores.iter_mut().zip(&per_track) {
        score.fp_in_plant_tracks = tracks.values().filter(|(t, f)| f > t).map(|(_, f)| f).sum();
    }
    scores
}

#[test]
fn insect_events_are_found_with_stated_precision_and_recall() {
    // One seed, one camera keeps the test short (rendering dominates); the README has
    // the robustness table.
    let seed = 1;
    let score = score_recording(
        &SceneParams::small(),
        seed,
        Camera::Left,
        &[settings(ParamSet::new())],
    )[0];
    let (precision, recall) = (score.precision(), score.recall());
    eprintln!(
        "seed {seed}: precision {precision:.3}, recall {recall:.3}, F1 {:.3}",
        score.f1()
    );
    assert!(
        precision >= SEED_1_PRECISION - REGRESSION_SLACK,
        "seed {seed}: precision {precision:.3}"
    );
    assert!(
        recall >= SEED_1_RECALL - REGRESSION_SLACK,
        "seed {seed}: recall {recall:.3}"
    );
}

/// Scores the left camera of a small-preset, strong-wind recording of `seed` with the
/// default parameters and with `rule` (a parameter whose 0 turns a behaviour off) at 0,
/// and asserts that the rule gains at least `min_precision_gain` of precision while
/// losing at most 0.01 of recall.
fn assert_rule_gains_precision_in_strong_wind(seed: u64, rule: &str, min_precision_gain: f64) {
    let mut params = SceneParams::small();
    let (amplitude_m, frequency_hz) = WindLevel::Strong.sway();
    params.plants.sway_amplitude_m = amplitude_m;
    params.plants.sway_frequency_hz = frequency_hz;
    let mut off = ParamSet::new();
    off.insert(rule, ParamValue::Double(0.0));
    let scores = score_recording(
        &params,
        seed,
        Camera::Left,
        &[settings(ParamSet::new()), settings(off)],
    );
    let (with, without) = (scores[0], scores[1]);
    let (p_with, r_with, p_without, r_without) = (
        with.precision(),
        with.recall(),
        without.precision(),
        without.recall(),
    );
    eprintln!(
        "seed {seed}, {rule}: precision / recall {p_with:.3} / {r_with:.3} with it, \
         {p_without:.3} / {r_without:.3} without"
    );
    assert!(
        p_with >= p_without + min_precision_gain,
        "{rule}: precision {p_with:.3} with it, {p_without:.3} without"
    );
    assert!(
        r_with >= r_without - 0.01,
        "{rule}: recall {r_with:.3} with it, {r_without:.3} without"
    );
}

/// Strong wind, small preset, seed 5, left camera: an insect takes off from a swaying
/// flower, its first moves revisit the pixels it sat on (not fast), and the flight
/// starts a new track while the old one (and a second track its blob split into on the
/// way in) stays on the flower, taking the flower's events for insect until
/// `hover_max_ms`. Ending those tracks when the flight's track is confirmed
/// (`takeoff_radius_px`) measured precision 0.857 → 0.956 at the same recall (0.837);
/// the bound leaves room on each side.
#[test]
fn the_tracks_a_take_off_leaves_on_a_swaying_flower_end() {
    assert_rule_gains_precision_in_strong_wind(5, "takeoff_radius_px", 0.05);
}

/// Strong wind, small preset, seed 3, left camera: tracks at rest are dragged over the
/// swaying plants by the plants' events and take them for insect. Ending a track once
/// slow events have moved its centre more than `slow_drift_max_px` (80) from where it
/// was at its last fast event measured precision 0.777 → 0.950 at the same recall
/// (0.880); the bound leaves room on each side.
#[test]
fn tracks_dragged_over_swaying_plants_end() {
    assert_rule_gains_precision_in_strong_wind(3, "slow_drift_max_px", 0.1);
}

fn env_list(name: &str, default: &str) -> Vec<String> {
    std::env::var(name)
        .unwrap_or_else(|_| default.to_string())
        .split([',', ' '])
        .filter(|s| !s.is_empty())
        .map(str::to_string)
        .collect()
}

/// `SEGMENTATION_PARAMS`: sets separated by `;`, each `name=value,...`.
fn param_sets() -> Vec<(String, ParamSet)> {
    let text = std::env::var("SEGMENTATION_PARAMS").unwrap_or_default();
    let mut sets: Vec<(String, ParamSet)> = text
        .split(';')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|set| {
            let mut params = ParamSet::new();
            for pair in set.split(',').filter(|s| !s.is_empty()) {
                let (name, value) = pair.split_once('=').expect("name=value");
                params.insert(name.trim(), ParamValue::parse(name, value.trim()).unwrap());
            }
            (set.to_string(), params)
        })
        .collect();
    if sets.is_empty() {
        sets.push(("defaults".into(), ParamSet::new()));
    }
    sets
}

/// The scene variants of the table: (label, parameters).
fn scene_variants(preset: &str) -> Vec<(String, SceneParams)> {
    let base = SceneParams::preset(preset).unwrap();
    let mut strong = base.clone();
    let (amplitude_m, frequency_hz) = WindLevel::Strong.sway();
    strong.plants.sway_amplitude_m = amplitude_m;
    strong.plants.sway_frequency_hz = frequency_hz;
    let mut noisy = base.clone();
    noisy.events.noise_hz_per_px = 1.0;
    let wanted = env_list("SEGMENTATION_SCENES", "base,strong,noise");
    [
        ("base", preset.to_string(), base),
        ("strong", format!("{preset}, --wind strong"), strong),
        ("noise", format!("{preset}, --noise-hz-per-px 1.0"), noisy),
    ]
    .into_iter()
    .filter(|(key, _, _)| wanted.iter().any(|w| w == key))
    .map(|(_, label, params)| (label, params))
    .collect()
}

#[test]
#[ignore = "minutes: renders 5 seeds x 3 scenes x 2 cameras; prints the README table"]
fn robustness_table() {
    let seeds: Vec<u64> = env_list("SEGMENTATION_SEEDS", "1,2,3,4,5")
        .iter()
        .map(|s| s.parse().unwrap())
        .collect();
    let sets = param_sets();
    let settings: Vec<ClassifierSettings> = sets.iter().map(|(_, p)| settings(p.clone())).collect();
    for preset in env_list("SEGMENTATION_PRESETS", "small") {
        for (scene_label, params) in scene_variants(&preset) {
            // [set][camera] totals over seeds, and the worst per-seed F1.
            let mut totals = vec![[Score::default(); 2]; sets.len()];
            let mut worst_f1 = vec![[1.0f64; 2]; sets.len()];
            for &seed in &seeds {
                for (c, camera) in [Camera::Left, Camera::Right].into_iter().enumerate() {
                    let scores = score_recording(&params, seed, camera, &settings);
                    for (s, score) in scores.iter().enumerate() {
                        totals[s][c].add(*score);
                        worst_f1[s][c] = worst_f1[s][c].min(score.f1());
                        if sets.len() == 1 {
                            println!(
                                "| {scene_label} | {seed} | {} | {:.3} | {:.3} | {:.3} |",
                                camera.name(),
                                score.precision(),
                                score.recall(),
                                score.f1()
                            );
                        }
                    }
                }
            }
            for (s, (set_label, _)) in sets.iter().enumerate() {
                for (c, camera) in [Camera::Left, Camera::Right].into_iter().enumerate() {
                    let t = totals[s][c];
                    println!(
                        "| {scene_label} | all {} seeds | {} | {:.3} | {:.3} | {:.3} | worst F1 {:.3} | {set_label} | FP {} ({} plant, {} of them just after an insect) FN {} ({} as noise) TP {} FP in plant tracks {}",
                        seeds.len(),
                        camera.name(),
                        t.precision(),
                        t.recall(),
                        t.f1(),
                        worst_f1[s][c],
                        t.fp,
                        t.fp_plant,
                        t.fp_plant_after_insect,
                        t.fn_,
                        t.fn_noise,
                        t.tp,
                        t.fp_in_plant_tracks
                    );
                }
            }
        }
    }
}

#[test]
fn optimised_classifier_matches_the_reference_on_simulated_recordings() {
    // Strong wind (fast plant edges, many candidate tracks) and 1 Hz/px noise (the
    // unsupported path inside confirmed gates), one camera each: every event gets the
    // class and the track the classifier gave before the speed-ups.
    let variants = scene_variants("small");
    // The rest radius, the take-off rule and the drift limit came after the reference
    // was frozen: off for the comparison.
    let mut params = ParamSet::new();
    params.insert("rest_radius_px", ParamValue::Double(0.0));
    params.insert("takeoff_radius_px", ParamValue::Double(0.0));
    params.insert("slow_drift_max_px", ParamValue::Double(0.0));
    let settings = settings(params);
    for (label, camera, seed) in [
        ("small, --wind strong", Camera::Left, 2),
        ("small, --noise-hz-per-px 1.0", Camera::Right, 4),
    ] {
        let params = &variants.iter().find(|(l, _)| l == label).unwrap().1;
        let r = render(params, seed, camera);
        let (w, h) = (
            u16::try_from(r.width).unwrap(),
            u16::try_from(r.height).unwrap(),
        );
        let mut fast = Classifier::new(settings, w, h);
        let mut slow = reference::ReferenceClassifier::new(settings, w, h);
        let mut insects = 0u64;
        for i in 0..r.t_us.len() {
            let (t, x, y) = (r.t_us[i], r.x[i], r.y[i]);
            let class = fast.classify(t, x, y);
            assert_eq!(
                class,
                slow.classify(t, x, y),
                "{label} seed {seed}: event {i}"
            );
            assert_eq!(
                fast.last_track(),
                slow.last_track(),
                "{label}: event {i} track"
            );
            insects += u64::from(class == EventClass::Insect);
        }
        assert!(insects > 1000, "{label}: only {insects} insect events");
    }
}
