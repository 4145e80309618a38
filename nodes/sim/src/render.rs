//! The event renderer: a contrast-threshold pixel model driven by the brightness of the
//! scene's sources, sampled on a fixed time step, only at the pixels a source covers.
//!
//! Per pixel: brightness `I` (background texture, composited far-to-near with the
//! anti-aliased coverage of stems, flower heads and insects; LED emission added), log level
//! `L = ln(I + log_offset)`. Between two samples `L` is taken as linear in time; each time
//! `L` moves a per-pixel threshold away from the pixel's reference level an event fires at
//! the interpolated crossing time, delayed to respect the refractory period, plus a
//! half-normal latency (jitter). Background activity is Poisson, independent of the pixels'
//! state. Events are sorted by (t, y, x, p) within blocks of steps and handed to a sink.

use crate::error::Result;
use crate::params::SceneParams;
use crate::rig::Camera;
use crate::rng::SimRng;
use crate::scene::Scene;
use event_codec::EventColumns;
use nalgebra::{Point2, Point3, Vector2};

/// Where a pixel's centre is, in the projection's pixel coordinates: ROS camera_info
/// (OpenCV) puts pixel (x, y) at integer coordinates, so an event at column x is the
/// light around x, not around x + 0.5 (COLMAP's convention, used by the SfM photos only).
const PIXEL_CENTRE_PX: f64 = 0.0;
/// Which of the two recordings of a session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Recording {
    /// Markers blinking (plus plants and noise).
    Calibration,
    /// Insects (plus plants and noise).
    Measurement,
}

impl Recording {
    /// Both, calibration first.
    pub const BOTH: [Recording; 2] = [Recording::Calibration, Recording::Measurement];

    /// Folder name in the session: `calib` / `meas`.
    pub fn folder(self) -> &'static str {
        match self {
            Recording::Calibration => "calib",
            Recording::Measurement => "meas",
        }
    }

    /// Duration, seconds.
    pub fn duration_s(self, params: &SceneParams) -> f64 {
        match self {
            Recording::Calibration => params.calibration_duration_s,
            Recording::Measurement => params.measurement_duration_s,
        }
    }
}

/// What caused an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum SourceClass {
    /// Background activity.
    Noise = 0,
    /// An LED of a marker box (source id = marker index, RED 0 … WHITE 3).
    Marker = 1,
    /// A stem or flower head (source id = stem id).
    Plant = 2,
    /// An insect (source id = trajectory id).
    Insect = 3,
}

impl SourceClass {
    /// All classes by code.
    pub const ALL: [SourceClass; 4] = [Self::Noise, Self::Marker, Self::Plant, Self::Insect];
}

/// The truth label of one event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Label {
    /// The kind of source.
    pub class: SourceClass,
    /// Which source of that kind.
    pub source_id: u32,
}

/// Receives the events of a recording block by block, in time order.
pub trait EventSink {
    /// One block: events sorted by time, and their labels in the same order.
    fn write_block(&mut self, events: &EventColumns, labels: &[Label]) -> Result<()>;
}

/// Collects everything in memory (tests, small scenes).
#[derive(Debug, Default, Clone)]
pub struct MemorySink {
    /// All events.
    pub events: EventColumns,
    /// All labels.
    pub labels: Vec<Label>,
}

impl EventSink for MemorySink {
    fn write_block(&mut self, events: &EventColumns, labels: &[Label]) -> Result<()> {
        for i in 0..events.len() {
            self.events
                .push(events.t_us[i], events.x[i], events.y[i], events.p[i]);
        }
        self.labels.extend_from_slice(labels);
        Ok(())
    }
}

/// Event counts of a rendered recording.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RenderStats {
    /// Events per `SourceClass` code.
    pub per_class: [u64; 4],
    /// Duration rendered, microseconds.
    pub duration_us: i64,
}

impl RenderStats {
    /// All events.
    pub fn total(&self) -> u64 {
        self.per_class.iter().sum()
    }
}

/// Label index of a pixel no source has drawn yet (an event there counts as noise).
const NO_LABEL: u16 = u16::MAX;

/// The labels a recording's events can carry, indexed by the `u16` the pixels store:
/// noise, the markers, the plants, the insects (as `session::label_palette`).
struct LabelTable {
    labels: Vec<Label>,
    markers: usize,
    plants: usize,
}

impl LabelTable {
    fn new(scene: &Scene) -> Result<Self> {
        let mut labels = vec![Label {
            class: SourceClass::Noise,
            source_id: 0,
        }];
        labels.extend((0..scene.world.markers.len() as u32).map(|m| Label {
            class: SourceClass::Marker,
            source_id: m,
        }));
        labels.extend(scene.plants.iter().map(|p| Label {
            class: SourceClass::Plant,
            source_id: p.stem_id,
        }));
        labels.extend(scene.insects.iter().map(|i| Label {
            class: SourceClass::Insect,
            source_id: i.id,
        }));
        if labels.len() >= usize::from(NO_LABEL) {
            return Err(crate::error::SimError::Parameter {
                field: "plants.*_count + insects.count",
                value: labels.len().to_string(),
                expected: "fewer than 65535 event sources (16-bit pixel labels)",
            });
        }
        Ok(Self {
            markers: scene.world.markers.len(),
            plants: scene.plants.len(),
            labels,
        })
    }

    const NOISE: u16 = 0;

    fn marker(&self, m: usize) -> u16 {
        (1 + m) as u16
    }

    fn plant(&self, k: usize) -> u16 {
        (1 + self.markers + k) as u16
    }

    fn insect(&self, k: usize) -> u16 {
        (1 + self.markers + self.plants + k) as u16
    }

    fn get(&self, index: u16) -> Label {
        self.labels
            .get(usize::from(index))
            .copied()
            .unwrap_or(Label {
                class: SourceClass::Noise,
                source_id: 0,
            })
    }
}

/// One thing to draw in a step.
enum Shape {
    Capsule {
        a: Point2<f64>,
        b: Point2<f64>,
        radius_px: f64,
    },
    Ellipse {
        centre: Point2<f64>,
        axis_a: Vector2<f64>,
        axis_b: Vector2<f64>,
    },
    Disc {
        centre: Point2<f64>,
        radius_px: f64,
    },
    LedRing {
        marker: usize,
        ring: usize,
    },
}

struct Draw {
    depth_m: f64,
    shape: Shape,
    intensity: f32,
    label: u16,
}

/// What drawing touches of a pixel (16 bytes, four to a cache line): each step reads
/// and writes this for every pixel a source covers, most of which do not change.
#[derive(Debug, Clone, Copy)]
struct Surface {
    /// Step in which `composite` was last reset (wraps; see `Sensor::next_step`).
    stamp: u16,
    /// `LabelTable` index of the topmost source drawn here.
    label: u16,
    /// Brightness composited in the current step.
    composite: f32,
    /// Brightness of the static background.
    background: f32,
    /// The composite brightness `level` was computed from, or NaN while a crossing is
    /// pending (held back by the refractory period): a pixel whose composite equals
    /// `shown` cannot fire, so its `Contrast` record is not read.
    shown: f32,
}

/// What only the contrast model touches of a pixel, for pixels whose brightness changed.
#[derive(Debug, Clone, Copy)]
struct Contrast {
    /// Time of the last event (refractory period), µs.
    last_event_us: f64,
    /// Log brightness at the last evaluation.
    level: f32,
    /// Log brightness of the last event (the contrast reference).
    reference: f32,
    threshold_on: f32,
    threshold_off: f32,
}

/// Side of the square tiles the per-pixel arrays are stored in, pixels.
const TILE_PX: usize = 16;
/// Pixels per tile.
const TILE_PIXELS: usize = TILE_PX * TILE_PX;

/// Where pixel (x, y) is stored: the arrays hold 16×16 tiles row by row, each tile's
/// pixels row by row. A step draws thin, mostly vertical stems over hundreds of rows;
/// in row-major order every row is another 4 KiB page (a TLB miss per pixel row), in
/// tiles a 16-row stretch of stem shares one page of `Surface` records.
#[derive(Debug, Clone, Copy)]
struct Grid {
    height: usize,
    tiles_x: usize,
}

impl Grid {
    fn new(width: usize, height: usize) -> Self {
        Self {
            height,
            tiles_x: width.div_ceil(TILE_PX),
        }
    }

    /// Array length (the last tile column and row padded to full tiles).
    fn len(&self) -> usize {
        self.tiles_x * self.height.div_ceil(TILE_PX) * TILE_PIXELS
    }

    #[inline]
    fn index(&self, x: usize, y: usize) -> usize {
        ((y / TILE_PX) * self.tiles_x + x / TILE_PX) * TILE_PIXELS
            + (y % TILE_PX) * TILE_PX
            + x % TILE_PX
    }

    /// Pixel (x, y) of an array index.
    #[inline]
    fn coords(&self, index: usize) -> (usize, usize) {
        let (tile, within) = (index / TILE_PIXELS, index % TILE_PIXELS);
        (
            (tile % self.tiles_x) * TILE_PX + within % TILE_PX,
            (tile / self.tiles_x) * TILE_PX + within / TILE_PX,
        )
    }
}

/// Per-pixel state and scratch buffers of one camera.
struct Sensor {
    width: usize,
    height: usize,
    grid: Grid,
    /// Per-pixel drawing state (hot: every covered pixel, every step).
    surface: Vec<Surface>,
    /// Per-pixel contrast state (only pixels whose brightness changed or that wait
    /// for the refractory period).
    contrast: Vec<Contrast>,
    touched_now: Vec<u32>,
    touched_prev: Vec<u32>,
    step: u16,
}

impl Sensor {
    fn new(params: &SceneParams, rng: &mut SimRng) -> Self {
        let (width, height) = (params.rig.width_px as usize, params.rig.height_px as usize);
        let n = width * height;
        let bg = &params.background;
        // Value noise: random values on a grid of cells, smoothly interpolated.
        let cell = bg.texture_cell_px;
        let gw = (width as f64 / cell).ceil() as usize + 2;
        let gh = (height as f64 / cell).ceil() as usize + 2;
        let grid: Vec<f64> = (0..gw * gh).map(|_| rng.unit()).collect();
        let mut background = Vec::with_capacity(n);
        for y in 0..height {
            for x in 0..width {
                let fx = x as f64 / cell;
                let fy = y as f64 / cell;
                let (ix, iy) = (fx.floor() as usize, fy.floor() as usize);
                let smooth = |t: f64| t * t * (3.0 - 2.0 * t);
                let (tx, ty) = (smooth(fx - ix as f64), smooth(fy - iy as f64));
                let g = |i: usize, j: usize| grid[j * gw + i];
                let v = (g(ix, iy) * (1.0 - tx) + g(ix + 1, iy) * tx) * (1.0 - ty)
                    + (g(ix, iy + 1) * (1.0 - tx) + g(ix + 1, iy + 1) * tx) * ty;
                background
                    .push((bg.intensity_min + (bg.intensity_max - bg.intensity_min) * v) as f32);
            }
        }
        let ev = &params.events;
        let offset = ev.log_offset as f32;
        let threshold = |mean: f64, rng: &mut SimRng| -> Vec<f32> {
            (0..n)
                .map(|_| (mean + ev.threshold_sigma * rng.normal()).max(ev.threshold_min) as f32)
                .collect()
        };
        let threshold_on = threshold(ev.threshold_on, rng);
        let threshold_off = threshold(ev.threshold_off, rng);
        let grid = Grid::new(width, height);
        // Padding pixels of partial tiles are never drawn.
        let padding_background = bg.intensity_min as f32;
        let mut surface = vec![
            Surface {
                stamp: 0,
                label: NO_LABEL,
                composite: 0.0,
                background: padding_background,
                shown: padding_background,
            };
            grid.len()
        ];
        let padding_level = (padding_background + offset).ln();
        let mut contrast = vec![
            Contrast {
                last_event_us: f64::NEG_INFINITY,
                level: padding_level,
                reference: padding_level,
                threshold_on: ev.threshold_on as f32,
                threshold_off: ev.threshold_off as f32,
            };
            grid.len()
        ];
        for (linear, (&b, (&on, &off))) in background
            .iter()
            .zip(threshold_on.iter().zip(&threshold_off))
            .enumerate()
        {
            let i = grid.index(linear % width, linear / width);
            surface[i].background = b;
            surface[i].shown = b;
            let level = (b + offset).ln();
            contrast[i] = Contrast {
                last_event_us: f64::NEG_INFINITY,
                level,
                reference: level,
                threshold_on: on,
                threshold_off: off,
            };
        }
        Self {
            width,
            height,
            grid,
            surface,
            contrast,
            touched_now: Vec::new(),
            touched_prev: Vec::new(),
            step: 0,
        }
    }

    /// Starts a step: the previous step's pixels become `touched_prev`. The stamp is 16
    /// bits; when it wraps every stamp is cleared, so no pixel drawn 65535 steps ago can
    /// pass for one drawn now.
    fn next_step(&mut self) {
        self.step = self.step.wrapping_add(1);
        if self.step == 0 {
            for s in &mut self.surface {
                s.stamp = 0;
            }
            self.step = 1;
        }
        std::mem::swap(&mut self.touched_now, &mut self.touched_prev);
        self.touched_now.clear();
    }

    #[inline]
    fn touch(&mut self, px: usize) -> &mut Surface {
        let step = self.step;
        let s = &mut self.surface[px];
        if s.stamp != step {
            s.stamp = step;
            s.composite = s.background;
            self.touched_now.push(px as u32);
        }
        s
    }

    #[inline]
    fn over(&mut self, px: usize, coverage: f32, intensity: f32, label: u16) {
        if coverage <= 0.0 {
            return;
        }
        let s = self.touch(px);
        let c = coverage.min(1.0);
        s.composite = s.composite * (1.0 - c) + c * intensity;
        if c > 0.2 || s.label == NO_LABEL {
            s.label = label;
        }
    }

    #[inline]
    fn add(&mut self, px: usize, amount: f32, label: u16) {
        let s = self.touch(px);
        s.composite += amount;
        if amount > 0.1 * s.background || s.label == NO_LABEL {
            s.label = label;
        }
    }

    fn capsule(
        &mut self,
        a: Point2<f64>,
        b: Point2<f64>,
        radius_px: f64,
        intensity: f32,
        label: u16,
    ) {
        let r_eff = radius_px.max(0.5);
        let scale = (radius_px / r_eff) as f32;
        let reach = r_eff + 1.0;
        let ab = b - a;
        let len2 = ab.norm_squared();
        let y_lo = (a.y.min(b.y) - reach).floor().max(0.0);
        let y_hi = (a.y.max(b.y) + reach).ceil().min(self.height as f64 - 1.0);
        if y_lo > y_hi {
            return;
        }
        for y in (y_lo as usize)..=(y_hi as usize) {
            let yc = y as f64 + PIXEL_CENTRE_PX;
            let (t0, t1) = if ab.y.abs() < 1e-9 {
                (0.0, 1.0)
            } else {
                let u0 = (yc - reach - a.y) / ab.y;
                let u1 = (yc + reach - a.y) / ab.y;
                (u0.min(u1).clamp(0.0, 1.0), u0.max(u1).clamp(0.0, 1.0))
            };
            let xa = a.x + ab.x * t0;
            let xb = a.x + ab.x * t1;
            let x_lo = (xa.min(xb) - reach).floor().max(0.0);
            let x_hi = (xa.max(xb) + reach).ceil().min(self.width as f64 - 1.0);
            if x_lo > x_hi {
                continue;
            }
            for x in (x_lo as usize)..=(x_hi as usize) {
                let q = Point2::new(x as f64 + PIXEL_CENTRE_PX, yc);
                let t = if len2 > 0.0 {
                    ((q - a).dot(&ab) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let d = (q - (a + ab * t)).norm();
                let c = ((r_eff - d + 0.5).clamp(0.0, 1.0)) as f32 * scale;
                self.over(self.grid.index(x, y), c, intensity, label);
            }
        }
    }

    fn ellipse(
        &mut self,
        centre: Point2<f64>,
        axis_a: Vector2<f64>,
        axis_b: Vector2<f64>,
        intensity: f32,
        label: u16,
    ) {
        let det = axis_a.x * axis_b.y - axis_a.y * axis_b.x;
        if det.abs() < 1e-6 {
            return;
        }
        // Pixels with coverage > 0 lie within half a pixel of the ellipse, so each row
        // only needs the ellipse's x-extent over a band one pixel either side of it.
        let extent = EllipseExtent::new(axis_a, axis_b);
        let (y_lo, y_hi) = (
            (centre.y - extent.half_height - ELLIPSE_MARGIN_PX)
                .floor()
                .max(0.0),
            (centre.y + extent.half_height + ELLIPSE_MARGIN_PX)
                .ceil()
                .min(self.height as f64 - 1.0),
        );
        if y_lo > y_hi {
            return;
        }
        for y in (y_lo as usize)..=(y_hi as usize) {
            let dy = y as f64 + PIXEL_CENTRE_PX - centre.y;
            let Some((dx_lo, dx_hi)) =
                extent.x_range(dy - ELLIPSE_MARGIN_PX, dy + ELLIPSE_MARGIN_PX)
            else {
                continue;
            };
            let x_lo = (centre.x + dx_lo - ELLIPSE_MARGIN_PX).floor().max(0.0);
            let x_hi = (centre.x + dx_hi + ELLIPSE_MARGIN_PX)
                .ceil()
                .min(self.width as f64 - 1.0);
            if x_lo > x_hi {
                continue;
            }
            for x in (x_lo as usize)..=(x_hi as usize) {
                let d =
                    Point2::new(x as f64 + PIXEL_CENTRE_PX, y as f64 + PIXEL_CENTRE_PX) - centre;
                let alpha = (d.x * axis_b.y - d.y * axis_b.x) / det;
                let beta = (axis_a.x * d.y - axis_a.y * d.x) / det;
                let rho = (alpha * alpha + beta * beta).sqrt();
                let c = if rho < 1e-9 {
                    1.0
                } else {
                    let radius_dir = d.norm() / rho;
                    ((1.0 - rho) * radius_dir + 0.5).clamp(0.0, 1.0)
                };
                self.over(self.grid.index(x, y), c as f32, intensity, label);
            }
        }
    }
}

/// Margin around an ellipse's outline (px) that contains every pixel centre of
/// non-zero anti-aliased coverage (those lie within half a pixel of the outline).
const ELLIPSE_MARGIN_PX: f64 = 1.0;

/// The extent of the ellipse `{α·a + β·b : α² + β² ≤ 1}` (centred at the origin), for
/// scanning it row by row: with `S = M·Mᵀ` (`M = [a b]`) its points satisfy
/// `s_yy·dx² − 2·s_xy·dx·dy + s_xx·dy² ≤ det S`.
struct EllipseExtent {
    s_xy: f64,
    s_yy: f64,
    det: f64,
    half_width: f64,
    half_height: f64,
}

impl EllipseExtent {
    fn new(axis_a: Vector2<f64>, axis_b: Vector2<f64>) -> Self {
        let s_xx = axis_a.x * axis_a.x + axis_b.x * axis_b.x;
        let s_xy = axis_a.x * axis_a.y + axis_b.x * axis_b.y;
        let s_yy = axis_a.y * axis_a.y + axis_b.y * axis_b.y;
        Self {
            s_xy,
            s_yy,
            det: (s_xx * s_yy - s_xy * s_xy).max(0.0),
            half_width: s_xx.sqrt(),
            half_height: s_yy.sqrt(),
        }
    }

    /// The x-interval of the chord at height `dy` (|dy| ≤ half height).
    fn chord(&self, dy: f64) -> (f64, f64) {
        if self.s_yy <= f64::MIN_POSITIVE {
            return (-self.half_width, self.half_width);
        }
        let mid = self.s_xy * dy / self.s_yy;
        let half = (self.det * (self.s_yy - dy * dy)).max(0.0).sqrt() / self.s_yy;
        (mid - half, mid + half)
    }

    /// The x-extent of the ellipse between heights `dy_lo` and `dy_hi`, if it reaches
    /// that band: the chords at the band's clipped edges, widened to the ellipse's
    /// leftmost/rightmost point when that lies inside the band (the set is convex).
    fn x_range(&self, dy_lo: f64, dy_hi: f64) -> Option<(f64, f64)> {
        let lo = dy_lo.max(-self.half_height);
        let hi = dy_hi.min(self.half_height);
        if lo > hi {
            return None;
        }
        let (a_lo, a_hi) = self.chord(lo);
        let (b_lo, b_hi) = self.chord(hi);
        let (mut x_lo, mut x_hi) = (a_lo.min(b_lo), a_hi.max(b_hi));
        if self.half_width > 0.0 {
            let dy_right = self.s_xy / self.half_width;
            if (lo..=hi).contains(&dy_right) {
                x_hi = self.half_width;
            }
            if (lo..=hi).contains(&-dy_right) {
                x_lo = -self.half_width;
            }
        }
        Some((x_lo, x_hi))
    }
}

/// The LED footprints of one camera: per marker, per ring, (`Grid` index, weight) pairs.
fn led_footprints(
    scene: &Scene,
    params: &SceneParams,
    camera: Camera,
    grid: Grid,
) -> Vec<Vec<Vec<(u32, f32)>>> {
    let rig = &scene.rig;
    let (w, h) = (params.rig.width_px as i64, params.rig.height_px as i64);
    let camera_centre = match camera {
        Camera::Left => Point3::origin(),
        Camera::Right => {
            Point3::from(-(rig.rotation_right_from_left.transpose() * rig.translation_right_m))
        }
    };
    let f = rig.focal_px(camera);
    let blur2 = params.markers.led_blur_px.powi(2);
    scene
        .world
        .markers
        .iter()
        .map(|marker| {
            let normal_event =
                scene.world.rotation_world_from_event.transpose() * marker.face_normal;
            marker
                .rings
                .iter()
                .map(|ring| {
                    let mut weights: Vec<(u32, f32)> = Vec::new();
                    for led in &ring.led_centres_m {
                        let led_event = scene.world.world_to_event(led);
                        if normal_event.dot(&(camera_centre - led_event)) <= 0.0 {
                            continue;
                        }
                        let Some(px) = rig.project(camera, &led_event) else {
                            continue;
                        };
                        let depth = rig.to_camera(camera, &led_event).z;
                        let r_px = f * marker.led_radius_m / depth;
                        let sigma2 = blur2 + 0.25 * r_px * r_px;
                        let peak = r_px * r_px / (2.0 * sigma2);
                        let reach = (3.0 * sigma2.sqrt()).ceil() as i64 + 1;
                        let (cx, cy) = (px.x.round() as i64, px.y.round() as i64);
                        for y in (cy - reach)..=(cy + reach) {
                            for x in (cx - reach)..=(cx + reach) {
                                if x < 0 || y < 0 || x >= w || y >= h {
                                    continue;
                                }
                                let d2 = (x as f64 + PIXEL_CENTRE_PX - px.x).powi(2)
                                    + (y as f64 + PIXEL_CENTRE_PX - px.y).powi(2);
                                let weight = peak * (-d2 / (2.0 * sigma2)).exp();
                                if weight < 1e-3 {
                                    continue;
                                }
                                weights.push(((y * w + x) as u32, weight as f32));
                            }
                        }
                    }
                    weights.sort_by_key(|&(px, _)| px);
                    // Merge LEDs that share a pixel.
                    let mut merged: Vec<(u32, f32)> = Vec::with_capacity(weights.len());
                    for (px, wt) in weights {
                        match merged.last_mut() {
                            Some(last) if last.0 == px => last.1 += wt,
                            _ => merged.push((px, wt)),
                        }
                    }
                    // Row-major order above (the order they are drawn in), stored
                    // as the sensor's array index.
                    for entry in &mut merged {
                        let linear = entry.0 as usize;
                        entry.0 = grid.index(linear % w as usize, linear / w as usize) as u32;
                    }
                    merged
                })
                .collect()
        })
        .collect()
}

/// Renders one camera of one recording into `sink`. `seed` is the session seed.
pub fn render_recording(
    scene: &Scene,
    params: &SceneParams,
    recording: Recording,
    camera: Camera,
    seed: u64,
    sink: &mut dyn EventSink,
) -> Result<RenderStats> {
    let stream = format!("{}/{}", recording.folder(), camera.name());
    let mut pixel_rng = SimRng::for_stream(seed, &format!("pixels/{}", camera.name()));
    let mut noise_rng = SimRng::for_stream(seed, &format!("noise/{stream}"));
    let mut jitter_rng = SimRng::for_stream(seed, &format!("jitter/{stream}"));
    let mut sensor = Sensor::new(params, &mut pixel_rng);
    let label_table = LabelTable::new(scene)?;
    let ev = &params.events;
    let rig = &scene.rig;
    let world = &scene.world;
    let f = rig.focal_px(camera);
    let dt_us = f64::from(ev.time_step_us);
    let duration_us = (recording.duration_s(params) * 1e6).round() as i64;
    let n_steps = (duration_us as f64 / dt_us).ceil() as u64;
    let leds = if recording == Recording::Calibration {
        led_footprints(scene, params, camera, sensor.grid)
    } else {
        Vec::new()
    };
    let n_pixels = (sensor.width * sensor.height) as u64;
    let offset = ev.log_offset as f32;
    let refractory = ev.refractory_us;
    let mut stats = RenderStats {
        duration_us,
        ..RenderStats::default()
    };
    let project = |p_world: &Point3<f64>| -> Option<(Point2<f64>, f64)> {
        let p_event = world.world_to_event(p_world);
        let depth = rig.to_camera(camera, &p_event).z;
        if depth <= 0.05 {
            return None;
        }
        rig.project(camera, &p_event).map(|px| (px, depth))
    };
    let mut draws: Vec<Draw> = Vec::new();
    let mut block_t: Vec<i64> = Vec::new();
    let mut block_x: Vec<u16> = Vec::new();
    let mut block_y: Vec<u16> = Vec::new();
    let mut block_p: Vec<u8> = Vec::new();
    let mut block_label: Vec<u16> = Vec::new();
    let mut order: Vec<u32> = Vec::new();
    let mut columns = EventColumns::default();
    let mut labels: Vec<Label> = Vec::new();
    let mut step: u64 = 0;
    while step < n_steps {
        let block_end_step = (step + u64::from(ev.steps_per_block)).min(n_steps);
        let block_start_us = (step as f64 * dt_us) as i64;
        let block_end_us = ((block_end_step as f64 * dt_us) as i64).min(duration_us);
        block_t.clear();
        block_x.clear();
        block_y.clear();
        block_p.clear();
        block_label.clear();
        while step < block_end_step {
            let t0 = step as f64 * dt_us;
            let t1 = t0 + dt_us;
            let t_s = t1 * 1e-6;
            sensor.next_step();
            draws.clear();
            for (k, plant) in scene.plants.iter().enumerate() {
                let label = label_table.plant(k);
                const STEM_SEGMENTS: usize = 4;
                let mut prev: Option<(Point2<f64>, f64)> = None;
                for k in 0..=STEM_SEGMENTS {
                    let s = k as f64 / STEM_SEGMENTS as f64;
                    let here = project(&plant.stem_point_m(s, t_s));
                    if let (Some((pa, da)), Some((pb, db))) = (prev, here) {
                        let depth = 0.5 * (da + db);
                        draws.push(Draw {
                            depth_m: depth,
                            shape: Shape::Capsule {
                                a: pa,
                                b: pb,
                                radius_px: f * plant.stem_radius_m / depth,
                            },
                            intensity: params.plants.stem_intensity as f32,
                            label,
                        });
                    }
                    prev = here;
                }
                if let Some((normal, radius)) = plant.head {
                    let centre = plant.stem_point_m(1.0, t_s);
                    let u = crate::scene::perpendicular(&normal);
                    let v = normal.cross(&u);
                    if let (Some((pc, depth)), Some((pu, _)), Some((pv, _))) = (
                        project(&centre),
                        project(&(centre + u * radius)),
                        project(&(centre + v * radius)),
                    ) {
                        draws.push(Draw {
                            depth_m: depth - 1e-4,
                            shape: Shape::Ellipse {
                                centre: pc,
                                axis_a: pu - pc,
                                axis_b: pv - pc,
                            },
                            intensity: plant.petal_intensity as f32,
                            label,
                        });
                    }
                }
            }
            if recording == Recording::Measurement {
                for (k, insect) in scene.insects.iter().enumerate() {
                    let Some(p) = insect.position_at(t_s) else {
                        continue;
                    };
                    if let Some((pc, depth)) = project(&p) {
                        draws.push(Draw {
                            depth_m: depth,
                            shape: Shape::Disc {
                                centre: pc,
                                radius_px: 0.5 * f * insect.size_m / depth,
                            },
                            intensity: params.insects.intensity as f32,
                            label: label_table.insect(k),
                        });
                    }
                }
            } else {
                let t_ms = t1 * 1e-3;
                for (m, timing) in scene.marker_timing.iter().enumerate() {
                    let depth = project(&world.markers[m].face_centre_m).map_or(1.0, |(_, d)| d);
                    for ring in 0..leds.get(m).map_or(0, Vec::len) {
                        if timing.ring_on(ring, t_ms) {
                            draws.push(Draw {
                                depth_m: depth,
                                shape: Shape::LedRing { marker: m, ring },
                                intensity: params.markers.led_intensity as f32,
                                label: label_table.marker(m),
                            });
                        }
                    }
                }
            }
            // Far to near; ties keep their order (stable sort).
            draws.sort_by(|a, b| b.depth_m.total_cmp(&a.depth_m));
            for draw in &draws {
                match draw.shape {
                    Shape::Capsule { a, b, radius_px } => {
                        sensor.capsule(a, b, radius_px, draw.intensity, draw.label)
                    }
                    Shape::Ellipse {
                        centre,
                        axis_a,
                        axis_b,
                    } => sensor.ellipse(centre, axis_a, axis_b, draw.intensity, draw.label),
                    Shape::Disc { centre, radius_px } => {
                        let axis = radius_px.max(0.5);
                        let dim = (radius_px / axis).powi(2) as f32;
                        let target = sensor.background_blend(centre, draw.intensity, dim);
                        sensor.ellipse(
                            centre,
                            Vector2::new(axis, 0.0),
                            Vector2::new(0.0, axis),
                            target,
                            draw.label,
                        );
                    }
                    Shape::LedRing { marker, ring } => {
                        for &(px, weight) in &leds[marker][ring] {
                            sensor.add(px as usize, weight * draw.intensity, draw.label);
                        }
                    }
                }
            }
            // Evaluate every pixel drawn now or in the previous step whose brightness
            // changed or that has a crossing pending.
            let current = sensor.step;
            let n_now = sensor.touched_now.len();
            let n_prev = sensor.touched_prev.len();
            for k in 0..(n_now + n_prev) {
                let px = if k < n_now {
                    sensor.touched_now[k] as usize
                } else {
                    let px = sensor.touched_prev[k - n_now] as usize;
                    let s = &mut sensor.surface[px];
                    if s.stamp == current {
                        continue;
                    }
                    s.composite = s.background;
                    px
                };
                let surface = sensor.surface[px];
                let brightness = surface.composite;
                if brightness == surface.shown {
                    continue;
                }
                let pixel = &mut sensor.contrast[px];
                let l0 = pixel.level;
                // `shown` is NaN while a crossing is pending: the brightness may be
                // the same, and then so is its logarithm.
                let l1 = (brightness + offset).ln();
                pixel.level = l1;
                let mut reference = pixel.reference;
                let mut last = pixel.last_event_us;
                let (on, off) = (pixel.threshold_on, pixel.threshold_off);
                let pending = loop {
                    let diff = l1 - reference;
                    let (target, polarity) = if diff >= on {
                        (reference + on, 1u8)
                    } else if diff <= -off {
                        (reference - off, 0u8)
                    } else {
                        break false;
                    };
                    let span = l1 - l0;
                    let fraction = if span.abs() > 1e-9 {
                        f64::from((target - l0) / span).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let crossing = t0 + fraction * dt_us;
                    let fire = crossing.max(last + refractory);
                    if fire > t1 {
                        break true;
                    }
                    reference = target;
                    last = fire;
                    let latency = ev.jitter_us * jitter_rng.normal().abs();
                    let t_us = ((fire + latency) as i64)
                        .clamp(block_start_us, block_end_us.max(block_start_us + 1) - 1);
                    block_t.push(t_us);
                    let (x, y) = sensor.grid.coords(px);
                    block_x.push(x as u16);
                    block_y.push(y as u16);
                    block_p.push(polarity);
                    block_label.push(surface.label);
                };
                pixel.reference = reference;
                pixel.last_event_us = last;
                sensor.surface[px].shown = if pending { f32::NAN } else { brightness };
            }
            step += 1;
        }
        // Background activity in this block.
        let block_len_us = (block_end_us - block_start_us).max(0);
        let mean = ev.noise_hz_per_px * n_pixels as f64 * block_len_us as f64 * 1e-6;
        let count = noise_rng.poisson(mean);
        for _ in 0..count {
            let t_us = block_start_us + noise_rng.below(block_len_us as u64) as i64;
            let px = noise_rng.below(n_pixels) as usize;
            block_t.push(t_us);
            block_x.push((px % sensor.width) as u16);
            block_y.push((px / sensor.width) as u16);
            block_p.push(noise_rng.below(2) as u8);
            block_label.push(LabelTable::NOISE);
        }
        order.clear();
        order.extend(0..block_t.len() as u32);
        order.sort_unstable_by_key(|&i| {
            let i = i as usize;
            (block_t[i], block_y[i], block_x[i], block_p[i], i)
        });
        columns.clear();
        labels.clear();
        for &i in &order {
            let i = i as usize;
            columns.push(block_t[i], block_x[i], block_y[i], block_p[i]);
            let label = label_table.get(block_label[i]);
            stats.per_class[label.class as usize] += 1;
            labels.push(label);
        }
        sink.write_block(&columns, &labels)?;
    }
    Ok(stats)
}

impl Sensor {
    /// A sub-pixel blob: dim its contrast by its area instead of drawing it smaller.
    fn background_blend(&self, centre: Point2<f64>, intensity: f32, dim: f32) -> f32 {
        let x = (centre.x.max(0.0) as usize).min(self.width - 1);
        let y = (centre.y.max(0.0) as usize).min(self.height - 1);
        let bg = self.surface[self.grid.index(x, y)].background;
        bg + (intensity - bg) * dim
    }
}
