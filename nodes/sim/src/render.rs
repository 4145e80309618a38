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
#[derive(Debug, Clone, Copy)]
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
    LedRing {
        marker: usize,
        ring: usize,
    },
}

impl Shape {
    /// Bit-for-bit the same geometry (then it covers every pixel exactly as before).
    fn same_as(&self, other: &Shape) -> bool {
        let p = |a: &Point2<f64>, b: &Point2<f64>| {
            a.x.to_bits() == b.x.to_bits() && a.y.to_bits() == b.y.to_bits()
        };
        let v = |a: &Vector2<f64>, b: &Vector2<f64>| {
            a.x.to_bits() == b.x.to_bits() && a.y.to_bits() == b.y.to_bits()
        };
        match (self, other) {
            (
                Shape::Capsule { a, b, radius_px },
                Shape::Capsule {
                    a: a2,
                    b: b2,
                    radius_px: r2,
                },
            ) => p(a, a2) && p(b, b2) && radius_px.to_bits() == r2.to_bits(),
            (
                Shape::Ellipse {
                    centre,
                    axis_a,
                    axis_b,
                },
                Shape::Ellipse {
                    centre: c2,
                    axis_a: a2,
                    axis_b: b2,
                },
            ) => p(centre, c2) && v(axis_a, a2) && v(axis_b, b2),
            (
                Shape::LedRing { marker, ring },
                Shape::LedRing {
                    marker: m2,
                    ring: r2,
                },
            ) => marker == m2 && ring == r2,
            _ => false,
        }
    }
}

/// One shape of one step: what it is, its brightness, label and identity.
#[derive(Debug, Clone, Copy)]
struct Draw {
    depth_m: f64,
    shape: Shape,
    intensity: f32,
    label: u16,
    /// The same part of the scene has the same key in every step (plant segment or head,
    /// insect, LED ring), so a step's draws can be matched with the previous step's.
    key: u32,
}

impl Draw {
    fn same_as(&self, other: &Draw) -> bool {
        self.shape.same_as(&other.shape)
            && self.intensity.to_bits() == other.intensity.to_bits()
            && self.label == other.label
    }
}

/// Slack (px) between the analytic coverage regions below and the coverage formulas'
/// thresholds: far above the rounding of pixel coordinates (< 1e-9 px at 1280 px in
/// f64) and small against a pixel, so the regions are certain and still tight.
const REGION_SLACK_PX: f64 = 0.01;

/// A shape prepared for drawing pixel by pixel: its coverage of any pixel, and per row
/// the pixels it may cover (`outer`) and those it certainly covers fully (`inner`).
#[derive(Debug, Clone, Copy)]
enum Prepared {
    /// Draws nothing (a degenerate ellipse).
    Empty,
    Capsule {
        a: Point2<f64>,
        ab: Vector2<f64>,
        len2: f64,
        r_eff: f64,
        scale: f32,
    },
    Ellipse {
        centre: Point2<f64>,
        axis_a: Vector2<f64>,
        axis_b: Vector2<f64>,
        det: f64,
        /// The ellipse grown so that it holds every pixel centre of non-zero coverage.
        outer: EllipseExtent,
        /// The ellipse shrunk so that every pixel centre in it has coverage 1.
        inner: Option<EllipseExtent>,
    },
    Led {
        marker: usize,
        ring: usize,
    },
}

/// What one shape does to one pixel.
enum Paint {
    /// Composited over what is below with this coverage (> 0).
    Over(f32),
    /// Light added.
    Add(f32),
}

impl Prepared {
    fn new(shape: &Shape) -> Self {
        match *shape {
            Shape::Capsule { a, b, radius_px } => {
                let r_eff = radius_px.max(0.5);
                let ab = b - a;
                Prepared::Capsule {
                    a,
                    ab,
                    len2: ab.norm_squared(),
                    r_eff,
                    scale: (radius_px / r_eff) as f32,
                }
            }
            Shape::Ellipse {
                centre,
                axis_a,
                axis_b,
            } => {
                let det = axis_a.x * axis_b.y - axis_a.y * axis_b.x;
                if det.abs() < 1e-6 {
                    return Prepared::Empty;
                }
                // Every direction's radius is at least the smallest singular value of
                // [a b]; the coverage `(1 − ρ)·radius + ½` is then > 0 only for
                // ρ < 1 + ½/σ_min and is 1 for ρ ≤ 1 − ½/σ_min.
                let s_xx = axis_a.x * axis_a.x + axis_b.x * axis_b.x;
                let s_yy = axis_a.y * axis_a.y + axis_b.y * axis_b.y;
                // σ_max² is the larger eigenvalue of S = M·Mᵀ, σ_min = |det M| / σ_max
                // (no cancellation for thin ellipses).
                let trace = s_xx + s_yy;
                let disc = (trace * trace - 4.0 * det * det).max(0.0);
                let sigma_min = det.abs() / (0.5 * (trace + disc.sqrt())).sqrt();
                let grow = 1.0 + (0.5 + REGION_SLACK_PX) / sigma_min;
                let shrink = 1.0 - (0.5 + REGION_SLACK_PX) / sigma_min;
                Prepared::Ellipse {
                    centre,
                    axis_a,
                    axis_b,
                    det,
                    outer: EllipseExtent::new(axis_a * grow, axis_b * grow),
                    inner: (shrink > 0.0)
                        .then(|| EllipseExtent::new(axis_a * shrink, axis_b * shrink)),
                }
            }
            Shape::LedRing { marker, ring } => Prepared::Led { marker, ring },
        }
    }

    /// Whether the coverage is exactly 1 wherever `inner_row` says so.
    fn has_inner(&self) -> bool {
        match *self {
            Prepared::Capsule { scale, .. } => scale == 1.0,
            Prepared::Ellipse { inner, .. } => inner.is_some(),
            Prepared::Empty | Prepared::Led { .. } => false,
        }
    }

    /// Rows (inclusive) holding every pixel the shape may cover, unclipped.
    fn outer_rows(&self) -> Option<(f64, f64)> {
        match *self {
            Prepared::Capsule { a, ab, r_eff, .. } => {
                let reach = r_eff + 0.5 + REGION_SLACK_PX;
                let b = a + ab;
                Some((a.y.min(b.y) - reach, a.y.max(b.y) + reach))
            }
            Prepared::Ellipse { centre, outer, .. } => {
                Some((centre.y - outer.half_height, centre.y + outer.half_height))
            }
            Prepared::Empty | Prepared::Led { .. } => None,
        }
    }

    /// Columns of every pixel the shape may cover, unclipped.
    fn outer_cols(&self) -> Option<(f64, f64)> {
        match *self {
            Prepared::Capsule { a, ab, r_eff, .. } => {
                let reach = r_eff + 0.5 + REGION_SLACK_PX;
                let b = a + ab;
                Some((a.x.min(b.x) - reach, a.x.max(b.x) + reach))
            }
            Prepared::Ellipse { centre, outer, .. } => {
                Some((centre.x - outer.half_width, centre.x + outer.half_width))
            }
            Prepared::Empty | Prepared::Led { .. } => None,
        }
    }

    /// The x-interval of row `y` that holds every pixel centre of non-zero coverage.
    fn outer_row(&self, y: f64) -> Option<(f64, f64)> {
        match *self {
            Prepared::Capsule { a, ab, r_eff, .. } => {
                capsule_row(a, ab, r_eff + 0.5 + REGION_SLACK_PX, y)
            }
            Prepared::Ellipse { centre, outer, .. } => ellipse_row(centre, &outer, y),
            Prepared::Empty | Prepared::Led { .. } => None,
        }
    }

    /// `(outer_row(y), inner_row(y))`, bit for bit; for a capsule in one pass that
    /// shares the row's offsets, the along-segment range and the end-disc tests.
    #[inline]
    fn rows_at(&self, y: f64) -> (Run, Run) {
        match *self {
            Prepared::Capsule { a, ab, r_eff, .. } => capsule_rows(
                a,
                ab,
                r_eff + 0.5 + REGION_SLACK_PX,
                r_eff - 0.5 - REGION_SLACK_PX,
                y,
            ),
            _ => (self.outer_row(y), self.inner_row(y)),
        }
    }

    /// The x-interval of row `y` whose pixel centres all have coverage exactly 1.
    fn inner_row(&self, y: f64) -> Option<(f64, f64)> {
        match *self {
            Prepared::Capsule { a, ab, r_eff, .. } => {
                let radius = r_eff - 0.5 - REGION_SLACK_PX;
                (radius > 0.0)
                    .then(|| capsule_row(a, ab, radius, y))
                    .flatten()
            }
            Prepared::Ellipse {
                centre,
                inner: Some(inner),
                ..
            } => ellipse_row(centre, &inner, y),
            _ => None,
        }
    }

    /// What the shape does to pixel (x, y): the same arithmetic as drawing it row by
    /// row, so the composite is the same to the bit. `None` where it does nothing.
    #[inline]
    fn paint(&self, x: usize, y: usize, grid_index: usize, leds: &LedTable) -> Option<Paint> {
        match *self {
            Prepared::Capsule {
                a,
                ab,
                len2,
                r_eff,
                scale,
            } => {
                let q = Point2::new(x as f64 + PIXEL_CENTRE_PX, y as f64 + PIXEL_CENTRE_PX);
                let t = if len2 > 0.0 {
                    ((q - a).dot(&ab) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let d = (q - (a + ab * t)).norm();
                let c = ((r_eff - d + 0.5).clamp(0.0, 1.0)) as f32 * scale;
                (c > 0.0).then_some(Paint::Over(c))
            }
            Prepared::Ellipse {
                centre,
                axis_a,
                axis_b,
                det,
                ..
            } => {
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
                let c = c as f32;
                (c > 0.0).then_some(Paint::Over(c))
            }
            Prepared::Led { marker, ring } => leds.weight(marker, ring, grid_index).map(Paint::Add),
            Prepared::Empty => None,
        }
    }
}

/// The x-interval of row `y` within `radius` of the segment from `a` to `a + ab`: the
/// union of the row's intervals in the two end discs and in the band along the segment
/// (the capsule is convex, so the union is one interval).
fn capsule_row(a: Point2<f64>, ab: Vector2<f64>, radius: f64, y: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for end in [a, a + ab] {
        let dy = y - end.y;
        let h2 = radius * radius - dy * dy;
        if h2 >= 0.0 {
            let h = h2.sqrt();
            lo = lo.min(end.x - h);
            hi = hi.max(end.x + h);
        }
    }
    let len2 = ab.norm_squared();
    if len2 > 0.0 {
        // With u = x − a.x: 0 ≤ (q − a)·ab ≤ |ab|² and |ab × (q − a)| ≤ radius·|ab|.
        let dy = y - a.y;
        let len = len2.sqrt();
        let along = linear_range(ab.x, dy * ab.y, 0.0, len2);
        let across = linear_range(-ab.y, ab.x * dy, -radius * len, radius * len);
        if let (Some((l1, h1)), Some((l2, h2))) = (along, across) {
            let (l, h) = (l1.max(l2), h1.min(h2));
            if l <= h {
                lo = lo.min(a.x + l);
                hi = hi.max(a.x + h);
            }
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// An x-interval of a row, if the row meets the region.
type Run = Option<(f64, f64)>;

/// `Prepared::rows_at` for many rows of one shape: a capsule's per-shape terms of
/// `capsule_rows` computed once (the same values, so the same rows to the bit) and rows
/// beyond its reach answered without arithmetic.
enum RowScan<'a> {
    Capsule(CapsuleScan),
    Other(&'a Prepared),
}

impl<'a> RowScan<'a> {
    fn new(shape: &'a Prepared) -> Self {
        match *shape {
            Prepared::Capsule { a, ab, r_eff, .. } => RowScan::Capsule(CapsuleScan::new(
                a,
                ab,
                r_eff + 0.5 + REGION_SLACK_PX,
                r_eff - 0.5 - REGION_SLACK_PX,
            )),
            _ => RowScan::Other(shape),
        }
    }

    #[inline]
    fn at(&self, y: f64) -> (Run, Run) {
        match self {
            RowScan::Capsule(c) => c.at(y),
            RowScan::Other(shape) => shape.rows_at(y),
        }
    }
}

/// The terms of `capsule_rows` that do not depend on the row.
struct CapsuleScan {
    a: Point2<f64>,
    b: Point2<f64>,
    ab: Vector2<f64>,
    outer: f64,
    inner: f64,
    has_inner: bool,
    len2: f64,
    len: f64,
    /// Rows outside `y_min..=y_max` are out of reach of both end discs and the band.
    y_min: f64,
    y_max: f64,
}

impl CapsuleScan {
    fn new(a: Point2<f64>, ab: Vector2<f64>, outer: f64, inner: f64) -> Self {
        let b = a + ab;
        let len2 = ab.norm_squared();
        Self {
            a,
            b,
            ab,
            outer,
            inner,
            has_inner: inner > 0.0,
            len2,
            len: len2.sqrt(),
            // Every point of the region is within `outer` of the segment, so its rows
            // are within `outer` of the ends' rows; one pixel of margin keeps the
            // rounding of the band's bounds away from the rows skipped.
            y_min: a.y.min(b.y) - outer - 1.0,
            y_max: a.y.max(b.y) + outer + 1.0,
        }
    }

    /// `capsule_rows(a, ab, outer, inner, y)`: the same operations on the same values.
    #[inline]
    fn at(&self, y: f64) -> (Run, Run) {
        if !(self.y_min..=self.y_max).contains(&y) {
            return (None, None);
        }
        let (outer, inner, ab) = (self.outer, self.inner, self.ab);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut lo_in, mut hi_in) = (f64::INFINITY, f64::NEG_INFINITY);
        for end in [self.a, self.b] {
            let dy = y - end.y;
            let h2 = outer * outer - dy * dy;
            if h2 >= 0.0 {
                let h = h2.sqrt();
                lo = lo.min(end.x - h);
                hi = hi.max(end.x + h);
                let h2_in = inner * inner - dy * dy;
                if self.has_inner && h2_in >= 0.0 {
                    let h_in = h2_in.sqrt();
                    lo_in = lo_in.min(end.x - h_in);
                    hi_in = hi_in.max(end.x + h_in);
                }
            }
        }
        if self.len2 > 0.0 {
            let dy = y - self.a.y;
            let len = self.len;
            if let Some((l1, h1)) = linear_range(ab.x, dy * ab.y, 0.0, self.len2) {
                let mut outer_band = false;
                if let Some((l2, h2)) = linear_range(-ab.y, ab.x * dy, -outer * len, outer * len) {
                    let (l, h) = (l1.max(l2), h1.min(h2));
                    if l <= h {
                        outer_band = true;
                        lo = lo.min(self.a.x + l);
                        hi = hi.max(self.a.x + h);
                    }
                }
                // The narrower band meets the row only where the wider one does.
                if self.has_inner && outer_band {
                    if let Some((l2, h2)) =
                        linear_range(-ab.y, ab.x * dy, -inner * len, inner * len)
                    {
                        let (l, h) = (l1.max(l2), h1.min(h2));
                        if l <= h {
                            lo_in = lo_in.min(self.a.x + l);
                            hi_in = hi_in.max(self.a.x + h);
                        }
                    }
                }
            }
        }
        (
            (lo <= hi).then_some((lo, hi)),
            (self.has_inner && lo_in <= hi_in).then_some((lo_in, hi_in)),
        )
    }
}

/// `(capsule_row(a, ab, outer, y), capsule_row(a, ab, inner, y))` where `inner <
/// outer` (`None` for the inner one when `inner ≤ 0`), with the same arithmetic.
fn capsule_rows(a: Point2<f64>, ab: Vector2<f64>, outer: f64, inner: f64, y: f64) -> (Run, Run) {
    let has_inner = inner > 0.0;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut lo_in, mut hi_in) = (f64::INFINITY, f64::NEG_INFINITY);
    for end in [a, a + ab] {
        let dy = y - end.y;
        let h2 = outer * outer - dy * dy;
        if h2 >= 0.0 {
            let h = h2.sqrt();
            lo = lo.min(end.x - h);
            hi = hi.max(end.x + h);
            // A disc of the smaller radius reaches the row only where the larger does.
            let h2_in = inner * inner - dy * dy;
            if has_inner && h2_in >= 0.0 {
                let h_in = h2_in.sqrt();
                lo_in = lo_in.min(end.x - h_in);
                hi_in = hi_in.max(end.x + h_in);
            }
        }
    }
    let len2 = ab.norm_squared();
    if len2 > 0.0 {
        let dy = y - a.y;
        let len = len2.sqrt();
        if let Some((l1, h1)) = linear_range(ab.x, dy * ab.y, 0.0, len2) {
            if let Some((l2, h2)) = linear_range(-ab.y, ab.x * dy, -outer * len, outer * len) {
                let (l, h) = (l1.max(l2), h1.min(h2));
                if l <= h {
                    lo = lo.min(a.x + l);
                    hi = hi.max(a.x + h);
                }
            }
            if has_inner {
                if let Some((l2, h2)) = linear_range(-ab.y, ab.x * dy, -inner * len, inner * len) {
                    let (l, h) = (l1.max(l2), h1.min(h2));
                    if l <= h {
                        lo_in = lo_in.min(a.x + l);
                        hi_in = hi_in.max(a.x + h);
                    }
                }
            }
        }
    }
    (
        (lo <= hi).then_some((lo, hi)),
        (has_inner && lo_in <= hi_in).then_some((lo_in, hi_in)),
    )
}

/// `{u : lo ≤ slope·u + offset ≤ hi}`.
fn linear_range(slope: f64, offset: f64, lo: f64, hi: f64) -> Option<(f64, f64)> {
    if slope.abs() < 1e-12 {
        return (lo <= offset && offset <= hi).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    let (u1, u2) = ((lo - offset) / slope, (hi - offset) / slope);
    Some((u1.min(u2), u1.max(u2)))
}

/// The chord of an ellipse centred at `centre` at row `y`.
fn ellipse_row(centre: Point2<f64>, extent: &EllipseExtent, y: f64) -> Option<(f64, f64)> {
    let dy = y - centre.y;
    if dy.abs() > extent.half_height {
        return None;
    }
    let (lo, hi) = extent.chord(dy);
    Some((centre.x + lo, centre.x + hi))
}

/// The pixels `p` with `lo ≤ p ≤ hi` and `0 ≤ p < size`. (Truncation instead of
/// `ceil`/`floor`, which are library calls on the baseline x86-64 target.)
#[inline]
fn pixel_range(lo: f64, hi: f64, size: usize) -> Option<(usize, usize)> {
    let lo = lo.max(0.0);
    let hi = hi.min(size as f64 - 1.0);
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return None;
    }
    // Both are in 0..size here, so truncation is the floor; through u32, one
    // conversion instruction (f64 → usize needs a branchy sequence on x86-64).
    let (lo_trunc, hi_trunc) = (lo as u32, hi as u32);
    let first = lo_trunc as usize + usize::from(f64::from(lo_trunc) < lo);
    let last = hi_trunc as usize;
    (first <= last).then_some((first, last))
}

/// LED footprints by marker and ring: in drawing (row-major) order for marking, and
/// sorted by sensor index for looking a pixel up.
struct LedTable {
    drawn: Vec<Vec<Vec<(u32, f32)>>>,
    sorted: Vec<Vec<Vec<(u32, f32)>>>,
    /// Per marker and ring, the pixel box (x0, x1, y0, y1) of its footprint.
    boxes: Vec<Vec<Option<PixelBox>>>,
}

/// Pixels x0..=x1, y0..=y1.
type PixelBox = (usize, usize, usize, usize);

impl LedTable {
    fn new(drawn: Vec<Vec<Vec<(u32, f32)>>>, grid: &Grid) -> Self {
        let boxes = drawn
            .iter()
            .map(|rings| {
                rings
                    .iter()
                    .map(|ring| {
                        ring.iter().fold(None, |bbox: Option<PixelBox>, &(px, _)| {
                            let (x, y) = grid.coords(px as usize);
                            Some(match bbox {
                                None => (x, x, y, y),
                                Some((x0, x1, y0, y1)) => {
                                    (x0.min(x), x1.max(x), y0.min(y), y1.max(y))
                                }
                            })
                        })
                    })
                    .collect()
            })
            .collect();
        let sorted = drawn
            .iter()
            .map(|rings| {
                rings
                    .iter()
                    .map(|ring| {
                        let mut ring = ring.clone();
                        ring.sort_by_key(|&(px, _)| px);
                        ring
                    })
                    .collect()
            })
            .collect();
        Self {
            drawn,
            sorted,
            boxes,
        }
    }

    fn rings(&self, marker: usize) -> usize {
        self.drawn.get(marker).map_or(0, Vec::len)
    }

    fn pixels(&self, marker: usize, ring: usize) -> &[(u32, f32)] {
        self.drawn
            .get(marker)
            .and_then(|rings| rings.get(ring))
            .map_or(&[], Vec::as_slice)
    }

    fn weight(&self, marker: usize, ring: usize, grid_index: usize) -> Option<f32> {
        let ring = self.sorted.get(marker)?.get(ring)?;
        let at = ring
            .binary_search_by_key(&(grid_index as u32), |&(px, _)| px)
            .ok()?;
        Some(ring[at].1)
    }
}

/// What a step keeps of a pixel between steps (16 bytes, four to a cache line).
#[derive(Debug, Clone, Copy)]
struct Surface {
    /// Key of the first shape (in drawing order) that covered the pixel when it was
    /// last recomposited, `NO_FIRST` if none.
    first: u16,
    /// `LabelTable` index of the topmost source drawn here.
    label: u16,
    /// Brightness composited in the last step that recomposited the pixel; the steps
    /// since drew the same shapes over it with the same coverage.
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
// The dirty bitmap's 64-bit words must not straddle tiles.
const _: () = assert!(TILE_PIXELS.is_multiple_of(64));

/// Where pixel (x, y) is stored: the arrays hold 16×16 tiles row by row, each tile's
/// pixels column by column. A step recomposites the edges of thin, mostly vertical
/// stems over hundreds of rows; in row-major order every row is another 4 KiB page (a
/// TLB miss per pixel row), in tiles a 16-row stretch of stem shares one page, and
/// in columns four vertically adjacent `Surface` records share a cache line.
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

    fn tiles(&self) -> usize {
        self.tiles_x * self.height.div_ceil(TILE_PX)
    }

    /// Array length (the last tile column and row padded to full tiles).
    fn len(&self) -> usize {
        self.tiles() * TILE_PIXELS
    }

    #[inline]
    fn index(&self, x: usize, y: usize) -> usize {
        ((y / TILE_PX) * self.tiles_x + x / TILE_PX) * TILE_PIXELS
            + (x % TILE_PX) * TILE_PX
            + y % TILE_PX
    }

    /// `index(x, y) = row_base(y) + column_offset(x)`.
    #[inline]
    fn row_base(&self, y: usize) -> usize {
        (y / TILE_PX) * self.tiles_x * TILE_PIXELS + y % TILE_PX
    }

    #[inline]
    fn column_offset(&self, x: usize) -> usize {
        (x / TILE_PX) * TILE_PIXELS + (x % TILE_PX) * TILE_PX
    }

    /// Pixel (x, y) of an array index.
    #[inline]
    fn coords(&self, index: usize) -> (usize, usize) {
        let (tile, within) = (index / TILE_PIXELS, index % TILE_PIXELS);
        (
            (tile % self.tiles_x) * TILE_PX + within / TILE_PX,
            (tile / self.tiles_x) * TILE_PX + within % TILE_PX,
        )
    }
}

/// No shape key (`pos_now`, `pos_prev`).
const NO_KEY: u32 = u32::MAX;
/// No shape covers the pixel (`Surface::first`).
const NO_FIRST: u16 = u16::MAX;

/// Per-pixel state and scratch buffers of one camera.
struct Sensor {
    width: usize,
    height: usize,
    grid: Grid,
    /// Per-pixel drawing state.
    surface: Vec<Surface>,
    /// Per-pixel contrast state (only pixels whose brightness changed or that wait
    /// for the refractory period).
    contrast: Vec<Contrast>,
    /// One bit per pixel (array index): recomposite it in this step. 115 KB for
    /// 1280×720, so marking stays in cache, and reading the bits visits the marked
    /// pixels in memory order.
    dirty: Vec<u64>,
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
                first: NO_FIRST,
                label: NO_LABEL,
                composite: padding_background,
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
            surface[i].composite = b;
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
            dirty: vec![0; surface.len().div_ceil(64)],
            surface,
            contrast,
        }
    }

    #[inline]
    fn mark(&mut self, x: usize, y: usize) {
        self.mark_index(self.grid.index(x, y));
    }

    #[inline]
    fn mark_index(&mut self, px: usize) {
        self.dirty[px / 64] |= 1 << (px % 64);
    }

    #[inline]
    fn is_marked(&self, px: usize) -> bool {
        self.dirty[px / 64] & (1 << (px % 64)) != 0
    }

    /// Integer pixel columns of an interval on a row, clipped to the sensor.
    fn columns(&self, interval: Option<(f64, f64)>) -> Option<(usize, usize)> {
        let (lo, hi) = interval?;
        pixel_range(lo, hi, self.width)
    }

    /// Integer pixel rows of an interval, clipped to the sensor.
    fn rows(&self, interval: Option<(f64, f64)>) -> Option<(usize, usize)> {
        let (lo, hi) = interval?;
        pixel_range(lo, hi, self.height)
    }

    /// Marks every pixel `shape` may cover.
    fn mark_all(&mut self, shape: &Prepared, leds: &LedTable) {
        if let Prepared::Led { marker, ring } = *shape {
            for &(px, _) in leds.pixels(marker, ring) {
                self.mark_index(px as usize);
            }
            return;
        }
        let Some((y_lo, y_hi)) = self.rows(shape.outer_rows()) else {
            return;
        };
        for y in y_lo..=y_hi {
            if let Some((x_lo, x_hi)) = self.columns(shape.outer_row(y as f64 + PIXEL_CENTRE_PX)) {
                for x in x_lo..=x_hi {
                    self.mark(x, y);
                }
            }
        }
    }

    /// Marks the pixels whose coverage may differ between `old` and `new`, two positions
    /// of one shape that both cover their inner regions fully: everything either may
    /// cover, less what both cover fully.
    fn mark_moved(&mut self, old: &Prepared, new: &Prepared) {
        let rows = match (old.outer_rows(), new.outer_rows()) {
            (Some((a0, a1)), Some((b0, b1))) => Some((a0.min(b0), a1.max(b1))),
            (a, b) => a.or(b),
        };
        let Some((y_lo, y_hi)) = self.rows(rows) else {
            return;
        };
        let (old_rows, new_rows) = (RowScan::new(old), RowScan::new(new));
        for y in y_lo..=y_hi {
            let yc = y as f64 + PIXEL_CENTRE_PX;
            let (old_outer, old_inner) = old_rows.at(yc);
            let (new_outer, new_inner) = new_rows.at(yc);
            let hull = match (self.columns(old_outer), self.columns(new_outer)) {
                (Some((a0, a1)), Some((b0, b1))) => (a0.min(b0), a1.max(b1)),
                (Some(a), None) | (None, Some(a)) => a,
                (None, None) => continue,
            };
            let inner = match (self.columns(old_inner), self.columns(new_inner)) {
                (Some((a0, a1)), Some((b0, b1))) if a0.max(b0) <= a1.min(b1) => {
                    Some((a0.max(b0), a1.min(b1)))
                }
                _ => None,
            };
            // The hull less the inner run: two runs of one row.
            let (skip_lo, skip_hi) = match inner {
                Some((i0, i1)) => (i0, i1 + 1),
                None => (hull.1 + 1, hull.1 + 1),
            };
            let row_base = self.grid.row_base(y);
            for x in (hull.0..=hull.1).filter(|x| !(skip_lo..skip_hi).contains(x)) {
                self.mark_index(row_base + self.grid.column_offset(x));
            }
        }
    }

    /// A sub-pixel blob: dim its contrast by its area instead of drawing it smaller.
    fn background_blend(&self, centre: Point2<f64>, intensity: f32, dim: f32) -> f32 {
        let x = (centre.x.max(0.0) as usize).min(self.width - 1);
        let y = (centre.y.max(0.0) as usize).min(self.height - 1);
        let bg = self.surface[self.grid.index(x, y)].background;
        bg + (intensity - bg) * dim
    }
}

/// The extent of the ellipse `{α·a + β·b : α² + β² ≤ 1}` (centred at the origin), for
/// scanning it row by row: with `S = M·Mᵀ` (`M = [a b]`) its points satisfy
/// `s_yy·dx² − 2·s_xy·dx·dy + s_xx·dy² ≤ det S`.
#[derive(Debug, Clone, Copy)]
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

/// How a step decides which pixels to recomposite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Redraw {
    /// Only pixels whose coverage can differ from the previous step's.
    Changed,
    /// Every pixel any shape of this or the previous step may cover (the reference the
    /// tests hold `Changed` to).
    #[cfg_attr(not(test), allow(dead_code))]
    Everything,
}

/// Per 16×16 tile, the draws (by index in drawing order) whose box reaches the tile.
struct TileLists {
    lists: Vec<Vec<u32>>,
    used: Vec<u32>,
}

impl TileLists {
    fn new(tiles: usize) -> Self {
        Self {
            lists: vec![Vec::new(); tiles],
            used: Vec::new(),
        }
    }

    fn clear(&mut self) {
        for &t in &self.used {
            self.lists[t as usize].clear();
        }
        self.used.clear();
    }

    /// Adds draw `index` to the tiles of pixel box x0..=x1, y0..=y1.
    fn add(&mut self, grid: &Grid, index: u32, (x0, x1, y0, y1): PixelBox) {
        for ty in (y0 / TILE_PX)..=(y1 / TILE_PX) {
            for tx in (x0 / TILE_PX)..=(x1 / TILE_PX) {
                let t = ty * grid.tiles_x + tx;
                if self.lists[t].is_empty() {
                    self.used.push(t as u32);
                }
                self.lists[t].push(index);
            }
        }
    }
}

/// A threshold crossing found in a step, before its latency is drawn. Latencies are
/// drawn in the order the pixels were first drawn in the step (`order`), so the events
/// do not depend on the order pixels are recomposited in.
struct Crossing {
    order: u64,
    fire_us: f64,
    px: u32,
    polarity: u8,
    label: u16,
}

/// Where a pixel comes in a step's drawing order: pixels a shape covers now by (first
/// covering draw, row, column), then pixels covered only in the previous step by the
/// same of that step.
fn draw_order(covered_now: bool, draw_index: u32, x: usize, y: usize) -> u64 {
    (u64::from(!covered_now) << 63) | (u64::from(draw_index) << 32) | ((y as u64) << 16) | x as u64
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
    render_with(
        scene,
        params,
        recording,
        camera,
        seed,
        sink,
        Redraw::Changed,
    )
}

fn render_with(
    scene: &Scene,
    params: &SceneParams,
    recording: Recording,
    camera: Camera,
    seed: u64,
    sink: &mut dyn EventSink,
    redraw: Redraw,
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
    let leds = LedTable::new(
        if recording == Recording::Calibration {
            led_footprints(scene, params, camera, sensor.grid)
        } else {
            Vec::new()
        },
        &sensor.grid,
    );
    // Shape keys: 5 per plant (4 stem segments, the head), one per insect, one per ring.
    const STEM_SEGMENTS: usize = 4;
    let insect_key = (STEM_SEGMENTS + 1) * scene.plants.len();
    let mut ring_key = Vec::with_capacity(leds.drawn.len());
    let mut n_keys = insect_key + scene.insects.len();
    for m in 0..leds.drawn.len() {
        ring_key.push(n_keys);
        n_keys += leds.rings(m);
    }
    if n_keys >= usize::from(NO_FIRST) {
        return Err(crate::error::SimError::Parameter {
            field: "plants.*_count + insects.count",
            value: n_keys.to_string(),
            expected: "fewer than 65535 shapes (5 per plant, 1 per insect and LED ring)",
        });
    }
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
    let mut prepared: Vec<Prepared> = Vec::new();
    let mut prev_draws: Vec<Draw> = Vec::new();
    let mut prev_prepared: Vec<Prepared> = Vec::new();
    // Index of each key in this and the previous step's drawing order.
    let mut pos_now = vec![NO_KEY; n_keys];
    let mut pos_prev = vec![NO_KEY; n_keys];
    let mut restricted_now: Vec<u32> = Vec::new();
    let mut restricted_prev: Vec<u32> = Vec::new();
    let mut reordered = vec![false; n_keys];
    let mut boxes: Vec<(i32, i32, i32, i32)> = Vec::new();
    let mut tiles = TileLists::new(sensor.grid.tiles());
    let mut pending: Vec<u32> = Vec::new();
    let mut pending_next: Vec<u32> = Vec::new();
    let mut crossings: Vec<Crossing> = Vec::new();
    let mut block_t: Vec<i64> = Vec::new();
    let mut block_x: Vec<u16> = Vec::new();
    let mut block_y: Vec<u16> = Vec::new();
    let mut block_p: Vec<u8> = Vec::new();
    let mut block_label: Vec<u16> = Vec::new();
    let mut order: Vec<(i64, u64, u32)> = Vec::new();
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
            draws.clear();
            for (k, plant) in scene.plants.iter().enumerate() {
                let label = label_table.plant(k);
                let mut prev: Option<(Point2<f64>, f64)> = None;
                for j in 0..=STEM_SEGMENTS {
                    let s = j as f64 / STEM_SEGMENTS as f64;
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
                            key: ((STEM_SEGMENTS + 1) * k + j - 1) as u32,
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
                            key: ((STEM_SEGMENTS + 1) * k + STEM_SEGMENTS) as u32,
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
                        // A disc; a sub-pixel one is drawn half a pixel wide, its
                        // contrast dimmed by its area.
                        let radius_px = 0.5 * f * insect.size_m / depth;
                        let axis = radius_px.max(0.5);
                        let dim = (radius_px / axis).powi(2) as f32;
                        draws.push(Draw {
                            depth_m: depth,
                            shape: Shape::Ellipse {
                                centre: pc,
                                axis_a: Vector2::new(axis, 0.0),
                                axis_b: Vector2::new(0.0, axis),
                            },
                            intensity: sensor.background_blend(
                                pc,
                                params.insects.intensity as f32,
                                dim,
                            ),
                            label: label_table.insect(k),
                            key: (insect_key + k) as u32,
                        });
                    }
                }
            } else {
                let t_ms = t1 * 1e-3;
                for (m, timing) in scene.marker_timing.iter().enumerate() {
                    let depth = project(&world.markers[m].face_centre_m).map_or(1.0, |(_, d)| d);
                    for ring in 0..leds.rings(m) {
                        if timing.ring_on(ring, t_ms) {
                            draws.push(Draw {
                                depth_m: depth,
                                shape: Shape::LedRing { marker: m, ring },
                                intensity: params.markers.led_intensity as f32,
                                label: label_table.marker(m),
                                key: (ring_key[m] + ring) as u32,
                            });
                        }
                    }
                }
            }
            // Far to near; ties keep their order (stable sort).
            draws.sort_by(|a, b| b.depth_m.total_cmp(&a.depth_m));
            prepared.clear();
            prepared.extend(draws.iter().map(|d| Prepared::new(&d.shape)));
            for (j, d) in draws.iter().enumerate() {
                pos_now[d.key as usize] = j as u32;
            }

            // Mark the pixels whose composite may differ from the previous step's. A
            // pixel's composite and label are a function of the shapes covering it, in
            // order, with their coverage; where none of that changed, neither did they.
            // Shapes that changed places in the drawing order: everything they cover.
            restricted_now.clear();
            restricted_now.extend(
                draws
                    .iter()
                    .map(|d| d.key)
                    .filter(|&k| pos_prev[k as usize] != NO_KEY),
            );
            restricted_prev.clear();
            restricted_prev.extend(
                prev_draws
                    .iter()
                    .map(|d| d.key)
                    .filter(|&k| pos_now[k as usize] != NO_KEY),
            );
            let first_moved = restricted_now
                .iter()
                .zip(&restricted_prev)
                .position(|(a, b)| a != b);
            if let Some(lo) = first_moved {
                let back = restricted_now
                    .iter()
                    .rev()
                    .zip(restricted_prev.iter().rev())
                    .position(|(a, b)| a != b)
                    .unwrap_or(0);
                let hi = restricted_now.len() - back;
                for &k in &restricted_now[lo..hi] {
                    reordered[k as usize] = true;
                }
            }
            for (j, d) in draws.iter().enumerate() {
                let key = d.key as usize;
                let new = &prepared[j];
                match pos_prev[key] {
                    NO_KEY => sensor.mark_all(new, &leds),
                    i => {
                        let (old_draw, old) = (&prev_draws[i as usize], &prev_prepared[i as usize]);
                        let same_look = old_draw.intensity.to_bits() == d.intensity.to_bits()
                            && old_draw.label == d.label;
                        if redraw == Redraw::Everything || reordered[key] {
                            sensor.mark_all(old, &leds);
                            sensor.mark_all(new, &leds);
                        } else if old_draw.same_as(d) {
                            // Covers every pixel as in the previous step.
                        } else if same_look && old.has_inner() && new.has_inner() {
                            sensor.mark_moved(old, new);
                        } else {
                            sensor.mark_all(old, &leds);
                            sensor.mark_all(new, &leds);
                        }
                    }
                }
                reordered[key] = false;
            }
            for (i, d) in prev_draws.iter().enumerate() {
                if pos_now[d.key as usize] == NO_KEY {
                    sensor.mark_all(&prev_prepared[i], &leds);
                }
            }

            // Which draws reach each tile.
            tiles.clear();
            boxes.clear();
            for (j, shape) in prepared.iter().enumerate() {
                let bbox = match *shape {
                    Prepared::Led { marker, ring } => leds
                        .boxes
                        .get(marker)
                        .and_then(|r| r.get(ring))
                        .copied()
                        .flatten(),
                    _ => match (
                        sensor.columns(shape.outer_cols()),
                        sensor.rows(shape.outer_rows()),
                    ) {
                        (Some((x0, x1)), Some((y0, y1))) => Some((x0, x1, y0, y1)),
                        _ => None,
                    },
                };
                match bbox {
                    Some(b) => {
                        tiles.add(&sensor.grid, j as u32, b);
                        boxes.push((b.0 as i32, b.1 as i32, b.2 as i32, b.3 as i32));
                    }
                    None => boxes.push((1, 0, 1, 0)),
                }
            }

            // Recomposite the marked pixels and evaluate those drawn now or in the
            // previous step (as if every covered pixel were drawn each step).
            crossings.clear();
            pending_next.clear();
            // Pixels waiting for the refractory period that keep their composite (the
            // marked ones are evaluated below).
            for &px in &pending {
                let px = px as usize;
                let first = sensor.surface[px].first;
                if sensor.is_marked(px) || first == NO_FIRST {
                    continue;
                }
                let (x, y) = sensor.grid.coords(px);
                let order = draw_order(true, pos_now[usize::from(first)], x, y);
                if evaluate(
                    &mut sensor,
                    px,
                    order,
                    t0,
                    dt_us,
                    offset,
                    refractory,
                    &mut crossings,
                ) {
                    pending_next.push(px as u32);
                }
            }
            for word in 0..sensor.dirty.len() {
                let mut bits = sensor.dirty[word];
                if bits == 0 {
                    continue;
                }
                sensor.dirty[word] = 0;
                // A word's 64 pixels lie in one tile: its origin once per word (a
                // division by the run-time tile count), then shifts.
                let tile_start = word * 64 / TILE_PIXELS * TILE_PIXELS;
                let (tile_x0, tile_y0) = sensor.grid.coords(tile_start);
                while bits != 0 {
                    let px = word * 64 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    let within = px - tile_start;
                    let (x, y) = (tile_x0 + within / TILE_PX, tile_y0 + within % TILE_PX);
                    let s = sensor.surface[px];
                    let mut composite = s.background;
                    let mut label = s.label;
                    let mut first = NO_FIRST;
                    let mut first_index = 0u32;
                    for &j in &tiles.lists[px / TILE_PIXELS] {
                        let (x0, x1, y0, y1) = boxes[j as usize];
                        let (xi, yi) = (x as i32, y as i32);
                        if xi < x0 || xi > x1 || yi < y0 || yi > y1 {
                            continue;
                        }
                        let draw = &draws[j as usize];
                        let Some(paint) = prepared[j as usize].paint(x, y, px, &leds) else {
                            continue;
                        };
                        if first == NO_FIRST {
                            first = draw.key as u16;
                            first_index = j;
                        }
                        match paint {
                            Paint::Over(coverage) => {
                                let c = coverage.min(1.0);
                                composite = composite * (1.0 - c) + c * draw.intensity;
                                if c > 0.2 || label == NO_LABEL {
                                    label = draw.label;
                                }
                            }
                            Paint::Add(weight) => {
                                let amount = weight * draw.intensity;
                                composite += amount;
                                if amount > 0.1 * s.background || label == NO_LABEL {
                                    label = draw.label;
                                }
                            }
                        }
                    }
                    let surface = &mut sensor.surface[px];
                    let old_first = surface.first;
                    surface.first = first;
                    surface.composite = composite;
                    surface.label = label;
                    let order = if first != NO_FIRST {
                        draw_order(true, first_index, x, y)
                    } else if old_first != NO_FIRST {
                        draw_order(false, pos_prev[usize::from(old_first)], x, y)
                    } else {
                        continue;
                    };
                    if evaluate(
                        &mut sensor,
                        px,
                        order,
                        t0,
                        dt_us,
                        offset,
                        refractory,
                        &mut crossings,
                    ) {
                        pending_next.push(px as u32);
                    }
                }
            }
            std::mem::swap(&mut pending, &mut pending_next);
            // Latencies in drawing order (stable: a pixel's crossings keep theirs).
            crossings.sort_by_key(|c| c.order);
            for c in &crossings {
                let latency = ev.jitter_us * jitter_rng.normal().abs();
                let t_us = ((c.fire_us + latency) as i64)
                    .clamp(block_start_us, block_end_us.max(block_start_us + 1) - 1);
                block_t.push(t_us);
                let (x, y) = sensor.grid.coords(c.px as usize);
                block_x.push(x as u16);
                block_y.push(y as u16);
                block_p.push(c.polarity);
                block_label.push(c.label);
            }
            for d in &prev_draws {
                pos_prev[d.key as usize] = NO_KEY;
            }
            std::mem::swap(&mut pos_now, &mut pos_prev);
            std::mem::swap(&mut draws, &mut prev_draws);
            std::mem::swap(&mut prepared, &mut prev_prepared);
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
        // Sorted by (t, y, x, p, index): y, x and p packed in one word, so the sort
        // compares keys held in place instead of gathering five arrays.
        order.clear();
        order.extend((0..block_t.len()).map(|i| {
            (
                block_t[i],
                event_key_yxp(block_y[i], block_x[i], block_p[i]),
                i as u32,
            )
        }));
        order.sort_unstable();
        columns.clear();
        labels.clear();
        for &(_, _, i) in &order {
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

/// (y, x, p) in one word that orders as the tuple.
#[inline]
fn event_key_yxp(y: u16, x: u16, p: u8) -> u64 {
    (u64::from(y) << 24) | (u64::from(x) << 8) | u64::from(p)
}

/// The contrast model at one pixel for the step from `t0` (µs): the crossings of its
/// thresholds while its log brightness moves linearly to that of its composite. Returns
/// whether a crossing waits for the refractory period (then `shown` is NaN).
#[allow(clippy::too_many_arguments)]
#[inline]
fn evaluate(
    sensor: &mut Sensor,
    px: usize,
    order: u64,
    t0: f64,
    dt_us: f64,
    offset: f32,
    refractory: f64,
    crossings: &mut Vec<Crossing>,
) -> bool {
    let surface = sensor.surface[px];
    let brightness = surface.composite;
    if brightness == surface.shown {
        return false;
    }
    let t1 = t0 + dt_us;
    let pixel = &mut sensor.contrast[px];
    let l0 = pixel.level;
    // `shown` is NaN while a crossing is pending: the brightness may be the same, and
    // then so is its logarithm.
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
        crossings.push(Crossing {
            order,
            fire_us: fire,
            px: px as u32,
            polarity,
            label: surface.label,
        });
    };
    pixel.reference = reference;
    pixel.last_event_us = last;
    sensor.surface[px].shown = if pending { f32::NAN } else { brightness };
    pending
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::SceneParams;

    /// Renders with both strategies and requires the same events and labels: skipping
    /// the pixels whose coverage cannot change must not change a single event.
    fn same_as_full_redraw(recording: Recording, sway_amplitude_m: f64, seed: u64) {
        let mut params = SceneParams::preset("small").unwrap();
        params.calibration_duration_s = 0.6;
        params.measurement_duration_s = 0.6;
        params.insects.start_fraction_max = 0.0;
        params.plants.sway_amplitude_m = sway_amplitude_m;
        let scene = Scene::build(&params, seed).unwrap();
        for camera in [Camera::Left, Camera::Right] {
            let mut changed = MemorySink::default();
            let mut full = MemorySink::default();
            let a = render_with(
                &scene,
                &params,
                recording,
                camera,
                seed,
                &mut changed,
                Redraw::Changed,
            )
            .unwrap();
            let b = render_with(
                &scene,
                &params,
                recording,
                camera,
                seed,
                &mut full,
                Redraw::Everything,
            )
            .unwrap();
            assert!(
                a.per_class[SourceClass::Plant as usize] > 100,
                "the plants must move: {a:?}"
            );
            assert_eq!(a, b);
            assert_eq!(changed.events, full.events);
            assert_eq!(changed.labels, full.labels);
        }
    }

    /// The one-pass capsule rows are the two single-radius rows, bit for bit (so the
    /// marked pixels are those of the row-by-row formulas), over random segments (long,
    /// short, vertical, horizontal, degenerate) and rows through and beyond them.
    #[test]
    fn capsule_rows_match_single_rows() {
        let mut rng = SimRng::new(7);
        let bits = |r: Option<(f64, f64)>| r.map(|(lo, hi)| (lo.to_bits(), hi.to_bits()));
        let mut both = 0;
        for case in 0..20_000 {
            let a = Point2::new(rng.uniform(-50.0, 1330.0), rng.uniform(-50.0, 770.0));
            let ab = match case % 4 {
                0 => Vector2::new(rng.uniform(-40.0, 40.0), rng.uniform(-300.0, 300.0)),
                1 => Vector2::new(0.0, rng.uniform(-300.0, 300.0)),
                2 => Vector2::new(rng.uniform(-300.0, 300.0), 0.0),
                _ => Vector2::new(rng.uniform(-1e-3, 1e-3), 0.0),
            };
            let r_eff = rng.uniform(0.5, 6.0);
            let (outer, inner) = (r_eff + 0.5 + REGION_SLACK_PX, r_eff - 0.5 - REGION_SLACK_PX);
            let y = (a.y + rng.uniform(-320.0, 320.0)).round();
            let (o, i) = capsule_rows(a, ab, outer, inner, y);
            let (so, si) = CapsuleScan::new(a, ab, outer, inner).at(y);
            assert_eq!(
                (bits(so), bits(si)),
                (bits(o), bits(i)),
                "scan, case {case}"
            );
            assert_eq!(
                bits(o),
                bits(capsule_row(a, ab, outer, y)),
                "outer, case {case}"
            );
            let single_inner = (inner > 0.0)
                .then(|| capsule_row(a, ab, inner, y))
                .flatten();
            assert_eq!(bits(i), bits(single_inner), "inner, case {case}");
            both += usize::from(o.is_some() && i.is_some());
        }
        assert!(both > 1000, "rows through the capsules: {both}");
    }

    /// The packed sort key orders a block as the (t, y, x, p, index) tuple does.
    #[test]
    fn packed_event_key_orders_as_tuple() {
        let mut rng = SimRng::new(11);
        let events: Vec<(i64, u16, u16, u8)> = (0..5_000)
            .map(|_| {
                (
                    rng.below(40) as i64,
                    rng.below(720) as u16,
                    rng.below(1280) as u16,
                    rng.below(2) as u8,
                )
            })
            .collect();
        let mut tuple: Vec<u32> = (0..events.len() as u32).collect();
        tuple.sort_unstable_by_key(|&i| {
            let (t, y, x, p) = events[i as usize];
            (t, y, x, p, i)
        });
        let mut packed: Vec<(i64, u64, u32)> = events
            .iter()
            .enumerate()
            .map(|(i, &(t, y, x, p))| (t, event_key_yxp(y, x, p), i as u32))
            .collect();
        packed.sort_unstable();
        let packed: Vec<u32> = packed.into_iter().map(|(_, _, i)| i).collect();
        assert_eq!(tuple, packed);
    }

    #[test]
    fn measurement_matches_full_redraw_in_strong_wind() {
        same_as_full_redraw(Recording::Measurement, 0.04, 3);
    }

    #[test]
    fn calibration_matches_full_redraw() {
        same_as_full_redraw(Recording::Calibration, 0.012, 1);
    }
}
