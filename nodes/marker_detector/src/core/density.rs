//! The spatio-temporal density filter: an ON event is kept when at least
//! `min_neighbours` other ON events fell in its 8-connected neighbourhood during the
//! `window_us` before it (a causal window: no look-ahead, no buffering, output in input
//! order).
//!
//! Each pixel remembers its last `min_neighbours` event times (a neighbour can supply all
//! the support alone). Three arrays over a padded grid (a one-pixel border that is never
//! written, so neighbours need no bounds checks; three neighbours per row read from one
//! slice):
//! - a one-byte **tick** per pixel, the newest time in units of `2^k ≥ window` µs modulo
//!   256 (≈0.9 MB for 1280×720, about the size of a core's L2 cache). A neighbour whose
//!   tick is neither the current one nor the one before cannot have fired within the
//!   window, so an event whose eight neighbours all fail that test (background noise) is
//!   dropped after reading three short rows of bytes; a tick that passes (a recent event,
//!   or one 256 ticks older by chance) sends the event to the exact check;
//! - the exact **newest** time per pixel (`u32` µs from an origin), read by the exact check;
//! - the **older** times, a ring of `min_neighbours - 1` slots per pixel (in no order:
//!   a check counts every slot within the window), read only for neighbours whose newest
//!   time is within the window, and written only when the pixel itself fired within the
//!   window: a time older than a
//!   window before `now` can never count again (input in time order), so a quiet pixel's
//!   event writes its tick and newest time and nothing else.

/// Times are stored relative to an origin, as `u32` microseconds; `0` means "never".
type StoredTime = u32;

/// Stored times are rebased before they would reach this value (≈71 minutes).
const REBASE_AT_US: i64 = (u32::MAX as i64) - 1;

/// The eight neighbour offsets, as (dx, dy).
const NEIGHBOURS: [(isize, isize); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// Streaming density filter over a `width × height` sensor. Feed events in time order.
#[derive(Debug, Clone)]
pub struct DensityFilter {
    width: usize,
    height: usize,
    /// Row length of the padded grid (`width + 2`): the one-pixel border is never
    /// written, so neighbours need no bounds checks.
    stride: usize,
    window_us: u32,
    min_neighbours: u32,
    /// Older times kept per pixel besides the newest (`min_neighbours - 1`).
    older_depth: usize,
    /// Newest event time per padded pixel, in ticks of `2^tick_shift` µs, modulo 256.
    ticks: Vec<u8>,
    /// `2^tick_shift ≥ window_us`, so an event within the window is at most one tick old.
    tick_shift: u32,
    /// Newest event time per padded pixel.
    newest: Vec<StoredTime>,
    /// Older event times per padded pixel, a ring of `older_depth` slots each. It holds
    /// the pixel's latest `older_depth` times before the newest among those that were
    /// within a window of the next event; the rest (stale, overwritten or never set)
    /// are more than a window old and never count.
    older: Vec<StoredTime>,
    /// Next ring slot to write per padded pixel (`< older_depth ≤ 63`).
    heads: Vec<u8>,
    /// Event time (µs) that stored time 0 stands for; set by the first event.
    origin_us: Option<i64>,
}

impl DensityFilter {
    /// A filter for a `width × height` sensor keeping events with at least
    /// `min_neighbours` (≥ 1) neighbour events in the last `window_us` (≥ 1) µs.
    pub fn new(width: u16, height: u16, window_us: u32, min_neighbours: u32) -> Self {
        let (width, height) = (usize::from(width), usize::from(height));
        let stride = width + 2;
        let cells = stride * (height + 2);
        let min_neighbours = min_neighbours.max(1);
        let older_depth = (min_neighbours - 1) as usize;
        let window_us = window_us.max(1);
        DensityFilter {
            width,
            height,
            stride,
            window_us,
            min_neighbours,
            older_depth,
            ticks: vec![0; cells],
            tick_shift: u32::BITS - (window_us - 1).leading_zeros(),
            newest: vec![0; cells],
            older: vec![0; cells * older_depth],
            heads: vec![0; if older_depth > 0 { cells } else { 0 }],
            origin_us: None,
        }
    }

    /// Sensor width (px).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Sensor height (px).
    pub fn height(&self) -> usize {
        self.height
    }

    /// Forgets every stored time.
    pub fn clear(&mut self) {
        self.ticks.fill(0);
        self.newest.fill(0);
        self.older.fill(0);
        self.heads.fill(0);
        self.origin_us = None;
    }

    /// Stored time of `t_us`, rebasing (and forgetting) when the range is exhausted.
    #[inline]
    fn stored(&mut self, t_us: i64) -> StoredTime {
        // The origin lies more than a window before the first event so that "never" (0)
        // is always outside the window.
        let lead = i64::from(self.window_us) + 1;
        let origin = *self.origin_us.get_or_insert(t_us - lead);
        let rel = t_us - origin;
        if (0..REBASE_AT_US).contains(&rel) {
            return rel as StoredTime;
        }
        // Far past the range (or a jump back in time): a fresh start costs one window.
        self.clear();
        self.origin_us = Some(t_us - lead);
        lead as StoredTime
    }

    /// Whether the event at (`x`, `y`, `t_us`) has enough support; records it either
    /// way. Events outside the sensor are not kept and not recorded.
    #[inline]
    pub fn keep(&mut self, t_us: i64, x: u16, y: u16) -> bool {
        let (x, y) = (usize::from(x), usize::from(y));
        if x >= self.width || y >= self.height {
            return false;
        }
        let now = self.stored(t_us);
        // Padded index of the pixel's upper-left neighbour; the pixel is at `+ stride + 1`.
        let corner = y * self.stride + x;
        let tick = self.tick(now);
        let supported = self.may_have_support(corner, tick) && self.support_reaches(corner, now);
        self.record(corner + self.stride + 1, now, tick);
        supported
    }

    /// Tick of a stored time (modulo 256: the truncation is intended).
    #[inline]
    fn tick(&self, t: StoredTime) -> u8 {
        t.checked_shr(self.tick_shift).unwrap_or(0) as u8
    }

    /// False when no neighbour of `corner + stride + 1` can have fired within the window:
    /// an event `≤ 2^tick_shift` µs old is at most one tick behind `tick`.
    #[inline]
    fn may_have_support(&self, corner: usize, tick: u8) -> bool {
        let stride = self.stride;
        let row = |start: usize| self.ticks.get(start..start + 3);
        let (Some(top), Some(mid), Some(bottom)) =
            (row(corner), row(corner + stride), row(corner + 2 * stride))
        else {
            return false;
        };
        let near = |t: u8| tick.wrapping_sub(t) <= 1;
        near(top[0])
            | near(top[1])
            | near(top[2])
            | near(mid[0])
            | near(mid[2])
            | near(bottom[0])
            | near(bottom[1])
            | near(bottom[2])
    }

    /// Whether the eight neighbours around `corner + stride + 1` hold at least
    /// `min_neighbours` times within the window before `now`.
    #[inline]
    fn support_reaches(&self, corner: usize, now: StoredTime) -> bool {
        let window = self.window_us;
        let stride = self.stride;
        // A time after `now` (events slightly out of order) wraps to a large value and
        // does not count.
        let recent = |t: StoredTime| now.wrapping_sub(t) <= window;
        // First pass: the newest time of each neighbour, one 3-wide slice per row.
        let row = |start: usize| self.newest.get(start..start + 3);
        let (Some(top), Some(mid), Some(bottom)) =
            (row(corner), row(corner + stride), row(corner + 2 * stride))
        else {
            return false;
        };
        // In NEIGHBOURS order.
        let flags = [
            recent(top[0]),
            recent(top[1]),
            recent(top[2]),
            recent(mid[0]),
            recent(mid[2]),
            recent(bottom[0]),
            recent(bottom[1]),
            recent(bottom[2]),
        ];
        let n_recent = flags.iter().filter(|&&f| f).count();
        let need = self.min_neighbours as usize;
        if n_recent >= need {
            return true;
        }
        if n_recent == 0 || self.older_depth == 0 {
            return false;
        }
        // Second pass: older times of the neighbours that fired recently (each slot
        // within the window is one more event, the ring's order does not matter).
        let centre = corner + stride + 1;
        let mut count = n_recent;
        for (offset, _) in NEIGHBOURS.iter().zip(flags).filter(|(_, f)| *f) {
            let j = centre.wrapping_add_signed(offset.1 * stride as isize + offset.0);
            let start = j * self.older_depth;
            if let Some(times) = self.older.get(start..start + self.older_depth) {
                count += times.iter().filter(|&&t| recent(t)).count();
                if count >= need {
                    return true;
                }
            }
        }
        false
    }

    #[inline]
    fn record(&mut self, cell: usize, now: StoredTime, tick: u8) {
        let (Some(own_tick), Some(slot)) = (self.ticks.get_mut(cell), self.newest.get_mut(cell))
        else {
            return;
        };
        let quiet = tick.wrapping_sub(std::mem::replace(own_tick, tick)) > 1;
        if quiet || self.older_depth == 0 {
            // The previous time (if any) is more than a window old: no need to read it.
            *slot = now;
            return;
        }
        let previous = std::mem::replace(slot, now);
        // A previous time more than a window before `now` can never count again, nor can
        // the older ones behind it: they stay as stale entries, skipped by the check.
        let stale = previous.saturating_add(self.window_us) < now;
        if !stale {
            let start = cell * self.older_depth;
            if let (Some(head), Some(times)) = (
                self.heads.get_mut(cell),
                self.older.get_mut(start..start + self.older_depth),
            ) {
                let slot = usize::from(*head);
                if let Some(t) = times.get_mut(slot) {
                    *t = previous;
                }
                *head = if slot + 1 >= self.older_depth {
                    0
                } else {
                    (slot + 1) as u8
                };
            }
        }
    }

    /// Filters a batch: appends the index of every kept event to `kept`.
    pub fn filter_batch(&mut self, t_us: &[i64], x: &[u16], y: &[u16], kept: &mut Vec<u32>) {
        for (i, ((&t, &x), &y)) in t_us.iter().zip(x).zip(y).enumerate() {
            if self.keep(t, x, y) {
                kept.push(i as u32);
            }
        }
    }
}

/// The rule written the obvious way (every neighbour's full history), for tests and the
/// benchmark's cross-check.
#[derive(Debug, Clone)]
pub struct ReferenceDensityFilter {
    width: usize,
    height: usize,
    window_us: i64,
    min_neighbours: usize,
    history: Vec<Vec<i64>>,
}

impl ReferenceDensityFilter {
    /// The same rule as [`DensityFilter::new`].
    pub fn new(width: u16, height: u16, window_us: u32, min_neighbours: u32) -> Self {
        let (width, height) = (usize::from(width), usize::from(height));
        ReferenceDensityFilter {
            width,
            height,
            window_us: i64::from(window_us.max(1)),
            min_neighbours: min_neighbours.max(1) as usize,
            history: vec![Vec::new(); width * height],
        }
    }

    /// Whether the event is kept (and records it).
    pub fn keep(&mut self, t_us: i64, x: u16, y: u16) -> bool {
        let (x, y) = (usize::from(x), usize::from(y));
        if x >= self.width || y >= self.height {
            return false;
        }
        let mut count = 0;
        for (dx, dy) in NEIGHBOURS {
            let (Some(nx), Some(ny)) = (x.checked_add_signed(dx), y.checked_add_signed(dy)) else {
                continue;
            };
            if nx >= self.width || ny >= self.height {
                continue;
            }
            count += self.history[ny * self.width + nx]
                .iter()
                .filter(|&&t| t <= t_us && t_us - t <= self.window_us)
                .count();
        }
        self.history[y * self.width + x].push(t_us);
        count >= self.min_neighbours
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn six_neighbours_within_the_window_keep_an_event() {
        let mut f = DensityFilter::new(10, 10, 500, 6);
        let ring = [(4, 4), (5, 4), (6, 4), (4, 5), (6, 5), (4, 6)];
        for (i, &(x, y)) in ring.iter().enumerate() {
            assert!(!f.keep(1000 + i as i64, x, y), "fewer than six before it");
        }
        assert!(f.keep(1100, 5, 5), "six neighbours within 0.5 ms");
        // 1.2 ms later the support has expired.
        assert!(!f.keep(2300, 5, 5));
    }

    /// A small seeded generator (64-bit LCG, high bits), so the test needs no crate.
    struct Lcg(u64);

    impl Lcg {
        fn below(&mut self, n: u64) -> u64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 33) % n
        }
    }

    #[test]
    fn same_decisions_as_the_reference_on_dense_and_sparse_input() {
        // Bursts on a small sensor (many kept events, neighbours with long histories)
        // alternating with quiet gaps longer than the window (stale histories).
        // (window, events needed, largest step between events in µs, seed): steps chosen
        // so that about as many events are kept as dropped.
        for (window_us, min_neighbours, max_step_us, seed) in [
            (500, 6, 16, 1),
            (50, 3, 4, 2),
            (200, 1, 60, 3),
            (800, 12, 20, 4),
        ] {
            let mut rng = Lcg(seed);
            let mut fast = DensityFilter::new(6, 5, window_us, min_neighbours);
            let mut reference = ReferenceDensityFilter::new(6, 5, window_us, min_neighbours);
            let (mut t, mut kept) = (1_000_i64, 0_usize);
            let events = 40_000;
            for i in 0..events {
                t += if rng.below(200) == 0 {
                    2_000
                } else {
                    rng.below(max_step_us + 1) as i64
                };
                // Mostly inside the sensor, a few on or past its edges.
                let x = rng.below(7) as u16;
                let y = rng.below(6) as u16;
                let (a, b) = (fast.keep(t, x, y), reference.keep(t, x, y));
                assert_eq!(
                    a, b,
                    "event {i} at ({x}, {y}, {t} µs), window {window_us}, need {min_neighbours}"
                );
                kept += usize::from(a);
            }
            // Both outcomes must occur often, or the comparison proves little.
            assert!(
                kept > events / 20 && kept < events * 19 / 20,
                "kept {kept} of {events}"
            );
        }
    }

    #[test]
    fn ticks_that_wrap_around_do_not_pass_old_events_as_recent() {
        // 0.5 ms window: ticks of 512 µs, so equal ticks recur every 256 × 512 µs.
        const TICK_CYCLE_US: i64 = 256 * 512;
        let mut rng = Lcg(7);
        let mut fast = DensityFilter::new(4, 4, 500, 2);
        let mut reference = ReferenceDensityFilter::new(4, 4, 500, 2);
        let (mut t, mut kept) = (1_000_i64, 0_usize);
        for i in 0..20_000 {
            // Short steps (real support) and jumps of one tick cycle ± 1.2 ms (old events
            // whose ticks look recent).
            t += if rng.below(8) == 0 {
                TICK_CYCLE_US - 1_200 + rng.below(2_400) as i64
            } else {
                rng.below(40) as i64
            };
            let (x, y) = (rng.below(4) as u16, rng.below(4) as u16);
            let (a, b) = (fast.keep(t, x, y), reference.keep(t, x, y));
            assert_eq!(a, b, "event {i} at ({x}, {y}, {t} µs)");
            kept += usize::from(a);
        }
        assert!(kept > 1_000 && kept < 19_000, "kept {kept} of 20000");
        // A lone pair exactly one cycle apart: same tick, far outside the window.
        let mut f = DensityFilter::new(4, 4, 500, 1);
        assert!(!f.keep(10_000, 1, 1));
        assert!(!f.keep(10_000 + TICK_CYCLE_US, 2, 1));
    }

    #[test]
    fn one_busy_neighbour_can_supply_all_support() {
        let mut f = DensityFilter::new(10, 10, 500, 6);
        for i in 0..6 {
            f.keep(1000 + i * 10, 3, 3);
        }
        assert!(f.keep(1100, 4, 4));
        assert!(!f.keep(1100, 6, 6), "two pixels away is not a neighbour");
    }
}
