//! The driver on the real EVT 3.0 sample: packets are self-contained, within their limits,
//! stamped in order, and decode to exactly the events of the file.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (house rules)

use beeline_msgs::from_cdr;
use beeline_msgs::ros::EventPacket;
use beeline_runtime::node::{Node, NodeConfig, Outbox, Production};
use beeline_runtime::params::{ParamSet, ParamValue};
use event_codec::{EventColumns, Evt3Decoder, RawHeader, TriggerColumns};
use event_driver::EventDriver;
use std::path::PathBuf;

fn sample(name: &str) -> PathBuf {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(name);
    assert!(
        path.exists(),
        "{} is missing: the real sample recordings live in ../shared/data beside the repository",
        path.display()
    );
    path
}

fn config(raw: &std::path::Path, extra: &[(&str, ParamValue)]) -> NodeConfig {
    let mut params = ParamSet::new();
    params.insert("raw_file", ParamValue::String(raw.display().to_string()));
    params.insert("frame_id", ParamValue::String("left_optical".into()));
    for (name, value) in extra {
        params.insert(*name, value.clone());
    }
    NodeConfig {
        name: "driver".into(),
        namespace: "/left".into(),
        params,
    }
}

fn run(node: &mut dyn Node) -> Vec<(i64, EventPacket)> {
    let mut out = Outbox::new();
    let mut packets = Vec::new();
    loop {
        let state = node.produce(&mut out).unwrap();
        for published in out.take_published() {
            assert_eq!(published.port, 0);
            packets.push((published.stamp_ns, from_cdr(&published.cdr).unwrap()));
        }
        if state == Production::Exhausted {
            return packets;
        }
    }
}

fn decode_whole_file(raw: &std::path::Path) -> EventColumns {
    let bytes = std::fs::read(raw).unwrap();
    let (header, offset) = RawHeader::parse(&bytes).unwrap();
    let mut decoder = Evt3Decoder::new(header.geometry);
    let mut events = EventColumns::default();
    decoder.decode(
        &bytes[offset..],
        &mut events,
        &mut TriggerColumns::default(),
    );
    events
}

#[test]
fn evt3_sample_packets_decode_alone_to_the_file_events() {
    let raw = sample("evt3_sample.raw");
    let mut node = EventDriver::from_node_config(&config(
        &raw,
        &[
            ("packet_duration_ms", ParamValue::Double(0.5)),
            ("packet_max_bytes", ParamValue::Integer(4096)),
            ("read_chunk_bytes", ParamValue::Integer(10_007)),
        ],
    ))
    .unwrap();
    let packets = run(node.as_mut());
    let expected = decode_whole_file(&raw);
    assert!(packets.len() > 20, "only {} packets", packets.len());

    let mut all = EventColumns::default();
    let mut last_stamp = i64::MIN;
    for (i, (stamp_ns, packet)) in packets.iter().enumerate() {
        assert_eq!(packet.seq, i as u64);
        assert_eq!(packet.encoding, "evt3");
        assert_eq!((packet.width, packet.height), (1280, 720));
        assert_eq!(packet.header.frame_id, "left_optical");
        assert_eq!(packet.header.stamp.to_nanos(), *stamp_ns);
        assert!(*stamp_ns >= last_stamp, "stamps go back at packet {i}");
        last_stamp = *stamp_ns;
        // Size limit: only the restated state prefix (4 words) may come on top.
        assert!(
            packet.events.len() <= 4096 + 8,
            "packet {i}: {} bytes",
            packet.events.len()
        );
        // Each packet alone, with its time base as the reference.
        let mut alone = Evt3Decoder::new(None);
        alone.set_time_reference((packet.time_base / 1000) as i64);
        let mut events = EventColumns::default();
        alone.decode(&packet.events, &mut events, &mut TriggerColumns::default());
        if let Some(&first) = events.t_us.first() {
            assert!(
                first * 1000 >= packet.time_base as i64,
                "packet {i}: first event at {first} µs before its time base {}",
                packet.time_base
            );
        }
        for k in 0..events.len() {
            all.push(events.t_us[k], events.x[k], events.y[k], events.p[k]);
        }
    }
    assert_eq!(all.len(), expected.len());
    assert_eq!(all.len(), 219_596, "the sample holds 219,596 events");
    assert!(all.t_us == expected.t_us && all.x == expected.x);
    assert!(all.y == expected.y && all.p == expected.p);
}

#[test]
fn stamp_offset_shifts_every_stamp() {
    let raw = sample("evt3_sample.raw");
    let plain = run(EventDriver::from_node_config(&config(&raw, &[]))
        .unwrap()
        .as_mut());
    let shifted = run(EventDriver::from_node_config(&config(
        &raw,
        &[("stamp_offset_ns", ParamValue::Integer(-11_000_000_000))],
    ))
    .unwrap()
    .as_mut());
    assert_eq!(plain.len(), shifted.len());
    for ((a, pa), (b, pb)) in plain.iter().zip(&shifted) {
        assert_eq!(*a - 11_000_000_000, *b);
        assert_eq!(pa.events, pb.events);
    }
}

#[test]
fn evt2_sample_is_transcoded_to_evt3_with_every_event() {
    let raw = sample("evt2_sample.raw");
    let packets = run(EventDriver::from_node_config(&config(&raw, &[]))
        .unwrap()
        .as_mut());
    let mut decoder = Evt3Decoder::new(None);
    let mut events = EventColumns::default();
    for (_, packet) in &packets {
        assert_eq!((packet.width, packet.height), (640, 480));
        decoder.decode(&packet.events, &mut events, &mut TriggerColumns::default());
    }
    // The EVT 2.0 sample holds 539,481 events (expelliarmus and evlib agree).
    assert_eq!(events.len(), 539_481);
}

#[test]
fn bad_files_and_parameters_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.raw");
    let error = EventDriver::from_node_config(&config(&missing, &[]))
        .err()
        .unwrap()
        .to_string();
    assert!(
        error.contains("nope.raw") && error.contains("/left/driver"),
        "{error}"
    );

    let headless = dir.path().join("headless.raw");
    std::fs::write(&headless, b"% evt 3.0\n% end\n\x00\x80\x00\x60").unwrap();
    let error = EventDriver::from_node_config(&config(&headless, &[]))
        .err()
        .unwrap()
        .to_string();
    assert!(error.contains("width and height"), "{error}");
    assert!(EventDriver::from_node_config(&config(
        &headless,
        &[
            ("width_px", ParamValue::Integer(640)),
            ("height_px", ParamValue::Integer(480))
        ]
    ))
    .is_ok());

    let error = EventDriver::from_node_config(&config(
        &sample("evt3_sample.raw"),
        &[("packet_duration_ms", ParamValue::Double(-1.0))],
    ))
    .err()
    .unwrap()
    .to_string();
    assert!(
        error.contains("packet_duration_ms") && error.contains("-1"),
        "{error}"
    );

    let error = EventDriver::from_node_config(&config(
        &sample("evt3_sample.raw"),
        &[("packet_ms", ParamValue::Double(1.0))],
    ))
    .err()
    .unwrap()
    .to_string();
    assert!(error.contains("packet_ms"), "{error}");
}

#[test]
fn recording_start_origin_starts_stamps_at_the_offset() {
    let raw = sample("evt3_sample.raw");
    let camera = run(EventDriver::from_node_config(&config(&raw, &[]))
        .unwrap()
        .as_mut());
    let from_start = run(EventDriver::from_node_config(&config(
        &raw,
        &[
            ("time_origin", ParamValue::String("recording_start".into())),
            ("stamp_offset_ns", ParamValue::Integer(5_000_000_000)),
        ],
    ))
    .unwrap()
    .as_mut());
    assert_eq!(from_start[0].0, 5_000_000_000);
    let shift = camera[0].0 - from_start[0].0;
    for ((a, _), (b, pb)) in camera.iter().zip(&from_start) {
        assert_eq!(a - shift, *b);
        // time_base stays the camera's clock: the packet's own time words say it.
        assert!(pb.time_base >= 11_718_656_000);
    }
}

#[test]
fn time_span_of_the_real_samples() {
    // evt3_sample.npy: t from 11,718,656 to 11,727,457 µs. The span follows time words,
    // so it ends at the last TIME_LOW, which may be after the last event's time.
    let (first, last) = event_driver::raw_file_time_span_us(&sample("evt3_sample.raw"))
        .unwrap()
        .unwrap();
    assert_eq!(first, 11_718_656);
    assert!((11_727_457..11_727_457 + 64).contains(&last), "last {last}");
    let events = decode_whole_file(&sample("evt3_sample.raw"));
    assert_eq!(events.t_us[0], first);

    let (first, last) = event_driver::raw_file_time_span_us(&sample("evt2_sample.raw"))
        .unwrap()
        .unwrap();
    assert!(first < last, "{first} {last}");
}

#[test]
fn a_raw_file_cut_inside_a_word_is_an_error_for_the_span_and_the_driver_naming_the_file() {
    // Found by the bad input campaign (tests/bad_input.rs): a body shorter than one span
    // packet that ends in half a word was reported as "holds no event time".
    for (name, word_bytes) in [("evt3_sample.raw", 2), ("evt2_sample.raw", 4)] {
        let bytes = std::fs::read(sample(name)).unwrap();
        let (_, body) = RawHeader::parse(&bytes).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let cut = dir.path().join(name);
        // A few whole words and then one byte of the next.
        std::fs::write(&cut, &bytes[..body + 64 * word_bytes + 1]).unwrap();
        let error = event_driver::raw_file_time_span_us(&cut)
            .unwrap_err()
            .to_string();
        assert!(
            error.contains(name) && error.contains("ends inside a word"),
            "{error}"
        );

        let mut driver = EventDriver::from_node_config(&config(&cut, &[])).unwrap();
        let mut out = Outbox::new();
        let error = loop {
            match driver.produce(&mut out) {
                Ok(Production::More) => continue,
                Ok(other) => panic!("{name}: the cut file ended with {other:?}"),
                Err(e) => break e.to_string(),
            }
        };
        assert!(
            error.contains(name) && error.contains("ends inside a word"),
            "{error}"
        );
    }
}
