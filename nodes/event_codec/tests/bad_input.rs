//! Malformed input: a clear error or a counted skip, never a panic.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (house rules)

use event_codec::{
    CodecError, EventColumns, EventFormat, Evt2Decoder, Evt3Decoder, Evt3Encoder, Evt3PacketCutter,
    Geometry, PacketLimits, RawHeader, TriggerColumns,
};

fn words(ws: &[u16]) -> Vec<u8> {
    ws.iter().flat_map(|w| w.to_le_bytes()).collect()
}

fn decode3(
    bytes: &[u8],
    geometry: Option<Geometry>,
) -> (EventColumns, TriggerColumns, Evt3Decoder) {
    let mut d = Evt3Decoder::new(geometry);
    let mut e = EventColumns::default();
    let mut t = TriggerColumns::default();
    d.decode(bytes, &mut e, &mut t);
    (e, t, d)
}

/// Decodes `bytes` whole and one word per call; asserts both give the same events and
/// counters (the one-word path is the reference of the block loops), returns the whole
/// decode's events and decoder.
fn decodes_like_word_by_word(bytes: &[u8], g: Geometry) -> (EventColumns, Evt3Decoder) {
    let (whole, _, d) = decode3(bytes, Some(g));
    let mut one_by_one = EventColumns::default();
    let mut single = Evt3Decoder::new(Some(g));
    for word in bytes.chunks(2) {
        single.decode(word, &mut one_by_one, &mut TriggerColumns::default());
    }
    assert_eq!(whole, one_by_one);
    assert_eq!(d.stats(), single.stats());
    (whole, d)
}

/// Deterministic pseudo-random bytes (xorshift64), so failures reproduce.
fn garbage(len: usize, seed: u64) -> Vec<u8> {
    let mut s = seed;
    (0..len)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 24) as u8
        })
        .collect()
}

#[test]
fn header_in_new_style_with_end_marker() {
    let mut file =
        b"% camera_integrator_name Prophesee\n% format EVT3;height=720;width=1280\n% end\n"
            .to_vec();
    let header_len = file.len();
    file.extend_from_slice(b"%  looks like text\n"); // a body may start with '%': `% end` ends the header
    let (h, offset) = RawHeader::parse(&file).unwrap();
    assert_eq!(offset, header_len);
    assert_eq!(h.format, EventFormat::Evt3);
    assert_eq!(
        h.geometry,
        Some(Geometry {
            width: 1280,
            height: 720
        })
    );
    assert_eq!(h.entries.len(), 2);
    assert_eq!(h.entries[1].key, "format");
}

#[test]
fn geometry_line_and_sensor_names() {
    let g = |text: &str| RawHeader::parse(text.as_bytes()).unwrap().0.geometry;
    assert_eq!(
        g("% evt 3.0\n% geometry 320x320\n"),
        Some(Geometry {
            width: 320,
            height: 320
        })
    );
    assert_eq!(
        g("% evt 3.0\n% plugin_name hal_plugin_imx636_evk4\n"),
        Some(Geometry {
            width: 1280,
            height: 720
        })
    );
    assert_eq!(
        g("% evt 2.0\n% sensor_generation 3.1\n"),
        Some(Geometry {
            width: 640,
            height: 480
        })
    );
    assert_eq!(
        g("% evt 2.0\n% plugin_name hal_plugin_gen31_fx3\n"),
        Some(Geometry {
            width: 640,
            height: 480
        })
    );
    assert_eq!(
        g("% evt 3.0\n% sensor_generation 4.1\n"),
        Some(Geometry {
            width: 1280,
            height: 720
        })
    );
}

#[test]
fn header_without_geometry_leaves_it_to_the_caller() {
    let (h, _) = RawHeader::parse(b"% evt 3.0\n% plugin_name hal_plugin_mystery\n").unwrap();
    assert_eq!(h.geometry, None);
}

#[test]
fn unsupported_and_missing_formats_are_errors() {
    for (text, value) in [
        (
            "% format EVT21;height=720;width=1280\n",
            "EVT21;height=720;width=1280",
        ),
        ("% evt 2.1\n", "2.1"),
        ("% format HISTO3D\n", "HISTO3D"),
    ] {
        match RawHeader::parse(text.as_bytes()) {
            Err(CodecError::UnsupportedFormat {
                value: v,
                offset: 0,
                ..
            }) => assert_eq!(v, value),
            other => panic!("{text:?}: {other:?}"),
        }
    }
    let err = RawHeader::parse(b"% date 2020\n").unwrap_err();
    assert_eq!(
        err,
        CodecError::MissingFormat {
            header_bytes: 12,
            line_count: 1
        }
    );
    assert!(err.to_string().contains("names no event format"), "{err}");
}

#[test]
fn truncated_header_line_is_not_a_header() {
    // A file cut inside its first line: no newline, so no header and no format.
    let err = RawHeader::parse(b"% evt 3.").unwrap_err();
    assert!(
        matches!(
            err,
            CodecError::MissingFormat {
                header_bytes: 0,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(RawHeader::parse(b"").is_err());
}

#[test]
fn bad_geometry_values_are_errors_naming_the_value() {
    for text in [
        "% evt 3.0\n% geometry 1280\n",
        "% evt 3.0\n% geometry 0x720\n",
        "% evt 3.0\n% geometry 4096x720\n",
        "% format EVT3;width=abc;height=720\n",
    ] {
        match RawHeader::parse(text.as_bytes()) {
            Err(e @ CodecError::BadGeometry { .. }) => {
                assert!(e.to_string().contains("not a valid sensor geometry"), "{e}")
            }
            other => panic!("{text:?}: {other:?}"),
        }
    }
    assert!(Geometry::new(0, 10).is_err());
    assert!(Geometry::new(2049, 10).is_err());
}

#[test]
fn truncated_bodies_report_the_trailing_bytes() {
    let mut d = Evt3Decoder::new(None);
    d.decode(
        &[0x00, 0x80, 0x12],
        &mut EventColumns::default(),
        &mut TriggerColumns::default(),
    );
    let err = d.finish().unwrap_err();
    assert_eq!(
        err,
        CodecError::TruncatedStream {
            format: EventFormat::Evt3,
            trailing_bytes: 1,
            stream_offset: 2,
            word_bytes: 2
        }
    );
    let mut d = Evt2Decoder::new(None);
    d.decode(
        &[0, 0, 0, 0x80, 1, 2, 3],
        &mut EventColumns::default(),
        &mut TriggerColumns::default(),
    );
    match d.finish() {
        Err(CodecError::TruncatedStream {
            trailing_bytes: 3,
            stream_offset: 4,
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    let mut cutter = Evt3PacketCutter::new(PacketLimits::new(10, 64).unwrap());
    cutter.push(&[1, 2, 3], &mut Vec::new());
    assert!(cutter.finish().is_err());
}

#[test]
fn evt3_events_outside_geometry_and_before_state_are_counted() {
    let g = Geometry {
        width: 1280,
        height: 720,
    };
    let bytes = words(&[
        5,              // ADDR_Y 5 before any time
        0x2000 | 7,     // ADDR_X: dropped, before time
        0x8000 | 0x123, // TIME_HIGH
        0x6000 | 0x456, // TIME_LOW
        0x4000 | 0x001, // VECT_12 without VECT_BASE_X: dropped, no address
        700,            // ADDR_Y 700
        0x2000 | 1279,  // inside
        0x2800 | 1280,  // outside (x)
        0x3000 | 1275,  // VECT_BASE_X 1275, p 0
        0x4FFF,         // 12 events at 1275..1287: 5 inside, 7 outside
        720,            // ADDR_Y 720: outside (y)
        0x2000 | 3,     // dropped
        0x1000,
        0x9000,
        0xB000,
        0xC000,
        0xD000, // undefined types
        0xE014,
        0xF123,
        0x7004,         // OTHERS + CONTINUED
        0xA000 | 0x301, // trigger id 3 value 1
    ]);
    let (e, t, d) = decode3(&bytes, Some(g));
    let s = *d.stats();
    let t_us = (0x123 << 12) | 0x456;
    assert_eq!(e.x, vec![1279, 1275, 1276, 1277, 1278, 1279]);
    assert_eq!(e.p, vec![0, 0, 0, 0, 0, 0]);
    assert!(e.y.iter().all(|&y| y == 700) && e.t_us.iter().all(|&t| t == t_us));
    assert_eq!(
        (t.t_us.as_slice(), t.id.as_slice(), t.value.as_slice()),
        (&[t_us][..], &[3u8][..], &[1u8][..])
    );
    assert_eq!(s.dropped_before_time, 1);
    assert_eq!(s.dropped_without_address, 1);
    assert_eq!(s.dropped_outside_geometry, 1 + 7 + 1);
    assert_eq!(s.unknown_words, 5);
    assert_eq!((s.others_words, s.continued_words), (1, 2));
    assert_eq!(
        (s.events, s.triggers, s.words),
        (6, 1, bytes.len() as u64 / 2)
    );
}

/// VECT_BASE_X, VECT_12, VECT_12, VECT_8 groups (the decoder applies the three masks together
/// when the whole group is valid) give the same events and counters as the same words decoded
/// one call per word, in every case: before time, before a row, row or columns outside, full,
/// empty and sparse masks, other vector orders, a base carried on after a group, and groups cut
/// by the decoder's internal 32-word blocks.
#[test]
fn evt3_vector_groups_decode_as_single_words() {
    let g = Geometry {
        width: 1280,
        height: 720,
    };
    let group = |base: u16, p: u16, m: [u16; 3]| {
        [
            0x3000 | (p << 11) | base,
            0x4000 | m[0],
            0x4000 | m[1],
            0x5000 | m[2],
        ]
    };
    let mut ws = Vec::new();
    ws.extend(group(10, 1, [0x001, 0x000, 0x00])); // before any TIME_HIGH: dropped
    ws.extend([0x8123, 0x6456]);
    ws.extend(group(20, 0, [0x003, 0x000, 0x80])); // before any ADDR_Y: dropped
    ws.push(700);
    ws.extend(group(0, 1, [0xFFF, 0xFFF, 0xFF])); // all 32 columns
    ws.extend(group(40, 0, [0x000, 0x000, 0x00])); // none
    ws.extend(group(80, 1, [0x801, 0x010, 0x01])); // four, one in each part
    ws.extend(group(1260, 0, [0xFFF, 0xFFF, 0xFF])); // 20 inside the width, 12 outside
    ws.extend(group(1248, 1, [0x000, 0x000, 0x80])); // ends exactly at the width
    ws.push(0x4000 | 0x001); // carries on at 1248 + 32 = 1280: outside
    ws.extend([0x3000 | 100, 0x4001, 0x5001, 0x4001]); // VECT_12, VECT_8, VECT_12: not a group
    ws.extend(group(200, 0, [0x005, 0x000, 0x00]));
    ws.push(0x5000 | 0x03); // carries on at 232
    ws.push(720); // row outside
    ws.extend(group(0, 0, [0x001, 0x001, 0x01]));
    ws.push(3);
    // Groups starting at every offset across the 32-word block boundaries that follow.
    for k in 0..40u16 {
        ws.extend(group(
            10 * k,
            k & 1,
            [1 << (k % 12), 0x800 >> (k % 12), 1 << (k % 8)],
        ));
        if k % 3 == 0 {
            ws.push(0x2000 | (900 + k));
        }
    }
    let (whole, d) = decodes_like_word_by_word(&words(&ws), g);
    let s = *d.stats();
    assert_eq!(s.dropped_before_time, 1);
    assert_eq!(s.dropped_without_address, 3);
    // 12 past the width in the group at 1260, 1 carried on past it, 3 on row 720.
    assert_eq!(s.dropped_outside_geometry, 12 + 1 + 3);
    assert_eq!(whole.x[..32], (0..32).collect::<Vec<u16>>()[..]);
    assert!(whole.y[..32].iter().all(|&y| y == 700) && whole.p[..32].iter().all(|&p| p == 1));
    assert_eq!(whole.x[32..36], [80, 91, 96, 104]);
    assert_eq!(whole.x[36..56], (1260..1280).collect::<Vec<u16>>()[..]);
    assert_eq!(whole.x[56], 1279);
    assert_eq!(whole.x[57..62], [100, 112, 120, 200, 202]);
    assert_eq!(whole.x[62..64], [232, 233]);
    assert_eq!(s.events as usize, 64 + 40 * 3 + 14);
}

/// TIME_LOW, ADDR_Y, ADDR_X triples (the decoder applies the last two words together) give the
/// same events and counters as the same words decoded one call per word, in every case: before
/// time, row or column outside, a backward TIME_LOW, extra row/column pairs, a broken triple,
/// and triples cut by the decoder's internal 32-word blocks.
#[test]
fn evt3_time_row_column_triples_decode_as_single_words() {
    let g = Geometry {
        width: 1280,
        height: 720,
    };
    let mut ws = vec![
        0x6010,
        5,
        0x2007, // before any TIME_HIGH: dropped
        0x6005, // TIME_LOW back before any TIME_HIGH: not a backward step
        0x8123, // TIME_HIGH
        0x6456,
        700,
        0x2800 | 1279, // kept, p 1
        0x6457,
        720,
        0x2003, // y outside
        0x6458,
        3,
        0x2000 | 1280, // x outside
        0x6400,
        4,
        0x2004, // TIME_LOW back: kept, time_backwards
        0x6401,
        6,
        0x2006,
        7,
        0x2807,
        8,
        0x2008, // extra pairs at one time
        0x6402,
        9,
        10,
        0x200A, // ADDR_Y twice: not a triple
        0x6403,
        11,
        0x3000 | 12,
        0x4001, // TIME_LOW, ADDR_Y, then a vector
        0x6404,
        0xE000,
        0x2001, // OTHERS inside the triple
    ];
    // Triples starting at every offset across the 32-word block boundaries that follow.
    for k in 0..40u16 {
        ws.extend([0x6500 | k, 100 + k, 0x2000 | (200 + k)]);
        if k % 3 == 0 {
            ws.push(0x2000 | (300 + k));
        }
    }
    let (whole, d) = decodes_like_word_by_word(&words(&ws), g);
    let s = *d.stats();
    assert_eq!(s.dropped_before_time, 1);
    assert_eq!(s.dropped_outside_geometry, 2);
    assert_eq!(s.time_backwards, 1);
    assert_eq!(s.others_words, 1);
    let t0 = (0x123 << 12) | 0x456;
    assert_eq!(
        (whole.t_us[0], whole.x[0], whole.y[0], whole.p[0]),
        (t0, 1279, 700, 1)
    );
    assert_eq!(whole.x[1..9], [4, 6, 7, 8, 10, 12, 1, 200]);
    assert_eq!(whole.p[1..5], [0, 0, 1, 0]);
    assert_eq!(whole.y[7], 11); // the OTHERS word leaves the row of the previous triple
    assert_eq!(s.events as usize, 8 + 40 + 14);
}

#[test]
fn evt3_time_wraps_and_backward_steps() {
    let bytes = words(&[
        0x8FFF, 0x6FFE, 0x0001, 0x2001, // t = 2^24 - 2
        0x8000, 0x6001, 0x2002, // TIME_HIGH drops by 0xFFF: a wrap, t = 2^24 + 1
        0x6000, 0x2003, // TIME_LOW goes back by 1: counted, kept
        0x8FF0, 0x2004, // forward by 0xFF0 within the period
        0x8005, 0x2005, // drop by 0xFEB >= 2048: the second wrap; low restarts at 0
    ]);
    let (e, _, d) = decode3(&bytes, None);
    let p = 1i64 << 24;
    assert_eq!(
        e.t_us,
        vec![p - 2, p + 1, p, p + (0xFF0 << 12), 2 * p + (5 << 12)]
    );
    assert_eq!(d.stats().time_wraps, 2);
    assert_eq!(d.stats().time_backwards, 1);
}

#[test]
fn evt2_layout_and_anomalies() {
    let g = Geometry {
        width: 640,
        height: 480,
    };
    let w = |kind: u32, ts: u32, x: u32, y: u32| (kind << 28) | (ts << 22) | (x << 11) | y;
    let ws = [
        w(1, 1, 2, 3),                          // before time: dropped
        0x8000_0000 | 100,                      // TIME_HIGH 100
        w(1, 5, 639, 479),                      // ON, inside
        w(0, 6, 640, 0),                        // outside
        w(0, 2, 1, 1),                          // OFF, time goes back
        0xA000_0000 | (7 << 22) | (4 << 8) | 1, // trigger
        0x5000_0000,
        0xE000_0000,
        0xF000_0000,
    ];
    let bytes: Vec<u8> = ws.iter().flat_map(|w| w.to_le_bytes()).collect();
    let mut d = Evt2Decoder::new(Some(g));
    let mut e = EventColumns::default();
    let mut t = TriggerColumns::default();
    d.decode(&bytes, &mut e, &mut t);
    assert_eq!(e.t_us, vec![100 * 64 + 5, 100 * 64 + 2]);
    assert_eq!(
        (e.x.as_slice(), e.y.as_slice(), e.p.as_slice()),
        (&[639u16, 1][..], &[479u16, 1][..], &[1u8, 0][..])
    );
    assert_eq!((t.t_us[0], t.id[0], t.value[0]), (100 * 64 + 7, 4, 1));
    let s = d.stats();
    assert_eq!(
        (
            s.dropped_before_time,
            s.dropped_outside_geometry,
            s.time_backwards
        ),
        (1, 1, 1)
    );
    assert_eq!(
        (s.unknown_words, s.others_words, s.continued_words),
        (1, 1, 1)
    );
}

#[test]
fn garbage_never_panics_and_every_word_is_accounted() {
    for seed in 1..=8u64 {
        let bytes = garbage(200_001, seed);
        let (e, t, d) = decode3(
            &bytes,
            Some(Geometry {
                width: 640,
                height: 480,
            }),
        );
        let s = d.stats();
        assert_eq!(s.words, 100_000);
        assert_eq!(s.events as usize, e.len());
        assert_eq!(s.triggers as usize, t.len());
        assert!(e.x.iter().all(|&x| x < 640) && e.y.iter().all(|&y| y < 480));
        assert!(d.finish().is_err());

        let mut d2 = Evt2Decoder::new(None);
        let mut e2 = EventColumns::default();
        d2.decode(&bytes, &mut e2, &mut TriggerColumns::default());
        assert_eq!(d2.stats().words, 50_000);

        let mut cutter = Evt3PacketCutter::new(PacketLimits::new(1000, 512).unwrap());
        let mut packets = Vec::new();
        cutter.push(&bytes[..200_000], &mut packets);
        packets.extend(cutter.finish().unwrap());
        let mut joined = EventColumns::default();
        let mut d3 = Evt3Decoder::new(Some(Geometry {
            width: 640,
            height: 480,
        }));
        for p in &packets {
            d3.decode(&p.bytes, &mut joined, &mut TriggerColumns::default());
        }
        assert_eq!(
            joined, e,
            "seed {seed}: packets of garbage decode differently"
        );
    }
    let _ = RawHeader::parse(&garbage(10_000, 99));
    let mut text = b"% evt 3.0\n%".to_vec();
    text.extend(garbage(5000, 7));
    let _ = RawHeader::parse(&text);
}

#[test]
fn encoder_rejects_bad_columns_with_the_offending_value() {
    let enc = |e: &EventColumns| {
        Evt3Encoder::new().encode(e, &TriggerColumns::default(), &mut Vec::new())
    };
    let mut e = EventColumns::default();
    e.push(10, 1, 1, 1);
    e.push(9, 1, 1, 1);
    assert_eq!(
        enc(&e).unwrap_err(),
        CodecError::TimeNotMonotonic {
            what: "event",
            index: 1,
            t_us: 9,
            previous_t_us: 10
        }
    );
    let mut e = EventColumns::default();
    e.push(1, 2048, 1, 1);
    assert!(matches!(
        enc(&e),
        Err(CodecError::FieldOutOfRange {
            field: "x",
            value: 2048,
            ..
        })
    ));
    let mut e = EventColumns::default();
    e.push(1, 1, 1, 2);
    assert!(matches!(
        enc(&e),
        Err(CodecError::FieldOutOfRange {
            field: "p",
            value: 2,
            ..
        })
    ));
    let mut e = EventColumns::default();
    e.push(-1, 1, 1, 0);
    assert!(matches!(
        enc(&e),
        Err(CodecError::FieldOutOfRange {
            field: "t_us",
            value: -1,
            ..
        })
    ));
    let mut e = EventColumns::default();
    e.push(1, 1, 1, 0);
    e.x.push(3);
    assert!(matches!(
        enc(&e),
        Err(CodecError::ColumnLengthMismatch { t_us: 1, x: 2, .. })
    ));
    let mut tr = TriggerColumns::default();
    tr.push(0, 16, 0);
    let err = Evt3Encoder::new()
        .encode(&EventColumns::default(), &tr, &mut Vec::new())
        .unwrap_err();
    assert!(matches!(
        err,
        CodecError::FieldOutOfRange {
            what: "trigger",
            field: "id",
            value: 16,
            ..
        }
    ));
    // Later calls may not go back in time either.
    let mut encoder = Evt3Encoder::new();
    let mut e = EventColumns::default();
    e.push(100, 1, 1, 0);
    encoder
        .encode(&e, &TriggerColumns::default(), &mut Vec::new())
        .unwrap();
    e.t_us[0] = 99;
    assert!(matches!(
        encoder.encode(&e, &TriggerColumns::default(), &mut Vec::new()),
        Err(CodecError::TimeNotMonotonic { .. })
    ));
}

#[test]
fn packet_limits_are_validated() {
    assert!(matches!(
        PacketLimits::new(0, 1024),
        Err(CodecError::BadPacketLimit {
            name: "max_duration_us",
            ..
        })
    ));
    assert!(matches!(
        PacketLimits::new(10, 31),
        Err(CodecError::BadPacketLimit {
            name: "max_bytes",
            ..
        })
    ));
    assert!(matches!(
        PacketLimits::new(10, 33),
        Err(CodecError::BadPacketLimit {
            name: "max_bytes",
            ..
        })
    ));
    assert!(PacketLimits::new(1, 32).is_ok());
}
