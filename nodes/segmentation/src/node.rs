//! The segmentation node: EventPacket in, the insect events as EventPacket out.

use crate::core::{ClassifierSettings, EventClass, HeldClassifier, HeldEvent};
use crate::error::SegmentationError;
use crate::learned::{Backend, ClassifiedEvent, LearnedSegmenter, LearnedSettings, UnetModel};
use beeline_msgs::ros::EventPacket;
use beeline_msgs::segmentation::EventClassCounts;
use beeline_runtime::node::{Input, Node, NodeConfig, NodeError, Outbox, Port};
use beeline_runtime::RuntimeError;
use event_codec::{EventColumns, Evt3Decoder, Evt3Encoder, Geometry, TriggerColumns};

/// Classifies one camera's events and publishes the insect ones.
///
/// Output packets mirror the input ones (same header, so same stamp; one output per
/// input, possibly empty, so downstream sees time advance), holding only the insect
/// events, encoded as self-contained evt3.
#[derive(Debug)]
pub struct Segmentation {
    settings: ClassifierSettings,
    /// The backend choice and the learned backend's parameters.
    learned: LearnedSettings,
    /// The U-Net, loaded and checked at start-up (backend `unet`), until the first packet.
    model: Option<UnetModel>,
    /// Created with the first packet's geometry.
    state: Option<Stream>,
}

#[derive(Debug)]
struct Stream {
    geometry: Geometry,
    decoder: Evt3Decoder,
    /// The classical classifier, holding back candidates' events until they are decided.
    classifier: HeldClassifier,
    /// The events it let out for one packet.
    released: Vec<HeldEvent>,
    output: Output,
    events: EventColumns,
    triggers: TriggerColumns,
    /// The learned backend (backend `unet`) and the events it classified in one packet.
    learned: Option<LearnedSegmenter>,
    classified: Vec<ClassifiedEvent>,
    /// The last input packet without its events, for what `finish` publishes.
    last_packet: EventPacket,
    last_stamp_ns: i64,
    /// Sequence number of the learned backend's next output packet.
    learned_seq: u64,
    /// Sequence number of the classical backend's next output packet.
    seq: u64,
}

impl Segmentation {
    /// Input topic (relative).
    pub const EVENTS: &'static str = "events";
    /// Output topic of the insect events (relative).
    pub const INSECT_EVENTS: &'static str = "insect_events";
    /// Output topic of the per-packet counts (relative).
    pub const COUNTS: &'static str = "segmentation/counts";

    /// Builds the node from its parameters.
    pub fn from_node_config(config: &NodeConfig) -> Result<Box<dyn Node>, RuntimeError> {
        let (learned_params, classical_params) = crate::learned::split_params(&config.params);
        let (settings, _table) = crate::config::from_node_config(&NodeConfig {
            params: classical_params,
            ..config.clone()
        })?;
        let (learned, _table) = crate::learned::from_node_config(&NodeConfig {
            params: learned_params,
            ..config.clone()
        })?;
        let model = match learned.backend {
            Backend::Classical => None,
            Backend::Unet => Some(
                UnetModel::load(&learned.model_path, learned.tile_px).map_err(|e| {
                    RuntimeError::NodeStart {
                        node: config.full_name(),
                        source: Box::new(e),
                    }
                })?,
            ),
        };
        Ok(Box::new(Segmentation {
            settings,
            learned,
            model,
            state: None,
        }))
    }

    fn stream(&mut self, packet: &EventPacket) -> Result<&mut Stream, SegmentationError> {
        let geometry = Geometry::new(packet.width, packet.height).map_err(|_| {
            SegmentationError::Geometry {
                seq: packet.seq,
                width: packet.width,
                height: packet.height,
            }
        })?;
        let learned = &self.learned;
        let model = &mut self.model;
        let stream = self.state.get_or_insert_with(|| Stream {
            geometry,
            decoder: Evt3Decoder::new(Some(geometry)),
            classifier: HeldClassifier::new(self.settings, geometry.width, geometry.height),
            released: Vec::new(),
            output: Output {
                encoder: Evt3Encoder::new(),
                insects: EventColumns::default(),
                last_t_us: i64::MIN,
            },
            events: EventColumns::default(),
            triggers: TriggerColumns::default(),
            learned: model
                .take()
                .map(|m| LearnedSegmenter::new(m, learned, geometry.width, geometry.height)),
            classified: Vec::new(),
            last_packet: EventPacket::default(),
            last_stamp_ns: i64::MIN,
            learned_seq: 0,
            seq: 0,
        });
        if stream.geometry != geometry {
            return Err(SegmentationError::GeometryChanged {
                seq: packet.seq,
                width: packet.width,
                height: packet.height,
                expected_width: stream.geometry.width,
                expected_height: stream.geometry.height,
            });
        }
        Ok(stream)
    }
}

impl Node for Segmentation {
    fn inputs(&self) -> Vec<Port> {
        vec![Port::data::<EventPacket>(Self::EVENTS)]
    }

    fn outputs(&self) -> Vec<Port> {
        vec![
            Port::data::<EventPacket>(Self::INSECT_EVENTS),
            Port::data::<EventClassCounts>(Self::COUNTS),
        ]
    }

    fn on_input(&mut self, input: Input<'_>, out: &mut Outbox) -> Result<(), NodeError> {
        let packet: EventPacket = input.decode()?;
        if packet.encoding != "evt3" {
            return Err(NodeError::new(
                "unsupported encoding",
                SegmentationError::Encoding {
                    seq: packet.seq,
                    encoding: packet.encoding.clone(),
                },
            ));
        }
        let stream = self
            .stream(&packet)
            .map_err(|e| NodeError::new("bad geometry", e))?;
        stream.events.clear();
        stream.triggers.clear();
        let before = *stream.decoder.stats();
        stream
            .decoder
            .decode(&packet.events, &mut stream.events, &mut stream.triggers);
        let after = *stream.decoder.stats();
        out.count_dropped(
            "events before the first time word",
            after.dropped_before_time - before.dropped_before_time,
        );
        out.count_dropped(
            "events without an address",
            after.dropped_without_address - before.dropped_without_address,
        );
        out.count_dropped(
            "events outside the geometry",
            after.dropped_outside_geometry - before.dropped_outside_geometry,
        );
        let events = &stream.events;
        if let Some(learned) = stream.learned.as_mut() {
            stream.classified.clear();
            let dropped = learned.dropped();
            for i in 0..events.len() {
                learned
                    .push(
                        events.t_us[i],
                        events.x[i],
                        events.y[i],
                        events.p[i],
                        &mut stream.classified,
                    )
                    .map_err(|e| NodeError::new("unet inference failed", e))?;
            }
            out.count_dropped(
                "events beyond unet_max_window_events",
                learned.dropped() - dropped,
            );
            stream.last_packet = EventPacket {
                header: packet.header.clone(),
                height: packet.height,
                width: packet.width,
                seq: packet.seq,
                time_base: packet.time_base,
                encoding: packet.encoding.clone(),
                is_bigendian: packet.is_bigendian,
                events: Vec::new(),
            };
            stream.last_stamp_ns = input.stamp_ns;
            return publish_classified(stream, input.stamp_ns, out);
        }
        stream.released.clear();
        let early = stream.classifier.released_early();
        for i in 0..events.len() {
            let (t, x, y, p) = (events.t_us[i], events.x[i], events.y[i], events.p[i]);
            stream.classifier.push(t, x, y, p, &mut stream.released);
        }
        out.count_dropped(
            "events let out undecided beyond max_held_events (not dropped: their candidate's later verdict is lost)",
            stream.classifier.released_early() - early,
        );
        stream.last_packet = EventPacket {
            header: packet.header.clone(),
            height: packet.height,
            width: packet.width,
            seq: packet.seq,
            time_base: packet.time_base,
            encoding: packet.encoding.clone(),
            is_bigendian: packet.is_bigendian,
            events: Vec::new(),
        };
        stream.last_stamp_ns = input.stamp_ns;
        let seq = stream.seq;
        stream.seq += 1;
        publish_released(stream, seq, input.stamp_ns, out)
    }

    fn finish(&mut self, out: &mut Outbox) -> Result<(), NodeError> {
        let Some(stream) = self.state.as_mut() else {
            return Ok(());
        };
        let Some(learned) = stream.learned.as_mut() else {
            // The classical classifier's held events go out in one last packet.
            stream.released.clear();
            stream.classifier.flush(&mut stream.released);
            if stream.released.is_empty() {
                return Ok(());
            }
            let (seq, stamp_ns) = (stream.seq, stream.last_stamp_ns);
            stream.seq += 1;
            return publish_released(stream, seq, stamp_ns, out);
        };
        stream.classified.clear();
        learned
            .flush(&mut stream.classified)
            .map_err(|e| NodeError::new("unet inference failed", e))?;
        if stream.classified.is_empty() {
            return Ok(());
        }
        let stamp_ns = stream.last_stamp_ns;
        publish_classified(stream, stamp_ns, out)
    }
}

/// Publishes the insect events and the class counts of `stream.released` (what the
/// classical classifier let out for one input packet, or its held events at the end),
/// with the header of the last input packet.
fn publish_released(
    stream: &mut Stream,
    seq: u64,
    stamp_ns: i64,
    out: &mut Outbox,
) -> Result<(), NodeError> {
    let events = stream
        .released
        .iter()
        .map(|e| (e.t_us, e.x, e.y, e.p, e.class));
    stream
        .output
        .publish(&stream.last_packet, events, seq, stamp_ns, out)
}

/// Publishes the insect events and the class counts of `stream.classified` (the learned
/// backend's output of one input packet, or of the last window at the end), with the
/// header of the last input packet.
fn publish_classified(
    stream: &mut Stream,
    stamp_ns: i64,
    out: &mut Outbox,
) -> Result<(), NodeError> {
    let events = stream
        .classified
        .iter()
        .map(|e| (e.t_us, e.x, e.y, e.p, e.class));
    let seq = stream.learned_seq;
    stream.learned_seq += 1;
    stream
        .output
        .publish(&stream.last_packet, events, seq, stamp_ns, out)
}

/// What encodes the insect events of the output packets.
#[derive(Debug)]
struct Output {
    encoder: Evt3Encoder,
    insects: EventColumns,
    /// Time of the last event handed to the encoder (µs): EVT 3.0 streams may step back
    /// a few µs (the real samples do); the encoder needs time order.
    last_t_us: i64,
}

impl Output {
    /// Publishes the insect events among `events` (`(t_us, x, y, p, class)`, in order)
    /// and the counts of every class, with `template`'s header and geometry.
    fn publish(
        &mut self,
        template: &EventPacket,
        events: impl Iterator<Item = (i64, u16, u16, u8, EventClass)>,
        seq: u64,
        stamp_ns: i64,
        out: &mut Outbox,
    ) -> Result<(), NodeError> {
        let mut counts = EventClassCounts {
            header: template.header.clone(),
            ..EventClassCounts::default()
        };
        self.insects.clear();
        let mut latest_us: Option<i64> = None;
        for (t_us, x, y, p, class) in events {
            latest_us = Some(latest_us.map_or(t_us, |l| l.max(t_us)));
            match class {
                EventClass::Noise => counts.noise += 1,
                EventClass::Plant => counts.plant += 1,
                EventClass::Insect => {
                    counts.insect += 1;
                    let t = t_us.max(self.last_t_us);
                    self.last_t_us = t;
                    self.insects.push(t, x, y, p);
                }
            }
        }
        let mut bytes = Vec::with_capacity(self.insects.len() * 2 + 16);
        self.encoder.start_self_contained();
        self.encoder
            .encode(&self.insects, &TriggerColumns::default(), &mut bytes)
            .map_err(|e| NodeError::new("unencodable insect events", e))?;
        // Every packet carries the time of the latest event classified in it, insect or
        // not: without it a stretch of more than 8 s without insects would cost the
        // downstream decoder a wrap of the 24-bit clock (all later times 16.77 s off).
        if let Some(latest) = latest_us {
            let latest = latest.max(self.last_t_us);
            self.encoder.mark_time(latest, &mut bytes);
            self.last_t_us = latest;
        }
        let insect_packet = EventPacket {
            header: template.header.clone(),
            height: template.height,
            width: template.width,
            seq,
            time_base: template.time_base,
            encoding: "evt3".into(),
            is_bigendian: false,
            events: bytes,
        };
        out.publish(0, stamp_ns, &insect_packet)?;
        out.publish(1, stamp_ns, &counts)
    }
}
