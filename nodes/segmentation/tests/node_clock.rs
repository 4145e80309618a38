//! The node's output stream keeps the event clock across long stretches without insects:
//! its insect packets, decoded one after the other by one decoder (as stereo_depth does),
//! give the insects' true times even when more than one 16.77 s wrap of the 24-bit EVT 3.0
//! clock passes without an insect event.
#![allow(clippy::unwrap_used)] // tests may unwrap (house rules)

use beeline_msgs::ros::{EventPacket, Header, Time};
use beeline_msgs::{from_cdr, to_cdr};
use beeline_runtime::node::{Input, NodeConfig, Outbox};
use beeline_runtime::params::ParamSet;
use event_codec::{EventColumns, Evt3Decoder, Evt3Encoder, TriggerColumns};
use segmentation::Segmentation;

const WIDTH: u16 = 240;
const HEIGHT: u16 = 120;
/// Packet length in event time, µs.
const PACKET_US: i64 = 1000;
/// Time step of the rendered disc, µs.
const STEP_US: i64 = 100;

/// Events of a disc of radius 4 px flying right at 1000 px/s for 150 ms from `t0_us`.
fn flight(t0_us: i64) -> Vec<(i64, u16, u16)> {
    let mut inside = vec![false; usize::from(WIDTH) * usize::from(HEIGHT)];
    let mut events = Vec::new();
    for t_us in (0..150_000).step_by(STEP_US as usize) {
        let cx = 20.0 + 1000.0 * t_us as f64 * 1e-6;
        for y in 0..HEIGHT {
            for x in 0..WIDTH {
                let now = (f64::from(x) - cx).powi(2) + (f64::from(y) - 60.0).powi(2) <= 16.0;
                let pixel = usize::from(y) * usize::from(WIDTH) + usize::from(x);
                if now != inside[pixel] {
                    inside[pixel] = now;
                    events.push((t0_us + t_us, x, y));
                }
            }
        }
    }
    events
}

#[test]
fn insect_times_survive_a_silence_longer_than_the_clock_wrap() {
    // A flight at 0.1 s and one at 40 s; in between only one isolated (noise) event per
    // packet, far from where the insects fly.
    let mut events = flight(100_000);
    events.extend(flight(40_000_000));
    let end_us = events.last().unwrap().0 + PACKET_US;
    let mut node = Segmentation::from_node_config(&NodeConfig {
        name: "segmentation".into(),
        namespace: "/left".into(),
        params: ParamSet::new(),
    })
    .unwrap();
    let mut encoder = Evt3Encoder::new();
    let mut decoder = Evt3Decoder::new(None);
    let (mut insects, mut triggers) = (EventColumns::default(), TriggerColumns::default());
    let mut out = Outbox::new();
    let mut next = 0;
    let mut seq = 0u64;
    let mut start = 0;
    while start < end_us {
        let mut columns = EventColumns::default();
        while next < events.len() && events[next].0 < start + PACKET_US {
            let (t, x, y) = events[next];
            columns.push(t, x, y, 1);
            next += 1;
        }
        if columns.is_empty() {
            columns.push(start + PACKET_US / 2, 200, 10 + (seq % 100) as u16, 0);
        }
        let mut bytes = Vec::new();
        encoder.start_self_contained();
        encoder
            .encode(&columns, &TriggerColumns::default(), &mut bytes)
            .unwrap();
        let packet = EventPacket {
            header: Header {
                stamp: Time::from_nanos(start * 1000),
                frame_id: "left_camera".into(),
            },
            height: u32::from(HEIGHT),
            width: u32::from(WIDTH),
            seq,
            time_base: (start * 1000) as u64,
            encoding: "evt3".into(),
            is_bigendian: false,
            events: bytes,
        };
        let cdr = to_cdr(&packet).unwrap();
        node.on_input(
            Input {
                port: 0,
                stamp_ns: start * 1000,
                cdr: &cdr,
            },
            &mut out,
        )
        .unwrap();
        for p in out.take_published() {
            if p.port == 0 {
                let insect_packet: EventPacket = from_cdr(&p.cdr).unwrap();
                decoder.decode(&insect_packet.events, &mut insects, &mut triggers);
            }
        }
        seq += 1;
        start += PACKET_US;
    }
    // Both flights come out as insect, each at its own time (to the µs: the decoder's
    // times are the input times, unchanged).
    let first = insects.t_us.iter().filter(|&&t| t < 1_000_000).count();
    let second: Vec<i64> = insects
        .t_us
        .iter()
        .copied()
        .filter(|&t| t >= 1_000_000)
        .collect();
    assert!(first > 100, "first flight: {first} insect events");
    assert!(
        second.len() > 100,
        "second flight: {} insect events",
        second.len()
    );
    let (lo, hi) = (second[0], second[second.len() - 1]);
    assert!(
        (40_000_000..40_150_000).contains(&lo) && (40_000_000..40_150_000).contains(&hi),
        "second flight decoded at {lo}..{hi} µs, expected within 40.00..40.15 s"
    );
}
