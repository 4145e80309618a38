//! The pure part of the driver: RAW body bytes in, self-contained EVT 3.0 packets out.
//! No I/O: the node reads the file and hands the bytes over chunk by chunk.

use event_codec::{
    CodecError, DecodeStats, EventColumns, EventFormat, Evt2Decoder, Evt3Encoder, Evt3Packet,
    Evt3PacketCutter, Geometry, PacketLimits, TriggerColumns,
};

/// Turns a RAW body (EVT 3.0 passed through word for word, or EVT 2.0 transcoded to
/// EVT 3.0) into self-contained EVT 3.0 packets, each decodable alone.
#[derive(Debug)]
pub struct Packetizer {
    cutter: Evt3PacketCutter,
    transcoder: Option<Transcoder>,
}

/// EVT 2.0 → EVT 3.0, reusing its buffers.
#[derive(Debug)]
struct Transcoder {
    decoder: Evt2Decoder,
    encoder: Evt3Encoder,
    events: EventColumns,
    triggers: TriggerColumns,
    words: Vec<u8>,
}

impl Packetizer {
    /// A packetizer for a body in `format`, closing packets at `limits`.
    pub fn new(
        format: EventFormat,
        geometry: Geometry,
        limits: PacketLimits,
    ) -> Result<Self, CodecError> {
        let transcoder = match format {
            EventFormat::Evt3 => None,
            EventFormat::Evt2 => Some(Transcoder {
                decoder: Evt2Decoder::new(Some(geometry)),
                encoder: Evt3Encoder::new(),
                events: EventColumns::default(),
                triggers: TriggerColumns::default(),
                words: Vec::new(),
            }),
        };
        Ok(Packetizer {
            cutter: Evt3PacketCutter::new(limits),
            transcoder,
        })
    }

    /// Consumes the next `chunk` of the body and appends the packets it completes.
    pub fn push(&mut self, chunk: &[u8], out: &mut Vec<Evt3Packet>) -> Result<(), CodecError> {
        match &mut self.transcoder {
            None => self.cutter.push(chunk, out),
            Some(t) => {
                t.events.clear();
                t.triggers.clear();
                t.decoder.decode(chunk, &mut t.events, &mut t.triggers);
                t.words.clear();
                t.encoder.encode(&t.events, &t.triggers, &mut t.words)?;
                self.cutter.push(&t.words, out);
            }
        }
        Ok(())
    }

    /// Ends the body: the last packet, if any.
    pub fn finish(&mut self) -> Result<Option<Evt3Packet>, CodecError> {
        if let Some(t) = &self.transcoder {
            t.decoder.finish()?;
        }
        self.cutter.finish()
    }

    /// What the EVT 2.0 decoder counted (None for EVT 3.0, which passes through).
    pub fn transcode_stats(&self) -> Option<&DecodeStats> {
        self.transcoder.as_ref().map(|t| t.decoder.stats())
    }
}

/// The sensor-time span (µs) of a RAW body: the time words of EVT 3.0 are followed
/// without decoding events (the packet cutter tracks them); EVT 2.0 is decoded. Feed the
/// body in chunks with [`TimeSpan::push`].
#[derive(Debug)]
pub struct TimeSpan {
    inner: SpanKind,
    packets: Vec<Evt3Packet>,
    first_us: Option<i64>,
    last_us: Option<i64>,
}

#[derive(Debug)]
enum SpanKind {
    Evt3(Evt3PacketCutter),
    Evt2(Box<Transcoder>),
}

/// Packets the span scanner cuts while it follows the time words; their bytes are
/// dropped at once, so this only bounds memory.
const SPAN_PACKET_BYTES: usize = 1 << 20;

impl TimeSpan {
    /// A scanner for a body in `format`.
    pub fn new(format: EventFormat) -> Result<Self, CodecError> {
        let inner = match format {
            EventFormat::Evt3 => SpanKind::Evt3(Evt3PacketCutter::new(PacketLimits::new(
                i64::MAX / 4,
                SPAN_PACKET_BYTES,
            )?)),
            EventFormat::Evt2 => SpanKind::Evt2(Box::new(Transcoder {
                decoder: Evt2Decoder::new(None),
                encoder: Evt3Encoder::new(),
                events: EventColumns::default(),
                triggers: TriggerColumns::default(),
                words: Vec::new(),
            })),
        };
        Ok(TimeSpan {
            inner,
            packets: Vec::new(),
            first_us: None,
            last_us: None,
        })
    }

    /// Consumes the next chunk of the body.
    pub fn push(&mut self, chunk: &[u8]) {
        match &mut self.inner {
            SpanKind::Evt3(cutter) => {
                cutter.push(chunk, &mut self.packets);
                for packet in self.packets.drain(..) {
                    self.first_us = self.first_us.or(packet.time_base_us);
                    self.last_us = packet.end_time_us.or(self.last_us);
                }
            }
            SpanKind::Evt2(t) => {
                t.events.clear();
                t.triggers.clear();
                t.decoder.decode(chunk, &mut t.events, &mut t.triggers);
                if let (Some(&first), Some(&last)) = (t.events.t_us.first(), t.events.t_us.last()) {
                    self.first_us = self.first_us.or(Some(first));
                    self.last_us = Some(self.last_us.map_or(last, |l| l.max(last)));
                }
            }
        }
    }

    /// The span: (time of the first packet or event, time of the last), µs of the
    /// sensor clock; `None` for a body without time. A body that ends inside a word is
    /// an error, as it is for the driver (and not a body "without time").
    pub fn finish(mut self) -> Result<Option<(i64, i64)>, CodecError> {
        match &mut self.inner {
            SpanKind::Evt3(cutter) => {
                if let Some(last) = cutter.finish()? {
                    self.first_us = self.first_us.or(last.time_base_us);
                    self.last_us = last.end_time_us.or(self.last_us);
                }
            }
            SpanKind::Evt2(t) => {
                t.decoder.finish()?;
            }
        }
        Ok(self.first_us.zip(self.last_us))
    }
}
