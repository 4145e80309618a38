//! CDR decoding of every message and service type beeline reads from DDS or bags: the
//! first byte picks the type, the rest is the CDR message (encapsulation header
//! included). Any bytes give a message or an error, never a panic; a decoded message
//! re-encodes, and decoding that encoding gives the same bytes again.
#![no_main]

use beeline_msgs::beeline::{GetNodeStatusRequest, GetNodeStatusResponse, NodeDiagnostics};
use beeline_msgs::depth::InsectPoints;
use beeline_msgs::markers::{Marker3DArray, MarkerObservationArray};
use beeline_msgs::registration::SimilarityTransform;
use beeline_msgs::registration_markers::RegisteredMarkerArray;
use beeline_msgs::ros::{CameraInfo, CompressedImage, EventPacket, MarkerArray, PointCloud2, TFMessage};
use beeline_msgs::segmentation::EventClassCounts;
use beeline_msgs::tracks::Trajectory;
use beeline_msgs::visits::{QueryVisitsRequest, QueryVisitsResponse, VisitSummary};
use beeline_msgs::{from_cdr, to_cdr, RosMessage};
use libfuzzer_sys::fuzz_target;

fn check<M: RosMessage>(bytes: &[u8]) {
    let Ok(message) = from_cdr::<M>(bytes) else {
        return;
    };
    let type_name = M::DEFINITION.type_name;
    let encoded = to_cdr(&message).unwrap_or_else(|e| panic!("{type_name}: decoded but cannot encode: {e}"));
    let again: M = from_cdr(&encoded).unwrap_or_else(|e| panic!("{type_name}: own encoding does not decode: {e}"));
    let twice = to_cdr(&again).unwrap_or_else(|e| panic!("{type_name}: {e}"));
    assert_eq!(encoded, twice, "{type_name}");
}

fuzz_target!(|data: &[u8]| {
    let Some((&kind, bytes)) = data.split_first() else {
        return;
    };
    match kind % 17 {
        0 => check::<EventPacket>(bytes),
        1 => check::<CameraInfo>(bytes),
        2 => check::<TFMessage>(bytes),
        3 => check::<PointCloud2>(bytes),
        4 => check::<MarkerArray>(bytes),
        5 => check::<CompressedImage>(bytes),
        6 => check::<MarkerObservationArray>(bytes),
        7 => check::<Marker3DArray>(bytes),
        8 => check::<SimilarityTransform>(bytes),
        9 => check::<RegisteredMarkerArray>(bytes),
        10 => check::<InsectPoints>(bytes),
        11 => check::<EventClassCounts>(bytes),
        12 => check::<Trajectory>(bytes),
        13 => check::<VisitSummary>(bytes),
        14 => check::<QueryVisitsRequest>(bytes),
        15 => check::<GetNodeStatusRequest>(bytes),
        _ => {
            check::<QueryVisitsResponse>(bytes);
            check::<GetNodeStatusResponse>(bytes);
            check::<NodeDiagnostics>(bytes);
        }
    }
});
