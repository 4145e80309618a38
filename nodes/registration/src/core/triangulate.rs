//! Triangulation of a marker centre from its detections in posed SfM images: a
//! two-view hypothesis search over the candidates, then DLT on every agreeing view, a
//! Gauss–Newton refinement of the pixel reprojection error, and rejection of views whose
//! reprojection error stays above the limit.
//!
//! Distractors (flowers with a marker's hue) are real 3D objects and triangulate as well
//! as the box does. What tells them apart without knowing the SfM model's scale is the
//! physical size of the blob, √area · depth / f, in SfM units: consistent across the
//! views of one object, and larger for a 12 cm box than for a 3–6 cm flower head. Among
//! the hypotheses seen in enough views the physically largest wins.

use nalgebra::{DMatrix, Matrix3, Vector3};

/// Views closer than this to the camera centre (SfM units along the optical axis) are
/// behind or on the camera: no projection.
const MIN_DEPTH: f64 = 1e-9;
/// Gauss–Newton iterations of the refinement (converges in 3–5 from the DLT point).
const REFINE_ITERATIONS: usize = 10;
/// Finite-difference step of the refinement's Jacobian, relative to the point's depth.
const JACOBIAN_STEP: f64 = 1e-6;

/// A camera's intrinsics as the triangulation needs them.
pub trait Lens {
    /// Pixel of a point in camera coordinates (z forward), `None` behind the camera.
    fn project(&self, point_camera: &Vector3<f64>) -> Option<[f64; 2]>;
    /// Undistorted normalised coordinates (x/z, y/z) of a pixel.
    fn normalised(&self, pixel: [f64; 2]) -> [f64; 2];
    /// Focal length in pixels (mean of fx and fy), for sizes.
    fn focal_px(&self) -> f64;
}

/// One posed image: `X_cam = R·X_world + t`.
#[derive(Clone, Copy)]
pub struct PosedView<'a> {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
    pub lens: &'a dyn Lens,
}

impl PosedView<'_> {
    /// Camera coordinates of a world point.
    pub fn to_camera(&self, world: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * world + self.translation
    }

    /// Pixel of a world point, `None` behind the camera.
    pub fn project(&self, world: &Vector3<f64>) -> Option<[f64; 2]> {
        let c = self.to_camera(world);
        if c.z <= MIN_DEPTH {
            return None;
        }
        self.lens.project(&c)
    }

    /// Reprojection error (px) of `world` against `pixel`, infinite behind the camera.
    pub fn reprojection_px(&self, world: &Vector3<f64>, pixel: [f64; 2]) -> f64 {
        match self.project(world) {
            Some(p) => ((p[0] - pixel[0]).powi(2) + (p[1] - pixel[1]).powi(2)).sqrt(),
            None => f64::INFINITY,
        }
    }
}

/// A marker candidate in one image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// The centre (px, COLMAP convention: top-left pixel centre at (0.5, 0.5)).
    pub pixel: [f64; 2],
    /// √(blob area) in pixels: with the depth it gives the box's physical size.
    pub size_px: f64,
    /// Normalised symmetry score of the centre.
    pub symmetry: f64,
}

/// Limits of the triangulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriangulationLimits {
    /// A view agrees when its candidate reprojects within this (px).
    pub max_reprojection_px: f64,
    /// Fewest agreeing views for a marker.
    pub min_views: usize,
    /// A view agrees only when its blob's physical size is within this factor of the
    /// hypothesis's (the two seed views' mean).
    pub size_ratio_max: f64,
    /// Hypotheses with fewer than this fraction of the best hypothesis's views are not
    /// considered, however large.
    pub min_view_fraction: f64,
}

/// A triangulated marker.
#[derive(Debug, Clone, PartialEq)]
pub struct Triangulated {
    /// SfM frame.
    pub point: Vector3<f64>,
    /// Per view used: (view index, candidate index, reprojection error px).
    pub views: Vec<(usize, usize, f64)>,
    /// Views with a candidate that did not agree (rejected by reprojection error or size).
    pub rejected_views: usize,
    /// RMS reprojection error over the views used (px).
    pub rms_reprojection_px: f64,
    /// Median physical size (√area · depth / f) over the views used, SfM units.
    pub size: f64,
}

/// Why a marker could not be triangulated.
#[derive(Debug, Clone, PartialEq)]
pub enum TriangulationFailure {
    /// Found in fewer images than needed.
    TooFewViews { found_in: usize, needed: usize },
    /// No hypothesis had enough agreeing views.
    NoConsensus { best_views: usize, needed: usize },
}

impl std::fmt::Display for TriangulationFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::TooFewViews { found_in, needed } => write!(
                f,
                "found in {found_in} image(s), {needed} needed for triangulation"
            ),
            Self::NoConsensus { best_views, needed } => write!(
                f,
                "no 3D position agrees with {needed} views (best: {best_views}) within the reprojection and size limits"
            ),
        }
    }
}

/// Linear triangulation (DLT) from normalised coordinates: each view adds the rows
/// `x·P₃ − P₁` and `y·P₃ − P₂` of `P = [R | t]`; the point is the right singular vector
/// of the smallest singular value.
pub fn dlt(views: &[PosedView<'_>], pixels: &[[f64; 2]]) -> Option<Vector3<f64>> {
    if views.len() < 2 || views.len() != pixels.len() {
        return None;
    }
    let mut a = DMatrix::<f64>::zeros(2 * views.len(), 4);
    for (i, (view, pixel)) in views.iter().zip(pixels).enumerate() {
        let [x, y] = view.lens.normalised(*pixel);
        let r = &view.rotation;
        let t = &view.translation;
        for col in 0..3 {
            a[(2 * i, col)] = x * r[(2, col)] - r[(0, col)];
            a[(2 * i + 1, col)] = y * r[(2, col)] - r[(1, col)];
        }
        a[(2 * i, 3)] = x * t.z - t.x;
        a[(2 * i + 1, 3)] = y * t.z - t.y;
    }
    // Row scaling does not change the solution; AᵀA's eigenvector of the smallest
    // eigenvalue is the same vector as A's last right singular vector.
    let ata = a.transpose() * &a;
    let eigen = ata.symmetric_eigen();
    let (index, _) = eigen
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    let h = eigen.eigenvectors.column(index);
    if h[3].abs() < f64::EPSILON * h.norm() {
        return None;
    }
    let point = Vector3::new(h[0] / h[3], h[1] / h[3], h[2] / h[3]);
    point.iter().all(|c| c.is_finite()).then_some(point)
}

/// Gauss–Newton refinement of `start` minimising the squared pixel reprojection errors.
pub fn refine(views: &[PosedView<'_>], pixels: &[[f64; 2]], start: Vector3<f64>) -> Vector3<f64> {
    let cost = |p: &Vector3<f64>| -> f64 {
        views
            .iter()
            .zip(pixels)
            .map(|(v, px)| v.reprojection_px(p, *px).powi(2))
            .sum()
    };
    let mut point = start;
    let mut current = cost(&point);
    for _ in 0..REFINE_ITERATIONS {
        let mut jtj = Matrix3::<f64>::zeros();
        let mut jtr = Vector3::<f64>::zeros();
        for (view, pixel) in views.iter().zip(pixels) {
            let Some(p0) = view.project(&point) else {
                return point;
            };
            let step = JACOBIAN_STEP * view.to_camera(&point).z.abs().max(1.0);
            let mut jac = nalgebra::Matrix2x3::<f64>::zeros();
            for axis in 0..3 {
                let mut plus = point;
                plus[axis] += step;
                let mut minus = point;
                minus[axis] -= step;
                let (Some(a), Some(b)) = (view.project(&plus), view.project(&minus)) else {
                    return point;
                };
                jac[(0, axis)] = (a[0] - b[0]) / (2.0 * step);
                jac[(1, axis)] = (a[1] - b[1]) / (2.0 * step);
            }
            let residual = nalgebra::Vector2::new(p0[0] - pixel[0], p0[1] - pixel[1]);
            jtj += jac.transpose() * jac;
            jtr += jac.transpose() * residual;
        }
        let Some(delta) = jtj.lu().solve(&jtr) else {
            break;
        };
        let candidate = point - delta;
        let next = cost(&candidate);
        if next.partial_cmp(&current) != Some(std::cmp::Ordering::Less) {
            break;
        }
        let converged = delta.norm() < 1e-12 * point.norm().max(1.0);
        point = candidate;
        current = next;
        if converged {
            break;
        }
    }
    point
}

/// Physical size (SfM units) of a candidate seen from `view` if the marker is at `world`.
fn physical_size(view: &PosedView<'_>, world: &Vector3<f64>, candidate: &Candidate) -> f64 {
    candidate.size_px * view.to_camera(world).z / view.lens.focal_px()
}

/// For a hypothesis point, the best agreeing candidate of every view.
fn agreeing(
    views: &[PosedView<'_>],
    candidates: &[Vec<Candidate>],
    point: &Vector3<f64>,
    reference_size: f64,
    limits: &TriangulationLimits,
) -> Vec<(usize, usize, f64)> {
    let mut out = Vec::new();
    for (vi, (view, cands)) in views.iter().zip(candidates).enumerate() {
        let best = cands
            .iter()
            .enumerate()
            .filter(|(_, c)| {
                let size = physical_size(view, point, c);
                size * limits.size_ratio_max >= reference_size
                    && size <= reference_size * limits.size_ratio_max
            })
            .map(|(ci, c)| (ci, view.reprojection_px(point, c.pixel)))
            .filter(|(_, e)| *e <= limits.max_reprojection_px)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((ci, e)) = best {
            out.push((vi, ci, e));
        }
    }
    out
}

fn solve(
    views: &[PosedView<'_>],
    candidates: &[Vec<Candidate>],
    chosen: &[(usize, usize, f64)],
) -> Option<Vector3<f64>> {
    let (vs, px): (Vec<_>, Vec<_>) = chosen
        .iter()
        .map(|(vi, ci, _)| (views[*vi], candidates[*vi][*ci].pixel))
        .unzip();
    let start = dlt(&vs, &px)?;
    Some(refine(&vs, &px, start))
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    match values.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => values[n / 2],
        n => 0.5 * (values[n / 2 - 1] + values[n / 2]),
    }
}

/// Reprojection errors below this never make a view an outlier (px).
const ROBUST_FLOOR_PX: f64 = 0.5;

/// One consensus hypothesis.
struct Hypothesis {
    agree: Vec<(usize, usize, f64)>,
    error_px: f64,
    size: f64,
}

/// Triangulates one marker from its candidates in every view (`candidates[i]` belongs to
/// `views[i]`, possibly empty).
pub fn triangulate_marker(
    views: &[PosedView<'_>],
    candidates: &[Vec<Candidate>],
    limits: &TriangulationLimits,
) -> Result<Triangulated, TriangulationFailure> {
    let mut best = triangulation_hypotheses(views, candidates, limits, 1)?;
    Ok(best.swap_remove(0))
}

/// Up to `max_hypotheses` distinct 3D objects that the candidates support, preferred
/// first (the first is [`triangulate_marker`]'s answer). A distractor of the marker's
/// hue that wins on size alone is then still replaceable by the next one when the
/// marker geometry says so.
pub fn triangulation_hypotheses(
    views: &[PosedView<'_>],
    candidates: &[Vec<Candidate>],
    limits: &TriangulationLimits,
    max_hypotheses: usize,
) -> Result<Vec<Triangulated>, TriangulationFailure> {
    let needed = limits.min_views.max(2);
    let found_in = candidates.iter().filter(|c| !c.is_empty()).count();
    if found_in < needed {
        return Err(TriangulationFailure::TooFewViews { found_in, needed });
    }
    // Hypotheses from every pair of candidates in two different views.
    let mut hypotheses = Vec::new();
    for i in 0..views.len() {
        for j in (i + 1)..views.len() {
            for ci in 0..candidates[i].len() {
                for cj in 0..candidates[j].len() {
                    let pair = [(i, ci, 0.0), (j, cj, 0.0)];
                    let Some(point) = solve(views, candidates, &pair) else {
                        continue;
                    };
                    let reference = 0.5
                        * (physical_size(&views[i], &point, &candidates[i][ci])
                            + physical_size(&views[j], &point, &candidates[j][cj]));
                    if reference.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                        continue;
                    }
                    let agree = agreeing(views, candidates, &point, reference, limits);
                    if agree.len() < needed {
                        continue;
                    }
                    let size = median(
                        agree
                            .iter()
                            .map(|(vi, ci, _)| {
                                physical_size(&views[*vi], &point, &candidates[*vi][*ci])
                            })
                            .collect(),
                    );
                    hypotheses.push(Hypothesis {
                        error_px: agree.iter().map(|a| a.2).sum(),
                        agree,
                        size,
                    });
                }
            }
        }
    }
    let most_views = hypotheses.iter().map(|h| h.agree.len()).max().unwrap_or(0);
    let floor = (limits.min_view_fraction * most_views as f64).ceil() as usize;
    // The preferred hypothesis must be well supported; alternatives only need the
    // minimum views (a box half hidden from the photo path is still a box).
    let (mut remaining, mut weak): (Vec<Hypothesis>, Vec<Hypothesis>) = hypotheses
        .into_iter()
        .filter(|h| h.agree.len() >= needed)
        .partition(|h| h.agree.len() >= floor);
    let no_consensus = TriangulationFailure::NoConsensus {
        best_views: most_views,
        needed,
    };
    let mut out = Vec::new();
    while out.len() < max_hypotheses {
        let Some(best) = take_preferred(&mut remaining) else {
            break;
        };
        // Hypotheses sharing most of their detections with this one are the same
        // object seen from another pair of views: not an alternative.
        remaining.append(&mut weak);
        remaining.retain(|h| !same_object(&best.agree, &h.agree));
        if let Some(t) = refine_hypothesis(views, candidates, limits, best, found_in, needed) {
            out.push(t);
        }
    }
    if out.is_empty() {
        return Err(no_consensus);
    }
    Ok(out)
}

/// Removes and returns the preferred hypothesis: the physically largest (sizes within
/// 10 % count as the same object), then more views, then the smaller error.
fn take_preferred(hypotheses: &mut Vec<Hypothesis>) -> Option<Hypothesis> {
    let mut best: Option<usize> = None;
    for (k, b) in hypotheses.iter().enumerate() {
        let Some(a) = best.map(|i| &hypotheses[i]) else {
            best = Some(k);
            continue;
        };
        let same_size = (a.size - b.size).abs() <= 0.1 * a.size.max(b.size);
        let b_better = if same_size {
            b.agree.len() > a.agree.len()
                || (b.agree.len() == a.agree.len() && b.error_px < a.error_px)
        } else {
            b.size > a.size
        };
        if b_better {
            best = Some(k);
        }
    }
    best.map(|k| hypotheses.swap_remove(k))
}

/// Two hypotheses whose (view, candidate) sets share at least half of the smaller set.
fn same_object(a: &[(usize, usize, f64)], b: &[(usize, usize, f64)]) -> bool {
    let shared = a
        .iter()
        .filter(|x| b.iter().any(|y| (x.0, x.1) == (y.0, y.1)))
        .count();
    2 * shared >= a.len().min(b.len())
}

/// All agreeing views of a hypothesis together, then re-selection with the refined point
/// until the set stops changing (twice is enough in practice; bounded).
fn refine_hypothesis(
    views: &[PosedView<'_>],
    candidates: &[Vec<Candidate>],
    limits: &TriangulationLimits,
    best: Hypothesis,
    found_in: usize,
    needed: usize,
) -> Option<Triangulated> {
    let reference = best.size;
    let mut chosen = best.agree;
    let mut point = solve(views, candidates, &chosen)?;
    for _ in 0..3 {
        let agree = agreeing(views, candidates, &point, reference, limits);
        if agree.len() < needed {
            break;
        }
        let same = agree
            .iter()
            .map(|a| (a.0, a.1))
            .eq(chosen.iter().map(|a| (a.0, a.1)));
        chosen = agree;
        match solve(views, candidates, &chosen) {
            Some(p) => point = p,
            None => break,
        }
        if same {
            break;
        }
    }
    // Views far worse than the typical one (a centre pulled by a speck or an occluding
    // leaf) go, as long as enough remain: beyond 3 median errors, and beyond 0.5 px
    // (the error a clean detection of a one-pixel LED pattern leaves).
    for _ in 0..2 {
        let errors: Vec<f64> = chosen
            .iter()
            .map(|(vi, ci, _)| views[*vi].reprojection_px(&point, candidates[*vi][*ci].pixel))
            .collect();
        let limit = (3.0 * median(errors.clone())).max(ROBUST_FLOOR_PX);
        let kept: Vec<_> = chosen
            .iter()
            .zip(&errors)
            .filter(|(_, e)| **e <= limit)
            .map(|(c, _)| *c)
            .collect();
        if kept.len() == chosen.len() || kept.len() < needed {
            break;
        }
        match solve(views, candidates, &kept) {
            Some(p) => {
                point = p;
                chosen = kept;
            }
            None => break,
        }
    }
    let views_used: Vec<_> = chosen
        .iter()
        .map(|(vi, ci, _)| {
            (
                *vi,
                *ci,
                views[*vi].reprojection_px(&point, candidates[*vi][*ci].pixel),
            )
        })
        .collect();
    let rms = (views_used.iter().map(|v| v.2 * v.2).sum::<f64>() / views_used.len() as f64).sqrt();
    let size = median(
        chosen
            .iter()
            .map(|(vi, ci, _)| physical_size(&views[*vi], &point, &candidates[*vi][*ci]))
            .collect(),
    );
    Some(Triangulated {
        point,
        rejected_views: found_in.saturating_sub(views_used.len()),
        rms_reprojection_px: rms,
        size,
        views: views_used,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    struct Pinhole {
        f: f64,
        c: [f64; 2],
    }
    impl Lens for Pinhole {
        fn project(&self, p: &Vector3<f64>) -> Option<[f64; 2]> {
            Some([
                self.f * p.x / p.z + self.c[0],
                self.f * p.y / p.z + self.c[1],
            ])
        }
        fn normalised(&self, px: [f64; 2]) -> [f64; 2] {
            [(px[0] - self.c[0]) / self.f, (px[1] - self.c[1]) / self.f]
        }
        fn focal_px(&self) -> f64 {
            self.f
        }
    }

    /// Cameras on an arc 2 m from the origin looking at it.
    fn arc_views(lens: &Pinhole, n: usize) -> Vec<PosedView<'_>> {
        (0..n)
            .map(|i| {
                let yaw = -0.6 + 1.2 * i as f64 / (n - 1) as f64;
                // Camera looks along +z of its frame; put it at distance 2 on the -z side.
                let rotation = *Rotation3::from_euler_angles(0.1, yaw, 0.0).matrix();
                PosedView {
                    rotation,
                    translation: Vector3::new(0.0, 0.0, 2.0),
                    lens,
                }
            })
            .collect()
    }

    const LIMITS: TriangulationLimits = TriangulationLimits {
        max_reprojection_px: 2.0,
        min_views: 2,
        size_ratio_max: 1.6,
        min_view_fraction: 0.5,
    };

    /// A perfect projection: refinement reaches the point to ~1e-9 of its 2 m range.
    const EXACT_TOL: f64 = 1e-7;

    #[test]
    fn exact_views_give_the_point_and_outliers_are_rejected() {
        let lens = Pinhole {
            f: 500.0,
            c: [320.0, 180.0],
        };
        let views = arc_views(&lens, 8);
        let truth = Vector3::new(0.05, -0.1, 0.2);
        let mut candidates: Vec<Vec<Candidate>> = views
            .iter()
            .map(|v| {
                let z = v.to_camera(&truth).z;
                vec![Candidate {
                    pixel: v.project(&truth).unwrap(),
                    size_px: 0.12 * lens.f / z,
                    symmetry: 0.9,
                }]
            })
            .collect();
        // A distractor (right size, wrong place) in view 3, a wrong detection in view 5.
        candidates[3].push(Candidate {
            pixel: [100.0, 100.0],
            size_px: 30.0,
            symmetry: 0.95,
        });
        candidates[5][0].pixel[0] += 25.0;
        let limits = LIMITS;
        let t = triangulate_marker(&views, &candidates, &limits).unwrap();
        assert!((t.point - truth).norm() < EXACT_TOL, "{:?}", t.point);
        assert_eq!(t.views.len(), 7);
        assert_eq!(t.rejected_views, 1);
        assert!(t.views.iter().all(|v| v.0 != 5));
    }

    #[test]
    fn the_box_wins_over_a_smaller_flower_of_its_colour() {
        let lens = Pinhole {
            f: 500.0,
            c: [320.0, 180.0],
        };
        let views = arc_views(&lens, 6);
        let flower = Vector3::new(0.3, 0.1, -0.2);
        let marker = Vector3::new(-0.2, -0.1, 0.1);
        let blob = |v: &PosedView<'_>, p: &Vector3<f64>, size_m: f64| Candidate {
            pixel: v.project(p).unwrap(),
            size_px: size_m * lens.f / v.to_camera(p).z,
            symmetry: 0.9,
        };
        // The flower is in every view; the box is hidden in two.
        let candidates: Vec<Vec<Candidate>> = views
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let mut c = vec![blob(v, &flower, 0.05)];
                if i % 3 != 0 {
                    c.push(blob(v, &marker, 0.12));
                }
                c
            })
            .collect();
        let t = triangulate_marker(&views, &candidates, &LIMITS).unwrap();
        assert!((t.point - marker).norm() < EXACT_TOL, "{:?}", t.point);
        assert_eq!(t.views.len(), 4);
        // The flower's views are rejected (size), none of the box's.
        assert_eq!(t.rejected_views, 2);
    }

    #[test]
    fn one_view_is_not_enough() {
        let lens = Pinhole {
            f: 500.0,
            c: [320.0, 180.0],
        };
        let views = arc_views(&lens, 3);
        let mut candidates = vec![Vec::new(); 3];
        candidates[1].push(Candidate {
            pixel: [300.0, 200.0],
            size_px: 40.0,
            symmetry: 0.9,
        });
        assert_eq!(
            triangulate_marker(&views, &candidates, &LIMITS),
            Err(TriangulationFailure::TooFewViews {
                found_in: 1,
                needed: 2
            })
        );
    }
}
