//! The classical insect/plant/noise classifier: pure, streaming, per camera.
//!
//! For each event, in order:
//! 1. **Noise**: it needs `min_support` other events in its 3×3 neighbourhood within
//!    `support_window_us` before it (a causal background-activity filter on the
//!    surface of last timestamps). Isolated events are noise.
//! 2. **Speed**: a plane `t = a·x + b·y + c` fitted to the last timestamps of its 5×5
//!    neighbourhood that lie within `plane_window_us` gives the local edge speed
//!    `1/‖(a, b)‖` (px/s; the normal flow of the edge, Benosman et al. 2014). Insects
//!    cross the image at hundreds to thousands of px/s; wind-swayed stems and flower
//!    heads oscillate slowly in place.
//! 3. **Revisits**: a fast event at a pixel whose previous burst of supported events
//!    ended less than `revisit_window_us` ago (bursts are separated by at least
//!    `revisit_gap_us` without a supported event there) is not taken as fast: a swaying
//!    plant sweeps the same pixels every sway period, and its edges, seen as texture
//!    flicker, often fit a steep (fast) plane; a flying insect crosses a pixel once.
//!    Noise events do not count as visits. The check runs before the plane fit, which it
//!    makes unnecessary for revisited events.
//! 4. **Tracks**: an insect is a compact blob. A fast event that falls in no track's gate
//!    (`track_radius_px` from its centre) starts a candidate; the fast events in its gate
//!    move its centre. At each power of two of its fast events from `confirm_events`
//!    on, once its centre has moved `confirm_travel_px`, the pixels with a supported
//!    event in the last `blob_window_us` within twice the radius are measured across
//!    the way it moved (and along their main axis): an insect is about its diameter
//!    wide whatever way it flies, a plant edge moves along its normal and so stretches
//!    across the motion (a stem, a petal's rim). Narrower than `max_blob_width_px`
//!    (standard deviation) `confirm_tests` times: the track is an insect; wider once: a
//!    plant edge (its events stay plant until it expires `confirm_window_us` after it
//!    started). The test keeps running at every doubling. Every event in a confirmed
//!    track's gate is **insect** (slow ones too: a hovering or landed insect moves
//!    slowly; unsupported ones too: an insect's edge pixel may lack neighbours) and
//!    moves the centre (unsupported ones do not). A track without a fast event for
//!    `rest_after_us` is at rest (landed, hovering): unsupported events count only
//!    within its rest reach — `rest_reach_spreads` times the RMS distance of its fast
//!    events from its centre, at least `rest_radius_px`, at most the gate — and they
//!    keep it alive (a landed insect on a slowly swaying flower fires sparsely). A track ends `insect_memory_us` after
//!    its last event or `hover_max_us` after its last fast one. The gate bounds what a
//!    hovering insect can take with it: a plant swaying next to it is insect only
//!    inside one gate, never chained from cell to cell. Otherwise supported events are
//!    **plant**.
//! 5. **Held classes** ([`HeldClassifier`], what the node runs): an event given to a
//!    candidate still being tested (plant or noise so far) is held, with every event
//!    after it, until the candidate is decided or `hold_us` has passed; if the candidate
//!    is confirmed, its held events become insect (an insect's first events, before its
//!    second blob test, are no longer lost). [`Classifier::classify`] alone gives the
//!    classes as they come.

mod grid;
mod hold;

use grid::{Cells, GateGrid};
pub use hold::{HeldClassifier, HeldEvent};

/// What an event is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventClass {
    /// Isolated: sensor noise.
    Noise = 0,
    /// Supported but slow and not near an insect: plant motion (or other scene motion).
    Plant = 1,
    /// An insect.
    Insect = 2,
}

/// The classifier's settings (validated in `config.rs`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassifierSettings {
    pub support_window_us: i64,
    pub min_support: u32,
    pub plane_window_us: i64,
    pub min_plane_points: u32,
    pub min_insect_speed_px_s: f64,
    pub insect_memory_us: i64,
    pub hover_max_us: i64,
    /// A confirmed track without a fast event for this long is at rest.
    pub rest_after_us: i64,
    /// Unsupported events this close to the centre of a track at rest are insect and
    /// keep it alive (0: unsupported events never keep a track alive).
    pub rest_radius_px: f64,
    /// ...or, when larger (and within the gate), this many times the RMS distance of the
    /// track's fast events from its centre (0: `rest_radius_px` alone).
    pub rest_reach_spreads: f64,
    /// A new track, once confirmed, ends every confirmed track within this distance of
    /// its first fast event that it moves away from and that has had no fast event for
    /// `TAKEOFF_QUIET_US`: those are what an insect that took off left behind (0: never).
    pub takeoff_radius_px: f64,
    /// A confirmed track whose centre slow events have moved farther than this from
    /// where it was at its last fast event ends (0: never).
    pub slow_drift_max_px: f64,
    pub revisit_gap_us: i64,
    pub revisit_window_us: i64,
    pub track_radius_px: f64,
    pub confirm_events: u32,
    pub confirm_travel_px: f64,
    pub confirm_window_us: i64,
    pub confirm_tests: u32,
    pub blob_window_us: i64,
    pub max_blob_width_px: f64,
    /// Longest time the held classifier ([`HeldClassifier`]) keeps an event whose
    /// candidate track is still being tested (0: no holding, classes as they come).
    pub hold_us: i64,
    /// Most events the held classifier keeps at once (bounded memory in bursts).
    pub max_held_events: usize,
}

/// Most insect tracks kept at once (bounded memory; a fast event that would start one
/// more is plant): far above the insects one camera sees at a time.
pub const MAX_TRACKS: usize = 64;

/// Weight of a fast (flying) event in a track's centre (exponential moving average):
/// ≈ the last 10 events, the leading edge of a blob a few pixels wide.
const FAST_WEIGHT: f32 = 0.1;
/// Weight of a slow event in a track's centre: a hovering or landed insect drifts slowly,
/// and a plant edge inside the gate should pull it little.
const SLOW_WEIGHT: f32 = 0.02;

/// Weight of a fast event in a track's spread (exponential moving average over ≈ the
/// last 50 fast events: an insect's outline, not one edge).
const SPREAD_WEIGHT: f32 = 0.02;

/// A track left behind by a take-off has had no fast event for this long when the new
/// track of the flight is confirmed (a neighbour still flying has), µs.
const TAKEOFF_QUIET_US: i64 = 3000;
/// ...and the new track moves away from it: the cosine between the new track's way from
/// its first fast event to its centre and the way from the old centre to that first event
/// is at least this (an insect arriving at a flower another one sits at moves towards it).
const TAKEOFF_MIN_COSINE: f32 = 0.5;

/// How often dead tracks are swept out of the list, µs.
const SWEEP_US: i64 = 1000;

/// One insect (or a candidate): a compact blob followed by its events.
#[derive(Debug, Clone, Copy)]
struct Track {
    x: f32,
    y: f32,
    /// Where its centre was at the last blob test (at first: where it started), px.
    birth_x: f32,
    birth_y: f32,
    /// Where its first fast event was, px.
    origin_x: f32,
    origin_y: f32,
    born_us: i64,
    last_us: i64,
    last_fast_us: i64,
    fast_events: u32,
    /// Mean squared distance of its fast events from its centre (exponential moving
    /// average), px²: the size of its blob while flying.
    spread_px2: f32,
    /// Its centre at its last fast event, px: slow events may drag it only
    /// `slow_drift_max_px` from there.
    anchor_x: f32,
    anchor_y: f32,
    confirmed: bool,
    /// Blob tests passed.
    passed: u32,
    /// Failed the blob test: plant until it expires (then a new candidate may be tested).
    rejected: bool,
    /// Serial number (diagnostics).
    id: u64,
    /// The cells of the gate grid it is counted in (with its `confirmed` state)...
    cells: Cells,
    /// ...computed for a centre here, px: they cover the gate of any centre within
    /// `grid::CENTRE_SLACK_PX` of it (a track moves a fraction of a pixel per event, so
    /// the cells are recomputed every few pixels instead of on every event).
    cells_x: f32,
    cells_y: f32,
}

/// Sentinel for "never" in the per-pixel planes (µs relative to the origin): further in
/// the past than any window (the longest, `revisit_window_ms` and `hover_max_ms`, are at
/// most 600 s, 6·10⁸ µs, below 2³⁰).
const NEVER: i32 = -(1 << 30);
/// The per-pixel planes hold 32-bit times relative to an origin (half the memory of 64
/// bits, so the planes of a 1280×720 sensor stay in cache); when an event is this far
/// past the origin, the origin moves to it and the planes are shifted (entries that fall
/// below `NEVER` become `NEVER`): once every ≈ 18 minutes of recording.
const REBASE_US: i64 = 1 << 30;

impl Track {
    /// A confirmed track lives `insect_memory_us` after its last event and `hover_max_us`
    /// after its last fast one; a candidate `confirm_window_us` after it started.
    fn alive(&self, t_us: i64, s: &ClassifierSettings) -> bool {
        if self.confirmed {
            t_us - self.last_us <= s.insect_memory_us && t_us - self.last_fast_us <= s.hover_max_us
        } else {
            t_us - self.born_us <= s.confirm_window_us
        }
    }
}

/// The streaming classifier of one camera; owns its per-pixel and per-cell buffers.
///
/// Per-event cost (the figures are in BENCHMARKS.md): the 3×3 support and the 5×5 plane
/// fit read 32-bit time rows directly away from the border (the border keeps a
/// clamped loop), window bounds are integer times computed once per event, the two
/// times the revisit check keeps per pixel share one 8-byte slot, and an event that is
/// not supported skips the track list unless a confirmed track's gate may reach its cell
/// of a coarse grid (likewise a supported one and any track).
#[derive(Debug, Clone)]
pub struct Classifier {
    settings: ClassifierSettings,
    width: usize,
    height: usize,
    /// Time the per-pixel planes are relative to, µs (`None` before the first event).
    origin_us: Option<i64>,
    /// Last event time per pixel (both polarities), µs from `origin_us`.
    last_us: Vec<i32>,
    /// Per pixel: the last supported (not noise) event, and the end of the burst of
    /// supported events before the current one, µs from `origin_us` (one slot: the
    /// revisit check reads and writes both).
    bursts: Vec<Burst>,
    /// Live tracks (confirmed insects and candidates), at most `MAX_TRACKS`.
    tracks: Vec<Track>,
    /// Where the tracks' gates may reach (each track counted in its cells).
    grid: GateGrid,
    /// `track_radius_px²`, the gate as the track stage compares it.
    gate_px2: f32,
    /// `rest_radius_px` squared.
    rest_px2: f32,
    /// `slow_drift_max_px` squared.
    drift_max_px2: f32,
    /// When dead tracks were last swept out, µs.
    swept_us: i64,
    /// Tracks started so far.
    tracks_started: u64,
    /// The track of the last event classified insect.
    last_track: Option<u64>,
    /// The candidate track the last event was given to, while it is being tested: its
    /// class becomes insect if that candidate is confirmed.
    last_candidate: Option<u64>,
    /// Candidates confirmed since the holder last took them (oldest first, at most
    /// `MAX_CONFIRMATIONS`).
    confirmations: Vec<u64>,
    /// Candidates decided so far (confirmed or failed a test): the holder looks again at
    /// what it holds when this moves.
    decisions: u64,
}

/// Most confirmations kept for the holder: far more than the tracks that can be
/// confirmed between two events (at most `MAX_TRACKS`).
const MAX_CONFIRMATIONS: usize = 2 * MAX_TRACKS;

/// The revisit state of one pixel, µs from the planes' origin.
#[derive(Debug, Clone, Copy)]
struct Burst {
    /// Last supported event.
    signal: i32,
    /// End of the burst before the current one.
    previous: i32,
}

/// `since` (µs from the origin) as a bound for 32-bit plane entries: `t >= bound` on an
/// `i32` entry equals `i64::from(t) >= since` (entries lie in `NEVER..REBASE_US`, inside
/// the clamped range).
fn bound_i32(since: i64) -> i32 {
    since.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
}

/// Points of the plane fit's 5×5 block, row by row, left to right.
const PLANE_POINTS: usize = 25;
/// Per point of the block: its column offset dx, row offset dy, and their products...
const PLANE_DX: [i32; PLANE_POINTS] = plane_weights(1, 0);
const PLANE_DY: [i32; PLANE_POINTS] = plane_weights(0, 1);
const PLANE_DX2: [i32; PLANE_POINTS] = plane_weights(2, 0);
const PLANE_DY2: [i32; PLANE_POINTS] = plane_weights(0, 2);
const PLANE_DXY: [i32; PLANE_POINTS] = plane_weights(1, 1);
/// ...and 1 for a neighbour, 0 for the centre (the event itself).
const PLANE_NEIGHBOUR: [i32; PLANE_POINTS] = {
    let mut w = [1; PLANE_POINTS];
    w[PLANE_POINTS / 2] = 0;
    w
};

/// `dx^px · dy^py` per point of the block.
const fn plane_weights(px: u32, py: u32) -> [i32; PLANE_POINTS] {
    let mut w = [0; PLANE_POINTS];
    let mut i = 0;
    while i < PLANE_POINTS {
        let (dx, dy) = ((i % 5) as i32 - 2, (i / 5) as i32 - 2);
        w[i] = dx.pow(px) * dy.pow(py);
        i += 1;
    }
    w
}

/// The speed `1/‖(a, b)‖` of the plane `t = a·dx + b·dy + c` from the sums of the
/// normal equations: `[n, Σdx, Σdy, Σdx², Σdy², Σdx·dy]` and `[Σt, Σdx·t, Σdy·t]`
/// (0 when the points are degenerate, infinite for a flat plane).
fn solve_plane(offsets: [i32; 6], times: [f64; 3]) -> f64 {
    let [n, sx, sy, sxx, syy, sxy] = offsets.map(f64::from);
    let [st, sxt, syt] = times;
    // Centre the sums and solve the 2×2 system for (a, b).
    let (mx, my, mt) = (sx / n, sy / n, st / n);
    let cxx = sxx - n * mx * mx;
    let cyy = syy - n * my * my;
    let cxy = sxy - n * mx * my;
    let cxt = sxt - n * mx * mt;
    let cyt = syt - n * my * mt;
    let det = cxx * cyy - cxy * cxy;
    if det.abs() < 1e-9 {
        return 0.0;
    }
    let a = (cyy * cxt - cxy * cyt) / det;
    let b = (cxx * cyt - cxy * cxt) / det;
    let gradient = (a * a + b * b).sqrt();
    if gradient <= 0.0 {
        return f64::INFINITY;
    }
    1.0 / gradient
}

impl Classifier {
    /// A classifier for a `width`×`height` sensor.
    pub fn new(settings: ClassifierSettings, width: u16, height: u16) -> Self {
        let (width, height) = (usize::from(width), usize::from(height));
        Classifier {
            settings,
            width,
            height,
            origin_us: None,
            last_us: vec![NEVER; width * height],
            bursts: vec![
                Burst {
                    signal: NEVER,
                    previous: NEVER,
                };
                width * height
            ],
            tracks: Vec::with_capacity(MAX_TRACKS),
            grid: GateGrid::new(width, height, settings.track_radius_px),
            gate_px2: (settings.track_radius_px * settings.track_radius_px) as f32,
            // Never beyond the gate (the gate grid proves events outside every gate).
            rest_px2: (settings
                .rest_radius_px
                .min(settings.track_radius_px)
                .powi(2)) as f32,
            drift_max_px2: (settings.slow_drift_max_px * settings.slow_drift_max_px) as f32,
            swept_us: i64::MIN / 4,
            tracks_started: 0,
            last_track: None,
            last_candidate: None,
            confirmations: Vec::new(),
            decisions: 0,
        }
    }

    /// Classifies one event (events must come in time order; `x`, `y` inside the
    /// sensor, which the decoder guarantees).
    pub fn classify(&mut self, t_us: i64, x: u16, y: u16) -> EventClass {
        let (x, y) = (usize::from(x), usize::from(y));
        if x >= self.width || y >= self.height {
            return EventClass::Noise;
        }
        // The settings this needs, not a copy of all of them (a memcpy per event).
        let (min_support, revisit_gap_us, revisit_window_us, min_speed_px_s, hold_us) = (
            self.settings.min_support,
            self.settings.revisit_gap_us,
            self.settings.revisit_window_us,
            self.settings.min_insect_speed_px_s,
            self.settings.hold_us,
        );
        let r = self.relative(t_us);
        let pixel = y * self.width + x;
        self.last_candidate = None;
        let supported = self.support(r, x, y) >= min_support;
        let class = if supported {
            let burst = &mut self.bursts[pixel];
            if r - i64::from(burst.signal) > revisit_gap_us {
                burst.previous = burst.signal;
            }
            burst.signal = r as i32;
            let revisited = r - i64::from(burst.previous) <= revisit_window_us;
            let fast = !revisited && self.speed_px_s(r, x, y) >= min_speed_px_s;
            self.track(t_us, x, y, fast)
        } else if self.grid.confirmed_near(x, y)
            && self.in_confirmed_track(t_us, x as f32, y as f32)
        {
            // An insect's edge pixel without enough neighbours yet (a small or thin
            // insect): taken for insect inside a confirmed track, without moving it.
            EventClass::Insect
        } else {
            if hold_us > 0 && self.grid.any_near(x, y) {
                // Inside a candidate's gate: noise unless the candidate is confirmed
                // (then, like the events in a confirmed gate, insect).
                self.last_candidate = self.candidate_at(t_us, x as f32, y as f32);
            }
            EventClass::Noise
        };
        self.last_us[pixel] = r as i32;
        class
    }

    /// `t_us` relative to the planes' origin (set by the first event, moved forward
    /// every `REBASE_US`), within the 32-bit range of the planes.
    fn relative(&mut self, t_us: i64) -> i64 {
        let origin = *self.origin_us.get_or_insert(t_us);
        let r = t_us - origin;
        if r < REBASE_US {
            // A clock far behind the origin (corrupt input) reads as "long ago".
            return r.max(i64::from(NEVER) + 1);
        }
        let shift = |e: i32| (i64::from(e) - r).max(i64::from(NEVER)) as i32;
        for e in self.last_us.iter_mut() {
            *e = shift(*e);
        }
        for b in self.bursts.iter_mut() {
            b.signal = shift(b.signal);
            b.previous = shift(b.previous);
        }
        self.origin_us = Some(t_us);
        0
    }

    /// Neighbours of (x, y) in its 3×3 neighbourhood with an event within
    /// `support_window_us` before `t_us` (µs from the origin).
    fn support(&self, t_us: i64, x: usize, y: usize) -> u32 {
        let since = bound_i32(t_us - self.settings.support_window_us);
        let w = self.width;
        if x == 0 || y == 0 || x + 1 >= w || y + 1 >= self.height {
            return self.support_at_border(since, x, y);
        }
        let c = y * w + x;
        let recent = |row: &[i32]| row.iter().map(|&t| u32::from(t >= since)).sum::<u32>();
        let (up, mid, down) = (
            &self.last_us[c - w - 1..c - w + 2],
            &self.last_us[c - 1..c + 2],
            &self.last_us[c + w - 1..c + w + 2],
        );
        recent(up) + recent(down) + u32::from(mid[0] >= since) + u32::from(mid[2] >= since)
    }

    /// `support` for a pixel on the sensor's border (the neighbourhood clamped).
    fn support_at_border(&self, since: i32, x: usize, y: usize) -> u32 {
        let mut count = 0;
        for ny in y.saturating_sub(1)..=(y + 1).min(self.height - 1) {
            let row = ny * self.width;
            for nx in x.saturating_sub(1)..=(x + 1).min(self.width - 1) {
                if (nx, ny) != (x, y) && self.last_us[row + nx] >= since {
                    count += 1;
                }
            }
        }
        count
    }

    /// Local normal-flow speed from a least-squares plane through the 5×5 surface of
    /// last timestamps (plus this event at the centre); 0 when too few points.
    ///
    /// The neighbours are visited row by row, left to right, and the time sums are
    /// accumulated in that order in `f64`: the same rounding, so the same speed, as the
    /// plain double loop of the first version. Away from the border the 5×5 block is
    /// read as five fixed rows, the points are counted first (too few: no fit), and a
    /// point outside the window adds an exact zero instead of a branch (`+0.0` to a sum
    /// that is never `-0.0`, `±0.0` to the offset sums: no bit changes). The offset sums
    /// (small integers) are exact in any order and are counted in integers.
    fn speed_px_s(&self, t_us: i64, x: usize, y: usize) -> f64 {
        let since = bound_i32(t_us - self.settings.plane_window_us);
        let w = self.width;
        let min_points = self.settings.min_plane_points as i32 + 1;
        if x < 2 || y < 2 || x + 2 >= w || y + 2 >= self.height {
            return self.speed_at_border(since, t_us, x, y, min_points);
        }
        // The 5×5 block row by row, left to right, as one flat array; the offset sums
        // are dot products with constant weight arrays.
        let mut times = [0i32; PLANE_POINTS];
        for (dy, row) in times.chunks_exact_mut(5).enumerate() {
            let start = (y + dy - 2) * w + x - 2;
            for (t, &last) in row.iter_mut().zip(&self.last_us[start..start + 5]) {
                *t = last;
            }
        }
        let mut valid = [0i32; PLANE_POINTS];
        for ((v, &t), &neighbour) in valid.iter_mut().zip(&times).zip(&PLANE_NEIGHBOUR) {
            // The centre is this event (in n with zero offsets), not a neighbour.
            *v = i32::from(t >= since) & neighbour;
        }
        let weighted = |weights: &[i32; PLANE_POINTS]| -> i32 {
            valid.iter().zip(weights).map(|(v, w)| v * w).sum()
        };
        let n = 1 + valid.iter().sum::<i32>();
        let (sx, sy) = (weighted(&PLANE_DX), weighted(&PLANE_DY));
        let (sxx, syy, sxy) = (
            weighted(&PLANE_DX2),
            weighted(&PLANE_DY2),
            weighted(&PLANE_DXY),
        );
        if n < min_points {
            return 0.0;
        }
        let (mut st, mut sxt, mut syt) = (0.0f64, 0.0f64, 0.0f64);
        for (i, (&t, &v)) in times.iter().zip(&valid).enumerate() {
            // Times relative to the event (seconds) keep the sums well conditioned.
            let dt = if v != 0 {
                (i64::from(t) - t_us) as f64 * 1e-6
            } else {
                0.0
            };
            st += dt;
            sxt += f64::from(PLANE_DX[i]) * dt;
            syt += f64::from(PLANE_DY[i]) * dt;
        }
        solve_plane([n, sx, sy, sxx, syy, sxy], [st, sxt, syt])
    }

    /// `speed_px_s` for a pixel within two of the sensor's border (the block clamped).
    fn speed_at_border(&self, since: i32, t_us: i64, x: usize, y: usize, min_points: i32) -> f64 {
        let (x0, x1) = (x.saturating_sub(2), (x + 2).min(self.width - 1));
        let (y0, y1) = (y.saturating_sub(2), (y + 2).min(self.height - 1));
        let (mut n, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (1i32, 0i32, 0i32, 0i32, 0, 0);
        let (mut st, mut sxt, mut syt) = (0.0f64, 0.0f64, 0.0f64);
        for ny in y0..=y1 {
            let dy = ny as i32 - y as i32;
            let row = &self.last_us[ny * self.width + x0..=ny * self.width + x1];
            for (nx, &t) in (x0..=x1).zip(row) {
                if t < since || (nx == x && dy == 0) {
                    continue;
                }
                let dx = nx as i32 - x as i32;
                let dt = (i64::from(t) - t_us) as f64 * 1e-6;
                n += 1;
                sx += dx;
                sy += dy;
                sxx += dx * dx;
                syy += dy * dy;
                sxy += dx * dy;
                st += dt;
                sxt += f64::from(dx) * dt;
                syt += f64::from(dy) * dt;
            }
        }
        if n < min_points {
            return 0.0;
        }
        solve_plane([n, sx, sy, sxx, syy, sxy], [st, sxt, syt])
    }

    /// The serial number of the track the last insect event belonged to (tracks are
    /// numbered from 0 as they start): which insect it was taken for, for diagnostics.
    pub fn last_track(&self) -> Option<u64> {
        self.last_track
    }

    /// Whether the candidate's recent events form a compact blob. The pixels with an
    /// event in the last `blob_window_us` within twice the track radius must be at most
    /// `max_blob_width_px` wide (standard deviation) across the way its centre went
    /// since the last test, and at most twice that long along their main axis. An
    /// insect is about its diameter wide whatever way it flies; a plant edge moves along
    /// its normal, so it stretches across the motion (a stem, a petal's rim) and past
    /// the window. The second bound catches a candidate whose centre slid along an edge
    /// (then "across" is the edge's motion).
    fn is_compact(&self, t_us: i64, k: &Track) -> bool {
        let (dx, dy) = (f64::from(k.x - k.birth_x), f64::from(k.y - k.birth_y));
        let norm = dx.hypot(dy);
        if norm <= 0.0 {
            return false;
        }
        let reach = 2.0 * self.settings.track_radius_px;
        let since = t_us - self.origin_us.unwrap_or(t_us) - self.settings.blob_window_us;
        let since = bound_i32(since);
        let (cx, cy) = (f64::from(k.x), f64::from(k.y));
        let x0 = (cx - reach).floor().max(0.0) as usize;
        let y0 = (cy - reach).floor().max(0.0) as usize;
        let x1 = ((cx + reach).ceil().max(0.0) as usize).min(self.width - 1);
        let y1 = ((cy + reach).ceil().max(0.0) as usize).min(self.height - 1);
        let (mut n, mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0);
        for y in y0..=y1 {
            let row = &self.bursts[y * self.width..(y + 1) * self.width];
            let ry = y as f64 - cy;
            for (x, b) in row.iter().enumerate().take(x1 + 1).skip(x0) {
                let rx = x as f64 - cx;
                if b.signal >= since && rx * rx + ry * ry <= reach * reach {
                    n += 1.0;
                    sx += rx;
                    sy += ry;
                    sxx += rx * rx;
                    sxy += rx * ry;
                    syy += ry * ry;
                }
            }
        }
        if n < 1.0 {
            return false;
        }
        let (mx, my) = (sx / n, sy / n);
        let (cxx, cxy, cyy) = (sxx / n - mx * mx, sxy / n - mx * my, syy / n - my * my);
        // Unit vector across the motion, and the variance along it.
        let (px, py) = (-dy / norm, dx / norm);
        let across = px * px * cxx + 2.0 * px * py * cxy + py * py * cyy;
        // The larger eigenvalue of the covariance: the variance along the main axis.
        let half_trace = 0.5 * (cxx + cyy);
        let major = half_trace + (0.25 * (cxx - cyy).powi(2) + cxy * cxy).sqrt();
        let width = self.settings.max_blob_width_px;
        across.max(0.0).sqrt() <= width && major.max(0.0).sqrt() <= 2.0 * width
    }

    /// The candidate track the last event was given to while it was being tested
    /// (`None` when the event went to no candidate, or the candidate had failed a test).
    pub fn last_candidate(&self) -> Option<u64> {
        self.last_candidate
    }

    /// Moves the serial numbers of the candidates confirmed since the last call to
    /// `into` (oldest first).
    pub fn take_confirmations(&mut self, into: &mut Vec<u64>) {
        into.append(&mut self.confirmations);
    }

    /// Candidates decided so far (confirmed, or failed a blob test).
    pub fn decisions(&self) -> u64 {
        self.decisions
    }

    /// While the candidate `id` is still being tested at `t_us` (alive, neither
    /// confirmed nor rejected): the last time it can be decided, µs (it expires after).
    pub fn candidate_deadline(&self, t_us: i64, id: u64) -> Option<i64> {
        let s = &self.settings;
        self.tracks
            .iter()
            .find(|k| k.id == id && !k.confirmed && !k.rejected && k.alive(t_us, s))
            .map(|k| k.born_us + s.confirm_window_us)
    }

    /// The nearest live candidate still being tested whose gate holds (x, y).
    fn candidate_at(&self, t_us: i64, x: f32, y: f32) -> Option<u64> {
        let s = &self.settings;
        let mut nearest: Option<(u64, f32)> = None;
        for k in &self.tracks {
            let d = (k.x - x) * (k.x - x) + (k.y - y) * (k.y - y);
            if d <= self.gate_px2
                && !k.confirmed
                && !k.rejected
                && nearest.is_none_or(|(_, best)| d < best)
                && k.alive(t_us, s)
            {
                nearest = Some((k.id, d));
            }
        }
        nearest.map(|(id, _)| id)
    }

    /// Whether (x, y) lies in the gate of a confirmed, live track.
    ///
    /// While the track is flying the event may lie anywhere in its gate; at rest (no fast
    /// event for `rest_after_us`) only within its rest reach (`rest_reach_spreads` times
    /// its spread, at least `rest_radius_px`, at most the gate), and then it keeps the
    /// track alive: a landed insect moves only with its slowly swaying flower and fires
    /// few events, most without neighbours, and the gate around it is mostly flower.
    fn in_confirmed_track(&mut self, t_us: i64, x: f32, y: f32) -> bool {
        let s = &self.settings;
        let (gate, rest) = (self.gate_px2, self.rest_px2);
        let spreads2 = (s.rest_reach_spreads * s.rest_reach_spreads) as f32;
        let found = self.tracks.iter_mut().find(|k| {
            let at_rest = t_us - k.last_fast_us > s.rest_after_us;
            let reach = if at_rest && rest > 0.0 {
                (spreads2 * k.spread_px2).clamp(rest, gate)
            } else {
                gate
            };
            k.confirmed
                && (k.x - x) * (k.x - x) + (k.y - y) * (k.y - y) <= reach
                && k.alive(t_us, s)
        });
        match found {
            Some(k) => {
                if rest > 0.0 && t_us - k.last_fast_us > s.rest_after_us {
                    k.last_us = t_us;
                }
                true
            }
            None => false,
        }
    }

    /// Ends the tracks a take-off left behind, now that `new` (the track at `index`) is
    /// confirmed: every other confirmed, live track within `takeoff_radius_px` of `new`'s
    /// first fast event that has had no fast event for `TAKEOFF_QUIET_US` and that `new`
    /// moves away from (`TAKEOFF_MIN_COSINE`).
    ///
    /// An insect that takes off first moves over the pixels it sat on; those events are
    /// revisits, not fast, so its track stays where it sat while the flight leaves the
    /// gate and starts a new track. Left alone, the track behind (and a second track the
    /// insect's blob may have split into on the way in) would take the swaying flower's
    /// events for insect until `hover_max_ms` (default preset seed 602: 27 000 plant
    /// events of one flower in 5.5 s). The cost: a second insect sitting within the
    /// radius loses its track when the first one leaves.
    fn end_tracks_left_behind(&mut self, t_us: i64, index: usize, new: &Track) {
        let s = self.settings;
        if s.takeoff_radius_px <= 0.0 {
            return;
        }
        let reach2 = (s.takeoff_radius_px * s.takeoff_radius_px) as f32;
        let (wx, wy) = (new.x - new.origin_x, new.y - new.origin_y);
        let way = wx.hypot(wy);
        for (j, k) in self.tracks.iter_mut().enumerate() {
            let (ox, oy) = (new.origin_x - k.x, new.origin_y - k.y);
            let d2 = ox * ox + oy * oy;
            let away = wx * ox + wy * oy >= TAKEOFF_MIN_COSINE * way * d2.sqrt();
            if j != index
                && k.confirmed
                && d2 <= reach2
                && way > 0.0
                && away
                && t_us - k.last_fast_us > TAKEOFF_QUIET_US
                && k.alive(t_us, &s)
            {
                // Dead from now on: swept out (and its cells cleared) with the others.
                k.last_us = i64::MIN / 4;
            }
        }
    }

    /// The track stage for a supported event: insect when it falls in the gate of a
    /// confirmed, live track (which it moves); a fast event elsewhere starts a candidate.
    fn track(&mut self, t_us: i64, px: usize, py: usize, fast: bool) -> EventClass {
        let s = &self.settings;
        // Dead tracks are skipped below and swept out once a millisecond (or when the
        // list is full), not on every event.
        if t_us - self.swept_us >= SWEEP_US || self.tracks.len() == MAX_TRACKS {
            let grid = &mut self.grid;
            self.tracks.retain(|k| {
                let alive = k.alive(t_us, s);
                if !alive {
                    grid.mark(k.cells, k.confirmed, false);
                }
                alive
            });
            self.swept_us = t_us;
        }
        let (x, y) = (px as f32, py as f32);
        let gate = self.gate_px2;
        let mut nearest: Option<(usize, f32)> = None;
        // The grid proves most events outside every gate without the scan.
        let candidates = if self.grid.any_near(px, py) {
            &self.tracks[..]
        } else {
            &[]
        };
        for (i, k) in candidates.iter().enumerate() {
            let d = (k.x - x) * (k.x - x) + (k.y - y) * (k.y - y);
            if d <= gate && nearest.is_none_or(|(_, best)| d < best) && k.alive(t_us, s) {
                nearest = Some((i, d));
            }
        }
        match nearest {
            Some((i, _)) => {
                // Updated in place (a copy of the track in and out cost more than the
                // update itself); copied only for the rare blob test and take-off.
                let drift_max_px2 = self.drift_max_px2;
                let k = &mut self.tracks[i];
                let was_confirmed = k.confirmed;
                let mut test = false;
                if fast {
                    let d2 = (x - k.x) * (x - k.x) + (y - k.y) * (y - k.y);
                    k.spread_px2 += SPREAD_WEIGHT * (d2 - k.spread_px2);
                    k.x += FAST_WEIGHT * (x - k.x);
                    k.y += FAST_WEIGHT * (y - k.y);
                    k.last_fast_us = t_us;
                    (k.anchor_x, k.anchor_y) = (k.x, k.y);
                    k.fast_events += 1;
                    // Tested when it reaches confirm_events fast events, and again at
                    // every doubling (a plant edge that once looked compact is caught
                    // later), each time across the way it went since the last test.
                    test = !k.rejected
                        && k.fast_events >= s.confirm_events
                        && k.fast_events.is_power_of_two()
                        && f64::from((k.x - k.birth_x).hypot(k.y - k.birth_y))
                            >= s.confirm_travel_px;
                } else if k.confirmed {
                    k.x += SLOW_WEIGHT * (x - k.x);
                    k.y += SLOW_WEIGHT * (y - k.y);
                    // A landed insect moves only as far as its flower sways; a track that
                    // slow (plant) events drag farther has slid off it onto the plants:
                    // it ends (this event and the ones after it are plant).
                    let drift2 = (k.x - k.anchor_x).powi(2) + (k.y - k.anchor_y).powi(2);
                    if drift_max_px2 > 0.0 && drift2 > drift_max_px2 {
                        k.confirmed = false;
                        k.rejected = true;
                    }
                }
                if test {
                    let tested = self.tracks[i];
                    let compact = self.is_compact(t_us, &tested);
                    let k = &mut self.tracks[i];
                    k.passed += u32::from(compact);
                    k.confirmed = compact && k.passed >= s.confirm_tests;
                    k.rejected = !compact;
                    self.decisions += u64::from(k.confirmed || k.rejected);
                    k.birth_x = k.x;
                    k.birth_y = k.y;
                }
                let k = &mut self.tracks[i];
                let class = if k.confirmed {
                    k.last_us = t_us;
                    self.last_track = Some(k.id);
                    if !was_confirmed && s.hold_us > 0 {
                        if self.confirmations.len() == MAX_CONFIRMATIONS {
                            self.confirmations.remove(0);
                        }
                        self.confirmations.push(k.id);
                    }
                    EventClass::Insect
                } else {
                    if !k.rejected {
                        self.last_candidate = Some(k.id);
                    }
                    EventClass::Plant
                };
                if k.confirmed && !was_confirmed {
                    let new = *k;
                    self.end_tracks_left_behind(t_us, i, &new);
                }
                let k = &mut self.tracks[i];
                let moved = (k.x - k.cells_x).abs().max((k.y - k.cells_y).abs());
                if moved > grid::CENTRE_SLACK_PX || k.confirmed != was_confirmed {
                    let cells = self.grid.cells(k.x, k.y);
                    (k.cells_x, k.cells_y) = (k.x, k.y);
                    if cells != k.cells || k.confirmed != was_confirmed {
                        self.grid.mark(k.cells, was_confirmed, false);
                        self.grid.mark(cells, k.confirmed, true);
                        k.cells = cells;
                    }
                }
                class
            }
            None => {
                if fast && self.tracks.len() < MAX_TRACKS {
                    let cells = self.grid.cells(x, y);
                    self.grid.mark(cells, false, true);
                    self.tracks.push(Track {
                        x,
                        y,
                        birth_x: x,
                        birth_y: y,
                        origin_x: x,
                        origin_y: y,
                        born_us: t_us,
                        last_us: t_us,
                        last_fast_us: t_us,
                        fast_events: 1,
                        spread_px2: 0.0,
                        anchor_x: x,
                        anchor_y: y,
                        confirmed: false,
                        passed: 0,
                        rejected: false,
                        id: self.tracks_started,
                        cells,
                        cells_x: x,
                        cells_y: y,
                    });
                    self.last_candidate = Some(self.tracks_started);
                    self.tracks_started += 1;
                }
                EventClass::Plant
            }
        }
    }
}
