//! A coarse map of where track gates may reach, so that an event far from every track
//! skips the track list: per cell of `CELL_PX`×`CELL_PX` pixels, how many tracks (and how
//! many confirmed ones) have a gate whose bounding square, one pixel wider, overlaps it.
//! The map over-covers (a square around a disc, dead tracks until they are swept out),
//! never under-covers, so a zero count is proof that no gate holds the pixel and the
//! classes are those of a scan of every track.

/// Cell side as a power of two: 16 px, a little more than the default gate's radius, so
/// a gate overlaps 2–3 cells a side.
const CELL_SHIFT: u32 = 4;

/// How far a track's centre may move from where its cells were computed before they
/// must be computed again, px: the cells cover this much more than the gate.
pub(super) const CENTRE_SLACK_PX: f32 = 2.0;

/// Cells a track's gate overlaps: columns `x0..=x1`, rows `y0..=y1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Cells {
    x0: u16,
    y0: u16,
    x1: u16,
    y1: u16,
}

/// Track counts per cell.
#[derive(Debug, Clone)]
pub(super) struct GateGrid {
    cols: usize,
    rows: usize,
    /// Gate radius plus the pixel of slack, px.
    reach_px: f32,
    /// Tracks of any kind per cell.
    any: Vec<u8>,
    /// Confirmed tracks per cell.
    confirmed: Vec<u8>,
}

impl GateGrid {
    pub(super) fn new(width: usize, height: usize, radius_px: f64) -> Self {
        let cols = (width >> CELL_SHIFT) + 1;
        let rows = (height >> CELL_SHIFT) + 1;
        GateGrid {
            cols,
            rows,
            // The gate compares squared distances in f32; one pixel of slack covers its
            // rounding with room to spare; the centre may have moved by the slack since.
            reach_px: radius_px as f32 + 1.0 + CENTRE_SLACK_PX,
            any: vec![0; cols * rows],
            confirmed: vec![0; cols * rows],
        }
    }

    /// The cells the gate of a track centred within `CENTRE_SLACK_PX` of (x, y) (in x and
    /// in y) may reach.
    pub(super) fn cells(&self, x: f32, y: f32) -> Cells {
        let cell = |v: f32, count: usize| {
            // `as` saturates (negative and NaN to 0), then clamp into the grid.
            ((v.max(0.0) as usize) >> CELL_SHIFT).min(count - 1) as u16
        };
        Cells {
            x0: cell(x - self.reach_px, self.cols),
            y0: cell(y - self.reach_px, self.rows),
            x1: cell(x + self.reach_px, self.cols),
            y1: cell(y + self.reach_px, self.rows),
        }
    }

    /// Adds (`add`) or removes a track's cells.
    pub(super) fn mark(&mut self, cells: Cells, confirmed: bool, add: bool) {
        for row in cells.y0..=cells.y1 {
            for col in cells.x0..=cells.x1 {
                let i = usize::from(row) * self.cols + usize::from(col);
                if add {
                    self.any[i] += 1;
                    self.confirmed[i] += u8::from(confirmed);
                } else {
                    self.any[i] -= 1;
                    self.confirmed[i] -= u8::from(confirmed);
                }
            }
        }
    }

    fn index(&self, x: usize, y: usize) -> usize {
        (y >> CELL_SHIFT) * self.cols + (x >> CELL_SHIFT)
    }

    /// Whether some track's gate may hold pixel (x, y).
    pub(super) fn any_near(&self, x: usize, y: usize) -> bool {
        self.any[self.index(x, y)] > 0
    }

    /// Whether some confirmed track's gate may hold pixel (x, y).
    pub(super) fn confirmed_near(&self, x: usize, y: usize) -> bool {
        self.confirmed[self.index(x, y)] > 0
    }
}
