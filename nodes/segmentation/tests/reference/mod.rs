//! A frozen copy of the classifier as it was at commit 8538626, before the speed-ups:
//! the optimised `segmentation::core::Classifier` must give the same class and the same
//! track for every event (`tests/equivalence.rs`, and the simulator recordings in the
//! workspace's `tests/segmentation_sim.rs`). Test-only: never change its logic; a new
//! behaviour of the classifier is checked against it with that behaviour switched off.
#![allow(dead_code)] // each test file that includes it uses a part

use segmentation::core::{ClassifierSettings, EventClass};

/// Most insect tracks kept at once (bounded memory; a fast event that would start one
/// more is plant): far above the insects one camera sees at a time.
pub const MAX_TRACKS: usize = 64;

/// Weight of a fast (flying) event in a track's centre (exponential moving average):
/// ≈ the last 10 events, the leading edge of a blob a few pixels wide.
const FAST_WEIGHT: f32 = 0.1;
/// Weight of a slow event in a track's centre: a hovering or landed insect drifts slowly,
/// and a plant edge inside the gate should pull it little.
const SLOW_WEIGHT: f32 = 0.02;

/// How often dead tracks are swept out of the list, µs.
const SWEEP_US: i64 = 1000;

/// One insect (or a candidate): a compact blob followed by its events.
#[derive(Debug, Clone, Copy)]
struct Track {
    x: f32,
    y: f32,
    /// Where it started, px.
    birth_x: f32,
    birth_y: f32,
    born_us: i64,
    last_us: i64,
    last_fast_us: i64,
    fast_events: u32,
    confirmed: bool,
    /// Blob tests passed.
    passed: u32,
    /// Failed the blob test: plant until it expires (then a new candidate may be tested).
    rejected: bool,
    /// Serial number (diagnostics).
    id: u64,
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
#[derive(Debug, Clone)]
pub struct ReferenceClassifier {
    settings: ClassifierSettings,
    width: usize,
    height: usize,
    /// Time the per-pixel planes are relative to, µs (`None` before the first event).
    origin_us: Option<i64>,
    /// Last event time per pixel (both polarities), µs from `origin_us`.
    last_us: Vec<i32>,
    /// Last supported (not noise) event per pixel, µs from `origin_us`.
    signal_us: Vec<i32>,
    /// End of the burst of supported events before the current one, per pixel, µs from
    /// `origin_us`.
    previous_burst_us: Vec<i32>,
    /// Live tracks (confirmed insects and candidates), at most `MAX_TRACKS`.
    tracks: Vec<Track>,
    /// When dead tracks were last swept out, µs.
    swept_us: i64,
    /// Tracks started so far.
    tracks_started: u64,
    /// The track of the last event classified insect.
    last_track: Option<u64>,
}

impl ReferenceClassifier {
    /// A classifier for a `width`×`height` sensor.
    pub fn new(settings: ClassifierSettings, width: u16, height: u16) -> Self {
        let (width, height) = (usize::from(width), usize::from(height));
        ReferenceClassifier {
            settings,
            width,
            height,
            origin_us: None,
            last_us: vec![NEVER; width * height],
            signal_us: vec![NEVER; width * height],
            previous_burst_us: vec![NEVER; width * height],
            tracks: Vec::with_capacity(MAX_TRACKS),
            swept_us: i64::MIN / 4,
            tracks_started: 0,
            last_track: None,
        }
    }

    /// Classifies one event (events must come in time order; `x`, `y` inside the
    /// sensor, which the decoder guarantees).
    pub fn classify(&mut self, t_us: i64, x: u16, y: u16) -> EventClass {
        let (x, y) = (usize::from(x), usize::from(y));
        if x >= self.width || y >= self.height {
            return EventClass::Noise;
        }
        let s = self.settings;
        let r = self.relative(t_us);
        let supported = self.support(r, x, y) >= s.min_support;
        let pixel = y * self.width + x;
        let revisited = supported && {
            if r - i64::from(self.signal_us[pixel]) > s.revisit_gap_us {
                self.previous_burst_us[pixel] = self.signal_us[pixel];
            }
            self.signal_us[pixel] = r as i32;
            r - i64::from(self.previous_burst_us[pixel]) <= s.revisit_window_us
        };
        let fast = supported && !revisited && self.speed_px_s(r, x, y) >= s.min_insect_speed_px_s;
        let class = if supported {
            self.track(t_us, x as f32, y as f32, fast)
        } else if self.in_confirmed_track(t_us, x as f32, y as f32) {
            // An insect's edge pixel without enough neighbours yet (a small or thin
            // insect): taken for insect inside a confirmed track, without moving it.
            EventClass::Insect
        } else {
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
        for plane in [
            &mut self.last_us,
            &mut self.signal_us,
            &mut self.previous_burst_us,
        ] {
            for e in plane.iter_mut() {
                *e = (i64::from(*e) - r).max(i64::from(NEVER)) as i32;
            }
        }
        self.origin_us = Some(t_us);
        0
    }

    fn support(&self, t_us: i64, x: usize, y: usize) -> u32 {
        let since = t_us - self.settings.support_window_us;
        let mut count = 0;
        for ny in y.saturating_sub(1)..=(y + 1).min(self.height - 1) {
            let row = ny * self.width;
            for nx in x.saturating_sub(1)..=(x + 1).min(self.width - 1) {
                if (nx, ny) != (x, y) && i64::from(self.last_us[row + nx]) >= since {
                    count += 1;
                }
            }
        }
        count
    }

    /// Local normal-flow speed from a least-squares plane through the 5×5 surface of
    /// last timestamps (plus this event at the centre); 0 when too few points.
    fn speed_px_s(&self, t_us: i64, x: usize, y: usize) -> f64 {
        let since = t_us - self.settings.plane_window_us;
        // Sums for the normal equations of t = a·dx + b·dy + c (dx, dy from the centre).
        let (mut n, mut sx, mut sy, mut st) = (1.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut sxx, mut syy, mut sxy, mut sxt, mut syt) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
        for ny in y.saturating_sub(2)..=(y + 2).min(self.height - 1) {
            let row = ny * self.width;
            for nx in x.saturating_sub(2)..=(x + 2).min(self.width - 1) {
                let t = i64::from(self.last_us[row + nx]);
                if (nx, ny) == (x, y) || t < since {
                    continue;
                }
                let dx = nx as f64 - x as f64;
                let dy = ny as f64 - y as f64;
                // Times relative to the event (seconds) keep the sums well conditioned.
                let dt = (t - t_us) as f64 * 1e-6;
                n += 1.0;
                sx += dx;
                sy += dy;
                st += dt;
                sxx += dx * dx;
                syy += dy * dy;
                sxy += dx * dy;
                sxt += dx * dt;
                syt += dy * dt;
            }
        }
        if n < f64::from(self.settings.min_plane_points) + 1.0 {
            return 0.0;
        }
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
        let (cx, cy) = (f64::from(k.x), f64::from(k.y));
        let x0 = (cx - reach).floor().max(0.0) as usize;
        let y0 = (cy - reach).floor().max(0.0) as usize;
        let x1 = ((cx + reach).ceil().max(0.0) as usize).min(self.width - 1);
        let y1 = ((cy + reach).ceil().max(0.0) as usize).min(self.height - 1);
        let (mut n, mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0);
        for y in y0..=y1 {
            let row = &self.signal_us[y * self.width..(y + 1) * self.width];
            let ry = y as f64 - cy;
            for (x, &t) in row.iter().enumerate().take(x1 + 1).skip(x0) {
                let rx = x as f64 - cx;
                if i64::from(t) >= since && rx * rx + ry * ry <= reach * reach {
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

    /// Whether (x, y) lies in the gate of a confirmed, live track.
    fn in_confirmed_track(&self, t_us: i64, x: f32, y: f32) -> bool {
        let s = self.settings;
        let gate = (s.track_radius_px * s.track_radius_px) as f32;
        self.tracks.iter().any(|k| {
            k.confirmed
                && (k.x - x) * (k.x - x) + (k.y - y) * (k.y - y) <= gate
                && k.alive(t_us, &s)
        })
    }

    /// The track stage for a supported event: insect when it falls in the gate of a
    /// confirmed, live track (which it moves); a fast event elsewhere starts a candidate.
    fn track(&mut self, t_us: i64, x: f32, y: f32, fast: bool) -> EventClass {
        let s = self.settings;
        // Dead tracks are skipped below and swept out once a millisecond (or when the
        // list is full), not on every event.
        if t_us - self.swept_us >= SWEEP_US || self.tracks.len() == MAX_TRACKS {
            self.tracks.retain(|k| k.alive(t_us, &s));
            self.swept_us = t_us;
        }
        let gate = (s.track_radius_px * s.track_radius_px) as f32;
        let mut nearest: Option<(usize, f32)> = None;
        for (i, k) in self.tracks.iter().enumerate() {
            let d = (k.x - x) * (k.x - x) + (k.y - y) * (k.y - y);
            if d <= gate && k.alive(t_us, &s) && nearest.is_none_or(|(_, best)| d < best) {
                nearest = Some((i, d));
            }
        }
        match nearest {
            Some((i, _)) => {
                let mut k = self.tracks[i];
                if fast {
                    k.x += FAST_WEIGHT * (x - k.x);
                    k.y += FAST_WEIGHT * (y - k.y);
                    k.last_fast_us = t_us;
                    k.fast_events += 1;
                    let travel = (k.x - k.birth_x).hypot(k.y - k.birth_y);
                    // Tested when it reaches confirm_events fast events, and again at
                    // every doubling (a plant edge that once looked compact is caught
                    // later), each time across the way it went since the last test.
                    if !k.rejected
                        && k.fast_events >= s.confirm_events
                        && k.fast_events.is_power_of_two()
                        && f64::from(travel) >= s.confirm_travel_px
                    {
                        let compact = self.is_compact(t_us, &k);
                        k.passed += u32::from(compact);
                        k.confirmed = compact && k.passed >= s.confirm_tests;
                        k.rejected = !compact;
                        k.birth_x = k.x;
                        k.birth_y = k.y;
                    }
                } else if k.confirmed {
                    k.x += SLOW_WEIGHT * (x - k.x);
                    k.y += SLOW_WEIGHT * (y - k.y);
                }
                let class = if k.confirmed {
                    k.last_us = t_us;
                    self.last_track = Some(k.id);
                    EventClass::Insect
                } else {
                    EventClass::Plant
                };
                self.tracks[i] = k;
                class
            }
            None => {
                if fast && self.tracks.len() < MAX_TRACKS {
                    self.tracks.push(Track {
                        x,
                        y,
                        birth_x: x,
                        birth_y: y,
                        born_us: t_us,
                        last_us: t_us,
                        last_fast_us: t_us,
                        fast_events: 1,
                        confirmed: false,
                        passed: 0,
                        rejected: false,
                        id: self.tracks_started,
                    });
                    self.tracks_started += 1;
                }
                EventClass::Plant
            }
        }
    }
}
