//! The SfM side of the registration: every marker colour located in every posed photo
//! and triangulated from the photos' poses (never from SfM points: marker faces carry
//! few of them).

use super::extract::{candidates, ExtractionParams, Rejections};
use super::mask::ColourRule;
use super::triangulate::{
    triangulation_hypotheses, Candidate, PosedView, Triangulated, TriangulationFailure,
    TriangulationLimits,
};
use crate::sfm::SfmPhoto;
use rayon::prelude::*;

/// 3D hypotheses kept per colour for the registration's consistency search: the box and
/// the three likeliest distractors (a scene has a few flowers of each marker hue); 4⁴ =
/// 256 similarity fits for four markers, well under a millisecond.
pub const MAX_HYPOTHESES_PER_MARKER: usize = 4;

/// A decoded photo: RGB bytes, row-major.
#[derive(Debug, Clone, Copy)]
pub struct PhotoPixels<'a> {
    pub width: usize,
    pub height: usize,
    pub rgb: &'a [u8],
}

/// One marker colour's result on the SfM side.
#[derive(Debug, Clone, PartialEq)]
pub struct SfmMarker {
    /// The colour's name.
    pub colour: String,
    /// Per photo, the candidates found.
    pub candidates: Vec<Vec<Candidate>>,
    /// Blobs that were not candidates, summed over the photos.
    pub rejections: Rejections,
    /// The preferred triangulation (physically largest object), or why not.
    pub result: Result<Triangulated, TriangulationFailure>,
    /// Every distinct 3D hypothesis, the preferred first (empty when `result` failed).
    pub hypotheses: Vec<Triangulated>,
}

impl SfmMarker {
    /// Photos with at least one candidate.
    pub fn photos_with_candidates(&self) -> usize {
        self.candidates.iter().filter(|c| !c.is_empty()).count()
    }
}

/// Locates every colour of `rules` in `photos` (`pixels[i]` is the image of
/// `photos[i]`; a photo whose size differs from its camera's is skipped, as its
/// calibration does not apply) and triangulates it.
pub fn locate_markers(
    photos: &[SfmPhoto],
    pixels: &[PhotoPixels<'_>],
    rules: &[ColourRule],
    extraction: &ExtractionParams,
    limits: &TriangulationLimits,
) -> Vec<SfmMarker> {
    let views: Vec<PosedView<'_>> = photos.iter().map(SfmPhoto::view).collect();
    rules
        .iter()
        .map(|rule| {
            // Photos in parallel; `collect` keeps their order.
            let found: Vec<(Vec<Candidate>, Rejections)> = photos
                .par_iter()
                .zip(pixels.par_iter())
                .map(|(photo, image)| {
                    if image.width as u64 != photo.width_px
                        || image.height as u64 != photo.height_px
                        || image.rgb.len() != image.width * image.height * 3
                    {
                        return (Vec::new(), Rejections::default());
                    }
                    candidates(image.rgb, image.width, image.height, rule, extraction)
                })
                .collect();
            let mut rejections = Rejections::default();
            let mut per_photo: Vec<Vec<Candidate>> = Vec::with_capacity(found.len());
            for (candidates, rejected) in found {
                rejections.add(&rejected);
                per_photo.push(candidates);
            }
            let hypotheses =
                triangulation_hypotheses(&views, &per_photo, limits, MAX_HYPOTHESES_PER_MARKER);
            let (result, hypotheses) = match hypotheses {
                Ok(all) => (Ok(all[0].clone()), all),
                Err(failure) => (Err(failure), Vec::new()),
            };
            SfmMarker {
                colour: rule.name.clone(),
                candidates: per_photo,
                rejections,
                result,
                hypotheses,
            }
        })
        .collect()
}
