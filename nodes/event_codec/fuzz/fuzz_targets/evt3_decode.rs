//! EVT 3.0: arbitrary bytes never panic; a split at any point, and word-by-word decoding,
//! give what the whole gives; the packet cutter keeps every event.
#![no_main]

use event_codec::{
    EventColumns, Evt3Decoder, Evt3PacketCutter, Geometry, PacketLimits, TriggerColumns,
};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&split, body)) = data.split_first() else {
        return;
    };
    let geometry = Some(Geometry { width: 640, height: 480 });
    let decode = |parts: &[&[u8]]| {
        let mut d = Evt3Decoder::new(geometry);
        let mut e = EventColumns::default();
        let mut t = TriggerColumns::default();
        for p in parts {
            d.decode(p, &mut e, &mut t);
        }
        (e, t, *d.stats())
    };
    let whole = decode(&[body]);
    let cut = usize::from(split).min(body.len());
    let parts = decode(&[&body[..cut], &body[cut..]]);
    assert_eq!(whole, parts);
    // One call per word: the decoder cannot look ahead, so its fast paths (a TIME_LOW taking
    // the ADDR_Y + ADDR_X after it, blocks of words) must agree with the word-by-word path.
    let words: Vec<&[u8]> = body.chunks(2).collect();
    assert_eq!(whole, decode(&words));

    let Ok(limits) = PacketLimits::new(i64::from(split) + 1, 32 + 2 * usize::from(split)) else {
        return;
    };
    let mut cutter = Evt3PacketCutter::new(limits);
    let mut packets = Vec::new();
    cutter.push(body, &mut packets);
    if let Ok(last) = cutter.finish() {
        packets.extend(last);
        let bytes: Vec<&[u8]> = packets.iter().map(|p| p.bytes.as_slice()).collect();
        let (e, t, _) = decode(&bytes);
        assert_eq!((e, t), (whole.0, whole.1));
    }
});
