//! figures/*.png: scenes over the SfM point cloud (a top view with framed axes and an
//! orthographic oblique view over a ground grid, both in metres; colours by time with a
//! colour bar, or per trajectory with a legend), altitude and speed over time. Rasterised
//! here (a 5×7 bitmap font, Bresenham lines) so the PNG bytes depend on the data only.

use super::ply::ColouredPoint;
use image::{ImageEncoder, Rgb, RgbImage};

/// One trajectory's samples: (t_s, world position in m), in time order.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackSeries {
    pub id: u32,
    pub samples: Vec<(f64, [f64; 3])>,
}

const WIDTH_PX: u32 = 1200;
const HEIGHT_PX: u32 = 900;
const MARGIN_LEFT_PX: i64 = 120;
const MARGIN_RIGHT_PX: i64 = 150;
const MARGIN_TOP_PX: i64 = 60;
const MARGIN_BOTTOM_PX: i64 = 90;
/// Glyphs are drawn at this many pixels per font dot.
const TEXT_SCALE: i64 = 2;
/// Extra room around the trajectories in the scene views, as a fraction of their extent.
const VIEW_PADDING_FRACTION: f64 = 0.25;
/// The smallest extent of a scene view (m), so a hovering insect still shows context.
const MIN_VIEW_EXTENT_M: f64 = 0.5;

const WHITE: Rgb<u8> = Rgb([255, 255, 255]);
const BLACK: Rgb<u8> = Rgb([0, 0, 0]);
const GREY: Rgb<u8> = Rgb([200, 200, 200]);

/// 5×7 glyphs, rows top to bottom, '1' = ink.
const FONT: [(char, &str); 45] = [
    ('0', "01110100011001110101110011000101110"),
    ('1', "00100011000010000100001000010001110"),
    ('2', "01110100010000100010001000100011111"),
    ('3', "11111000100010000010000011000101110"),
    ('4', "00010001100101010010111110001000010"),
    ('5', "11111100001111000001000011000101110"),
    ('6', "00110010001000011110100011000101110"),
    ('7', "11111000010001000100010000100001000"),
    ('8', "01110100011000101110100011000101110"),
    ('9', "01110100011000101111000010001001100"),
    ('A', "01110100011000111111100011000110001"),
    ('B', "11110100011000111110100011000111110"),
    ('C', "01110100011000010000100001000101110"),
    ('D', "11100100101000110001100011001011100"),
    ('E', "11111100001000011110100001000011111"),
    ('F', "11111100001000011110100001000010000"),
    ('G', "01110100011000010111100011000101111"),
    ('H', "10001100011000111111100011000110001"),
    ('I', "01110001000010000100001000010001110"),
    ('J', "00111000100001000010000101001001100"),
    ('K', "10001100101010011000101001001010001"),
    ('L', "10000100001000010000100001000011111"),
    ('M', "10001110111010110101100011000110001"),
    ('N', "10001100011100110101100111000110001"),
    ('O', "01110100011000110001100011000101110"),
    ('P', "11110100011000111110100001000010000"),
    ('Q', "01110100011000110001101011001001101"),
    ('R', "11110100011000111110101001001010001"),
    ('S', "01111100001000001110000010000111110"),
    ('T', "11111001000010000100001000010000100"),
    ('U', "10001100011000110001100011000101110"),
    ('V', "10001100011000110001100010101000100"),
    ('W', "10001100011000110101101011010101010"),
    ('X', "10001100010101000100010101000110001"),
    ('Y', "10001100010101000100001000010000100"),
    ('Z', "11111000010001000100010001000011111"),
    ('.', "00000000000000000000000000110001100"),
    ('-', "00000000000000011111000000000000000"),
    ('/', "00001000100001000100010000100010000"),
    ('(', "00010001000100001000010000010000010"),
    (')', "01000001000001000010000100010001000"),
    (':', "00000011000110000000011000110000000"),
    (',', "00000000000000000000011000010001000"),
    ('=', "00000000001111100000111110000000000"),
    (' ', "00000000000000000000000000000000000"),
];

/// Viridis anchors (matplotlib's colour map at 0, ¼, ½, ¾, 1).
const VIRIDIS: [[f64; 3]; 5] = [
    [68.0, 1.0, 84.0],
    [59.0, 82.0, 139.0],
    [33.0, 145.0, 140.0],
    [94.0, 201.0, 98.0],
    [253.0, 231.0, 37.0],
];

/// Distinct colours for per-trajectory series (cycled).
const PALETTE: [[u8; 3]; 8] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [23, 190, 207],
];

/// Time colour for `fraction` in [0, 1].
pub fn time_colour(fraction: f64) -> [u8; 3] {
    let f = if fraction.is_finite() {
        fraction.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let scaled = f * (VIRIDIS.len() - 1) as f64;
    let i = (scaled.floor() as usize).min(VIRIDIS.len() - 2);
    let w = scaled - i as f64;
    let mut out = [0u8; 3];
    for (c, o) in out.iter_mut().enumerate() {
        *o = (VIRIDIS[i][c] * (1.0 - w) + VIRIDIS[i + 1][c] * w).round() as u8;
    }
    out
}

/// A per-trajectory colour.
pub fn series_colour(index: usize) -> [u8; 3] {
    PALETTE[index % PALETTE.len()]
}

struct Canvas {
    image: RgbImage,
}

impl Canvas {
    fn new() -> Self {
        Canvas {
            image: RgbImage::from_pixel(WIDTH_PX, HEIGHT_PX, WHITE),
        }
    }

    fn set(&mut self, x: i64, y: i64, colour: Rgb<u8>) {
        if x >= 0 && y >= 0 && x < WIDTH_PX as i64 && y < HEIGHT_PX as i64 {
            self.image.put_pixel(x as u32, y as u32, colour);
        }
    }

    fn dot(&mut self, x: i64, y: i64, radius: i64, colour: Rgb<u8>) {
        for dy in -radius..=radius {
            for dx in -radius..=radius {
                if dx * dx + dy * dy <= radius * radius {
                    self.set(x + dx, y + dy, colour);
                }
            }
        }
    }

    fn line(&mut self, from: (i64, i64), to: (i64, i64), colour: Rgb<u8>) {
        let (mut x, mut y) = from;
        let dx = (to.0 - x).abs();
        let dy = -(to.1 - y).abs();
        let sx = if x < to.0 { 1 } else { -1 };
        let sy = if y < to.1 { 1 } else { -1 };
        let mut error = dx + dy;
        loop {
            self.set(x, y, colour);
            if (x, y) == to {
                break;
            }
            let e2 = 2 * error;
            if e2 >= dy {
                error += dy;
                x += sx;
            }
            if e2 <= dx {
                error += dx;
                y += sy;
            }
        }
    }

    fn text(&mut self, x: i64, y: i64, text: &str, colour: Rgb<u8>) {
        let mut pen = x;
        for ch in text.chars().map(|c| c.to_ascii_uppercase()) {
            if let Some((_, rows)) = FONT.iter().find(|(c, _)| *c == ch) {
                for (i, bit) in rows.bytes().enumerate() {
                    if bit == b'1' {
                        let (col, row) = ((i % 5) as i64, (i / 5) as i64);
                        for sy in 0..TEXT_SCALE {
                            for sx in 0..TEXT_SCALE {
                                self.set(
                                    pen + col * TEXT_SCALE + sx,
                                    y + row * TEXT_SCALE + sy,
                                    colour,
                                );
                            }
                        }
                    }
                }
            }
            pen += 6 * TEXT_SCALE;
        }
    }

    fn png(&self) -> Vec<u8> {
        let mut out = Vec::new();
        let encoder = image::codecs::png::PngEncoder::new(&mut out);
        // Writing into a Vec cannot fail for a well-formed buffer of the declared size.
        if encoder
            .write_image(
                self.image.as_raw(),
                WIDTH_PX,
                HEIGHT_PX,
                image::ExtendedColorType::Rgb8,
            )
            .is_err()
        {
            out.clear();
        }
        out
    }
}

fn text_width_px(text: &str) -> i64 {
    text.chars().count() as i64 * 6 * TEXT_SCALE
}

/// A range of values, drawn along one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Range {
    min: f64,
    max: f64,
}

impl Range {
    fn of(values: impl Iterator<Item = f64>) -> Option<Range> {
        let mut r: Option<Range> = None;
        for v in values.filter(|v| v.is_finite()) {
            r = Some(match r {
                None => Range { min: v, max: v },
                Some(r) => Range {
                    min: r.min.min(v),
                    max: r.max.max(v),
                },
            });
        }
        r
    }

    fn span(self) -> f64 {
        self.max - self.min
    }

    /// Widened to at least `min_span`, about its centre.
    fn at_least(self, min_span: f64) -> Range {
        if self.span() >= min_span {
            return self;
        }
        let centre = 0.5 * (self.min + self.max);
        Range {
            min: centre - 0.5 * min_span,
            max: centre + 0.5 * min_span,
        }
    }

    fn padded(self, fraction: f64) -> Range {
        let pad = self.span() * fraction;
        Range {
            min: self.min - pad,
            max: self.max + pad,
        }
    }

    /// Ticks at a 1-2-5 step giving about five of them, and the decimals they need.
    fn ticks(self) -> (Vec<f64>, usize) {
        let span = self.span();
        if !(span > 0.0 && span.is_finite()) {
            return (vec![self.min], 2);
        }
        let rough = span / 5.0;
        let magnitude = 10f64.powf(rough.log10().floor());
        let step = [1.0, 2.0, 5.0, 10.0]
            .iter()
            .map(|m| m * magnitude)
            .find(|s| *s >= rough)
            .unwrap_or(10.0 * magnitude);
        let decimals = (-step.log10().floor()).max(0.0) as usize;
        let first = (self.min / step).ceil() as i64;
        let last = (self.max / step).floor() as i64;
        ((first..=last).map(|k| k as f64 * step).collect(), decimals)
    }
}

/// Data → pixel mapping of the plot area.
#[derive(Debug, Clone, Copy)]
struct Axes {
    x: Range,
    y: Range,
}

impl Axes {
    fn area() -> (i64, i64, i64, i64) {
        (
            MARGIN_LEFT_PX,
            MARGIN_TOP_PX,
            WIDTH_PX as i64 - MARGIN_RIGHT_PX,
            HEIGHT_PX as i64 - MARGIN_BOTTOM_PX,
        )
    }

    /// Ranges widened so one metre is as long on both axes.
    fn equal_aspect(x: Range, y: Range) -> Axes {
        let (left, top, right, bottom) = Axes::area();
        let (w, h) = ((right - left) as f64, (bottom - top) as f64);
        let metres_per_px = (x.span() / w).max(y.span() / h);
        Axes {
            x: x.centred_span(metres_per_px * w),
            y: y.centred_span(metres_per_px * h),
        }
    }

    fn pixel_of(&self, x: f64, y: f64) -> Option<(i64, i64)> {
        let (left, top, right, bottom) = Axes::area();
        let fx = (x - self.x.min) / self.x.span();
        let fy = (y - self.y.min) / self.y.span();
        if !(0.0..=1.0).contains(&fx) || !(0.0..=1.0).contains(&fy) {
            return None;
        }
        Some((
            left + (fx * (right - left) as f64).round() as i64,
            bottom - (fy * (bottom - top) as f64).round() as i64,
        ))
    }

    /// The plot area's outline.
    fn draw_box(&self, canvas: &mut Canvas) {
        let (left, top, right, bottom) = Axes::area();
        for (a, b) in [
            ((left, top), (right, top)),
            ((right, top), (right, bottom)),
            ((right, bottom), (left, bottom)),
            ((left, bottom), (left, top)),
        ] {
            canvas.line(a, b, BLACK);
        }
    }

    fn draw_frame(&self, canvas: &mut Canvas, title: &str, x_label: &str, y_label: &str) {
        let (left, top, right, bottom) = Axes::area();
        for (a, b) in [
            ((left, top), (right, top)),
            ((right, top), (right, bottom)),
            ((right, bottom), (left, bottom)),
            ((left, bottom), (left, top)),
        ] {
            canvas.line(a, b, BLACK);
        }
        let (xs, x_decimals) = self.x.ticks();
        for v in xs {
            if let Some((px, _)) = self.pixel_of(v, self.y.min) {
                canvas.line((px, bottom), (px, bottom + 8), BLACK);
                let label = format!("{v:.x_decimals$}");
                canvas.text(px - text_width_px(&label) / 2, bottom + 14, &label, BLACK);
            }
        }
        let (ys, y_decimals) = self.y.ticks();
        for v in ys {
            if let Some((_, py)) = self.pixel_of(self.x.min, v) {
                canvas.line((left - 8, py), (left, py), BLACK);
                let label = format!("{v:.y_decimals$}");
                canvas.text(left - 12 - text_width_px(&label), py - 7, &label, BLACK);
            }
        }
        canvas.text(
            (left + right) / 2 - text_width_px(x_label) / 2,
            bottom + 50,
            x_label,
            BLACK,
        );
        canvas.text(left - 100, top - 28, y_label, BLACK);
        canvas.text(
            (left + right) / 2 - text_width_px(title) / 2,
            14,
            title,
            BLACK,
        );
    }
}

impl Range {
    /// A range of `span` with the same centre.
    fn centred_span(self, span: f64) -> Range {
        let centre = 0.5 * (self.min + self.max);
        Range {
            min: centre - 0.5 * span,
            max: centre + 0.5 * span,
        }
    }
}

/// The colour bar for time on the right of the plot area.
fn draw_time_bar(canvas: &mut Canvas, time: Range) {
    let (_, top, right, bottom) = Axes::area();
    let x0 = right + 30;
    let x1 = x0 + 24;
    for py in top..=bottom {
        let f = (bottom - py) as f64 / (bottom - top) as f64;
        let c = Rgb(time_colour(f));
        canvas.line((x0, py), (x1, py), c);
    }
    let (ticks, decimals) = time.ticks();
    for v in ticks {
        let f = (v - time.min) / time.span();
        if (0.0..=1.0).contains(&f) {
            let py = bottom - (f * (bottom - top) as f64).round() as i64;
            canvas.line((x1, py), (x1 + 6, py), BLACK);
            canvas.text(x1 + 10, py - 7, &format!("{v:.decimals$}"), BLACK);
        }
    }
    canvas.text(x0 - 10, top - 28, "T (S)", BLACK);
}

/// Light version of a cloud colour, so trajectories stand out over it.
fn faded(rgb: [u8; 3]) -> Rgb<u8> {
    Rgb(rgb.map(|c| ((c as u16 + 2 * 255) / 3) as u8))
}

/// How a scene figure looks at the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// From above: world x right, y up, with tick labels on the frame.
    Top,
    /// An orthographic view from above and the side ([`OBLIQUE_AZIMUTH_DEG`],
    /// [`OBLIQUE_ELEVATION_DEG`]) over a ground grid labelled in metres.
    Oblique,
}

/// Compass direction the oblique viewer looks towards (degrees from world +y towards +x):
/// a quarter-diagonal so that both horizontal axes foreshorten and neither hides the other.
pub const OBLIQUE_AZIMUTH_DEG: f64 = 30.0;
/// How far the oblique viewer looks down (degrees below the horizon): steep enough to see
/// the ground layout, shallow enough to read heights.
pub const OBLIQUE_ELEVATION_DEG: f64 = 35.0;

/// How a curve is coloured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Colouring {
    /// Each segment by its time on the figure's time scale.
    Time,
    /// One colour.
    Fixed([u8; 3]),
}

/// A polyline of a scene figure, with a label at its start.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    pub label: String,
    pub samples: Vec<(f64, [f64; 3])>,
    pub colouring: Colouring,
}

/// A flower of a scene figure: highlighted ones are drawn large with their label.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowerMark {
    pub position: [f64; 3],
    pub label: String,
    pub highlighted: bool,
    /// A horizontal circle of this radius (m) around it: the visit radius.
    pub ring_radius_m: Option<f64>,
}

/// What a scene figure shows, in the world frame (m).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene<'a> {
    pub title: String,
    /// The SfM cloud, drawn faded beneath everything (cropped to the view).
    pub cloud: &'a [ColouredPoint],
    /// Points coloured by time (e.g. every 3D insect point).
    pub points: &'a [(f64, [f64; 3])],
    pub curves: Vec<Curve>,
    pub flowers: Vec<FlowerMark>,
    /// The time scale (s) of the colours and of the colour bar; None: no bar.
    pub time_range_s: Option<(f64, f64)>,
    /// (text, colour) rows in the right margin, for figures without a colour bar.
    pub legend: Vec<(String, [u8; 3])>,
    /// A line under the title (e.g. why the figure is empty).
    pub note: Option<String>,
}

fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// World → screen (u right, v up, both in m) and depth (larger: farther).
#[derive(Debug, Clone, Copy)]
struct Projector {
    right: [f64; 3],
    up: [f64; 3],
    toward: [f64; 3],
}

impl Projector {
    fn new(view: View) -> Self {
        match view {
            View::Top => Projector {
                right: [1.0, 0.0, 0.0],
                up: [0.0, 1.0, 0.0],
                toward: [0.0, 0.0, -1.0],
            },
            View::Oblique => {
                let (a, e) = (
                    OBLIQUE_AZIMUTH_DEG.to_radians(),
                    OBLIQUE_ELEVATION_DEG.to_radians(),
                );
                let h = [a.sin(), a.cos(), 0.0];
                Projector {
                    right: [a.cos(), -a.sin(), 0.0],
                    up: [e.sin() * h[0], e.sin() * h[1], e.cos()],
                    toward: [e.cos() * h[0], e.cos() * h[1], -e.sin()],
                }
            }
        }
    }

    fn uv(&self, p: [f64; 3]) -> (f64, f64) {
        (dot3(p, self.right), dot3(p, self.up))
    }

    fn depth(&self, p: [f64; 3]) -> f64 {
        dot3(p, self.toward)
    }
}

/// Thick line: the segment and its neighbours one pixel off in both directions.
fn thick_line(canvas: &mut Canvas, a: (i64, i64), b: (i64, i64), colour: Rgb<u8>) {
    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (-1, 0), (0, -1)] {
        canvas.line((a.0 + dx, a.1 + dy), (b.0 + dx, b.1 + dy), colour);
    }
}

/// Text on a white box, so that labels stay legible over the cloud and the curves.
fn boxed_text(canvas: &mut Canvas, x: i64, y: i64, text: &str, colour: Rgb<u8>) {
    let w = text_width_px(text);
    for py in (y - 3)..(y + 7 * TEXT_SCALE + 3) {
        for px in (x - 3)..(x + w + 1) {
            canvas.set(px, py, WHITE);
        }
    }
    canvas.text(x, y, text, colour);
}

/// The world box a scene figure shows: its content padded, at least
/// [`MIN_VIEW_EXTENT_M`] wide, the cloud beneath it (to the lowest cloud point inside).
#[derive(Debug, Clone, Copy)]
struct WorldBox {
    x: Range,
    y: Range,
    z: Range,
}

fn world_box(scene: &Scene<'_>) -> WorldBox {
    let mut content: Vec<[f64; 3]> = scene.points.iter().map(|(_, p)| *p).collect();
    content.extend(
        scene
            .curves
            .iter()
            .flat_map(|c| c.samples.iter().map(|(_, p)| *p)),
    );
    content.extend(scene.flowers.iter().map(|f| f.position));
    if content.is_empty() {
        content.extend(scene.cloud.iter().map(|p| p.xyz_m));
    }
    let axis = |i: usize| {
        Range::of(content.iter().map(|p| p[i]))
            .unwrap_or(Range { min: 0.0, max: 1.0 })
            .at_least(MIN_VIEW_EXTENT_M)
            .padded(VIEW_PADDING_FRACTION)
    };
    let (x, y) = (axis(0), axis(1));
    let inside = |p: &&ColouredPoint| {
        (x.min..=x.max).contains(&p.xyz_m[0]) && (y.min..=y.max).contains(&p.xyz_m[1])
    };
    let z_content = Range::of(content.iter().map(|p| p[2])).unwrap_or(Range { min: 0.0, max: 1.0 });
    let z_cloud = Range::of(scene.cloud.iter().filter(inside).map(|p| p.xyz_m[2]));
    let z = Range {
        min: z_cloud.map_or(z_content.min, |c| c.min.min(z_content.min)),
        max: z_content.max,
    }
    .at_least(MIN_VIEW_EXTENT_M * 0.5);
    WorldBox { x, y, z }
}

/// A scene figure in `view`: the faded cloud, time-coloured points, curves, flowers,
/// axes in metres and the time colour bar or a legend.
pub fn scene_png(scene: &Scene<'_>, view: View) -> Vec<u8> {
    let projector = Projector::new(view);
    let bounds = world_box(scene);
    let corners: Vec<[f64; 3]> = (0..8)
        .map(|i| {
            [
                if i & 1 == 0 {
                    bounds.x.min
                } else {
                    bounds.x.max
                },
                if i & 2 == 0 {
                    bounds.y.min
                } else {
                    bounds.y.max
                },
                if i & 4 == 0 {
                    bounds.z.min
                } else {
                    bounds.z.max
                },
            ]
        })
        .collect();
    let u = Range::of(corners.iter().map(|c| projector.uv(*c).0)).unwrap_or(bounds.x);
    let v = Range::of(corners.iter().map(|c| projector.uv(*c).1)).unwrap_or(bounds.y);
    let axes = match view {
        View::Top => Axes::equal_aspect(bounds.x, bounds.y),
        // A little room around the box for the grid's labels.
        View::Oblique => Axes::equal_aspect(u.padded(0.06), v.padded(0.06)),
    };
    let pixel = |p: [f64; 3]| {
        let (a, b) = projector.uv(p);
        axes.pixel_of(a, b)
    };
    let mut canvas = Canvas::new();
    if view == View::Oblique {
        draw_ground_grid(&mut canvas, &bounds, &pixel);
    }

    // The cloud inside the box, far to near so nearer points cover farther ones.
    let mut cloud: Vec<&ColouredPoint> = scene
        .cloud
        .iter()
        .filter(|p| {
            (bounds.x.min..=bounds.x.max).contains(&p.xyz_m[0])
                && (bounds.y.min..=bounds.y.max).contains(&p.xyz_m[1])
        })
        .collect();
    cloud.sort_by(|a, b| {
        projector
            .depth(b.xyz_m)
            .total_cmp(&projector.depth(a.xyz_m))
    });
    for p in cloud {
        if let Some((x, y)) = pixel(p.xyz_m) {
            canvas.dot(x, y, 2, faded(p.rgb));
        }
    }

    let time = scene
        .time_range_s
        .and_then(|(a, b)| Range::of([a, b].into_iter()))
        .map(|r| r.at_least(1e-3));
    let time_rgb = |t: f64| match time {
        Some(r) => Rgb(time_colour((t - r.min) / r.span())),
        None => BLACK,
    };
    for (t, p) in scene.points {
        if let Some((x, y)) = pixel(*p) {
            canvas.dot(x, y, 1, time_rgb(*t));
        }
    }
    for flower in scene.flowers.iter().filter(|f| !f.highlighted) {
        if let Some((x, y)) = pixel(flower.position) {
            canvas.dot(x, y, 5, Rgb([90, 90, 90]));
            canvas.dot(x, y, 3, Rgb([235, 170, 225]));
        }
    }
    for curve in &scene.curves {
        let mut previous: Option<(i64, i64)> = None;
        for (t, p) in &curve.samples {
            let here = pixel(*p);
            let colour = match curve.colouring {
                Colouring::Time => time_rgb(*t),
                Colouring::Fixed(c) => Rgb(c),
            };
            if let (Some(a), Some(b)) = (previous, here) {
                thick_line(&mut canvas, a, b, colour);
            }
            previous = here;
        }
    }
    for flower in scene.flowers.iter().filter(|f| f.highlighted) {
        if let Some(r) = flower.ring_radius_m {
            let ring: Vec<Option<(i64, i64)>> = (0..=72)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 72.0;
                    let c = flower.position;
                    pixel([c[0] + r * a.cos(), c[1] + r * a.sin(), c[2]])
                })
                .collect();
            for w in ring.windows(2) {
                if let (Some(a), Some(b)) = (w[0], w[1]) {
                    canvas.line(a, b, Rgb([200, 0, 160]));
                }
            }
        }
        if let Some((x, y)) = pixel(flower.position) {
            canvas.dot(x, y, 8, BLACK);
            canvas.dot(x, y, 6, Rgb([230, 60, 200]));
        }
    }
    // Labels last, on white boxes.
    for curve in &scene.curves {
        if let Some((x, y)) = curve.samples.first().and_then(|(_, p)| pixel(*p)) {
            let colour = match curve.colouring {
                Colouring::Time => BLACK,
                Colouring::Fixed(c) => Rgb(c),
            };
            if !curve.label.is_empty() {
                boxed_text(&mut canvas, x + 6, y - 20, &curve.label, colour);
            }
        }
    }
    for flower in scene.flowers.iter().filter(|f| f.highlighted) {
        if let Some((x, y)) = pixel(flower.position) {
            boxed_text(&mut canvas, x + 12, y - 7, &flower.label, BLACK);
        }
    }

    match view {
        View::Top => axes.draw_frame(&mut canvas, &scene.title, "X (M)", "Y (M)"),
        View::Oblique => {
            axes.draw_box(&mut canvas);
            let (left, _, right, _) = Axes::area();
            canvas.text(
                (left + right) / 2 - text_width_px(&scene.title) / 2,
                14,
                &scene.title,
                BLACK,
            );
            let caption = format!(
                "OBLIQUE VIEW, AZIMUTH {OBLIQUE_AZIMUTH_DEG:.0}, ELEVATION {OBLIQUE_ELEVATION_DEG:.0} DEG, ORTHOGRAPHIC"
            );
            canvas.text(left, HEIGHT_PX as i64 - 40, &caption, BLACK);
        }
    }
    if let Some(note) = &scene.note {
        let (left, _, right, _) = Axes::area();
        canvas.text(
            (left + right) / 2 - text_width_px(note) / 2,
            36,
            note,
            Rgb([160, 0, 0]),
        );
    }
    match time {
        Some(r) => draw_time_bar(&mut canvas, r),
        None => draw_legend(&mut canvas, &scene.legend),
    }
    canvas.png()
}

/// Rows of coloured text in the right margin.
fn draw_legend(canvas: &mut Canvas, rows: &[(String, [u8; 3])]) {
    let (_, top, right, _) = Axes::area();
    for (i, (text, colour)) in rows.iter().enumerate() {
        let y = top + 10 + i as i64 * 24;
        for dy in 0..6 {
            canvas.line(
                (right + 10, y + 4 + dy),
                (right + 30, y + 4 + dy),
                Rgb(*colour),
            );
        }
        canvas.text(right + 36, y, text, BLACK);
    }
}

/// The ground grid of an oblique view: lines of constant x and y on the box's floor at
/// round metre values, labelled along its near edges, and a vertical z scale at its
/// near corner.
fn draw_ground_grid(
    canvas: &mut Canvas,
    bounds: &WorldBox,
    pixel: &dyn Fn([f64; 3]) -> Option<(i64, i64)>,
) {
    let floor = bounds.z.min;
    let grid = Rgb([215, 215, 215]);
    let (xs, x_decimals) = bounds.x.ticks();
    let (ys, y_decimals) = bounds.y.ticks();
    for x in &xs {
        if let (Some(a), Some(b)) = (
            pixel([*x, bounds.y.min, floor]),
            pixel([*x, bounds.y.max, floor]),
        ) {
            canvas.line(a, b, grid);
        }
        if let Some((px, py)) = pixel([*x, bounds.y.min, floor]) {
            let label = format!("{x:.x_decimals$}");
            canvas.line((px, py), (px, py + 6), BLACK);
            canvas.text(px - text_width_px(&label) / 2, py + 10, &label, BLACK);
        }
    }
    for y in &ys {
        if let (Some(a), Some(b)) = (
            pixel([bounds.x.min, *y, floor]),
            pixel([bounds.x.max, *y, floor]),
        ) {
            canvas.line(a, b, grid);
        }
        if let Some((px, py)) = pixel([bounds.x.min, *y, floor]) {
            let label = format!("{y:.y_decimals$}");
            canvas.line((px - 6, py), (px, py), BLACK);
            canvas.text(px - 10 - text_width_px(&label), py - 7, &label, BLACK);
        }
    }
    // The floor's outline and the axis names beside the middle of the labelled edges.
    let corner = |x: f64, y: f64| pixel([x, y, floor]);
    let outline = [
        corner(bounds.x.min, bounds.y.min),
        corner(bounds.x.max, bounds.y.min),
        corner(bounds.x.max, bounds.y.max),
        corner(bounds.x.min, bounds.y.max),
        corner(bounds.x.min, bounds.y.min),
    ];
    for w in outline.windows(2) {
        if let (Some(a), Some(b)) = (w[0], w[1]) {
            canvas.line(a, b, Rgb([120, 120, 120]));
        }
    }
    // Axis names between the two middle ticks, outside the labels.
    let between = |ticks: &[f64], range: Range| match ticks.len() {
        0 | 1 => 0.5 * (range.min + range.max),
        n => 0.5 * (ticks[n / 2 - 1] + ticks[n / 2]),
    };
    if let Some((px, py)) = corner(between(&xs, bounds.x), bounds.y.min) {
        canvas.text(px - text_width_px("X (M)") / 2, py + 30, "X (M)", BLACK);
    }
    let widest_y_label = ys
        .iter()
        .map(|y| text_width_px(&format!("{y:.y_decimals$}")))
        .max()
        .unwrap_or(0);
    if let Some((px, py)) = corner(bounds.x.min, between(&ys, bounds.y)) {
        canvas.text(
            px - 24 - widest_y_label - text_width_px("Y (M)"),
            py - 7,
            "Y (M)",
            BLACK,
        );
    }
    // z scale: a vertical line at the floor's leftmost corner (behind the content, clear
    // of the x and y labels) with round ticks.
    let (zs, z_decimals) = bounds.z.ticks();
    let floor_corners = [
        [bounds.x.min, bounds.y.min],
        [bounds.x.max, bounds.y.min],
        [bounds.x.max, bounds.y.max],
        [bounds.x.min, bounds.y.max],
    ];
    let base = floor_corners
        .iter()
        .filter_map(|c| corner(c[0], c[1]).map(|p| (p.0, *c)))
        .min_by_key(|(u, _)| *u)
        .map_or(floor_corners[3], |(_, c)| c);
    if let (Some(a), Some(b)) = (
        pixel([base[0], base[1], bounds.z.min]),
        pixel([base[0], base[1], bounds.z.max]),
    ) {
        canvas.line(a, b, BLACK);
        canvas.text(b.0 - text_width_px("Z (M)") / 2, b.1 - 24, "Z (M)", BLACK);
    }
    let floor_py = pixel([base[0], base[1], bounds.z.min]).map(|p| p.1);
    for z in zs {
        if let Some((px, py)) = pixel([base[0], base[1], z]) {
            // The floor's own tick would sit on the y labels at that corner.
            if floor_py.is_some_and(|f| (f - py).abs() < 7 * TEXT_SCALE) {
                continue;
            }
            let label = format!("{z:.z_decimals$}");
            canvas.line((px - 6, py), (px, py), BLACK);
            canvas.text(px - 10 - text_width_px(&label), py - 7, &label, BLACK);
        }
    }
}

/// A quantity over time, one line per trajectory, its id written at its start.
pub fn time_series_png(series: &[(u32, Vec<(f64, f64)>)], title: &str, y_label: &str) -> Vec<u8> {
    let all = || series.iter().flat_map(|(_, s)| s.iter());
    let x = Range::of(all().map(|(t, _)| *t))
        .unwrap_or(Range { min: 0.0, max: 1.0 })
        .at_least(1e-3);
    let y = Range::of(all().map(|(_, v)| *v))
        .unwrap_or(Range { min: 0.0, max: 1.0 })
        .at_least(1e-3)
        .padded(0.05);
    let axes = Axes { x, y };
    let mut canvas = Canvas::new();
    let (left, top, right, bottom) = Axes::area();
    for gx in x.ticks().0 {
        if let Some((px, _)) = axes.pixel_of(gx, y.min) {
            canvas.line((px, top), (px, bottom), GREY);
        }
    }
    for gy in y.ticks().0 {
        if let Some((_, py)) = axes.pixel_of(x.min, gy) {
            canvas.line((left, py), (right, py), GREY);
        }
    }
    for (index, (id, samples)) in series.iter().enumerate() {
        let colour = Rgb(series_colour(index));
        let mut previous: Option<(i64, i64)> = None;
        for (t, v) in samples {
            let here = axes.pixel_of(*t, *v);
            if let (Some(a), Some(b)) = (previous, here) {
                canvas.line(a, b, colour);
                canvas.line((a.0, a.1 + 1), (b.0, b.1 + 1), colour);
            }
            previous = here;
        }
        if let Some((px, py)) = samples.first().and_then(|(t, v)| axes.pixel_of(*t, *v)) {
            canvas.text(px + 4, py - 18, &id.to_string(), colour);
        }
    }
    axes.draw_frame(&mut canvas, title, "T (S)", y_label);
    canvas.png()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_inside() {
        let (ticks, decimals) = Range {
            min: 0.13,
            max: 1.07,
        }
        .ticks();
        assert_eq!(decimals, 1);
        // 0.2 steps from 0.2 to 1.0: five ticks, all inside the range.
        assert_eq!(ticks.len(), 5);
        assert!(ticks.iter().all(|t| (0.13..=1.07).contains(t)));
    }

    #[test]
    fn time_colour_runs_from_dark_purple_to_yellow() {
        assert_eq!(time_colour(0.0), [68, 1, 84]);
        assert_eq!(time_colour(1.0), [253, 231, 37]);
        assert_eq!(time_colour(f64::NAN), [68, 1, 84]);
    }

    #[test]
    fn the_oblique_projection_is_orthonormal_and_keeps_up_up() {
        // Sines and cosines of fixed angles: rounding error ~1e-16.
        const TOLERANCE: f64 = 1e-12;
        let p = Projector::new(View::Oblique);
        for (a, b, expected) in [
            (p.right, p.right, 1.0),
            (p.up, p.up, 1.0),
            (p.toward, p.toward, 1.0),
            (p.right, p.up, 0.0),
            (p.right, p.toward, 0.0),
            (p.up, p.toward, 0.0),
        ] {
            assert!((dot3(a, b) - expected).abs() < TOLERANCE);
        }
        // A higher point is higher on the screen, and the far side (the viewer looks
        // towards +y) is farther away.
        assert!(p.uv([0.0, 0.0, 1.0]).1 > p.uv([0.0, 0.0, 0.0]).1);
        assert!(p.depth([0.0, 1.0, 0.0]) > p.depth([0.0, 0.0, 0.0]));
        let top = Projector::new(View::Top);
        assert_eq!(top.uv([0.25, -1.5, 7.0]), (0.25, -1.5));
    }

    #[test]
    fn a_view_is_a_png_of_the_declared_size() {
        let scene = Scene {
            title: "TEST".into(),
            curves: vec![Curve {
                label: "3".into(),
                samples: (0..50)
                    .map(|i| (i as f64 * 0.1, [i as f64 * 0.01, 0.2, 0.3]))
                    .collect(),
                colouring: Colouring::Time,
            }],
            time_range_s: Some((0.0, 4.9)),
            ..Scene::default()
        };
        let png = scene_png(&scene, View::Oblique);
        let decoded = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!(decoded.dimensions(), (WIDTH_PX, HEIGHT_PX));
        // Some pixel carries the last sample's time colour (yellow end of the map).
        let yellow = Rgb(time_colour(1.0));
        assert!(decoded.pixels().any(|p| *p == yellow));
    }
}
