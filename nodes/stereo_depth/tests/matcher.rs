//! The row matcher on hand-made xt images.
#![allow(clippy::unwrap_used)] // tests may unwrap (house rules)

use stereo_depth::core::{
    subpixel_offset, xt_key, BinnedEvent, CellMatch, MatchParams, RowMatcher, RowOccupancy,
    Unmatched,
};

/// Sub-pixel offsets are ratios of small integers: exact to float rounding.
const OFFSET_TOLERANCE_PX: f64 = 1e-12;

fn params() -> MatchParams {
    MatchParams {
        neighbourhood_px: 19,
        min_overlaps: 5,
        min_disparity_px: 1,
        max_disparity_px: 200,
        candidate_bins: 0,
        fallback_candidate_bins: 0,
        match_polarity: true,
        accept_unique_pairs: true,
        left_right_check: true,
        left_right_tolerance_px: 1,
        subpixel_disparity: true,
    }
}

/// Occupancy of (bin, column, polarity) pixels.
fn occupancy(pixels: &[(u32, u16, u8)]) -> RowOccupancy {
    let mut events: Vec<BinnedEvent> = pixels
        .iter()
        .enumerate()
        .map(|(i, &(bin, column, p))| BinnedEvent {
            bin,
            key: xt_key(column, p),
            event: i as u32,
        })
        .collect();
    events.sort();
    RowOccupancy::build(&events, 40)
}

/// A diagonal streak (a moving edge) of ON events starting at `column`, two per bin.
fn streak(column: u16) -> Vec<(u32, u16, u8)> {
    (0..12u32)
        .flat_map(|b| {
            [
                (b + 10, column + b as u16, 1),
                (b + 10, column + b as u16 + 6, 1),
            ]
        })
        .collect()
}

#[test]
fn a_shifted_streak_matches_at_its_shift_with_all_pixels_overlapping() {
    let left = occupancy(&streak(100));
    let right = occupancy(&streak(60));
    let matcher = RowMatcher::new(&left, &right, params());
    // Centred on (15, 105), the 19 x 19 neighbourhood holds the whole streak part within
    // ±9 columns and bins.
    assert!(matcher.overlaps(15, 105, 40) >= 10);
    assert_eq!(matcher.overlaps(15, 105, 41), 0);
    match matcher.match_cell(15, xt_key(105, 1)) {
        CellMatch::Matched {
            disparity_px,
            overlaps,
        } => {
            assert!((disparity_px - 40.0).abs() <= 0.5, "{disparity_px}");
            assert!(overlaps > 5);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn opposite_polarity_is_no_candidate_unless_polarity_is_ignored() {
    let left = occupancy(&streak(100));
    let off: Vec<_> = streak(60).into_iter().map(|(b, c, _)| (b, c, 0)).collect();
    let right = occupancy(&off);
    let matcher = RowMatcher::new(&left, &right, params());
    assert_eq!(
        matcher.match_cell(15, xt_key(105, 1)),
        CellMatch::Unmatched(Unmatched::NoCandidate)
    );
}

#[test]
fn a_repeated_pattern_is_ambiguous() {
    let left = occupancy(&streak(100));
    let mut twice = streak(60);
    twice.extend(streak(20));
    let right = occupancy(&twice);
    let matcher = RowMatcher::new(&left, &right, params());
    assert_eq!(
        matcher.match_cell(15, xt_key(105, 1)),
        CellMatch::Unmatched(Unmatched::Ambiguous)
    );
}

#[test]
fn a_unique_pair_is_taken_directly_only_when_allowed() {
    let left = occupancy(&[(5, 300, 1)]);
    let right = occupancy(&[(5, 280, 1)]);
    let matcher = RowMatcher::new(&left, &right, params());
    match matcher.match_cell(5, xt_key(300, 1)) {
        CellMatch::Matched { disparity_px, .. } => {
            assert!((disparity_px - 20.0).abs() <= OFFSET_TOLERANCE_PX)
        }
        other => panic!("{other:?}"),
    }
    let strict = MatchParams {
        accept_unique_pairs: false,
        ..params()
    };
    let matcher = RowMatcher::new(&left, &right, strict);
    assert_eq!(
        matcher.match_cell(5, xt_key(300, 1)),
        CellMatch::Unmatched(Unmatched::TooFewOverlaps)
    );
}

#[test]
fn candidates_in_neighbouring_bins_when_asked() {
    let left = occupancy(&[(5, 300, 1)]);
    let right = occupancy(&[(6, 280, 1)]);
    let same_bin = RowMatcher::new(&left, &right, params());
    assert_eq!(
        same_bin.match_cell(5, xt_key(300, 1)),
        CellMatch::Unmatched(Unmatched::NoCandidate)
    );
    let wider = MatchParams {
        candidate_bins: 1,
        ..params()
    };
    let matcher = RowMatcher::new(&left, &right, wider);
    assert!(matches!(
        matcher.match_cell(5, xt_key(300, 1)),
        CellMatch::Matched { .. }
    ));
}

#[test]
fn far_candidates_only_when_none_is_near() {
    // A slow edge: the right event of the left one (bin 5, column 300) comes 4 bins later.
    let left = occupancy(&[(5, 300, 1)]);
    let far_only = occupancy(&[(9, 270, 1)]);
    let near = MatchParams {
        candidate_bins: 1,
        ..params()
    };
    let fallback = MatchParams {
        fallback_candidate_bins: 5,
        ..near
    };
    assert_eq!(
        RowMatcher::new(&left, &far_only, near).match_cell(5, xt_key(300, 1)),
        CellMatch::Unmatched(Unmatched::NoCandidate)
    );
    let found = RowMatcher::new(&left, &far_only, fallback).match_cell(5, xt_key(300, 1));
    assert!(
        matches!(found, CellMatch::Matched { disparity_px, .. } if (disparity_px - 30.0).abs() <= OFFSET_TOLERANCE_PX),
        "{found:?}"
    );
    // A candidate within candidate_bins wins: the far one is not looked at.
    let both = occupancy(&[(6, 280, 1), (9, 270, 1)]);
    let found = RowMatcher::new(&left, &both, fallback).match_cell(5, xt_key(300, 1));
    assert!(
        matches!(found, CellMatch::Matched { disparity_px, .. } if (disparity_px - 20.0).abs() <= OFFSET_TOLERANCE_PX),
        "{found:?}"
    );
    // Beyond the fallback's reach: still no candidate.
    let too_far = occupancy(&[(11, 270, 1)]);
    assert_eq!(
        RowMatcher::new(&left, &too_far, fallback).match_cell(5, xt_key(300, 1)),
        CellMatch::Unmatched(Unmatched::NoCandidate)
    );
}

#[test]
fn equiangular_subpixel_offsets() {
    for (below, peak, above, expected) in [
        (2, 4, 2, 0.0),
        (0, 4, 4, 0.5),
        (4, 4, 0, -0.5),
        (2, 4, 3, 0.25),
        (3, 3, 3, 0.0),
    ] {
        let offset = subpixel_offset(below, peak, above);
        assert!(
            (offset - expected).abs() <= OFFSET_TOLERANCE_PX,
            "({below}, {peak}, {above}) → {offset}, expected {expected}"
        );
    }
}
