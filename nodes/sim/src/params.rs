//! Scene parameters (a serde YAML document) and the `small` / `default` presets.
//! Every number of the scene is here; a scene file may give any subset (the rest keeps the
//! `default` preset's value) and unknown keys are errors.

use crate::error::{Result, SimError};
use serde::{Deserialize, Serialize};

/// The whole scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneParams {
    /// Length of the calibration recording (markers blinking), seconds.
    pub calibration_duration_s: f64,
    /// Length of the measurement recording (insects), seconds.
    pub measurement_duration_s: f64,
    /// A trajectory point lies at a flower when within this distance of its centre, metres.
    pub visit_radius_m: f64,
    /// Truth trajectories are sampled at this rate, Hz.
    pub trajectory_rate_hz: f64,
    /// The stereo rig.
    pub rig: RigParams,
    /// The per-pixel event model.
    pub events: EventModelParams,
    /// Background brightness seen behind the moving things.
    pub background: BackgroundParams,
    /// LED marker boxes.
    pub markers: MarkerParams,
    /// Plants and wind.
    pub plants: PlantParams,
    /// Insects.
    pub insects: InsectParams,
    /// The SfM frame relative to the event frame.
    pub sfm_frame: SfmFrameParams,
}

/// Two event cameras side by side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RigParams {
    /// Sensor width, pixels.
    pub width_px: u32,
    /// Sensor height, pixels.
    pub height_px: u32,
    /// Focal length of the left camera, pixels.
    pub focal_px: f64,
    /// Focal length of the right camera minus the left one, pixels.
    pub right_focal_offset_px: f64,
    /// Principal point offset from the image centre (x, y), pixels, left camera.
    pub left_principal_offset_px: [f64; 2],
    /// Principal point offset from the image centre (x, y), pixels, right camera.
    pub right_principal_offset_px: [f64; 2],
    /// Distance between the optical centres, metres.
    pub baseline_m: f64,
    /// Right camera centre off the ideal baseline (y, z in the left frame), metres.
    pub right_centre_offset_m: [f64; 2],
    /// Right camera rotation against the left one about the left x, y, z axes, degrees.
    pub right_rotation_deg: [f64; 3],
    /// Radial distortion k1, k2 of the left camera (plumb_bob).
    pub left_radial: [f64; 2],
    /// Radial distortion k1, k2 of the right camera (plumb_bob).
    pub right_radial: [f64; 2],
    /// Height of the left camera above the ground, metres.
    pub camera_height_m: f64,
    /// How far the cameras look down from the horizontal, degrees.
    pub camera_pitch_down_deg: f64,
}

/// Contrast-threshold event model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EventModelParams {
    /// Mean ON threshold (log-intensity increase per event).
    pub threshold_on: f64,
    /// Mean OFF threshold (log-intensity decrease per event).
    pub threshold_off: f64,
    /// Standard deviation of the per-pixel thresholds (same units).
    pub threshold_sigma: f64,
    /// Thresholds are clamped to at least this.
    pub threshold_min: f64,
    /// A pixel does not fire again within this time, microseconds.
    pub refractory_us: f64,
    /// Standard deviation of the (non-negative, half-normal) timestamp latency, microseconds.
    pub jitter_us: f64,
    /// Brightness is sampled at this step; crossings are interpolated inside it, microseconds.
    pub time_step_us: u32,
    /// Events are sorted and encoded in blocks of this many steps.
    pub steps_per_block: u32,
    /// Background activity (Poisson, each polarity half), events per second per pixel.
    pub noise_hz_per_px: f64,
    /// Added to the intensity before the logarithm (dark current).
    pub log_offset: f64,
}

/// Static background brightness (a smooth random texture per camera).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BackgroundParams {
    /// Darkest background (linear units).
    pub intensity_min: f64,
    /// Brightest background (linear units).
    pub intensity_max: f64,
    /// Size of the texture cells, pixels.
    pub texture_cell_px: f64,
}

/// Four LED marker boxes (RED, BLUE, YELLOW, WHITE).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MarkerParams {
    /// Nearest face-centre depth (event-frame z), metres.
    pub depth_min_m: f64,
    /// Farthest face-centre depth, metres.
    pub depth_max_m: f64,
    /// Face width and height, metres.
    pub face_size_m: f64,
    /// Box depth behind the face, metres.
    pub box_depth_m: f64,
    /// LEDs per ring, outer to inner.
    pub ring_led_counts: Vec<u32>,
    /// Ring radii, outer to inner, metres.
    pub ring_radii_m: Vec<f64>,
    /// Radius of one LED's emitting disc, metres.
    pub led_radius_m: f64,
    /// Optical blur (Gaussian sigma) of an LED image, pixels.
    pub led_blur_px: f64,
    /// Brightness an LED adds when ON (linear units, background ≈ 0.3–0.55).
    pub led_intensity: f64,
    /// ON (= OFF) half period per colour RED, BLUE, YELLOW, WHITE, milliseconds.
    pub half_period_ms: [f64; 4],
    /// Delay between successive rings (outer first) per colour, milliseconds.
    pub ring_delay_ms: [f64; 4],
    /// Largest angle between a face normal and the direction to the cameras, degrees.
    pub face_tilt_max_deg: f64,
    /// Smallest distance between marker centres in the left image, pixels.
    pub min_separation_px: f64,
}

/// Plants (stems with flower heads) in wind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantParams {
    /// Flowers that insects visit.
    pub flower_count: u32,
    /// Flowers with marker-like hues that nobody visits.
    pub distractor_count: u32,
    /// Grass stems without a head.
    pub grass_count: u32,
    /// Nearest flower-head depth (event-frame z), metres.
    pub depth_min_m: f64,
    /// Farthest flower-head depth, metres.
    pub depth_max_m: f64,
    /// Flower-head height above the ground, range, metres.
    pub head_height_m: [f64; 2],
    /// Flower-head radius range, metres.
    pub head_radius_m: [f64; 2],
    /// Stem radius, metres.
    pub stem_radius_m: f64,
    /// Brightness of stems (linear units).
    pub stem_intensity: f64,
    /// Brightness range of petals (linear units).
    pub petal_intensity: [f64; 2],
    /// Sway amplitude at the top of a 0.4 m stem, metres (scales with stem length).
    pub sway_amplitude_m: f64,
    /// Main sway frequency range, Hz.
    pub sway_frequency_hz: [f64; 2],
    /// Wind direction in the world frame (azimuth from +x), degrees.
    pub wind_azimuth_deg: f64,
}

/// Insects flying between flowers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InsectParams {
    /// How many insects (one trajectory each).
    pub count: u32,
    /// Body size range (diameter of the blob), metres.
    pub size_m: [f64; 2],
    /// Cruising speed range, metres per second.
    pub speed_mps: [f64; 2],
    /// Time at a flower (hovering or landed), seconds.
    pub dwell_s: [f64; 2],
    /// Flowers visited per insect (inclusive range).
    pub visits: [u32; 2],
    /// Probability that an insect lands (else hovers) at a flower.
    pub landing_probability: f64,
    /// Hover height above the flower head, metres.
    pub hover_height_m: f64,
    /// Each hover is centred up to this far (metres, uniform over a disc) to the side of
    /// the point above the flower centre, so insects at one flower do not share a point.
    pub hover_spread_m: f64,
    /// Distance of each landing spot from the flower centre as a fraction of the head
    /// radius (range; the direction around the head's axis is uniform).
    pub landing_spot_fraction: [f64; 2],
    /// Hover wander amplitude, metres.
    pub hover_wander_m: f64,
    /// Brightness of an insect (linear units; dark against the background).
    pub intensity: f64,
    /// Latest start time as a fraction of the measurement duration.
    pub start_fraction_max: f64,
}

/// The SfM frame: a similarity transform away from the event frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SfmFrameParams {
    /// SfM units per metre, range (drawn uniformly).
    pub scale: [f64; 2],
    /// Heading of the world x axis, range, degrees (drawn uniformly).
    pub yaw_deg: [f64; 2],
    /// Left camera position in the world frame (x, y), range, metres.
    pub camera_xy_m: [f64; 2],
}

impl Default for SceneParams {
    fn default() -> Self {
        Self {
            calibration_duration_s: 10.0,
            measurement_duration_s: 60.0,
            visit_radius_m: 0.10,
            trajectory_rate_hz: 1000.0,
            rig: RigParams::default(),
            events: EventModelParams::default(),
            background: BackgroundParams::default(),
            markers: MarkerParams::default(),
            plants: PlantParams::default(),
            insects: InsectParams::default(),
            sfm_frame: SfmFrameParams::default(),
        }
    }
}

impl Default for RigParams {
    fn default() -> Self {
        Self {
            width_px: 1280,
            height_px: 720,
            focal_px: 1030.0,
            right_focal_offset_px: 2.0,
            left_principal_offset_px: [3.5, -2.0],
            right_principal_offset_px: [-4.0, 2.5],
            baseline_m: 0.125,
            right_centre_offset_m: [0.0015, -0.001],
            right_rotation_deg: [0.25, -0.4, 0.3],
            left_radial: [-0.06, 0.04],
            right_radial: [-0.05, 0.03],
            camera_height_m: 0.55,
            camera_pitch_down_deg: 20.0,
        }
    }
}

impl Default for EventModelParams {
    fn default() -> Self {
        Self {
            threshold_on: 0.3,
            threshold_off: 0.3,
            threshold_sigma: 0.03,
            threshold_min: 0.1,
            refractory_us: 100.0,
            jitter_us: 30.0,
            time_step_us: 500,
            steps_per_block: 40,
            noise_hz_per_px: 0.1,
            log_offset: 0.01,
        }
    }
}

impl Default for BackgroundParams {
    fn default() -> Self {
        Self {
            intensity_min: 0.3,
            intensity_max: 0.55,
            texture_cell_px: 24.0,
        }
    }
}

impl Default for MarkerParams {
    fn default() -> Self {
        Self {
            depth_min_m: 0.7,
            depth_max_m: 1.15,
            face_size_m: 0.12,
            box_depth_m: 0.05,
            ring_led_counts: vec![24, 16, 12, 7],
            ring_radii_m: vec![0.050, 0.038, 0.026, 0.014],
            led_radius_m: 0.0015,
            led_blur_px: 0.7,
            led_intensity: 6.0,
            half_period_ms: [268.5, 333.5, 441.5, 551.5],
            ring_delay_ms: [55.0, 70.0, 85.0, 100.0],
            face_tilt_max_deg: 25.0,
            min_separation_px: 220.0,
        }
    }
}

impl Default for PlantParams {
    fn default() -> Self {
        Self {
            flower_count: 8,
            distractor_count: 4,
            grass_count: 10,
            depth_min_m: 0.6,
            depth_max_m: 1.3,
            head_height_m: [0.15, 0.40],
            head_radius_m: [0.015, 0.03],
            stem_radius_m: 0.002,
            stem_intensity: 0.2,
            petal_intensity: [0.7, 0.95],
            sway_amplitude_m: 0.012,
            sway_frequency_hz: [0.4, 1.2],
            wind_azimuth_deg: 30.0,
        }
    }
}

impl Default for InsectParams {
    fn default() -> Self {
        Self {
            count: 5,
            size_m: [0.003, 0.015],
            speed_mps: [0.5, 3.0],
            dwell_s: [0.5, 5.0],
            visits: [2, 4],
            landing_probability: 0.5,
            hover_height_m: 0.04,
            hover_spread_m: 0.02,
            landing_spot_fraction: [0.2, 0.8],
            hover_wander_m: 0.008,
            intensity: 0.12,
            start_fraction_max: 0.5,
        }
    }
}

impl Default for SfmFrameParams {
    fn default() -> Self {
        Self {
            scale: [0.95, 1.05],
            yaw_deg: [-180.0, 180.0],
            camera_xy_m: [-2.0, 2.0],
        }
    }
}

/// Wind strengths offered on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WindLevel {
    /// Almost still.
    Calm,
    /// The preset's value.
    Moderate,
    /// Strong sway (stress tests).
    Strong,
}

impl WindLevel {
    /// Sway amplitude (m at a 0.4 m stem top) and frequency range (Hz) of this level.
    pub fn sway(self) -> (f64, [f64; 2]) {
        match self {
            Self::Calm => (0.003, [0.3, 0.8]),
            Self::Moderate => (0.012, [0.4, 1.2]),
            Self::Strong => (0.04, [0.8, 2.0]),
        }
    }
}

impl SceneParams {
    /// A preset by name: `small` (tests, demo) or `default`.
    pub fn preset(name: &str) -> Result<Self> {
        match name {
            "default" => Ok(Self::default()),
            "small" => Ok(Self::small()),
            other => Err(SimError::Parameter {
                field: "preset",
                value: other.to_string(),
                expected: "small or default",
            }),
        }
    }

    /// The small preset: 6 s calibration (five blinks of the slowest marker, WHITE at
    /// 1103 ms: the detector needs four ON-to-ON cycles), 4 s measurement, 2 insects,
    /// few plants.
    pub fn small() -> Self {
        let mut p = Self {
            calibration_duration_s: 6.0,
            measurement_duration_s: 4.0,
            ..Self::default()
        };
        p.plants.flower_count = 3;
        p.plants.distractor_count = 2;
        p.plants.grass_count = 3;
        p.insects.count = 2;
        p.insects.dwell_s = [0.5, 1.0];
        p.insects.visits = [2, 2];
        p.insects.start_fraction_max = 0.1;
        p.events.time_step_us = 1000;
        p.events.steps_per_block = 20;
        p
    }

    /// Parses a scene YAML; missing keys keep the `default` preset's values.
    pub fn from_yaml(text: &str, file: &str) -> Result<Self> {
        let params: Self = serde_yaml::from_str(text).map_err(|e| SimError::SceneFile {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        params.validate()?;
        Ok(params)
    }

    /// Checks every range; the error names the parameter, value and allowed range.
    pub fn validate(&self) -> Result<()> {
        fn check(
            ok: bool,
            field: &'static str,
            value: String,
            expected: &'static str,
        ) -> Result<()> {
            if ok {
                Ok(())
            } else {
                Err(SimError::Parameter {
                    field,
                    value,
                    expected,
                })
            }
        }
        fn range(r: [f64; 2], field: &'static str, lo: f64, hi: f64) -> Result<()> {
            check(
                r[0].is_finite() && r[1].is_finite() && lo <= r[0] && r[0] <= r[1] && r[1] <= hi,
                field,
                format!("{r:?}"),
                "a range [low, high] with low <= high inside the parameter's bounds (see README)",
            )
        }
        let positive = "a finite number > 0";
        check(
            self.calibration_duration_s > 0.0 && self.calibration_duration_s <= 3600.0,
            "calibration_duration_s",
            self.calibration_duration_s.to_string(),
            "0 < s <= 3600",
        )?;
        check(
            self.measurement_duration_s > 0.0 && self.measurement_duration_s <= 3600.0,
            "measurement_duration_s",
            self.measurement_duration_s.to_string(),
            "0 < s <= 3600",
        )?;
        check(
            self.visit_radius_m > 0.0 && self.visit_radius_m.is_finite(),
            "visit_radius_m",
            self.visit_radius_m.to_string(),
            positive,
        )?;
        check(
            self.trajectory_rate_hz >= 1.0 && self.trajectory_rate_hz <= 100_000.0,
            "trajectory_rate_hz",
            self.trajectory_rate_hz.to_string(),
            "1..=100000",
        )?;
        let rig = &self.rig;
        check(
            (16..=2048).contains(&rig.width_px),
            "rig.width_px",
            rig.width_px.to_string(),
            "16..=2048 (EVT 3.0 address space)",
        )?;
        check(
            (16..=2048).contains(&rig.height_px),
            "rig.height_px",
            rig.height_px.to_string(),
            "16..=2048 (EVT 3.0 address space)",
        )?;
        check(
            rig.focal_px > 10.0 && rig.focal_px.is_finite(),
            "rig.focal_px",
            rig.focal_px.to_string(),
            "> 10",
        )?;
        check(
            rig.baseline_m > 0.0 && rig.baseline_m < 10.0,
            "rig.baseline_m",
            rig.baseline_m.to_string(),
            "0 < b < 10",
        )?;
        check(
            rig.right_rotation_deg.iter().all(|a| a.abs() <= 10.0),
            "rig.right_rotation_deg",
            format!("{:?}", rig.right_rotation_deg),
            "each |angle| <= 10",
        )?;
        check(
            rig.camera_height_m > 0.05 && rig.camera_height_m < 10.0,
            "rig.camera_height_m",
            rig.camera_height_m.to_string(),
            "0.05 < h < 10",
        )?;
        check(
            (0.0..=80.0).contains(&rig.camera_pitch_down_deg),
            "rig.camera_pitch_down_deg",
            rig.camera_pitch_down_deg.to_string(),
            "0..=80",
        )?;
        let ev = &self.events;
        check(
            ev.threshold_min > 0.0
                && ev.threshold_on >= ev.threshold_min
                && ev.threshold_off >= ev.threshold_min,
            "events.threshold_on/off/min",
            format!(
                "{}/{}/{}",
                ev.threshold_on, ev.threshold_off, ev.threshold_min
            ),
            "0 < threshold_min <= threshold_on, threshold_off",
        )?;
        check(
            ev.threshold_sigma >= 0.0 && ev.threshold_sigma.is_finite(),
            "events.threshold_sigma",
            ev.threshold_sigma.to_string(),
            ">= 0",
        )?;
        check(
            ev.refractory_us >= 0.0 && ev.refractory_us < 1e6,
            "events.refractory_us",
            ev.refractory_us.to_string(),
            "0 <= us < 1e6",
        )?;
        check(
            ev.jitter_us >= 0.0 && ev.jitter_us < 1e5,
            "events.jitter_us",
            ev.jitter_us.to_string(),
            "0 <= us < 1e5",
        )?;
        check(
            (10..=100_000).contains(&ev.time_step_us),
            "events.time_step_us",
            ev.time_step_us.to_string(),
            "10..=100000",
        )?;
        check(
            (1..=100_000).contains(&ev.steps_per_block),
            "events.steps_per_block",
            ev.steps_per_block.to_string(),
            "1..=100000",
        )?;
        check(
            (0.0..=100.0).contains(&ev.noise_hz_per_px),
            "events.noise_hz_per_px",
            ev.noise_hz_per_px.to_string(),
            "0..=100",
        )?;
        check(
            ev.log_offset > 0.0 && ev.log_offset.is_finite(),
            "events.log_offset",
            ev.log_offset.to_string(),
            positive,
        )?;
        let bg = &self.background;
        range(
            [bg.intensity_min, bg.intensity_max],
            "background.intensity_min/max",
            1e-3,
            100.0,
        )?;
        check(
            bg.texture_cell_px >= 1.0,
            "background.texture_cell_px",
            bg.texture_cell_px.to_string(),
            ">= 1",
        )?;
        let m = &self.markers;
        range(
            [m.depth_min_m, m.depth_max_m],
            "markers.depth_min_m/max_m",
            0.05,
            100.0,
        )?;
        check(
            m.face_size_m > 0.0 && m.box_depth_m > 0.0,
            "markers.face_size_m/box_depth_m",
            format!("{}/{}", m.face_size_m, m.box_depth_m),
            "both > 0",
        )?;
        check(
            !m.ring_led_counts.is_empty()
                && m.ring_led_counts.len() == m.ring_radii_m.len()
                && m.ring_led_counts.iter().all(|&c| c > 0),
            "markers.ring_led_counts",
            format!("{:?}", m.ring_led_counts),
            "one count > 0 per ring radius",
        )?;
        check(
            m.ring_radii_m
                .iter()
                .all(|&r| r > 0.0 && 2.0 * r < m.face_size_m),
            "markers.ring_radii_m",
            format!("{:?}", m.ring_radii_m),
            "each 0 < r < face_size_m / 2",
        )?;
        check(
            m.led_radius_m > 0.0 && m.led_blur_px > 0.0 && m.led_intensity > 0.0,
            "markers.led_radius_m/led_blur_px/led_intensity",
            format!("{}/{}/{}", m.led_radius_m, m.led_blur_px, m.led_intensity),
            "all > 0",
        )?;
        check(
            m.half_period_ms.iter().all(|&h| h >= 1.0) && m.ring_delay_ms.iter().all(|&d| d >= 0.0),
            "markers.half_period_ms/ring_delay_ms",
            format!("{:?}/{:?}", m.half_period_ms, m.ring_delay_ms),
            "half periods >= 1 ms, delays >= 0",
        )?;
        check(
            (0.0..=80.0).contains(&m.face_tilt_max_deg),
            "markers.face_tilt_max_deg",
            m.face_tilt_max_deg.to_string(),
            "0..=80",
        )?;
        let p = &self.plants;
        range(
            [p.depth_min_m, p.depth_max_m],
            "plants.depth_min_m/max_m",
            0.05,
            100.0,
        )?;
        range(p.head_height_m, "plants.head_height_m", 0.01, 5.0)?;
        range(p.head_radius_m, "plants.head_radius_m", 0.001, 0.5)?;
        range(p.petal_intensity, "plants.petal_intensity", 1e-3, 100.0)?;
        range(p.sway_frequency_hz, "plants.sway_frequency_hz", 0.0, 50.0)?;
        check(
            p.stem_radius_m > 0.0 && p.stem_intensity > 0.0,
            "plants.stem_radius_m/stem_intensity",
            format!("{}/{}", p.stem_radius_m, p.stem_intensity),
            "both > 0",
        )?;
        check(
            (0.0..=1.0).contains(&p.sway_amplitude_m),
            "plants.sway_amplitude_m",
            p.sway_amplitude_m.to_string(),
            "0..=1",
        )?;
        let i = &self.insects;
        range(i.size_m, "insects.size_m", 1e-4, 0.1)?;
        range(i.speed_mps, "insects.speed_mps", 0.01, 20.0)?;
        range(i.dwell_s, "insects.dwell_s", 0.0, 600.0)?;
        check(
            i.visits[0] >= 1 && i.visits[0] <= i.visits[1] && i.visits[1] <= 1000,
            "insects.visits",
            format!("{:?}", i.visits),
            "1 <= low <= high <= 1000",
        )?;
        check(
            i.count == 0 || p.flower_count > 0,
            "plants.flower_count",
            p.flower_count.to_string(),
            ">= 1 when there are insects",
        )?;
        check(
            (0.0..=1.0).contains(&i.landing_probability),
            "insects.landing_probability",
            i.landing_probability.to_string(),
            "0..=1",
        )?;
        check(
            (0.0..=1.0).contains(&i.start_fraction_max),
            "insects.start_fraction_max",
            i.start_fraction_max.to_string(),
            "0..=1",
        )?;
        check(
            i.intensity > 0.0 && i.hover_height_m >= 0.0 && i.hover_wander_m >= 0.0,
            "insects.intensity/hover_height_m/hover_wander_m",
            format!("{}/{}/{}", i.intensity, i.hover_height_m, i.hover_wander_m),
            "intensity > 0, the others >= 0",
        )?;
        check(
            i.hover_spread_m >= 0.0 && i.hover_spread_m <= 1.0,
            "insects.hover_spread_m",
            i.hover_spread_m.to_string(),
            "0..=1 (metres)",
        )?;
        let [spot_lo, spot_hi] = i.landing_spot_fraction;
        check(
            (0.0..=1.0).contains(&spot_lo) && (spot_lo..=1.0).contains(&spot_hi),
            "insects.landing_spot_fraction",
            format!("{:?}", i.landing_spot_fraction),
            "0 <= low <= high <= 1 (fractions of the head radius)",
        )?;
        range(self.sfm_frame.scale, "sfm_frame.scale", 1e-3, 1e3)?;
        range(self.sfm_frame.yaw_deg, "sfm_frame.yaw_deg", -360.0, 360.0)?;
        range(
            self.sfm_frame.camera_xy_m,
            "sfm_frame.camera_xy_m",
            -1e4,
            1e4,
        )?;
        Ok(())
    }
}
