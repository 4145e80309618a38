//! EVT 3.0 decoder: 16-bit little-endian words, the 4 high bits give the word type.

use crate::columns::{
    DecodeStats, EventBatch, EventColumns, TriggerColumns, BATCH_EVENTS, MAX_EVENTS_PER_WORD,
};
use crate::error::CodecError;
use crate::header::{EventFormat, Geometry};

/// EVT 3.0 word types (bits 15..12).
pub mod word {
    /// Row address: y in bits 10..0, system type in bit 11.
    pub const ADDR_Y: u16 = 0x0;
    /// One event: x in bits 10..0, polarity in bit 11, at the current row and time.
    pub const ADDR_X: u16 = 0x2;
    /// Base column and polarity for the following vector words.
    pub const VECT_BASE_X: u16 = 0x3;
    /// 12-bit mask of events at base x + bit index; base x then advances by 12.
    pub const VECT_12: u16 = 0x4;
    /// 8-bit mask of events at base x + bit index; base x then advances by 8.
    pub const VECT_8: u16 = 0x5;
    /// Low 12 bits of the 24-bit µs time.
    pub const TIME_LOW: u16 = 0x6;
    /// 4 extra payload bits of the preceding word.
    pub const CONTINUED_4: u16 = 0x7;
    /// High 12 bits of the 24-bit µs time.
    pub const TIME_HIGH: u16 = 0x8;
    /// External trigger: value in bit 0, channel id in bits 11..8.
    pub const EXT_TRIGGER: u16 = 0xA;
    /// System event; subtype in bits 11..0, payload in CONTINUED words.
    pub const OTHERS: u16 = 0xE;
    /// 12 extra payload bits of the preceding word.
    pub const CONTINUED_12: u16 = 0xF;
}

/// Bits of the EVT 3.0 time counter: TIME_HIGH (12) + TIME_LOW (12).
pub const TIME_BITS: u32 = 24;
/// Span of the EVT 3.0 time counter before it wraps: 2^24 µs ≈ 16.8 s.
pub const TIME_PERIOD_US: i64 = 1 << TIME_BITS;
/// A TIME_HIGH that drops by at least half its range is a wrap, not a glitch (the rule of the
/// vendor's decoder); smaller drops are counted as `time_backwards`.
const HIGH_WRAP_DROP: u16 = 1 << 11;

/// Streaming EVT 3.0 decoder. State (time, row, vector base, wrap count, a pending odd byte)
/// persists across [`Evt3Decoder::decode`] calls, so a stream cut anywhere decodes identically.
#[derive(Clone)]
pub struct Evt3Decoder {
    state: State,
    batch: Box<EventBatch>,
    pending_byte: Option<u8>,
    bytes_consumed: u64,
}

impl std::fmt::Debug for Evt3Decoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Evt3Decoder")
            .field("state", &self.state)
            .field("pending_byte", &self.pending_byte)
            .field("bytes_consumed", &self.bytes_consumed)
            .finish()
    }
}

/// Row value meaning "no EVT_ADDR_Y seen yet": above any 11-bit address, so it fails every
/// `y < height` test without a separate flag in the hot loop.
const ROW_UNKNOWN: u16 = u16::MAX;

/// Words decoded between two checks of the batch's free room.
const BLOCK_WORDS: usize = 32;
/// Bytes of one block of words.
const BLOCK_BYTES: usize = 2 * BLOCK_WORDS;
/// Flush the batch before a block when it holds more events than this (a block cannot add
/// more than `BLOCK_WORDS * MAX_EVENTS_PER_WORD`).
const BLOCK_FLUSH_ABOVE: usize = BATCH_EVENTS - BLOCK_WORDS * MAX_EVENTS_PER_WORD;
/// Same for a single word.
const WORD_FLUSH_ABOVE: usize = BATCH_EVENTS - MAX_EVENTS_PER_WORD;

/// Everything the word loop reads and writes, copied into a local for the loop's duration.
#[derive(Debug, Clone, Copy)]
struct State {
    width: u16,
    height: u16,
    /// Time of the current word, µs: `(period << 24) | (TIME_HIGH << 12) | TIME_LOW`, so the
    /// period, TIME_HIGH and TIME_LOW are all read back from it. Meaningful once `time_known`.
    t_us: i64,
    time_known: bool,
    /// When set, the next TIME_HIGH seen without known time picks the epoch nearest this time.
    time_reference_us: Option<i64>,
    /// Current row, or [`ROW_UNKNOWN`].
    y: u16,
    base_x: u16,
    base_p: u8,
    base_known: bool,
    stats: DecodeStats,
}

/// Columns covered by a VECT_BASE_X, VECT_12, VECT_12, VECT_8 group.
const GROUP_COLUMNS: u32 = 12 + 12 + 8;
/// Events of a vector mask staged before looking at how many there are (the vector groups of
/// the real sample hold 2 events in 93 % of cases, 3 in 6 %).
const VECTOR_CANDIDATES: usize = 3;

/// Writes one candidate event into slot `n` of the batch (kept only if the caller then
/// advances `n`).
#[inline(always)]
fn stage(b: &mut EventBatch, n: usize, t: i64, x: u16, y: u16, p: u8) {
    let i = slot(n);
    b.t_us[i] = t;
    b.x[i] = x;
    b.y[i] = y;
    b.p[i] = p;
}

/// Stages the events of the 32-column `mask` (bit i: column `base + i`) at time `t`, row `y`,
/// polarity `p`, all known valid. The first [`VECTOR_CANDIDATES`] are written unconditionally
/// (a fixed count, no branch on the mask), then any left one by one.
#[inline(always)]
fn vector_run(
    t: i64,
    y: u16,
    base: u16,
    p: u8,
    mask: u32,
    b: &mut EventBatch,
    mut n: usize,
) -> usize {
    let mut m = mask;
    for _ in 0..VECTOR_CANDIDATES {
        // trailing_zeros of an empty mask is 32: a column past the group, never kept.
        stage(b, n, t, base + m.trailing_zeros() as u16, y, p);
        n += usize::from(m != 0);
        m &= m.wrapping_sub(1);
    }
    while m != 0 {
        stage(b, n, t, base + m.trailing_zeros() as u16, y, p);
        n += 1;
        m &= m - 1;
    }
    n
}

/// Index into the batch arrays; the mask is a no-op (the batch is flushed before it fills) that
/// lets the compiler drop the bounds checks.
#[inline(always)]
fn slot(n: usize) -> usize {
    n & (BATCH_EVENTS - 1)
}

impl Evt3Decoder {
    /// A decoder for a sensor of the given geometry (events outside it are dropped and counted);
    /// `None` accepts the whole 2048x2048 address space.
    pub fn new(geometry: Option<Geometry>) -> Self {
        let g = geometry.unwrap_or_else(Geometry::full_address_space);
        Evt3Decoder {
            state: State {
                width: g.width,
                height: g.height,
                t_us: 0,
                time_known: false,
                time_reference_us: None,
                y: ROW_UNKNOWN,
                base_x: 0,
                base_p: 0,
                base_known: false,
                stats: DecodeStats::default(),
            },
            batch: Box::new(EventBatch::new()),
            pending_byte: None,
            bytes_consumed: 0,
        }
    }

    /// Forgets the time, row and vector base (not the stats), and resolves the next TIME_HIGH to
    /// the 2^24 µs period that puts it nearest `t_us`. Use it to decode a self-contained packet
    /// alone when its approximate start time is known (e.g. a message's time base).
    pub fn set_time_reference(&mut self, t_us: i64) {
        let s = &mut self.state;
        s.time_known = false;
        s.y = ROW_UNKNOWN;
        s.base_known = false;
        s.time_reference_us = Some(t_us);
    }

    /// Counters since creation.
    pub fn stats(&self) -> &DecodeStats {
        &self.state.stats
    }

    /// Current decoded time in µs, once a TIME_HIGH has been seen.
    pub fn time_us(&self) -> Option<i64> {
        self.state.time_known.then_some(self.state.t_us)
    }

    /// Checks that the stream ended on a word boundary.
    pub fn finish(&self) -> Result<(), CodecError> {
        match self.pending_byte {
            None => Ok(()),
            Some(_) => Err(CodecError::TruncatedStream {
                format: EventFormat::Evt3,
                trailing_bytes: 1,
                stream_offset: self.bytes_consumed - 1,
                word_bytes: 2,
            }),
        }
    }

    /// Decodes `chunk` (any length; an odd trailing byte is kept for the next call), appending
    /// events to `events` and triggers to `triggers`. Returns the number of events appended.
    pub fn decode(
        &mut self,
        chunk: &[u8],
        events: &mut EventColumns,
        triggers: &mut TriggerColumns,
    ) -> usize {
        let before = events.len();
        self.bytes_consumed += chunk.len() as u64;
        let mut rest = chunk;
        if let Some(low) = self.pending_byte {
            let Some((&high, tail)) = rest.split_first() else {
                return 0;
            };
            self.pending_byte = None;
            let word = [low, high];
            run(&mut self.state, &mut self.batch, &word, events, triggers);
            rest = tail;
        }
        let whole = rest.len() & !1;
        if let Some(&odd) = rest.get(whole) {
            self.pending_byte = Some(odd);
        }
        events.reserve(whole / 2);
        run(
            &mut self.state,
            &mut self.batch,
            &rest[..whole],
            events,
            triggers,
        );
        events.len() - before
    }
}

/// Decodes whole words (`bytes.len()` even) through the batch into `events`.
fn run(
    state: &mut State,
    batch: &mut EventBatch,
    bytes: &[u8],
    events: &mut EventColumns,
    triggers: &mut TriggerColumns,
) {
    let mut s = *state;
    let mut n = 0usize;
    let mut blocks = bytes.chunks_exact(BLOCK_BYTES);
    for block in &mut blocks {
        if n > BLOCK_FLUSH_ABOVE {
            s.flush(batch, n, events);
            n = 0;
        }
        if let Ok(block) = <&[u8; BLOCK_BYTES]>::try_from(block) {
            n = s.words(block, batch, n, triggers);
        }
    }
    for pair in blocks.remainder().chunks_exact(2) {
        if n > WORD_FLUSH_ABOVE {
            s.flush(batch, n, events);
            n = 0;
        }
        if let Ok(pair) = <&[u8; 2]>::try_from(pair) {
            n = s.words(pair, batch, n, triggers);
        }
    }
    s.flush(batch, n, events);
    s.stats.words += (bytes.len() / 2) as u64;
    *state = s;
}

impl State {
    /// Moves the first `n` staged events to `events`.
    #[inline]
    fn flush(&mut self, batch: &mut EventBatch, n: usize, events: &mut EventColumns) {
        batch.len = n;
        batch.flush_into(events);
        self.stats.events += n as u64;
    }

    /// Rows below this limit may take events: the height once time is known, else 0.
    #[inline(always)]
    fn row_limit(&self) -> u16 {
        if self.time_known {
            self.height
        } else {
            0
        }
    }

    /// Applies a fixed number of words; returns the new batch length. The batch must have room
    /// for `MAX_EVENTS_PER_WORD` events per word.
    #[inline(always)]
    fn words<const BYTES: usize>(
        &mut self,
        bytes: &[u8; BYTES],
        b: &mut EventBatch,
        mut n: usize,
        triggers: &mut TriggerColumns,
    ) -> usize {
        let (pairs, _) = bytes.as_chunks::<2>();
        let mut t = self.t_us;
        let mut y = self.y;
        let mut row_limit = self.row_limit();
        let mut k = 0;
        while let Some(pair) = pairs.get(k) {
            let w = u16::from_le_bytes(*pair);
            k += 1;
            let value = w & 0x7FF;
            if w & 0xD000 == 0 {
                // ADDR_Y or ADDR_X (type 0 or 2: only bit 13 may be set), 80 % of a real
                // stream's words, without branching on which: the candidate event is always
                // written and kept only for a valid ADDR_X.
                let is_x = w & 0x2000 != 0;
                y = if is_x { y } else { value };
                let i = slot(n);
                b.t_us[i] = t;
                b.x[i] = value;
                b.y[i] = y;
                b.p[i] = ((w >> 11) & 1) as u8;
                let keep = is_x & (y < row_limit) & (value < self.width);
                n += usize::from(keep);
                if is_x & !keep {
                    self.y = y;
                    self.drop_event(value, false);
                }
                continue;
            }
            match w >> 12 {
                word::TIME_LOW => {
                    // Before the first TIME_HIGH this changes nothing that matters: that
                    // TIME_HIGH starts its period at low 0 (and no backward step is counted).
                    let next = (t & !0xFFF) | i64::from(w & 0xFFF);
                    let time_known = row_limit != 0;
                    self.stats.time_backwards += u64::from((next < t) & time_known);
                    t = next;
                    // A sparse stream (noise, edge pixels alone at their time) is mostly
                    // TIME_LOW, ADDR_Y, ADDR_X triples, sometimes with more ADDR_Y, ADDR_X
                    // pairs at one time: those are applied here (a pair with one 32-bit read
                    // and test) until another kind of word comes, saving trips through the
                    // dispatch above.
                    while let Some(Ok(next_two)) = pairs
                        .get(k..k + 2)
                        .map(|p| <[u8; 4]>::try_from(p.as_flattened()))
                    {
                        let two = u32::from_le_bytes(next_two);
                        if two & 0xF000_F000 == 0x2000_0000 {
                            y = (two & 0x7FF) as u16;
                            let x = ((two >> 16) & 0x7FF) as u16;
                            let i = slot(n);
                            b.t_us[i] = t;
                            b.x[i] = x;
                            b.y[i] = y;
                            b.p[i] = ((two >> 27) & 1) as u8;
                            if (y < row_limit) & (x < self.width) {
                                n += 1;
                            } else {
                                self.y = y;
                                self.drop_event(x, false);
                            }
                            k += 2;
                        } else if two & 0xF000 == 0x6000 {
                            let next = (t & !0xFFF) | i64::from(two & 0xFFF);
                            if next < t {
                                self.stats.time_backwards += u64::from(time_known);
                            }
                            t = next;
                            k += 1;
                        } else {
                            break;
                        }
                    }
                }
                word::VECT_BASE_X => {
                    self.base_x = value;
                    self.base_p = ((w >> 11) & 1) as u8;
                    self.base_known = true;
                    // The sensors write a row's vector as VECT_BASE_X, VECT_12, VECT_12, VECT_8
                    // (32 columns): when all of it is valid, the three masks are applied as
                    // one. The four words are read as one u64, this one (`k` is past it) in
                    // the low 16 bits.
                    if let Some(Ok(four)) = pairs
                        .get(k - 1..k + 3)
                        .map(|p| <[u8; 8]>::try_from(p.as_flattened()))
                    {
                        let four = u64::from_le_bytes(four);
                        // The kinds first: an encoder's vectors rarely take this form.
                        if four & 0xF000_F000_F000_0000 == 0x5000_4000_4000_0000
                            && (y < row_limit)
                                & (u32::from(value) + GROUP_COLUMNS <= u32::from(self.width))
                        {
                            let mask = ((four >> 16) & 0xFFF)
                                | (((four >> 32) & 0xFFF) << 12)
                                | (((four >> 48) & 0xFF) << 24);
                            n = vector_run(t, y, value, self.base_p, mask as u32, b, n);
                            self.base_x = value + GROUP_COLUMNS as u16;
                            k += 3;
                        }
                    }
                }
                word::VECT_12 => n = self.vector(t, y, row_limit, w & 0xFFF, 12, b, n),
                word::VECT_8 => n = self.vector(t, y, row_limit, w & 0xFF, 8, b, n),
                _ => {
                    self.t_us = t;
                    self.y = y;
                    self.rare_word(w, triggers);
                    t = self.t_us;
                    row_limit = self.row_limit();
                }
            }
        }
        self.t_us = t;
        self.y = y;
        n
    }

    /// Applies a TIME_HIGH, EXT_TRIGGER, OTHERS, CONTINUED or undefined word. Not inlined, so
    /// that the loop over the frequent words keeps its state in registers.
    #[inline(never)]
    fn rare_word(&mut self, w: u16, triggers: &mut TriggerColumns) {
        match w >> 12 {
            word::TIME_HIGH => self.time_high(w & 0xFFF),
            word::EXT_TRIGGER => {
                if self.time_known {
                    triggers.push(self.t_us, ((w >> 8) & 0xF) as u8, (w & 1) as u8);
                    self.stats.triggers += 1;
                } else {
                    self.stats.dropped_before_time += 1;
                }
            }
            word::OTHERS => self.stats.others_words += 1,
            word::CONTINUED_4 | word::CONTINUED_12 => self.stats.continued_words += 1,
            _ => self.stats.unknown_words += 1,
        }
    }

    /// Stages the events of a VECT_12 / VECT_8 `mask` at the current time `t`, row `y` (taken
    /// when below `row_limit`) and vector base, then advances the base by `span`.
    #[allow(clippy::too_many_arguments)] // the loop's registers, passed as they are
    #[inline(always)]
    fn vector(
        &mut self,
        t: i64,
        y: u16,
        row_limit: u16,
        mask: u16,
        span: u16,
        b: &mut EventBatch,
        mut n: usize,
    ) -> usize {
        let base = self.base_x;
        self.base_x = base.wrapping_add(span);
        let fast = (y < row_limit)
            & self.base_known
            & (u32::from(base) + u32::from(span) <= u32::from(self.width));
        if fast {
            let p = self.base_p;
            let mut m = mask;
            while m != 0 {
                let i = slot(n);
                b.t_us[i] = t;
                b.x[i] = base + m.trailing_zeros() as u16;
                b.y[i] = y;
                b.p[i] = p;
                n += 1;
                m &= m - 1;
            }
            n
        } else {
            self.y = y;
            self.vector_checked(t, mask, base, b, n)
        }
    }

    /// [`State::vector`] when the row, the base or the span's end may be invalid: each event is
    /// checked.
    #[cold]
    #[inline(never)]
    fn vector_checked(
        &mut self,
        t: i64,
        mask: u16,
        base: u16,
        b: &mut EventBatch,
        mut n: usize,
    ) -> usize {
        let row_ready = self.time_known && self.y < self.height;
        let mut m = mask;
        while m != 0 {
            let x = base.wrapping_add(m.trailing_zeros() as u16);
            m &= m - 1;
            if row_ready && self.base_known && x < self.width {
                let i = slot(n);
                b.t_us[i] = t;
                b.x[i] = x;
                b.y[i] = self.y;
                b.p[i] = self.base_p;
                n += 1;
            } else {
                self.drop_event(x, true);
            }
        }
        n
    }

    /// Counts one dropped event at column `x` under the first reason that applies.
    #[cold]
    #[inline(never)]
    fn drop_event(&mut self, x: u16, needs_base: bool) {
        if !self.time_known {
            self.stats.dropped_before_time += 1;
        } else if self.y == ROW_UNKNOWN || (needs_base && !self.base_known) {
            self.stats.dropped_without_address += 1;
        } else if self.y >= self.height || x >= self.width {
            self.stats.dropped_outside_geometry += 1;
        }
    }

    fn time_high(&mut self, high: u16) {
        if !self.time_known {
            let epoch = match self.time_reference_us.take() {
                Some(reference) => crate::packet::nearest_epoch(reference, high),
                None => self.t_us >> TIME_BITS,
            };
            self.time_known = true;
            self.t_us = compose(epoch, high, 0);
            return;
        }
        let previous_high = ((self.t_us >> 12) & 0xFFF) as u16;
        let mut epoch = self.t_us >> TIME_BITS;
        if previous_high >= high + HIGH_WRAP_DROP {
            epoch += 1;
            self.stats.time_wraps += 1;
        }
        // As the vendor's decoder: a new TIME_HIGH starts its period at low 0 until the
        // TIME_LOW that follows it.
        let low = if high == previous_high {
            (self.t_us & 0xFFF) as u16
        } else {
            0
        };
        self.set_time(compose(epoch, high, low));
    }

    #[inline]
    fn set_time(&mut self, t_us: i64) {
        if t_us < self.t_us {
            self.stats.time_backwards += 1;
        }
        self.t_us = t_us;
    }
}

#[inline]
fn compose(epoch: i64, high: u16, low: u16) -> i64 {
    (epoch << TIME_BITS) | (i64::from(high) << 12) | i64::from(low)
}
