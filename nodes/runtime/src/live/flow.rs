//! The pure parts of the live shell's flow control: when to wait for the readers'
//! acknowledgements, how to count sequence gaps, and how long to sleep to pace a
//! source against its stamps. No clock and no I/O here; the shell passes times in.
//!
//! Why a byte budget: RustDDS 0.15 bounds a reliable writer's send window in
//! *samples* (RESOURCE_LIMITS max_samples, 8192 by default), not bytes. With messages
//! of ≈1 MB that is gigabytes in flight, while the reader's UDP socket holds at most
//! `net.core.rmem_max` (4 MiB here). The shell therefore keeps its own window in
//! bytes: after writing [`AckWindow::budget_bytes`] it waits until every matched
//! reader has acknowledged everything, so no more than about one budget is ever
//! outstanding at the receiver.

use std::collections::{BTreeMap, VecDeque};
use std::time::Duration;

/// Decides when a publisher must wait for acknowledgements (see the module docs).
#[derive(Debug, Clone)]
pub struct AckWindow {
    budget_bytes: usize,
    budget_messages: usize,
    unacknowledged_bytes: usize,
    unacknowledged_messages: usize,
}

impl AckWindow {
    /// A window of `budget_bytes` and at most `budget_messages` messages (each at
    /// least one).
    pub fn new(budget_bytes: usize, budget_messages: usize) -> Self {
        AckWindow {
            budget_bytes: budget_bytes.max(1),
            budget_messages: budget_messages.max(1),
            unacknowledged_bytes: 0,
            unacknowledged_messages: 0,
        }
    }

    /// The budget in bytes.
    pub fn budget_bytes(&self) -> usize {
        self.budget_bytes
    }

    /// Bytes written since the last full acknowledgement.
    pub fn unacknowledged_bytes(&self) -> usize {
        self.unacknowledged_bytes
    }

    /// Records a written message of `bytes`; true when the writer must now wait for
    /// acknowledgements before writing more.
    pub fn wrote(&mut self, bytes: usize) -> bool {
        self.unacknowledged_bytes = self.unacknowledged_bytes.saturating_add(bytes);
        self.unacknowledged_messages += 1;
        self.unacknowledged_bytes >= self.budget_bytes
            || self.unacknowledged_messages >= self.budget_messages
    }

    /// Everything written so far has been acknowledged.
    pub fn acknowledged(&mut self) {
        self.unacknowledged_bytes = 0;
        self.unacknowledged_messages = 0;
    }
}

/// Counts samples missing from each writer's sequence on one topic. DDS numbers every
/// writer's samples 1, 2, 3...; a reliable reader gets them in order, so a jump means
/// the writer dropped samples (a GAP) and they are lost. The first sample seen from a
/// writer sets its base: a reader that joins late has not lost what came before.
#[derive(Debug, Clone, Default)]
pub struct SequenceGaps {
    next_expected: BTreeMap<[u8; 16], i64>,
    lost: u64,
    out_of_order: u64,
    before_first: u64,
}

/// What one received sample meant for the sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SequenceStep {
    /// The sample that was expected (or the first from its writer).
    InOrder,
    /// `missing` samples before this one never arrived.
    Gap { missing: u64 },
    /// A sample at or below one already seen (a duplicate or reordering).
    Behind,
}

impl SequenceGaps {
    /// An empty tracker.
    pub fn new() -> Self {
        Self::default()
    }

    /// Records sample `sequence` from writer `writer`.
    pub fn observe(&mut self, writer: [u8; 16], sequence: i64) -> SequenceStep {
        let step = match self.next_expected.get(&writer) {
            None => {
                // DDS numbers a writer's samples from 1: what came before this one
                // went out before this reader was there (or while it was not).
                let earlier = u64::try_from(sequence.saturating_sub(1)).unwrap_or(0);
                self.before_first = self.before_first.saturating_add(earlier);
                SequenceStep::InOrder
            }
            Some(&expected) if sequence == expected => SequenceStep::InOrder,
            Some(&expected) if sequence > expected => SequenceStep::Gap {
                missing: u64::try_from(sequence - expected).unwrap_or(u64::MAX),
            },
            Some(_) => SequenceStep::Behind,
        };
        match step {
            SequenceStep::Gap { missing } => self.lost = self.lost.saturating_add(missing),
            SequenceStep::Behind => self.out_of_order += 1,
            SequenceStep::InOrder => {}
        }
        if step != SequenceStep::Behind {
            self.next_expected
                .insert(writer, sequence.saturating_add(1));
        }
        step
    }

    /// Samples missing so far, over all writers.
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// Samples that came at or below one already seen.
    pub fn out_of_order(&self) -> u64 {
        self.out_of_order
    }

    /// Samples the writers had sent before the first one this reader got from each
    /// (summed over writers): for a node restarted mid-run, what its earlier
    /// incarnation handled plus what nobody handled.
    pub fn before_first(&self) -> u64 {
        self.before_first
    }

    /// How many writers were seen.
    pub fn writers(&self) -> usize {
        self.next_expected.len()
    }
}

/// The samples taken from the readers and not yet handed to the node, handed out in
/// arrival order without ever reordering the samples of one stream (one writer on one
/// input port).
///
/// A reliable reader hands over each writer's samples in sequence order, but their
/// receive times are not in that order: a sample repaired after a lost fragment is
/// stamped when the repair came, later than the samples behind it. Sorting by receive
/// time alone therefore swaps a writer's samples and makes a late sample look like a
/// gap followed by a duplicate. This queue keeps every stream's own order and
/// interleaves the streams by the receive time of each stream's next sample.
#[derive(Debug)]
pub struct ArrivalQueue<K, T> {
    streams: BTreeMap<K, VecDeque<(u64, usize, T)>>,
    len: usize,
    bytes: usize,
}

impl<K: Ord + Clone, T> Default for ArrivalQueue<K, T> {
    fn default() -> Self {
        ArrivalQueue {
            streams: BTreeMap::new(),
            len: 0,
            bytes: 0,
        }
    }
}

impl<K: Ord + Clone, T> ArrivalQueue<K, T> {
    /// An empty queue.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends `item` (of `bytes`, received at `received_ticks`) to its `stream`.
    pub fn push(&mut self, stream: K, received_ticks: u64, bytes: usize, item: T) {
        self.streams
            .entry(stream)
            .or_default()
            .push_back((received_ticks, bytes, item));
        self.len += 1;
        self.bytes = self.bytes.saturating_add(bytes);
    }

    /// The next item: the head of the stream whose head came first (ties: the lowest
    /// stream key).
    pub fn pop(&mut self) -> Option<T> {
        let key = self
            .streams
            .iter()
            .filter_map(|(key, queue)| queue.front().map(|(ticks, _, _)| (*ticks, key)))
            .min_by_key(|(ticks, _)| *ticks)
            .map(|(_, key)| key.clone())?;
        let queue = self.streams.get_mut(&key)?;
        let (_, bytes, item) = queue.pop_front()?;
        if queue.is_empty() {
            self.streams.remove(&key);
        }
        self.len -= 1;
        self.bytes = self.bytes.saturating_sub(bytes);
        Some(item)
    }

    /// Items waiting.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing waits.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Bytes waiting.
    pub fn bytes(&self) -> usize {
        self.bytes
    }
}

/// The bound on what a node's shell holds for it: the samples taken from its readers
/// and not yet handed to the node, in bytes. Beyond [`InputBacklog::max_bytes`] a new
/// data sample is dropped (the newest, not the oldest) and counted on its input port.
///
/// Why the newest: what waits has been taken in order and may already sit in the
/// stamp merge; refusing at the door keeps every input's handed messages one
/// contiguous run per overflow, is decided by the taker thread alone (no reach into
/// the node loop's queues) and bounds the channel between the two as well. A stage
/// that falls behind then works through what it has and loses the samples that came
/// while it was full, as a full socket buffer does.
///
/// Latched inputs (camera_info, the calibration's results, transforms) are never
/// dropped: a transient-local writer does not send them again, and without them a
/// stage hands no data at all. They count towards the bytes. A sample larger than
/// the whole bound is taken when nothing else waits, so a big message never stalls
/// an input for good.
#[derive(Debug, Clone)]
pub struct InputBacklog {
    max_bytes: usize,
    bytes: usize,
    messages: usize,
    peak_bytes: usize,
    dropped: Vec<u64>,
}

/// Bytes charged per held sample on top of its CDR body: the shell's bookkeeping (the
/// sample's queue entry, writer id, sequence number, receive time), rounded up, so a
/// flood of empty messages is bounded too.
pub const BACKLOG_OVERHEAD_BYTES: usize = 128;

impl InputBacklog {
    /// A bound of `max_bytes` over `ports` input ports.
    pub fn new(max_bytes: usize, ports: usize) -> Self {
        InputBacklog {
            max_bytes,
            bytes: 0,
            messages: 0,
            peak_bytes: 0,
            dropped: vec![0; ports],
        }
    }

    /// What a sample of `body_bytes` is charged (see [`BACKLOG_OVERHEAD_BYTES`]).
    pub fn charge(body_bytes: usize) -> usize {
        body_bytes.saturating_add(BACKLOG_OVERHEAD_BYTES)
    }

    /// Offers a sample of `body_bytes` on `port`; true when it is taken (and now
    /// held), false when it is dropped (and counted on `port`). `latched` samples
    /// are always taken.
    pub fn admit(&mut self, port: usize, body_bytes: usize, latched: bool) -> bool {
        let charge = Self::charge(body_bytes);
        let fits = self.bytes.saturating_add(charge) <= self.max_bytes;
        if latched || fits || self.messages == 0 {
            self.bytes = self.bytes.saturating_add(charge);
            self.messages += 1;
            self.peak_bytes = self.peak_bytes.max(self.bytes);
            true
        } else {
            if let Some(count) = self.dropped.get_mut(port) {
                *count += 1;
            }
            false
        }
    }

    /// A held sample of `body_bytes` left the backlog (it was handed to the node).
    pub fn release(&mut self, body_bytes: usize) {
        self.bytes = self.bytes.saturating_sub(Self::charge(body_bytes));
        self.messages = self.messages.saturating_sub(1);
    }

    /// The bound in bytes.
    pub fn max_bytes(&self) -> usize {
        self.max_bytes
    }

    /// Bytes held now.
    pub fn bytes(&self) -> usize {
        self.bytes
    }

    /// Samples held now.
    pub fn messages(&self) -> usize {
        self.messages
    }

    /// The most bytes ever held at once.
    pub fn peak_bytes(&self) -> usize {
        self.peak_bytes
    }

    /// Samples dropped so far, per input port.
    pub fn dropped(&self) -> &[u64] {
        &self.dropped
    }

    /// Samples dropped so far over all ports.
    pub fn dropped_total(&self) -> u64 {
        self.dropped.iter().sum()
    }
}

/// Hands a node's inputs over in the order the replay executor would, as far as a live
/// process can know it: latched inputs (calibration, camera_info, transforms) first
/// and as they come; no data message before every latched input has delivered once (in
/// a replay they are stamped before the data they configure); and the data inputs
/// merged by (stamp, topic name), a message being handed only once every other open
/// data input has a message waiting, so that nothing stamped earlier can still come
/// on it. Each input's own messages keep their order.
///
/// An input is closed when its publishers are gone (the shell tells, from discovery);
/// a closed input is not waited for. `pop(true)` gives up the wait (the shell does so
/// after a bounded time, and at the end, so a silent publisher cannot hold the node
/// for ever).
#[derive(Debug)]
pub struct StampMerge<T> {
    ports: Vec<MergePort<T>>,
    len: usize,
    bytes: usize,
}

#[derive(Debug)]
struct MergePort<T> {
    topic: String,
    latched: bool,
    seen: bool,
    closed: bool,
    /// Not waited for until its next message (the shell gave up on it).
    given_up: bool,
    queue: VecDeque<(i64, usize, T)>,
}

/// What [`StampMerge::pop`] found.
#[derive(Debug, PartialEq, Eq)]
pub enum MergeStep<T> {
    /// The next message of `port`.
    Next { port: usize, item: T },
    /// Nothing can be handed yet: input `port` is open and has nothing waiting.
    Waiting { port: usize },
    /// Nothing waits at all.
    Empty,
}

impl<T> StampMerge<T> {
    /// A merge over inputs given as (topic name, latched), in port order.
    pub fn new(ports: Vec<(String, bool)>) -> Self {
        StampMerge {
            ports: ports
                .into_iter()
                .map(|(topic, latched)| MergePort {
                    topic,
                    latched,
                    seen: false,
                    closed: false,
                    given_up: false,
                    queue: VecDeque::new(),
                })
                .collect(),
            len: 0,
            bytes: 0,
        }
    }

    /// Queues `item` (of `bytes`, stamped `stamp_ns`) on input `port`; an unknown
    /// port is ignored and false.
    pub fn push(&mut self, port: usize, stamp_ns: i64, bytes: usize, item: T) -> bool {
        let Some(entry) = self.ports.get_mut(port) else {
            return false;
        };
        entry.seen = true;
        entry.given_up = false;
        entry.queue.push_back((stamp_ns, bytes, item));
        self.len += 1;
        self.bytes = self.bytes.saturating_add(bytes);
        true
    }

    /// Marks input `port` as closed (publishers gone) or open again.
    pub fn set_closed(&mut self, port: usize, closed: bool) {
        if let Some(entry) = self.ports.get_mut(port) {
            entry.closed = closed;
        }
    }

    /// Stops waiting for input `port` until its next message comes (the shell calls
    /// this when it has waited too long for a silent input).
    pub fn stop_waiting_for(&mut self, port: usize) {
        if let Some(entry) = self.ports.get_mut(port) {
            entry.given_up = true;
        }
    }

    /// The next message in merge order, or why there is none; `give_up` hands the
    /// earliest waiting message even when an open input has nothing waiting.
    pub fn pop(&mut self, give_up: bool) -> MergeStep<T> {
        if self.len == 0 {
            return MergeStep::Empty;
        }
        let latched_head = self
            .ports
            .iter()
            .position(|p| p.latched && !p.queue.is_empty());
        let chosen = match latched_head {
            Some(port) => port,
            None => {
                let waiting_for = self.ports.iter().position(|p| {
                    p.queue.is_empty() && !p.closed && !p.given_up && (!p.latched || !p.seen)
                });
                match waiting_for {
                    Some(port) if !give_up => return MergeStep::Waiting { port },
                    _ => {}
                }
                let earliest = self
                    .ports
                    .iter()
                    .enumerate()
                    .filter_map(|(i, p)| p.queue.front().map(|(stamp, _, _)| (*stamp, &p.topic, i)))
                    .min();
                match earliest {
                    Some((_, _, port)) => port,
                    None => return MergeStep::Empty,
                }
            }
        };
        let Some((_, bytes, item)) = self.ports[chosen].queue.pop_front() else {
            return MergeStep::Empty;
        };
        self.len -= 1;
        self.bytes = self.bytes.saturating_sub(bytes);
        MergeStep::Next { port: chosen, item }
    }

    /// Messages waiting.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing waits.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Bytes waiting.
    pub fn bytes(&self) -> usize {
        self.bytes
    }
}

/// Paces a source node against its stamps: a message stamped `stamp_ns` is due
/// `(stamp_ns - first_stamp_ns) / speed` after the first one was published.
#[derive(Debug, Clone)]
pub struct Pacer {
    speed: f64,
    first_stamp_ns: Option<i64>,
}

impl Pacer {
    /// `speed` × real time; 0 (or anything not positive and finite) is as fast as
    /// possible.
    pub fn new(speed: f64) -> Self {
        Pacer {
            speed,
            first_stamp_ns: None,
        }
    }

    /// How long to wait before publishing a message stamped `stamp_ns`, `elapsed`
    /// after the first message was published.
    pub fn delay(&mut self, stamp_ns: i64, elapsed: Duration) -> Duration {
        if !(self.speed.is_finite() && self.speed > 0.0) {
            return Duration::ZERO;
        }
        let first = *self.first_stamp_ns.get_or_insert(stamp_ns);
        let since_first_ns = stamp_ns.saturating_sub(first).max(0) as f64;
        let due = Duration::from_secs_f64(since_first_ns / self.speed / 1e9);
        due.saturating_sub(elapsed)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (house rules)
mod tests {
    use super::*;

    #[test]
    fn ack_window_asks_to_wait_once_the_budget_is_written() {
        let mut window = AckWindow::new(1000, 100);
        assert!(!window.wrote(400));
        assert!(!window.wrote(599));
        assert!(window.wrote(1));
        window.acknowledged();
        assert_eq!(window.unacknowledged_bytes(), 0);
        assert!(
            window.wrote(5000),
            "one message over the budget waits at once"
        );
        window.acknowledged();
        assert!(!(0..99).any(|_| window.wrote(1)));
        assert!(window.wrote(1), "the 100th small message waits");
    }

    #[test]
    fn sequence_gaps_count_missing_samples_per_writer() {
        let (a, b) = ([1u8; 16], [2u8; 16]);
        let mut gaps = SequenceGaps::new();
        assert_eq!(gaps.observe(a, 5), SequenceStep::InOrder); // late joiner: base 5
        assert_eq!(gaps.observe(a, 6), SequenceStep::InOrder);
        assert_eq!(gaps.observe(b, 1), SequenceStep::InOrder);
        assert_eq!(gaps.observe(a, 9), SequenceStep::Gap { missing: 2 });
        assert_eq!(gaps.observe(b, 2), SequenceStep::InOrder);
        assert_eq!(gaps.observe(a, 9), SequenceStep::Behind);
        assert_eq!(gaps.observe(a, 10), SequenceStep::InOrder);
        assert_eq!(
            (gaps.lost(), gaps.out_of_order(), gaps.writers()),
            (2, 1, 2)
        );
        // Writer a's first sample was its 5th, b's its 1st.
        assert_eq!(gaps.before_first(), 4);
    }

    #[test]
    fn arrival_queue_keeps_each_writers_order_and_interleaves_by_receive_time() {
        // (stream, sequence, received_ticks): writer "a" had sample 2 repaired late
        // (ticks 50), after its samples 3 and 4 had come; writer "b" is in between.
        let batch = [
            ("a", 1, 10),
            ("a", 2, 50),
            ("a", 3, 20),
            ("a", 4, 30),
            ("b", 1, 15),
            ("b", 2, 60),
        ];
        let mut queue = ArrivalQueue::new();
        for sample in batch {
            queue.push(sample.0, sample.2, 100, sample);
        }
        assert_eq!((queue.len(), queue.bytes()), (6, 600));
        let mut order = Vec::new();
        let mut gaps = SequenceGaps::new();
        while let Some(sample) = queue.pop() {
            let writer = if sample.0 == "a" {
                [1u8; 16]
            } else {
                [2u8; 16]
            };
            assert_eq!(
                gaps.observe(writer, i64::from(sample.1)),
                SequenceStep::InOrder
            );
            order.push((sample.0, sample.1));
        }
        assert_eq!(
            order,
            vec![("a", 1), ("b", 1), ("a", 2), ("a", 3), ("a", 4), ("b", 2)]
        );
        assert!(queue.is_empty() && queue.bytes() == 0);
    }

    #[test]
    fn input_backlog_drops_the_newest_data_beyond_its_bound_and_counts_per_port() {
        let charge = InputBacklog::charge(1000);
        assert_eq!(charge, 1000 + BACKLOG_OVERHEAD_BYTES);
        // Room for exactly three 1000-byte samples.
        let mut backlog = InputBacklog::new(3 * charge, 2);
        assert!(backlog.admit(0, 1000, false));
        assert!(backlog.admit(1, 1000, false));
        assert!(backlog.admit(0, 1000, false));
        assert_eq!((backlog.messages(), backlog.bytes()), (3, 3 * charge));
        // Full: new data on either port is dropped and counted on that port.
        assert!(!backlog.admit(0, 1000, false));
        assert!(!backlog.admit(1, 1000, false));
        assert!(!backlog.admit(1, 1, false));
        assert_eq!(backlog.dropped(), &[1, 2]);
        // A latched sample is taken even now, and counts.
        assert!(backlog.admit(1, 10, true));
        assert_eq!(backlog.bytes(), 3 * charge + InputBacklog::charge(10));
        // Handing samples to the node makes room again.
        backlog.release(1000);
        backlog.release(10);
        assert!(backlog.admit(0, 1000, false));
        assert_eq!(backlog.dropped_total(), 3);
        assert_eq!(backlog.peak_bytes(), 3 * charge + InputBacklog::charge(10));
        // An unknown port is dropped without a count to put it in (and no panic).
        assert!(!backlog.admit(7, 1000, false));
        assert_eq!(backlog.dropped_total(), 3);
    }

    #[test]
    fn input_backlog_takes_an_oversized_sample_only_when_nothing_waits() {
        let mut backlog = InputBacklog::new(100, 1);
        assert!(backlog.admit(0, 5000, false), "alone, it is taken");
        assert!(!backlog.admit(0, 1, false), "behind it, nothing fits");
        backlog.release(5000);
        assert_eq!((backlog.messages(), backlog.bytes()), (0, 0));
        assert!(backlog.admit(0, 5000, false));
        assert_eq!(backlog.dropped(), &[1]);
    }

    #[test]
    fn pacer_spaces_messages_by_stamp_over_speed() {
        // Durations from f64 seconds round to the nanosecond; a microsecond is far
        // below any sleep the shell can honour.
        const TOLERANCE: Duration = Duration::from_micros(1);
        let mut pacer = Pacer::new(2.0);
        assert_eq!(pacer.delay(1_000_000_000, Duration::ZERO), Duration::ZERO);
        // 1 s of stamps at 2× real time is due 0.5 s after the first.
        let wait = pacer.delay(2_000_000_000, Duration::from_millis(100));
        assert!(
            wait.abs_diff(Duration::from_millis(400)) <= TOLERANCE,
            "{wait:?}"
        );
        assert_eq!(
            pacer.delay(2_000_000_000, Duration::from_secs(1)),
            Duration::ZERO
        );
        let mut flat_out = Pacer::new(0.0);
        assert_eq!(flat_out.delay(0, Duration::ZERO), Duration::ZERO);
        assert_eq!(
            flat_out.delay(9_000_000_000, Duration::ZERO),
            Duration::ZERO
        );
    }
    #[test]
    fn stamp_merge_orders_data_by_stamp_after_the_latched_inputs() {
        // Ports: 0 left data, 1 right data, 2 latched camera_info.
        let mut merge = StampMerge::new(vec![
            ("/left/e".to_string(), false),
            ("/right/e".to_string(), false),
            ("/info".to_string(), true),
        ]);
        assert_eq!(merge.pop(false), MergeStep::Empty);
        merge.push(0, 10, 1, "l10");
        merge.push(0, 30, 1, "l30");
        // Right has nothing yet, and camera_info never came: both are waited for.
        assert_eq!(merge.pop(false), MergeStep::Waiting { port: 1 });
        merge.push(1, 20, 1, "r20");
        assert_eq!(merge.pop(false), MergeStep::Waiting { port: 2 });
        merge.push(2, 5, 1, "info");
        assert_eq!(
            merge.pop(false),
            MergeStep::Next {
                port: 2,
                item: "info"
            }
        );
        assert_eq!(
            merge.pop(false),
            MergeStep::Next {
                port: 0,
                item: "l10"
            }
        );
        assert_eq!(
            merge.pop(false),
            MergeStep::Next {
                port: 1,
                item: "r20"
            }
        );
        // r20 is gone: l30 waits until right has something or is closed.
        assert_eq!(merge.pop(false), MergeStep::Waiting { port: 1 });
        merge.set_closed(1, true);
        assert_eq!(
            merge.pop(false),
            MergeStep::Next {
                port: 0,
                item: "l30"
            }
        );
        assert_eq!(merge.pop(false), MergeStep::Empty);
        assert_eq!((merge.len(), merge.bytes()), (0, 0));
    }

    #[test]
    fn stamp_merge_breaks_ties_by_topic_and_gives_up_on_request() {
        let mut merge = StampMerge::new(vec![("/b".to_string(), false), ("/a".to_string(), false)]);
        merge.push(0, 7, 1, "b7");
        merge.push(1, 7, 1, "a7");
        // Equal stamps: the replay orders by topic name after rank.
        assert_eq!(
            merge.pop(false),
            MergeStep::Next {
                port: 1,
                item: "a7"
            }
        );
        assert_eq!(merge.pop(false), MergeStep::Waiting { port: 1 });
        assert_eq!(
            merge.pop(true),
            MergeStep::Next {
                port: 0,
                item: "b7"
            }
        );
        // Given up on /a: /b flows without it, until /a speaks again.
        merge.stop_waiting_for(1);
        merge.push(0, 8, 1, "b8");
        assert_eq!(
            merge.pop(false),
            MergeStep::Next {
                port: 0,
                item: "b8"
            }
        );
        merge.push(1, 9, 1, "a9");
        merge.push(0, 10, 1, "b10");
        assert_eq!(
            merge.pop(false),
            MergeStep::Next {
                port: 1,
                item: "a9"
            }
        );
        assert_eq!(merge.pop(false), MergeStep::Waiting { port: 1 });
        // A message pushed on an unknown port is refused.
        assert!(!merge.push(9, 1, 1, "x"));
    }
}
