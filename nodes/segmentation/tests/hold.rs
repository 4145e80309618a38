//! The held classifier: events of a candidate track being tested wait for its verdict
//! and become insect when it is confirmed; output order, completeness and the time and
//! memory bounds; the node publishes the held events, the last ones at `finish`.
#![allow(clippy::unwrap_used)] // tests may unwrap (house rules)

use beeline_msgs::ros::{EventPacket, Header, Time};
use beeline_msgs::segmentation::EventClassCounts;
use beeline_runtime::node::{Input, NodeConfig, Outbox};
use beeline_runtime::params::{ParamSet, ParamValue};
use event_codec::{EventColumns, Evt3Decoder, Evt3Encoder, Geometry, TriggerColumns};
use segmentation::core::{Classifier, ClassifierSettings, EventClass, HeldClassifier, HeldEvent};
use segmentation::Segmentation;

const WIDTH: u16 = 240;
const HEIGHT: u16 = 120;
/// Time step of the synthetic sensor, µs: a shape moving at 1000 px/s moves 0.1 px.
const STEP_US: i64 = 100;
/// Scene length, µs.
const DURATION_US: i64 = 150_000;
/// Packet length for the node test, µs (the drivers' default).
const PACKET_US: i64 = 10_000;
/// Holding on, as stereo_depth's default context allows (the node's default is off).
const HOLD: &[(&str, &str)] = &[("candidate_hold_ms", "16")];

fn params(pairs: &[(&str, &str)]) -> ParamSet {
    let mut params = ParamSet::new();
    for (name, value) in pairs {
        params.insert(*name, ParamValue::parse(name, value).unwrap());
    }
    params
}

fn config(pairs: &[(&str, &str)]) -> NodeConfig {
    NodeConfig {
        name: "segmentation".into(),
        namespace: "/left".into(),
        params: params(pairs),
    }
}

fn settings(pairs: &[(&str, &str)]) -> ClassifierSettings {
    segmentation::config::from_node_config(&config(pairs))
        .unwrap()
        .0
}

/// A 4 px disc flying at 1000 px/s right and 200 px/s down (an insect), plus isolated
/// events on a fixed lattice (noise) every 5 ms: a pixel fires each time its centre
/// enters or leaves the disc.
fn scene() -> Vec<(i64, u16, u16)> {
    let mut state = vec![false; usize::from(WIDTH) * usize::from(HEIGHT)];
    let mut events = Vec::new();
    for t_us in (0..DURATION_US).step_by(STEP_US as usize) {
        let t_s = t_us as f64 * 1e-6;
        let (cx, cy) = (20.0 + 1000.0 * t_s, 40.0 + 200.0 * t_s);
        for y in 0..HEIGHT {
            for x in 0..WIDTH {
                let now = (f64::from(x) - cx).powi(2) + (f64::from(y) - cy).powi(2) <= 16.0;
                let pixel = usize::from(y) * usize::from(WIDTH) + usize::from(x);
                if now != state[pixel] {
                    state[pixel] = now;
                    events.push((t_us, x, y));
                }
            }
        }
        if t_us % 5000 == 0 {
            let k = (t_us / 5000) as u16;
            events.push((t_us, (7 + 37 * k) % WIDTH, (3 + 23 * k) % HEIGHT));
        }
    }
    events
}

/// Runs the held classifier over `events`, flushing at the end.
fn held(settings: ClassifierSettings, events: &[(i64, u16, u16)]) -> Vec<HeldEvent> {
    let mut classifier = HeldClassifier::new(settings, WIDTH, HEIGHT);
    let mut out = Vec::new();
    for &(t, x, y) in events {
        classifier.push(t, x, y, 1, &mut out);
    }
    classifier.flush(&mut out);
    out
}

#[test]
fn without_holding_the_classes_are_the_plain_classifiers() {
    // The default is no holding.
    assert_eq!(settings(&[]).hold_us, 0);
    let events = scene();
    let s = settings(&[("candidate_hold_ms", "0")]);
    let mut plain = Classifier::new(s, WIDTH, HEIGHT);
    let out = held(s, &events);
    assert_eq!(out.len(), events.len());
    for (e, &(t, x, y)) in out.iter().zip(&events) {
        assert_eq!((e.t_us, e.x, e.y), (t, x, y));
        assert_eq!(
            e.class,
            plain.classify(t, x, y),
            "event at {t} µs ({x}, {y})"
        );
    }
}

#[test]
fn a_confirmed_candidates_held_events_become_insect() {
    // With a 16 ms hold, what the holder must give: the plain class, except for an event given to a
    // candidate that is confirmed before the event is due (insect). Event i is due at
    // the first event j ≥ i at least `hold_us` after it (confirmations at j count: the
    // holder looks at them before letting events out).
    let events = scene();
    let s = settings(HOLD);
    let mut plain = Classifier::new(s, WIDTH, HEIGHT);
    let mut taken = Vec::new();
    let mut confirmed_at: Vec<(u64, usize)> = Vec::new();
    let mut given = Vec::new();
    for (j, &(t, x, y)) in events.iter().enumerate() {
        given.push((plain.classify(t, x, y), plain.last_candidate()));
        plain.take_confirmations(&mut taken);
        confirmed_at.extend(taken.drain(..).map(|id| (id, j)));
    }
    assert!(
        !confirmed_at.is_empty(),
        "the disc's track is never confirmed"
    );
    let out = held(s, &events);
    assert_eq!(out.len(), events.len());
    let mut turned = 0;
    for (i, ((e, &(t, x, y)), &(class, candidate))) in
        out.iter().zip(&events).zip(&given).enumerate()
    {
        assert_eq!((e.t_us, e.x, e.y), (t, x, y), "output order");
        let due = (i..events.len())
            .find(|&j| events[j].0 - t >= s.hold_us)
            .unwrap_or(events.len());
        let confirmed =
            candidate.is_some_and(|id| confirmed_at.iter().any(|&(c, at)| c == id && at <= due));
        let expected = if confirmed { EventClass::Insect } else { class };
        assert_eq!(e.class, expected, "event at {t} µs ({x}, {y})");
        turned += u32::from(confirmed && class != EventClass::Insect);
    }
    // The disc's candidate collects its first 64 fast events and more before its second
    // blob test: well over 20 of them must have been turned.
    assert!(turned > 20, "only {turned} events turned insect");
}

#[test]
fn no_event_is_held_longer_than_the_hold() {
    let events = scene();
    let s = settings(&[("candidate_hold_ms", "2")]);
    let mut classifier = HeldClassifier::new(s, WIDTH, HEIGHT);
    let mut out = Vec::new();
    for (i, &(t, x, y)) in events.iter().enumerate() {
        classifier.push(t, x, y, 1, &mut out);
        // Input is in time order: every event more than hold_us older than this one
        // has gone out (and only events pushed so far).
        let due = events[..=i]
            .iter()
            .take_while(|e| t - e.0 >= s.hold_us)
            .count();
        assert!(out.len() >= due, "at {t} µs: {} out, {due} due", out.len());
        assert_eq!(out.len() + classifier.held(), i + 1);
    }
}

#[test]
fn max_held_events_bounds_the_queue() {
    let events = scene();
    let s = settings(&[("max_held_events", "10"), ("candidate_hold_ms", "100")]);
    let mut classifier = HeldClassifier::new(s, WIDTH, HEIGHT);
    let mut out = Vec::new();
    for &(t, x, y) in &events {
        classifier.push(t, x, y, 1, &mut out);
        assert!(classifier.held() <= 10, "{} held", classifier.held());
    }
    assert!(
        classifier.released_early() > 0,
        "the bound was never reached"
    );
    classifier.flush(&mut out);
    assert_eq!(out.len(), events.len());
    assert_eq!(classifier.held(), 0);
}

/// Self-contained evt3 packets of `PACKET_US`, as CDR, with their stamps.
fn packets(events: &[(i64, u16, u16)]) -> Vec<(i64, Vec<u8>)> {
    let mut out = Vec::new();
    let mut encoder = Evt3Encoder::new();
    let mut start = 0;
    while start < events.len() {
        let end_us = (events[start].0 / PACKET_US + 1) * PACKET_US;
        let mut chunk = EventColumns::default();
        while start < events.len() && events[start].0 < end_us {
            let (t, x, y) = events[start];
            chunk.push(t, x, y, 1);
            start += 1;
        }
        let mut bytes = Vec::new();
        encoder.start_self_contained();
        encoder
            .encode(&chunk, &TriggerColumns::default(), &mut bytes)
            .unwrap();
        let stamp_ns = end_us * 1000;
        let packet = EventPacket {
            header: Header {
                stamp: Time {
                    sec: (stamp_ns / 1_000_000_000) as i32,
                    nanosec: (stamp_ns % 1_000_000_000) as u32,
                },
                frame_id: "left".into(),
            },
            height: u32::from(HEIGHT),
            width: u32::from(WIDTH),
            seq: out.len() as u64,
            time_base: 0,
            encoding: "evt3".into(),
            is_bigendian: false,
            events: bytes,
        };
        out.push((stamp_ns, beeline_msgs::to_cdr(&packet).unwrap()));
    }
    out
}

#[test]
fn the_node_publishes_the_held_classes_and_flushes_at_the_end() {
    let events = scene();
    let expected: Vec<(i64, u16, u16)> = held(settings(HOLD), &events)
        .iter()
        .filter(|e| e.class == EventClass::Insect)
        .map(|e| (e.t_us, e.x, e.y))
        .collect();
    let mut node = Segmentation::from_node_config(&config(HOLD)).unwrap();
    let mut outbox = Outbox::new();
    let mut published = Vec::new();
    let packets = packets(&events);
    for (stamp_ns, cdr) in &packets {
        let input = Input {
            port: 0,
            stamp_ns: *stamp_ns,
            cdr,
        };
        node.on_input(input, &mut outbox).unwrap();
        let out = outbox.take_published();
        assert_eq!(
            out.len(),
            2,
            "one insect packet and one counts message per input"
        );
        assert!(out.iter().all(|p| p.stamp_ns == *stamp_ns));
        published.extend(out);
    }
    node.finish(&mut outbox).unwrap();
    published.extend(outbox.take_published());
    let geometry = Geometry::new(u32::from(WIDTH), u32::from(HEIGHT)).unwrap();
    let (mut insects, mut counted) = (Vec::new(), 0u64);
    let mut total = 0u64;
    for p in &published {
        if p.port == 0 {
            let packet: EventPacket = beeline_msgs::from_cdr(&p.cdr).unwrap();
            let (mut columns, mut triggers) = (EventColumns::default(), TriggerColumns::default());
            Evt3Decoder::new(Some(geometry)).decode(&packet.events, &mut columns, &mut triggers);
            insects
                .extend((0..columns.len()).map(|i| (columns.t_us[i], columns.x[i], columns.y[i])));
        } else {
            let counts: EventClassCounts = beeline_msgs::from_cdr(&p.cdr).unwrap();
            counted += counts.insect;
            total += counts.insect + counts.plant + counts.noise;
        }
    }
    assert_eq!(insects, expected);
    assert_eq!(counted, expected.len() as u64);
    assert_eq!(total, events.len() as u64, "every event counted once");
}
