//! Marker candidates in one RGB photo: per colour, HSV threshold, opening then closing,
//! connected components, shape filter (area, fill, aspect, border), crop, and the centre
//! of rotational symmetry of the grey crop (gradient product transform).

use super::mask::{ColourRule, Component, Mask};
use super::rings::fit_rings;
use super::symmetry::{find_centre, Gradient};
use super::triangulate::Candidate;

/// Parameters of the extraction (see the README's table).
#[derive(Debug, Clone, PartialEq)]
pub struct ExtractionParams {
    /// Opening radius (px): specks thinner than 2r+1 go.
    pub opening_radius_px: usize,
    /// Closing radius (px): holes narrower than 2r+1 (the LEDs) are filled.
    pub closing_radius_px: usize,
    /// Smallest blob (px²).
    pub min_area_px: usize,
    /// Largest blob as a fraction of the image.
    pub max_area_fraction: f64,
    /// Smallest area / bounding-box area.
    pub min_fill: f64,
    /// Largest bounding-box aspect ratio.
    pub max_aspect: f64,
    /// Smallest normalised symmetry score of a centre.
    pub min_symmetry: f64,
    /// Symmetry radius as a fraction of the blob's smaller bounding-box side.
    pub symmetry_radius_fraction: f64,
    /// Centres are searched within this fraction of the blob's larger side around its centroid.
    pub search_fraction: f64,
    /// Candidates kept per colour and photo (largest blobs first).
    pub max_candidates: usize,
    /// How the centre is measured (the symmetry score is computed and thresholded in
    /// every mode).
    pub centre: CentreMethod,
}

/// How a candidate's centre is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CentreMethod {
    /// Concentric ellipses fitted to the LED dots (`rings.rs`); the LED pixels' mean
    /// where too few dots are found (counted in `Rejections::ring_fallback`).
    Rings,
    /// The mean LED pixel of the front face.
    LedCentroid,
    /// The gradient product transform's maximum.
    Symmetry,
}

/// Why blobs were not candidates (counts per photo and colour).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rejections {
    pub too_small: u64,
    pub too_large: u64,
    pub on_border: u64,
    pub bad_shape: u64,
    pub asymmetric: u64,
    pub surplus: u64,
    /// Candidates (not rejections) whose rings could not be fitted, centred on the mean
    /// LED pixel instead.
    pub ring_fallback: u64,
}

impl Rejections {
    /// Adds `other`'s counts.
    pub fn add(&mut self, other: &Rejections) {
        self.too_small += other.too_small;
        self.too_large += other.too_large;
        self.on_border += other.on_border;
        self.bad_shape += other.bad_shape;
        self.asymmetric += other.asymmetric;
        self.surplus += other.surplus;
        self.ring_fallback += other.ring_fallback;
    }
}

/// ITU-R BT.601 luma of an sRGB pixel, in [0, 1].
fn luma(p: &[u8]) -> f64 {
    (0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2])) / 255.0
}

/// Luma bins of the face histogram: ≈0.03 wide, finer than the shading step between a
/// box's faces and coarser than the photo noise.
const FACE_LUMA_BINS: usize = 32;

/// The front (LED) face of a marker blob: the box shows two or three faces of one hue
/// but different shading; the LED face, turned towards the cameras, is the largest
/// region of one shade. Pixels of the blob within 1.5 bins of the luma histogram's mode,
/// closed over the LEDs, largest component.
fn front_face(
    mask: &Mask,
    rgb: &[u8],
    width: usize,
    blob: &Component,
    closing_radius_px: usize,
) -> Option<FrontFace> {
    let (bw, bh) = blob.size();
    let mut histogram = [0usize; FACE_LUMA_BINS];
    let bin = |l: f64| ((l * FACE_LUMA_BINS as f64) as usize).min(FACE_LUMA_BINS - 1);
    let lumas: Vec<Option<f64>> = (blob.min_y..=blob.max_y)
        .flat_map(|y| (blob.min_x..=blob.max_x).map(move |x| (x, y)))
        .map(|(x, y)| {
            mask.bits[y * width + x]
                .then(|| luma(&rgb[(y * width + x) * 3..(y * width + x) * 3 + 3]))
        })
        .collect();
    for l in lumas.iter().flatten() {
        histogram[bin(*l)] += 1;
    }
    let mode = histogram
        .iter()
        .enumerate()
        .max_by_key(|(i, n)| (**n, std::cmp::Reverse(*i)))?
        .0;
    let centre = (mode as f64 + 0.5) / FACE_LUMA_BINS as f64;
    let tolerance = 1.5 / FACE_LUMA_BINS as f64;
    let local = Mask {
        width: bw,
        height: bh,
        bits: lumas
            .iter()
            .map(|l| l.is_some_and(|l| (l - centre).abs() <= tolerance))
            .collect(),
    };
    let closed = local.close(closing_radius_px);
    let face = closed.components().into_iter().max_by_key(|c| c.area_px)?;
    // The LEDs: pixels inside the closed face (its bounding box, the closing filled
    // them) whose shade is not the face's. Neighbouring faces of the same shade carry no
    // LEDs, so they do not move the pattern.
    let (fw, fh) = face.size();
    let mut leds = vec![0.0; fw * fh];
    let (mut sum_x, mut sum_y, mut count) = (0.0, 0.0, 0usize);
    for y in 0..fh {
        for x in 0..fw {
            let (lx, ly) = (face.min_x + x, face.min_y + y);
            let i = ly * bw + lx;
            let led = closed.bits[i] && !local.bits[i];
            if led {
                leds[y * fw + x] = 1.0;
                sum_x += x as f64;
                sum_y += y as f64;
                count += 1;
            }
        }
    }
    let face = face.offset(blob.min_x, blob.min_y);
    let centroid = (count > 0).then(|| {
        (
            sum_x / count as f64 + face.min_x as f64,
            sum_y / count as f64 + face.min_y as f64,
        )
    });
    Some(FrontFace {
        leds,
        led_centroid: centroid,
        face,
    })
}

/// The LED face of a blob.
struct FrontFace {
    face: Component,
    /// 1 on LED pixels, over the face's bounding box.
    leds: Vec<f64>,
    /// Mean LED pixel (photo pixel indices).
    led_centroid: Option<(f64, f64)>,
}

/// Candidates of one colour in an RGB photo (`rgb`: width × height × 3 bytes).
pub fn candidates(
    rgb: &[u8],
    width: usize,
    height: usize,
    rule: &ColourRule,
    params: &ExtractionParams,
) -> (Vec<Candidate>, Rejections) {
    let mut rejections = Rejections::default();
    let mask = Mask::threshold(rgb, width, height, rule)
        .open(params.opening_radius_px)
        .close(params.closing_radius_px);
    let max_area = params.max_area_fraction * (width * height) as f64;
    let mut blobs: Vec<Component> = Vec::new();
    for c in mask.components() {
        if c.area_px < params.min_area_px {
            rejections.too_small += 1;
        } else if c.area_px as f64 > max_area {
            rejections.too_large += 1;
        } else if c.touches_border {
            rejections.on_border += 1;
        } else if c.fill() < params.min_fill || c.aspect() > params.max_aspect {
            rejections.bad_shape += 1;
        } else {
            blobs.push(c);
        }
    }
    blobs.sort_by_key(|blob| std::cmp::Reverse(blob.area_px));
    let mut out = Vec::new();
    for blob in blobs {
        if out.len() >= params.max_candidates {
            rejections.surplus += 1;
            continue;
        }
        let Some(FrontFace {
            face,
            leds,
            led_centroid: Some((mx, my)),
        }) = front_face(&mask, rgb, width, &blob, params.closing_radius_px)
        else {
            rejections.asymmetric += 1;
            continue;
        };
        let (fw, fh) = face.size();
        let radius =
            ((params.symmetry_radius_fraction * fw.min(fh) as f64).round() as usize).max(2);
        // The symmetry transform of the LED pattern (the rings are point-symmetric about
        // the marker centre), over the face's box.
        let (cx0, cy0) = (face.min_x, face.min_y);
        let gradient = Gradient::sobel(&leds, fw, fh);
        let reach = (params.search_fraction * fw.max(fh) as f64).max(2.0);
        let window = (
            ((mx - reach).max(0.0) as usize).saturating_sub(cx0),
            ((my - reach).max(0.0) as usize).saturating_sub(cy0),
            ((mx + reach) as usize).saturating_sub(cx0),
            ((my + reach) as usize).saturating_sub(cy0),
        );
        let stride = (radius / 8).max(1);
        match find_centre(&gradient, window, radius, stride) {
            Some(centre) if centre.score >= params.min_symmetry => {
                let [x, y] = match params.centre {
                    CentreMethod::Symmetry => [cx0 as f64 + centre.x, cy0 as f64 + centre.y],
                    CentreMethod::LedCentroid => [mx, my],
                    CentreMethod::Rings => match fit_rings(rgb, width, &mask, &blob) {
                        Some(fit) => fit.centre,
                        None => {
                            rejections.ring_fallback += 1;
                            [mx, my]
                        }
                    },
                };
                out.push(Candidate {
                    // Pixel index i has its centre at i + 0.5 (COLMAP's convention).
                    pixel: [x + 0.5, y + 0.5],
                    size_px: (blob.area_px as f64).sqrt(),
                    symmetry: centre.score,
                });
            }
            _ => rejections.asymmetric += 1,
        }
    }
    (out, rejections)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> ExtractionParams {
        ExtractionParams {
            opening_radius_px: 1,
            closing_radius_px: 3,
            min_area_px: 40,
            max_area_fraction: 0.2,
            min_fill: 0.5,
            max_aspect: 3.0,
            min_symmetry: 0.3,
            symmetry_radius_fraction: 0.45,
            search_fraction: 0.35,
            max_candidates: 3,
            centre: CentreMethod::LedCentroid,
        }
    }

    fn red() -> ColourRule {
        ColourRule {
            name: "RED".into(),
            hue_min_deg: 340.0,
            hue_max_deg: 20.0,
            saturation_min: 0.5,
            saturation_max: 1.0,
            value_min: 0.15,
            value_max: 1.0,
        }
    }

    /// A red square face with pale LED dots on rings around (cx, cy), on green ground,
    /// with a red "side" strip that makes the blob asymmetric.
    fn photo(w: usize, h: usize, cx: f64, cy: f64) -> Vec<u8> {
        let mut img = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let (fx, fy) = (x as f64 + 0.5, y as f64 + 0.5);
                let mut p = [70u8, 100, 45];
                let (dx, dy) = (fx - cx, fy - cy);
                if dx.abs() <= 20.0 && dy.abs() <= 20.0 {
                    p = [180, 25, 30];
                    for (ring, n) in [(16.0, 24), (11.0, 16), (6.0, 8)] {
                        for k in 0..n {
                            let a = std::f64::consts::TAU * k as f64 / n as f64;
                            let (lx, ly) = (ring * a.cos(), ring * a.sin());
                            if (dx - lx).powi(2) + (dy - ly).powi(2) < 1.2 {
                                p = [230, 225, 210];
                            }
                        }
                    }
                } else if dx > 20.0 && dx <= 27.0 && dy.abs() <= 20.0 - (dx - 20.0) {
                    p = [110, 15, 18];
                }
                img[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&p);
            }
        }
        img
    }

    #[test]
    fn the_ring_centre_not_the_blob_centroid() {
        // Rings of LEDs rendered on a pixel grid: their symmetry centre is within a few
        // tenths of a pixel; the blob centroid is ≈2.5 px off (the side strip).
        const CENTRE_TOL_PX: f64 = 0.35;
        let (w, h) = (160, 120);
        let (cx, cy) = (70.3, 55.8);
        let img = photo(w, h, cx, cy);
        let (cands, rej) = candidates(&img, w, h, &red(), &params());
        assert_eq!(cands.len(), 1, "{rej:?}");
        let c = cands[0];
        assert!((c.pixel[0] - cx).abs() < CENTRE_TOL_PX, "{c:?}");
        assert!((c.pixel[1] - cy).abs() < CENTRE_TOL_PX, "{c:?}");
        assert!(c.size_px > 40.0 && c.size_px < 45.0, "{c:?}");
    }

    #[test]
    fn the_ring_fit_finds_the_centre_behind_a_side_face() {
        // The same photo, centred by the ring fit: its dots are 3-5 px discs, whose
        // centroids sit within a tenth of a pixel of the true LED positions.
        const CENTRE_TOL_PX: f64 = 0.2;
        let (w, h) = (160, 120);
        let (cx, cy) = (70.3, 55.8);
        let img = photo(w, h, cx, cy);
        let rings = ExtractionParams {
            centre: CentreMethod::Rings,
            ..params()
        };
        let (cands, rej) = candidates(&img, w, h, &red(), &rings);
        assert_eq!(cands.len(), 1, "{rej:?}");
        assert_eq!(rej.ring_fallback, 0, "{rej:?}");
        let c = cands[0];
        assert!((c.pixel[0] - cx).abs() < CENTRE_TOL_PX, "{c:?}");
        assert!((c.pixel[1] - cy).abs() < CENTRE_TOL_PX, "{c:?}");
    }

    #[test]
    fn small_specks_and_cut_blobs_are_rejected() {
        let (w, h) = (160, 120);
        // The face is cut by the left border.
        let img = photo(w, h, 10.0, 60.0);
        let (cands, rej) = candidates(&img, w, h, &red(), &params());
        assert!(cands.is_empty());
        assert_eq!(rej.on_border, 1);
    }
}
