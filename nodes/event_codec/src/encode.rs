//! EVT 3.0 encoder: time-sorted events and triggers to 16-bit words, vectorised where a row has
//! several same-time, same-polarity events within 12 columns.

use crate::columns::{EventColumns, TriggerColumns};
use crate::error::CodecError;
use crate::evt3::word;
use crate::header::MAX_SENSOR_SIDE_PX;

/// Columns one VECT_12 word covers.
const VECT_12_SPAN: u16 = 12;
/// Columns one VECT_8 word covers.
const VECT_8_SPAN: u16 = 8;
/// Largest TIME_HIGH step the decoder follows across a wrap without ambiguity (in 4096 µs
/// units): a drop of at least 2048 is read as a wrap, so steps are kept at or below it.
const MAX_HIGH_STEP: i64 = 1 << 11;

/// Streaming EVT 3.0 encoder. It mirrors the decoder's state and writes only the words that
/// change it, so consecutive [`Evt3Encoder::encode`] calls form one stream.
#[derive(Debug, Clone, Default)]
pub struct Evt3Encoder {
    /// `t_us >> 12` of the last TIME_HIGH written, wraps included.
    high_abs: Option<i64>,
    time_low: u16,
    y: Option<u16>,
    /// Base column and polarity the decoder holds for vector words.
    base: Option<(u16, u8)>,
    last_t_us: i64,
}

impl Evt3Encoder {
    /// A fresh encoder; its first word sequence is self-contained.
    pub fn new() -> Self {
        Self::default()
    }

    /// Makes the next encoded bytes self-contained: they start with TIME_HIGH and TIME_LOW, and
    /// write ADDR_Y and VECT_BASE_X again before they are relied on, so they decode alone (with
    /// [`crate::Evt3Decoder::set_time_reference`] when times exceed 2^24 µs).
    pub fn start_self_contained(&mut self) {
        self.high_abs = None;
        self.y = None;
        self.base = None;
    }

    /// Appends the time words (TIME_HIGH, TIME_LOW) that bring a decoder's clock to `t_us`
    /// without an event, so that a stream with long silences keeps its clock: the 24-bit
    /// EVT 3.0 time wraps every 16.77 s, and a decoder tells a wrap from a small step back
    /// only if no two time words are more than 8.39 s (2048 TIME_HIGH units) apart. An
    /// encoder that writes one packet per input packet marks each packet's time this way,
    /// as a sensor's own stream does. A time before the last one encoded writes nothing.
    pub fn mark_time(&mut self, t_us: i64, out: &mut Vec<u8>) {
        if self.high_abs.is_some() && t_us < self.last_t_us {
            return;
        }
        self.ensure_time(t_us, out);
    }

    /// Appends the EVT 3.0 words for `events` and `triggers` (each sorted by time, and not
    /// before anything encoded earlier) to `out`. Nothing is written when the input is invalid.
    pub fn encode(
        &mut self,
        events: &EventColumns,
        triggers: &TriggerColumns,
        out: &mut Vec<u8>,
    ) -> Result<(), CodecError> {
        self.validate(events, triggers)?;
        out.reserve(events.len() * 2 + triggers.len() * 2);
        let n = events.len();
        let mut trig = 0usize;
        let mut i = 0usize;
        while i < n {
            let t = events.t_us[i];
            while trig < triggers.len() && triggers.t_us[trig] < t {
                self.trigger(triggers, trig, out);
                trig += 1;
            }
            self.ensure_time(t, out);
            let y = events.y[i];
            if self.y != Some(y) {
                push_word(out, word::ADDR_Y, y);
                self.y = Some(y);
            }
            i = self.row_run(events, i, out);
        }
        while trig < triggers.len() {
            self.trigger(triggers, trig, out);
            trig += 1;
        }
        Ok(())
    }

    /// Encodes the events from `start` that share its time, row and polarity and ascend in x:
    /// as vector words when that saves words, otherwise as one ADDR_X. Returns the next index.
    fn row_run(&mut self, ev: &EventColumns, start: usize, out: &mut Vec<u8>) -> usize {
        let (t, y, p, x) = (ev.t_us[start], ev.y[start], ev.p[start], ev.x[start]);
        let same_run = |j: usize, prev_x: u16| {
            j < ev.len() && ev.t_us[j] == t && ev.y[j] == y && ev.p[j] == p && ev.x[j] > prev_x
        };
        let base_fits =
            matches!(self.base, Some((bx, bp)) if bp == p && x >= bx && x - bx < VECT_12_SPAN);
        if !base_fits {
            let mate = same_run(start + 1, x) && ev.x[start + 1] - x < VECT_12_SPAN;
            if !mate {
                push_word(out, word::ADDR_X, (u16::from(p) << 11) | x);
                return start + 1;
            }
            push_word(out, word::VECT_BASE_X, (u16::from(p) << 11) | x);
            self.base = Some((x, p));
        }
        let Some((bx, _)) = self.base else {
            return start + 1;
        };
        let mut mask: u16 = 0;
        let mut j = start;
        let mut prev_x = x;
        while j == start || (same_run(j, prev_x) && ev.x[j] - bx < VECT_12_SPAN) {
            mask |= 1 << (ev.x[j] - bx);
            prev_x = ev.x[j];
            j += 1;
        }
        let span = if mask >> VECT_8_SPAN == 0 {
            push_word(out, word::VECT_8, mask);
            VECT_8_SPAN
        } else {
            push_word(out, word::VECT_12, mask);
            VECT_12_SPAN
        };
        self.base = Some((bx + span, p));
        j
    }

    fn trigger(&mut self, triggers: &TriggerColumns, k: usize, out: &mut Vec<u8>) {
        self.ensure_time(triggers.t_us[k], out);
        let payload = (u16::from(triggers.id[k]) << 8) | u16::from(triggers.value[k]);
        push_word(out, word::EXT_TRIGGER, payload);
    }

    fn ensure_time(&mut self, t_us: i64, out: &mut Vec<u8>) {
        let high = t_us >> 12;
        let low = (t_us & 0xFFF) as u16;
        match self.high_abs {
            Some(current) if current == high => {}
            Some(mut current) => {
                while high - current > MAX_HIGH_STEP {
                    current += MAX_HIGH_STEP;
                    push_word(out, word::TIME_HIGH, (current & 0xFFF) as u16);
                }
                push_word(out, word::TIME_HIGH, (high & 0xFFF) as u16);
                self.time_low = 0;
            }
            None => {
                push_word(out, word::TIME_HIGH, (high & 0xFFF) as u16);
                self.time_low = 0;
                // A fresh decoder reads TIME_LOW 0 from here; write it so the stream is explicit.
                push_word(out, word::TIME_LOW, low);
                self.time_low = low;
            }
        }
        self.high_abs = Some(high);
        if self.time_low != low {
            push_word(out, word::TIME_LOW, low);
            self.time_low = low;
        }
        self.last_t_us = t_us;
    }

    fn validate(&self, ev: &EventColumns, tr: &TriggerColumns) -> Result<(), CodecError> {
        let n = ev.t_us.len();
        if ev.x.len() != n || ev.y.len() != n || ev.p.len() != n {
            return Err(CodecError::ColumnLengthMismatch {
                t_us: n,
                x: ev.x.len(),
                y: ev.y.len(),
                p: ev.p.len(),
            });
        }
        let m = tr.t_us.len();
        if tr.id.len() != m || tr.value.len() != m {
            return Err(CodecError::TriggerLengthMismatch {
                t_us: m,
                id: tr.id.len(),
                value: tr.value.len(),
            });
        }
        let side = MAX_SENSOR_SIDE_PX as u16;
        let range = |what, index, field, value: i64, expected| CodecError::FieldOutOfRange {
            what,
            index,
            field,
            value,
            expected,
        };
        check_times("event", &ev.t_us, self.last_t_us)?;
        check_times("trigger", &tr.t_us, self.last_t_us)?;
        for i in 0..n {
            if ev.x[i] >= side {
                return Err(range("event", i, "x", ev.x[i].into(), "0..2048"));
            }
            if ev.y[i] >= side {
                return Err(range("event", i, "y", ev.y[i].into(), "0..2048"));
            }
            if ev.p[i] > 1 {
                return Err(range("event", i, "p", ev.p[i].into(), "0 or 1"));
            }
        }
        for k in 0..m {
            if tr.id[k] > 0xF {
                return Err(range("trigger", k, "id", tr.id[k].into(), "0..16"));
            }
            if tr.value[k] > 1 {
                return Err(range("trigger", k, "value", tr.value[k].into(), "0 or 1"));
            }
        }
        Ok(())
    }
}

fn check_times(what: &'static str, times: &[i64], after_us: i64) -> Result<(), CodecError> {
    let mut previous = after_us;
    for (index, &t_us) in times.iter().enumerate() {
        if t_us < 0 {
            return Err(CodecError::FieldOutOfRange {
                what,
                index,
                field: "t_us",
                value: t_us,
                expected: ">= 0",
            });
        }
        if t_us < previous {
            return Err(CodecError::TimeNotMonotonic {
                what,
                index,
                t_us,
                previous_t_us: previous,
            });
        }
        previous = t_us;
    }
    Ok(())
}

#[inline]
pub(crate) fn push_word(out: &mut Vec<u8>, kind: u16, payload: u16) {
    out.extend_from_slice(&((kind << 12) | (payload & 0x0FFF)).to_le_bytes());
}
