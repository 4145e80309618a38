//! The marker centre from its LED rings: the LEDs (lit or dark, both differ from the
//! enclosure's colour) are found as small dots of local colour contrast inside the blob,
//! and concentric ellipses of one shape (the perspective image of concentric circles on
//! the face) are fitted to them; their common centre is the marker centre.
//!
//! Why not the mean LED pixel: a photo samples an LED of a few tenths of a pixel or
//! misses it, and a box shows two or three faces of different shade, so the pixel mean
//! moves with aliasing and with which face was taken for the LED face. The ring fit
//! needs neither the face outline nor every LED, and it does not need the ring radii:
//! each ring's radius is a free parameter.

use super::mask::{Component, Mask};
use nalgebra::{DMatrix, DVector, Matrix2, Vector2};

/// A fitted ring pattern.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RingFit {
    /// Common centre of the rings, in pixel indices (column, row; a pixel's centre is at
    /// its index).
    pub centre: [f64; 2],
    /// LED dots on the fitted rings.
    pub dots: usize,
    /// Rings found.
    pub rings: usize,
    /// RMS distance of the dots from their ring, px.
    pub rms_px: f64,
}

/// Fewest dots a fit needs: five parameters of the shared ellipse shape and centre plus
/// one radius per ring, with room to reject outliers.
const MIN_DOTS: usize = 8;
/// A ring needs this many dots (fewer: a stray speck, not a ring).
const MIN_DOTS_PER_RING: usize = 4;
/// Least colour contrast of an LED pixel (8-bit levels, Euclidean over RGB): well above
/// photo noise of a few levels per channel.
const MIN_CONTRAST_DN: f64 = 15.0;
/// Gauss–Newton style re-assignments of dots to rings.
const ITERATIONS: usize = 12;

/// Fits the LED rings of `blob` (a component of `mask`, the closed colour mask of the
/// marker) in the photo `rgb` (width × height × 3 bytes).
pub fn fit_rings(rgb: &[u8], width: usize, mask: &Mask, blob: &Component) -> Option<RingFit> {
    let dots = led_dots(rgb, width, mask, blob);
    if dots.len() < MIN_DOTS {
        return None;
    }
    fit_concentric(&dots)
}

/// Centres (pixel indices) of the small high-contrast dots inside the blob.
fn led_dots(rgb: &[u8], width: usize, mask: &Mask, blob: &Component) -> Vec<Vector2<f64>> {
    let (bw, bh) = blob.size();
    let size = (blob.area_px as f64).sqrt();
    // The local enclosure colour: the mean over a window a little wider than an LED, of
    // blob pixels only (LEDs cover a few per cent of a face, so they barely move it).
    let half = ((0.06 * size).round() as usize).max(2);
    let inside = |x: usize, y: usize| mask.bits[(blob.min_y + y) * width + blob.min_x + x];
    let pixel = |x: usize, y: usize| {
        let i = ((blob.min_y + y) * width + blob.min_x + x) * 3;
        [
            f64::from(rgb[i]),
            f64::from(rgb[i + 1]),
            f64::from(rgb[i + 2]),
        ]
    };
    // Integral images of the mask and of the masked colour, (bw + 1) × (bh + 1).
    let stride = bw + 1;
    let mut count = vec![0.0; stride * (bh + 1)];
    let mut sums = vec![[0.0; 3]; stride * (bh + 1)];
    for y in 0..bh {
        let mut row_count = 0.0;
        let mut row_sum = [0.0; 3];
        for x in 0..bw {
            if inside(x, y) {
                row_count += 1.0;
                let p = pixel(x, y);
                for c in 0..3 {
                    row_sum[c] += p[c];
                }
            }
            let i = (y + 1) * stride + x + 1;
            count[i] = count[i - stride] + row_count;
            for c in 0..3 {
                sums[i][c] = sums[i - stride][c] + row_sum[c];
            }
        }
    }
    let mut contrast = vec![0.0; bw * bh];
    for y in 0..bh {
        for x in 0..bw {
            if !inside(x, y) {
                continue;
            }
            let (x0, y0) = (x.saturating_sub(half), y.saturating_sub(half));
            let (x1, y1) = ((x + half + 1).min(bw), (y + half + 1).min(bh));
            let n = count[y1 * stride + x1] - count[y0 * stride + x1] - count[y1 * stride + x0]
                + count[y0 * stride + x0];
            if n < 1.0 {
                continue;
            }
            let p = pixel(x, y);
            let mut d2 = 0.0;
            for c in 0..3 {
                let s = sums[y1 * stride + x1][c]
                    - sums[y0 * stride + x1][c]
                    - sums[y1 * stride + x0][c]
                    + sums[y0 * stride + x0][c];
                d2 += (p[c] - s / n).powi(2);
            }
            contrast[y * bw + x] = d2.sqrt();
        }
    }
    // Threshold: above the noise of the face (median + 6 robust sigmas) and the floor.
    let mut values: Vec<f64> = contrast.iter().copied().filter(|c| *c > 0.0).collect();
    if values.is_empty() {
        return Vec::new();
    }
    values.sort_by(f64::total_cmp);
    let median = values[values.len() / 2];
    let mut deviations: Vec<f64> = values.iter().map(|v| (v - median).abs()).collect();
    deviations.sort_by(f64::total_cmp);
    let mad = deviations[deviations.len() / 2];
    let threshold = (median + 6.0 * 1.4826 * mad).max(MIN_CONTRAST_DN);
    let dot_mask = Mask {
        width: bw,
        height: bh,
        bits: contrast.iter().map(|c| *c >= threshold).collect(),
    };
    // Dots are small and compact; box edges and shading steps give long thin runs.
    let max_area = (std::f64::consts::PI * (0.05 * size).powi(2)).max(6.0);
    let mut dots = Vec::new();
    for dot in dot_mask.components() {
        let (w, h) = dot.size();
        if dot.area_px as f64 > max_area || w.max(h) > 2 * w.min(h) + 1 {
            continue;
        }
        let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
        for y in dot.min_y..=dot.max_y {
            for x in dot.min_x..=dot.max_x {
                if dot_mask.bits[y * bw + x] {
                    let weight = contrast[y * bw + x];
                    sx += weight * x as f64;
                    sy += weight * y as f64;
                    sw += weight;
                }
            }
        }
        if sw > 0.0 {
            dots.push(Vector2::new(
                sx / sw + blob.min_x as f64,
                sy / sw + blob.min_y as f64,
            ));
        }
    }
    dots
}

/// Concentric ellipses of one shape through `dots`: `(d − c)ᵀ Q (d − c) = ρ_k²` for the
/// ring `k` of each dot. Linear least squares in `Q` (trace 1), `Q c` and one constant per
/// ring; dots are re-assigned to rings by their normalised radius, and dots far from
/// every ring are dropped, until the centre settles.
pub fn fit_concentric(dots: &[Vector2<f64>]) -> Option<RingFit> {
    let n = dots.len();
    if n < MIN_DOTS {
        return None;
    }
    let mut centre = symmetry_vote(dots);
    let mut shape = initial_shape(dots, &centre).1;
    // Coarse to fine: the centre and shape under which the radii bunch most, then least
    // squares from there.
    let (mut lo, mut hi) = (dots[0], dots[0]);
    for d in dots {
        lo = lo.inf(d);
        hi = hi.sup(d);
    }
    // The shape is searched at every centre: a wrong shape misleads the centre (keeping
    // it fixed on the finer levels lost 4 mm on one marker of the README's seeds).
    let mut step = 0.04 * (hi - lo).max();
    for _ in 0..4 {
        let mut best = (bunching(dots, &shape, &centre), centre, shape);
        for iy in -4i32..=4 {
            for ix in -4i32..=4 {
                let candidate = centre + Vector2::new(f64::from(ix), f64::from(iy)) * step;
                let (score, candidate_shape) = initial_shape(dots, &candidate);
                if score > best.0 {
                    best = (score, candidate, candidate_shape);
                }
            }
        }
        (centre, shape) = (best.1, best.2);
        step /= 3.0;
    }
    let mut inlier = vec![true; n];
    let mut result = None;
    for _ in 0..ITERATIONS {
        let radii: Vec<f64> = dots
            .iter()
            .map(|d| normalised_radius(&shape, &centre, d))
            .collect();
        let rings = assign_rings(&radii, &inlier)?;
        let ring_count = rings.iter().flatten().max().map_or(0, |k| k + 1);
        let used: Vec<usize> = (0..n).filter(|&i| rings[i].is_some()).collect();
        if used.len() < MIN_DOTS {
            return None;
        }
        // Unknowns: a, b (Q = [[a, b], [b, 1 − a]]), u = Q c (2), w_k (per ring).
        // Coordinates relative to the current centre and scaled, for conditioning.
        let scale = radii.iter().copied().fold(0.0, f64::max).max(1.0);
        let unknowns = 4 + ring_count;
        let mut design = DMatrix::zeros(used.len(), unknowns);
        let mut target = DVector::zeros(used.len());
        for (row, &i) in used.iter().enumerate() {
            let v = (dots[i] - centre) / scale;
            let (x, y) = (v.x, v.y);
            design[(row, 0)] = x * x - y * y;
            design[(row, 1)] = 2.0 * x * y;
            design[(row, 2)] = -2.0 * x;
            design[(row, 3)] = -2.0 * y;
            if let Some(k) = rings[i] {
                design[(row, 4 + k)] = -1.0;
            }
            target[row] = -y * y;
        }
        let solution = design.svd(true, true).solve(&target, 1e-12).ok()?;
        let (a, b) = (solution[0], solution[1]);
        let q = Matrix2::new(a, b, b, 1.0 - a);
        if q.determinant() <= 0.0 || a <= 0.0 {
            return None;
        }
        let u = Vector2::new(solution[2], solution[3]);
        let shift = q.try_inverse()? * u * scale;
        let new_centre = centre + shift;
        shape = q;
        // Residuals: distance of each dot from its ring along the radius, px.
        let ring_radius: Vec<f64> = (0..ring_count)
            .map(|k| {
                let members: Vec<f64> = used
                    .iter()
                    .filter(|&&i| rings[i] == Some(k))
                    .map(|&i| normalised_radius(&shape, &new_centre, &dots[i]))
                    .collect();
                members.iter().sum::<f64>() / members.len().max(1) as f64
            })
            .collect();
        let residual = |i: usize| -> Option<f64> {
            let k = rings[i]?;
            Some(normalised_radius(&shape, &new_centre, &dots[i]) - ring_radius[k])
        };
        let mut abs: Vec<f64> = used
            .iter()
            .filter_map(|&i| residual(i))
            .map(f64::abs)
            .collect();
        abs.sort_by(f64::total_cmp);
        let mad = abs[abs.len() / 2];
        // Dots off their ring by more than 3 robust sigmas (or 0.75 px, the sampling
        // error of a one-pixel LED) are outliers for the next round.
        let limit = (3.0 * 1.4826 * mad).max(0.75);
        let mut changed = false;
        for (i, keep) in inlier.iter_mut().enumerate() {
            let ok = residual(i).is_some_and(|r| r.abs() <= limit) || rings[i].is_none();
            if *keep && !ok {
                *keep = false;
                changed = true;
            }
        }
        let kept: Vec<f64> = used
            .iter()
            .filter(|&&i| inlier[i])
            .filter_map(|&i| residual(i))
            .collect();
        let rms = (kept.iter().map(|r| r * r).sum::<f64>() / kept.len().max(1) as f64).sqrt();
        let settled = shift.norm() < 1e-4 && !changed;
        centre = new_centre;
        result = Some(RingFit {
            centre: [centre.x, centre.y],
            dots: kept.len(),
            rings: ring_count,
            rms_px: rms,
        });
        if settled {
            break;
        }
    }
    // A pattern whose dots stray from their rings by more than the sampling error of a
    // one-pixel LED (or 3 % of the pattern's size, for large photos) is no ring pattern.
    let extent = dots.iter().map(|d| (d - centre).norm()).fold(0.0, f64::max);
    let rms_limit = (0.03 * extent).max(0.75);
    result.filter(|fit| fit.dots >= MIN_DOTS && fit.rms_px <= rms_limit)
}

/// `√((d − c)ᵀ Q (d − c))` with `Q` scaled to unit determinant (px).
fn normalised_radius(shape: &Matrix2<f64>, centre: &Vector2<f64>, dot: &Vector2<f64>) -> f64 {
    let v = dot - centre;
    let det = shape.determinant().max(f64::MIN_POSITIVE);
    ((v.transpose() * shape * v)[(0, 0)] / det.sqrt())
        .max(0.0)
        .sqrt()
}

/// Rings as runs of similar normalised radius among the inlier dots: a new ring starts at
/// a gap wider than 1 px or 6 % of the largest radius. Runs with too few dots are not
/// rings (their dots get `None`).
fn assign_rings(radii: &[f64], inlier: &[bool]) -> Option<Vec<Option<usize>>> {
    let mut order: Vec<usize> = (0..radii.len()).filter(|&i| inlier[i]).collect();
    order.sort_by(|&i, &j| radii[i].total_cmp(&radii[j]));
    let largest = order.last().map(|&i| radii[i])?;
    let gap = (0.06 * largest).max(1.0);
    let mut runs: Vec<Vec<usize>> = Vec::new();
    let mut previous = f64::NEG_INFINITY;
    for &i in &order {
        if radii[i] - previous > gap || runs.is_empty() {
            runs.push(Vec::new());
        }
        if let Some(run) = runs.last_mut() {
            run.push(i);
        }
        previous = radii[i];
    }
    let mut rings = vec![None; radii.len()];
    let mut k = 0;
    for run in runs.iter().filter(|run| run.len() >= MIN_DOTS_PER_RING) {
        for &i in run {
            rings[i] = Some(k);
        }
        k += 1;
    }
    (k > 0).then_some(rings)
}

/// A first ellipse shape and its [`bunching`] score: of a coarse grid of axis ratios and orientations, the one under
/// which the dots' radii about `centre` bunch most tightly (dots of one ring share a
/// radius only under the right shape). The dots' scatter would be biased by missing LEDs.
fn initial_shape(dots: &[Vector2<f64>], centre: &Vector2<f64>) -> (usize, Matrix2<f64>) {
    let mut best = (0usize, Matrix2::identity());
    let mut radii = vec![0.0; dots.len()];
    for ratio in [1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4] {
        let angles = if ratio == 1.0 { 1 } else { 12 };
        for step in 0..angles {
            let angle = std::f64::consts::PI * step as f64 / angles as f64;
            let (sin, cos) = angle.sin_cos();
            let rotation = Matrix2::new(cos, -sin, sin, cos);
            // Unit determinant: radii stay in pixels of the mean axis.
            let axes = Matrix2::new(ratio, 0.0, 0.0, 1.0 / ratio);
            let shape = rotation * axes * rotation.transpose();
            let pairs = bunching_into(dots, &shape, centre, &mut radii);
            if pairs > best.0 {
                best = (pairs, shape);
            }
        }
    }
    best
}

/// How tightly the dots' radii about `centre` under `shape` bunch: the number of dot pairs
/// whose radii differ by less than 0.7 px (or 1.5 % of the largest radius).
fn bunching(dots: &[Vector2<f64>], shape: &Matrix2<f64>, centre: &Vector2<f64>) -> usize {
    bunching_into(dots, shape, centre, &mut vec![0.0; dots.len()])
}

/// [`bunching`] with a caller's buffer for the radii.
fn bunching_into(
    dots: &[Vector2<f64>],
    shape: &Matrix2<f64>,
    centre: &Vector2<f64>,
    radii: &mut [f64],
) -> usize {
    for (r, d) in radii.iter_mut().zip(dots) {
        *r = normalised_radius(shape, centre, d);
    }
    radii.sort_by(f64::total_cmp);
    let largest = radii.last().copied().unwrap_or(0.0);
    let tolerance = (0.015 * largest).max(0.7);
    let mut pairs = 0;
    let mut start = 0;
    for (i, r) in radii.iter().enumerate() {
        while r - radii[start] > tolerance {
            start += 1;
        }
        pairs += i - start;
    }
    pairs
}

/// A first centre that missing LEDs do not bias: the rings are point-symmetric about the
/// centre (also after an affine tilt), so the midpoints of dot pairs pile up there. The
/// densest cell of a midpoint histogram (cells of 3 % of the pattern's extent, at least
/// a pixel, counted with their 8 neighbours), refined to the mean midpoint near it.
fn symmetry_vote(dots: &[Vector2<f64>]) -> Vector2<f64> {
    let (mut lo, mut hi) = (dots[0], dots[0]);
    for d in dots {
        lo = lo.inf(d);
        hi = hi.sup(d);
    }
    let cell = (0.03 * (hi - lo).max()).max(1.0);
    let columns = ((hi.x - lo.x) / cell) as usize + 1;
    let rows = ((hi.y - lo.y) / cell) as usize + 1;
    let mut midpoints = Vec::with_capacity(dots.len() * dots.len() / 2);
    let mut histogram = vec![0u32; columns * rows];
    let cell_of = |m: &Vector2<f64>| {
        let cx = (((m.x - lo.x) / cell) as usize).min(columns - 1);
        let cy = (((m.y - lo.y) / cell) as usize).min(rows - 1);
        (cx, cy)
    };
    for (i, a) in dots.iter().enumerate() {
        for b in &dots[i + 1..] {
            let m = (a + b) / 2.0;
            let (cx, cy) = cell_of(&m);
            histogram[cy * columns + cx] += 1;
            midpoints.push(m);
        }
    }
    let votes = |cx: usize, cy: usize| {
        let mut n = 0;
        for y in cy.saturating_sub(1)..=(cy + 1).min(rows - 1) {
            for x in cx.saturating_sub(1)..=(cx + 1).min(columns - 1) {
                n += histogram[y * columns + x];
            }
        }
        n
    };
    let mut best = (0, 0, 0);
    for cy in 0..rows {
        for cx in 0..columns {
            let n = votes(cx, cy);
            if n > best.0 {
                best = (n, cx, cy);
            }
        }
    }
    let peak = Vector2::new(
        lo.x + (best.1 as f64 + 0.5) * cell,
        lo.y + (best.2 as f64 + 0.5) * cell,
    );
    let near: Vec<&Vector2<f64>> = midpoints
        .iter()
        .filter(|m| (*m - peak).amax() <= 1.5 * cell)
        .collect();
    if near.is_empty() {
        return peak;
    }
    near.iter().fold(Vector2::zeros(), |sum, m| sum + *m) / near.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Dots of four rings (24, 16, 12, 7 LEDs) on a face tilted by an affine map.
    fn ring_dots(centre: Vector2<f64>, affine: Matrix2<f64>, lit: [bool; 4]) -> Vec<Vector2<f64>> {
        let mut dots = Vec::new();
        for ((count, radius), _) in [(24, 20.0), (16, 15.2), (12, 10.4), (7, 5.6)]
            .into_iter()
            .zip(lit)
            .filter(|(_, on)| *on)
        {
            for k in 0..count {
                let a = std::f64::consts::TAU * (k as f64 + 0.3) / count as f64;
                dots.push(centre + affine * Vector2::new(radius * a.cos(), radius * a.sin()));
            }
        }
        dots
    }

    #[test]
    fn tilted_rings_give_their_centre() {
        // Exact dots: the fit is algebraic, so only rounding remains.
        const EXACT_TOL_PX: f64 = 1e-6;
        let centre = Vector2::new(103.4, 57.9);
        let affine = Matrix2::new(0.9, 0.25, -0.1, 0.7);
        let fit = fit_concentric(&ring_dots(centre, affine, [true; 4])).unwrap();
        assert!((fit.centre[0] - centre.x).abs() < EXACT_TOL_PX, "{fit:?}");
        assert!((fit.centre[1] - centre.y).abs() < EXACT_TOL_PX, "{fit:?}");
        assert_eq!(fit.rings, 4);
        assert_eq!(fit.dots, 59);
    }

    #[test]
    fn missing_dots_and_a_stray_do_not_move_the_centre() {
        // Half the outer ring missing (the dot mean would move by ≈5 px) plus one speck
        // off every ring; dots rounded to whole pixels as a photo samples them. The
        // tolerance is a few tenths of the ±0.5 px rounding, averaged over ≈40 dots.
        const CENTRE_TOL_PX: f64 = 0.25;
        let centre = Vector2::new(60.2, 44.7);
        let affine = Matrix2::new(1.0, 0.1, 0.05, 0.8);
        let mut dots: Vec<Vector2<f64>> = ring_dots(centre, affine, [true, false, true, true])
            .into_iter()
            .enumerate()
            .filter(|(i, _)| *i >= 12)
            .map(|(_, d)| d.map(f64::round))
            .collect();
        dots.push(centre + Vector2::new(13.0, -3.0));
        let fit = fit_concentric(&dots).unwrap();
        assert!((fit.centre[0] - centre.x).abs() < CENTRE_TOL_PX, "{fit:?}");
        assert!((fit.centre[1] - centre.y).abs() < CENTRE_TOL_PX, "{fit:?}");
    }

    #[test]
    fn dots_of_a_simulator_photo_give_the_true_centre() {
        // The dots found on a 40 px marker of a `beeline sim` photo (small preset, seed 1,
        // YELLOW in frame 4): one-pixel LEDs, 36 of 59 caught, one speck on the box edge.
        // The truth's face centre is (258.2, 184.55) in pixel indices. Tolerance: the
        // ±0.5 px sampling of each dot, averaged over the ≈30 dots on rings.
        const CENTRE_TOL_PX: f64 = 0.3;
        let dots: Vec<Vector2<f64>> = [
            (262, 170),
            (266, 171),
            (251, 172),
            (254, 174),
            (263, 174),
            (266, 176),
            (271, 176),
            (250, 177),
            (258, 177),
            (245, 178),
            (262, 178),
            (265, 180),
            (272, 180),
            (248, 181),
            (252, 181),
            (261, 181),
            (266, 184),
            (269, 184),
            (273, 184),
            (247, 185),
            (265, 188),
            (244, 189),
            (257, 189),
            (262, 191),
            (271, 191),
            (258, 192),
            (266, 192),
            (245, 193),
            (250, 193),
            (268, 194),
            (254, 195),
            (258, 196),
            (265, 197),
            (254, 199),
            (258, 199),
            (243, 205),
        ]
        .iter()
        .map(|&(x, y)| Vector2::new(f64::from(x), f64::from(y)))
        .collect();
        let fit = fit_concentric(&dots).unwrap();
        assert!((fit.centre[0] - 258.2).abs() < CENTRE_TOL_PX, "{fit:?}");
        assert!((fit.centre[1] - 184.55).abs() < CENTRE_TOL_PX, "{fit:?}");
    }

    #[test]
    fn too_few_dots_is_no_fit() {
        let dots = ring_dots(
            Vector2::new(10.0, 10.0),
            Matrix2::identity(),
            [false, false, false, true],
        );
        assert!(fit_concentric(&dots[..5]).is_none());
    }
}
