//! Chunk independence: a stream cut anywhere decodes to the same events; packet cutting keeps
//! the events, and every packet decodes alone.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (house rules)

mod common;

use common::*;
use event_codec::{
    EventColumns, Evt2Decoder, Evt3Decoder, Evt3PacketCutter, PacketLimits, TriggerColumns,
};

/// Decodes `body` fed as consecutive chunks of the sizes `sizes` yields (cycled).
fn decode_evt3_chunked(file: &RawFile, sizes: &[usize], first: usize) -> EventColumns {
    let mut d = Evt3Decoder::new(file.header.geometry);
    let mut events = EventColumns::default();
    let mut triggers = TriggerColumns::default();
    let body = file.body();
    let mut pos = first.min(body.len());
    d.decode(&body[..pos], &mut events, &mut triggers);
    let mut k = 0;
    while pos < body.len() {
        let end = (pos + sizes[k % sizes.len()]).min(body.len());
        d.decode(&body[pos..end], &mut events, &mut triggers);
        pos = end;
        k += 1;
    }
    d.finish().unwrap();
    events
}

#[test]
fn evt3_sample_decodes_identically_when_cut_at_every_byte_boundary() {
    let file = RawFile::load("evt3_sample.raw");
    let (whole, _) = decode_all(&file);
    assert_eq!(whole.len(), 219_596);
    // Chunks of 1 byte cut at every byte boundary; of 2 bytes from offset 0 at every word
    // boundary and from offset 1 inside every word; the cycling sizes mix both.
    let cycling: Vec<usize> = (1..=37).collect();
    for (sizes, first, what) in [
        (&[1usize][..], 0usize, "1-byte chunks"),
        (&[2], 0, "2-byte chunks"),
        (&[2], 1, "2-byte chunks after an odd first byte"),
        (&[3], 0, "3-byte chunks"),
        (&cycling[..], 5, "chunks of 1..=37 bytes"),
    ] {
        let chunked = decode_evt3_chunked(&file, sizes, first);
        if let Some(diff) = first_difference(&chunked, &whole) {
            panic!("{what}: {diff}");
        }
    }
}

#[test]
fn evt3_sample_prefix_split_at_each_of_the_first_8000_bytes() {
    let file = RawFile::load("evt3_sample.raw");
    const PREFIX_BYTES: usize = 8000;
    let body = &file.body()[..PREFIX_BYTES];
    let decode = |cut: usize| {
        let mut d = Evt3Decoder::new(file.header.geometry);
        let mut events = EventColumns::default();
        let mut triggers = TriggerColumns::default();
        d.decode(&body[..cut], &mut events, &mut triggers);
        d.decode(&body[cut..], &mut events, &mut triggers);
        (events, *d.stats())
    };
    let (whole, whole_stats) = decode(0);
    assert!(
        whole.len() > 1000,
        "prefix too small to be a test: {}",
        whole.len()
    );
    for cut in 1..PREFIX_BYTES {
        let (events, stats) = decode(cut);
        if let Some(diff) = first_difference(&events, &whole) {
            panic!("cut at byte {cut}: {diff}");
        }
        assert_eq!(stats, whole_stats, "cut at byte {cut}: stats differ");
    }
}

#[test]
fn evt2_sample_decodes_identically_in_odd_chunks() {
    let file = RawFile::load("evt2_sample.raw");
    let (whole, _) = decode_all(&file);
    assert_eq!(whole.len(), 539_481);
    for size in [1usize, 3, 5, 7, 4093] {
        let mut d = Evt2Decoder::new(file.header.geometry);
        let mut events = EventColumns::default();
        let mut triggers = TriggerColumns::default();
        for chunk in file.body().chunks(size) {
            d.decode(chunk, &mut events, &mut triggers);
        }
        d.finish().unwrap();
        if let Some(diff) = first_difference(&events, &whole) {
            panic!("{size}-byte chunks: {diff}");
        }
    }
}

fn check_packets(file: &RawFile, limits: PacketLimits, feed_bytes: usize) {
    let (whole, _) = decode_all(file);
    let mut cutter = Evt3PacketCutter::new(limits);
    let mut packets = Vec::new();
    for chunk in file.body().chunks(feed_bytes) {
        cutter.push(chunk, &mut packets);
    }
    packets.extend(cutter.finish().unwrap());
    assert!(
        packets.len() > 3,
        "limits too loose to test cutting: {}",
        packets.len()
    );

    // In order, through one decoder: the original events.
    let mut d = Evt3Decoder::new(file.header.geometry);
    let mut joined = EventColumns::default();
    let mut triggers = TriggerColumns::default();
    for p in &packets {
        d.decode(&p.bytes, &mut joined, &mut triggers);
    }
    if let Some(diff) = first_difference(&joined, &whole) {
        panic!("packets decoded in order: {diff}");
    }

    // Each alone, through a fresh decoder: the same events, within the packet's limits.
    let mut alone = EventColumns::default();
    for (k, p) in packets.iter().enumerate() {
        let mut d = Evt3Decoder::new(file.header.geometry);
        if let Some(t) = p.time_base_us {
            d.set_time_reference(t);
        }
        let before = alone.len();
        d.decode(&p.bytes, &mut alone, &mut triggers);
        let continued_overrun = 4; // at most two CONTINUED words may follow the size limit
        assert!(
            p.bytes.len() <= limits.max_bytes + continued_overrun,
            "packet {k}: {} bytes",
            p.bytes.len()
        );
        if let Some(base) = p.time_base_us {
            for &t in &alone.t_us[before..] {
                assert!(
                    t >= base && t - base < limits.max_duration_us,
                    "packet {k}: t {t}, base {base}"
                );
            }
        }
    }
    if let Some(diff) = first_difference(&alone, &whole) {
        panic!("packets decoded alone: {diff}");
    }
}

#[test]
fn evt3_sample_cut_into_packets_by_time() {
    let file = RawFile::load("evt3_sample.raw");
    check_packets(&file, PacketLimits::new(500, 1 << 20).unwrap(), 4096);
}

#[test]
fn evt3_sample_cut_into_packets_by_size_fed_in_odd_chunks() {
    let file = RawFile::load("evt3_sample.raw");
    check_packets(&file, PacketLimits::new(1_000_000, 1000).unwrap(), 333);
}

/// Self-contained packets of one event each at `event_times_us`, one empty packet every
/// `packet_us` between them, each empty one with a time mark when `marked`; decoded by one
/// decoder across the packets (as stereo_depth decodes the segmentation's output).
fn decode_sparse_packets(event_times_us: &[i64], packet_us: i64, marked: bool) -> Vec<i64> {
    use event_codec::Evt3Encoder;
    let mut encoder = Evt3Encoder::new();
    let mut decoder = Evt3Decoder::new(None);
    let (mut out, mut triggers) = (EventColumns::default(), TriggerColumns::default());
    let mut t = 0;
    let end = event_times_us.last().copied().unwrap_or(0);
    while t <= end {
        let mut bytes = Vec::new();
        encoder.start_self_contained();
        let mut events = EventColumns::default();
        for &e in event_times_us
            .iter()
            .filter(|&&e| e >= t && e < t + packet_us)
        {
            events.push(e, 5, 7, 1);
        }
        encoder
            .encode(&events, &TriggerColumns::default(), &mut bytes)
            .unwrap();
        if marked {
            encoder.mark_time(t + packet_us - 1, &mut bytes);
        }
        decoder.decode(&bytes, &mut out, &mut triggers);
        t += packet_us;
    }
    out.t_us
}

#[test]
fn time_marks_keep_the_clock_across_long_silences() {
    // Insect events 1 ms, 20 s and 40 s into a recording, nothing between (more than one
    // 16.77 s wrap of the 24-bit clock), in 100 ms packets: with a time mark in every
    // packet the decoder keeps the true times exactly; without, a silence of more than
    // 8.4 s makes the later times wrong by a multiple of 2^24 µs.
    let times = [1_000, 20_000_000, 40_000_000];
    assert_eq!(decode_sparse_packets(&times, 100_000, true), times);
    let unmarked = decode_sparse_packets(&times, 100_000, false);
    assert_eq!(unmarked[0], times[0]);
    assert_ne!(
        unmarked[1..],
        times[1..],
        "the unmarked stream should lose its wraps"
    );
}
