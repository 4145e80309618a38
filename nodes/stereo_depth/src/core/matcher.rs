//! Event correlation in one rectified row (paper §3.1.2): the row's events of both
//! cameras over a window form xt images (column × time bin); in the yt image a left and a
//! right event that share the row and the time bin are candidates for one another. A
//! unique candidate pair is taken directly; otherwise the pairing whose xt
//! neighbourhoods overlap most wins, if it overlaps in more than `min_overlaps` pixels.
//! Beyond the paper: a tie between disparities more than one pixel apart is rejected, the
//! chosen right event must choose the same disparity back (left-right consistency), and
//! the disparity is refined to sub-pixel precision from the overlaps at d ± 1.

/// How events are paired (validated in `config.rs`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchParams {
    /// Side of the square xt neighbourhood (columns and time bins), odd.
    pub neighbourhood_px: u16,
    /// A pairing is accepted when its neighbourhoods overlap in more pixels than this.
    pub min_overlaps: u32,
    /// Smallest disparity searched (px), from the largest depth.
    pub min_disparity_px: i32,
    /// Largest disparity searched (px), from the smallest depth.
    pub max_disparity_px: i32,
    /// Right events this many time bins before or after the left event's bin are
    /// candidates too (0: the same yt pixel only, as in the paper).
    pub candidate_bins: u32,
    /// A left event without a candidate within `candidate_bins` looks this many bins away
    /// (no fallback when ≤ `candidate_bins`): a slow edge crosses the two cameras' pixel
    /// grids up to one pixel's travel time apart.
    pub fallback_candidate_bins: u32,
    /// Pair events of equal polarity only; the xt images are then per polarity.
    pub match_polarity: bool,
    /// Take a unique candidate pair directly.
    pub accept_unique_pairs: bool,
    /// Require the chosen right event to choose the same disparity back.
    pub left_right_check: bool,
    /// Largest difference (px) between the left's and the right's choice.
    pub left_right_tolerance_px: i32,
    /// Refine the disparity from the overlaps at d − 1 and d + 1.
    pub subpixel_disparity: bool,
}

/// One event of a row, binned: time bin within the window, xt key
/// (`2 · rounded rectified column + polarity`, polarity 0 when polarity is not matched),
/// and its index in the window's event array.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct BinnedEvent {
    pub bin: u32,
    pub key: u16,
    pub event: u32,
}

/// The xt key of `column` with `polarity` (0 or 1).
pub fn xt_key(column: u16, polarity: u8) -> u16 {
    (column << 1) | u16::from(polarity & 1)
}

/// The occupied xt pixels of one row of one camera: per time bin the sorted, distinct
/// keys (column and polarity) that saw an event.
#[derive(Debug, Default)]
pub struct RowOccupancy {
    /// `keys[bin_start[b]..bin_start[b + 1]]` are the keys of bin `b`.
    bin_start: Vec<u32>,
    keys: Vec<u16>,
}

impl RowOccupancy {
    /// Builds the occupancy of `events`, sorted by (bin, key), over `bins` time bins.
    pub fn build(events: &[BinnedEvent], bins: u32) -> Self {
        let mut bin_start = Vec::with_capacity(bins as usize + 1);
        let mut keys = Vec::with_capacity(events.len());
        let mut next = events.iter().peekable();
        for b in 0..bins {
            bin_start.push(keys.len() as u32);
            while let Some(e) = next.next_if(|e| e.bin == b) {
                if keys.len() as u32 == bin_start[b as usize] || keys.last() != Some(&e.key) {
                    keys.push(e.key);
                }
            }
        }
        bin_start.push(keys.len() as u32);
        RowOccupancy { bin_start, keys }
    }

    fn bins(&self) -> u32 {
        self.bin_start.len().saturating_sub(1) as u32
    }

    /// The sorted distinct keys of time bin `bin` (empty outside the window).
    pub fn keys(&self, bin: u32) -> &[u16] {
        let b = bin as usize;
        match (self.bin_start.get(b), self.bin_start.get(b + 1)) {
            (Some(&start), Some(&end)) => &self.keys[start as usize..end as usize],
            _ => &[],
        }
    }

    /// The keys of `bin` whose column lies within `[low, high]`.
    fn keys_in(&self, bin: u32, low: i32, high: i32) -> &[u16] {
        let keys = self.keys(bin);
        let from = keys.partition_point(|&k| i32::from(k) < 2 * low);
        let to = keys.partition_point(|&k| i32::from(k) <= 2 * high + 1);
        &keys[from..to.max(from)]
    }
}

/// Why a left event got no 3D point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unmatched {
    /// No right event in the same row and time bin(s) within the disparity range.
    NoCandidate,
    /// The best pairing's neighbourhoods overlap in `min_overlaps` pixels or fewer.
    TooFewOverlaps,
    /// Two disparities more than a pixel apart overlap equally well.
    Ambiguous,
    /// The chosen right event prefers another disparity.
    LeftRightInconsistent,
}

/// The outcome for one occupied left xt pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CellMatch {
    Matched {
        /// Rectified x_left − x_right (px), sub-pixel when enabled.
        disparity_px: f64,
        /// Overlapping xt pixels of the chosen pairing.
        overlaps: u32,
    },
    Unmatched(Unmatched),
}

/// Matches the occupied xt pixels of one row of the left camera against the right.
#[derive(Debug)]
pub struct RowMatcher<'a> {
    left: &'a RowOccupancy,
    right: &'a RowOccupancy,
    params: MatchParams,
    half: i32,
}

impl<'a> RowMatcher<'a> {
    /// A matcher of `left` against `right` (the same row and window).
    pub fn new(left: &'a RowOccupancy, right: &'a RowOccupancy, params: MatchParams) -> Self {
        RowMatcher {
            left,
            right,
            params,
            half: i32::from(params.neighbourhood_px / 2),
        }
    }

    /// Pixels where the left neighbourhood centred at (`bin`, `left_column`) and the
    /// right neighbourhood centred at (`bin`, `left_column − disparity`) are both occupied
    /// (with the same polarity when polarity is matched).
    pub fn overlaps(&self, bin: u32, left_column: i32, disparity: i32) -> u32 {
        let h = self.half;
        let first = bin.saturating_sub(h as u32);
        let last = (bin + h as u32).min(self.left.bins().saturating_sub(1));
        let (low, high) = (left_column - h, left_column + h);
        let shift = 2 * disparity;
        let mut count = 0;
        for b in first..=last {
            let l = self.left.keys_in(b, low, high);
            if l.is_empty() {
                continue;
            }
            let r = self.right.keys_in(b, low - disparity, high - disparity);
            let (mut i, mut j) = (0, 0);
            while i < l.len() && j < r.len() {
                let (a, c) = (i32::from(l[i]), i32::from(r[j]) + shift);
                match a.cmp(&c) {
                    std::cmp::Ordering::Equal => {
                        count += 1;
                        i += 1;
                        j += 1;
                    }
                    std::cmp::Ordering::Less => i += 1,
                    std::cmp::Ordering::Greater => j += 1,
                }
            }
        }
        count
    }

    /// The best of `candidates` (left column, disparity), the smaller disparity on equal
    /// overlaps: (disparity, overlaps, whether a disparity more than a pixel away ties).
    fn best(
        &self,
        bin: u32,
        candidates: impl Iterator<Item = (i32, i32)>,
    ) -> Option<(i32, u32, bool)> {
        let mut best: Option<(i32, u32)> = None;
        let mut tied_far = false;
        for (left_column, disparity) in candidates {
            let score = self.overlaps(bin, left_column, disparity);
            match best {
                None => best = Some((disparity, score)),
                Some((_, s)) if score > s => {
                    tied_far = false;
                    best = Some((disparity, score));
                }
                Some((d, s)) if score == s && (disparity - d).abs() > 1 => tied_far = true,
                Some(_) => {}
            }
        }
        best.map(|(d, s)| (d, s, tied_far))
    }

    /// The bins within `reach` of `bin`.
    fn candidate_bins(&self, bin: u32, reach: u32) -> std::ops::RangeInclusive<u32> {
        bin.saturating_sub(reach)..=(bin + reach).min(self.left.bins().saturating_sub(1))
    }

    /// Columns of `occupancy` within `[low, high]` with the polarity of `key`, over the
    /// bins within `reach` of `bin`, sorted and distinct.
    fn candidates(
        &self,
        occupancy: &RowOccupancy,
        bin: u32,
        key: u16,
        (low, high): (i32, i32),
        reach: u32,
    ) -> Vec<i32> {
        let polarity = key & 1;
        let mut columns = Vec::new();
        for b in self.candidate_bins(bin, reach) {
            columns.extend(
                occupancy
                    .keys_in(b, low, high)
                    .iter()
                    .filter(|&&k| k & 1 == polarity)
                    .map(|&k| i32::from(k >> 1)),
            );
        }
        columns.sort_unstable();
        columns.dedup();
        columns
    }

    /// Whether the bins within `reach` of `bin` hold at most one pixel of `occupancy`
    /// with the polarity of `key` in the whole row (asked only for a single candidate, so
    /// the count stops at two).
    fn alone_in_row(&self, occupancy: &RowOccupancy, bin: u32, key: u16, reach: u32) -> bool {
        self.candidate_bins(bin, reach)
            .flat_map(|b| occupancy.keys(b).iter())
            .filter(|&&k| k & 1 == key & 1)
            .nth(1)
            .is_none()
    }

    /// Matches the left xt pixel (`bin`, `key`).
    pub fn match_cell(&self, bin: u32, key: u16) -> CellMatch {
        let p = &self.params;
        let xl = i32::from(key >> 1);
        let range = (xl - p.max_disparity_px, xl - p.min_disparity_px);
        let mut reach = p.candidate_bins;
        let mut right_columns = self.candidates(self.right, bin, key, range, reach);
        if right_columns.is_empty() && p.fallback_candidate_bins > reach {
            reach = p.fallback_candidate_bins;
            right_columns = self.candidates(self.right, bin, key, range, reach);
        }
        // Tried smallest disparity (largest right column) first.
        let Some((disparity, overlaps, tied_far)) =
            self.best(bin, right_columns.iter().rev().map(|&xr| (xl, xl - xr)))
        else {
            return CellMatch::Unmatched(Unmatched::NoCandidate);
        };
        // Unique: one candidate column, this left pixel alone in its bin (it is there, so
        // at most one) and the right pixel alone in the searched bins.
        let unique = right_columns.len() == 1
            && self.alone_in_row(self.left, bin, key, 0)
            && self.alone_in_row(self.right, bin, key, reach);
        if !(unique && p.accept_unique_pairs) {
            if overlaps <= p.min_overlaps {
                return CellMatch::Unmatched(Unmatched::TooFewOverlaps);
            }
            if tied_far {
                return CellMatch::Unmatched(Unmatched::Ambiguous);
            }
            if p.left_right_check {
                let xr = xl - disparity;
                let left_columns = self.candidates(
                    self.left,
                    bin,
                    key,
                    (xr + p.min_disparity_px, xr + p.max_disparity_px),
                    reach,
                );
                let back = self.best(bin, left_columns.iter().map(|&c| (c, c - xr)));
                let consistent = match back {
                    Some((d, s, _)) => {
                        (d - disparity).abs() <= p.left_right_tolerance_px || s == overlaps
                    }
                    None => false,
                };
                if !consistent {
                    return CellMatch::Unmatched(Unmatched::LeftRightInconsistent);
                }
            }
        }
        let mut disparity_px = f64::from(disparity);
        if p.subpixel_disparity && overlaps > 0 {
            let below = self.overlaps(bin, xl, disparity - 1);
            let above = self.overlaps(bin, xl, disparity + 1);
            disparity_px += subpixel_offset(below, overlaps, above);
        }
        if disparity_px <= 0.0 {
            return CellMatch::Unmatched(Unmatched::NoCandidate);
        }
        CellMatch::Matched {
            disparity_px,
            overlaps,
        }
    }
}

/// The sub-pixel offset of a correlation peak from its scores at d − 1, d, d + 1, by the
/// equiangular (V-shaped) fit: the overlap of two binary blobs falls off linearly with
/// their shift, so a V fits it better than a parabola. Within [−0.5, 0.5].
pub fn subpixel_offset(below: u32, peak: u32, above: u32) -> f64 {
    let (b, c, a) = (f64::from(below), f64::from(peak), f64::from(above));
    let denominator = 2.0 * (c - b.min(a));
    if denominator <= 0.0 {
        return 0.0;
    }
    ((a - b) / denominator).clamp(-0.5, 0.5)
}
