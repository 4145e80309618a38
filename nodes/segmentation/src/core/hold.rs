//! Holding the events of candidate tracks until their blob tests decide them.
//!
//! A candidate becomes an insect only after `confirm_tests` blob tests (at 32 and 64 of
//! its fast events with the defaults); the [`Classifier`] gives its events plant (or
//! noise) meanwhile, so an insect's first events are lost. The [`HeldClassifier`] keeps
//! each event that went to a candidate still being tested, and every event after it
//! (the output stays in input order), until the candidate is confirmed (the held events
//! become insect), fails a test or expires (they keep their class), or the event is
//! `hold_us` old, or more than `max_held_events` are held (then the oldest goes out with
//! what is known so far). Events behind no open candidate go out at once. The output
//! depends only on the input events (no clock); memory is bounded by `max_held_events`.

use super::{Classifier, ClassifierSettings, EventClass, MAX_CONFIRMATIONS};
use std::collections::VecDeque;

/// One classified event as it leaves the holder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeldEvent {
    pub t_us: i64,
    pub x: u16,
    pub y: u16,
    pub p: u8,
    pub class: EventClass,
}

/// An event waiting for its candidate's verdict.
#[derive(Debug, Clone, Copy)]
struct Waiting {
    event: HeldEvent,
    /// The candidate it went to (`NO_CANDIDATE`: it waits only behind earlier events).
    candidate: u64,
}

/// `Waiting::candidate` of an event that went to no candidate (serial numbers count
/// from 0 and never reach it).
const NO_CANDIDATE: u64 = u64::MAX;

impl Waiting {
    fn candidate(&self) -> Option<u64> {
        (self.candidate != NO_CANDIDATE).then_some(self.candidate)
    }
}

/// What is known of a candidate that held events went to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Verdict {
    /// Confirmed: its held events are insect.
    Confirmed,
    /// Failed a test or expired: its held events keep their class.
    Closed,
    /// Still being tested; decided at the latest by this time, µs.
    Open { deadline_us: i64 },
}

/// The classifier with its output held back while candidate tracks are tested.
#[derive(Debug, Clone)]
pub struct HeldClassifier {
    classifier: Classifier,
    hold_us: i64,
    max_held: usize,
    queue: VecDeque<Waiting>,
    /// Candidates confirmed while events may wait for them (newest last, bounded).
    confirmed: VecDeque<u64>,
    /// Scratch for `Classifier::take_confirmations`.
    taken: Vec<u64>,
    /// The verdict on the candidate of the event at the front, as last looked up (valid
    /// while the classifier's decision count is `cached_decisions`): most held events in
    /// a row went to the same candidate, so the track list is scanned once for them.
    cached: Option<(u64, Verdict)>,
    cached_decisions: u64,
    /// Latest event time seen, µs.
    now_us: i64,
    /// The event at the front waits at least until this time, µs, unless a candidate
    /// is decided (the classifier's decision count moves from `wait_decisions`) or the
    /// queue is full: later events skip the release loop meanwhile.
    wait_until_us: i64,
    wait_decisions: u64,
    /// Events let out before their candidate was decided because `max_held_events`
    /// were held.
    released_early: u64,
}

impl HeldClassifier {
    /// A held classifier for a `width`×`height` sensor.
    pub fn new(settings: ClassifierSettings, width: u16, height: u16) -> Self {
        HeldClassifier {
            classifier: Classifier::new(settings, width, height),
            hold_us: settings.hold_us,
            max_held: settings.max_held_events.max(1),
            queue: VecDeque::new(),
            confirmed: VecDeque::with_capacity(MAX_CONFIRMATIONS),
            taken: Vec::new(),
            cached: None,
            cached_decisions: 0,
            now_us: i64::MIN,
            wait_until_us: i64::MIN,
            wait_decisions: 0,
            released_early: 0,
        }
    }

    /// Classifies one event (time order as for [`Classifier::classify`]) and appends to
    /// `out` the events whose class is now final, in input order.
    pub fn push(&mut self, t_us: i64, x: u16, y: u16, p: u8, out: &mut Vec<HeldEvent>) {
        let class = self.classifier.classify(t_us, x, y);
        let event = HeldEvent {
            t_us,
            x,
            y,
            p,
            class,
        };
        self.now_us = self.now_us.max(t_us);
        self.classifier.take_confirmations(&mut self.taken);
        for id in self.taken.drain(..) {
            if self.confirmed.len() == MAX_CONFIRMATIONS {
                self.confirmed.pop_front();
            }
            self.confirmed.push_back(id);
        }
        let candidate = self.classifier.last_candidate();
        let was_empty = self.queue.is_empty();
        if self.hold_us <= 0 || (candidate.is_none() && was_empty) {
            out.push(event);
            return;
        }
        self.queue.push_back(Waiting {
            event,
            candidate: candidate.unwrap_or(NO_CANDIDATE),
        });
        let unchanged = !was_empty
            && self.now_us < self.wait_until_us
            && self.classifier.decisions() == self.wait_decisions
            && self.queue.len() <= self.max_held;
        if !unchanged {
            self.release(out);
        }
    }

    /// Lets out every held event with what is known now (the end of the stream).
    pub fn flush(&mut self, out: &mut Vec<HeldEvent>) {
        while let Some(w) = self.queue.pop_front() {
            let verdict = w.candidate().map(|id| self.verdict(id));
            out.push(decided(w, verdict));
        }
    }

    /// Events held now.
    pub fn held(&self) -> usize {
        self.queue.len()
    }

    /// Events let out before their candidate was decided because `max_held_events` were
    /// held, so far.
    pub fn released_early(&self) -> u64 {
        self.released_early
    }

    /// The classifier inside (diagnostics: its last track).
    pub fn classifier(&self) -> &Classifier {
        &self.classifier
    }

    /// What is known now of candidate `id` (cached while no candidate is decided).
    fn verdict(&mut self, id: u64) -> Verdict {
        let decisions = self.classifier.decisions();
        if decisions != self.cached_decisions {
            self.cached = None;
            self.cached_decisions = decisions;
        }
        if let Some((cached_id, verdict)) = self.cached {
            let expired =
                matches!(verdict, Verdict::Open { deadline_us } if self.now_us > deadline_us);
            if cached_id == id && !expired {
                return verdict;
            }
        }
        let verdict = if self.confirmed.contains(&id) {
            Verdict::Confirmed
        } else {
            match self.classifier.candidate_deadline(self.now_us, id) {
                Some(deadline_us) => Verdict::Open { deadline_us },
                None => Verdict::Closed,
            }
        };
        self.cached = Some((id, verdict));
        verdict
    }

    /// Lets out the events at the front that no longer wait: their candidate is decided,
    /// or they are `hold_us` old, or too many are held.
    fn release(&mut self, out: &mut Vec<HeldEvent>) {
        while let Some(&front) = self.queue.front() {
            let verdict = front.candidate().map(|id| self.verdict(id));
            if let Some(Verdict::Open { deadline_us }) = verdict {
                let due_us = front.event.t_us.saturating_add(self.hold_us);
                if self.now_us < due_us {
                    if self.queue.len() <= self.max_held {
                        // Nothing changes for the front before this, unless a
                        // candidate is decided.
                        self.wait_until_us = due_us.min(deadline_us.saturating_add(1));
                        self.wait_decisions = self.classifier.decisions();
                        return;
                    }
                    self.released_early += 1;
                }
            }
            self.queue.pop_front();
            out.push(decided(front, verdict));
        }
    }
}

/// The event's class: insect when its candidate has been confirmed.
fn decided(w: Waiting, verdict: Option<Verdict>) -> HeldEvent {
    HeldEvent {
        class: if verdict == Some(Verdict::Confirmed) {
            EventClass::Insect
        } else {
            w.event.class
        },
        ..w.event
    }
}
