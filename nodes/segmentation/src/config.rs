//! The segmentation parameters.

use crate::core::ClassifierSettings;
use beeline_runtime::node::NodeConfig;
use beeline_runtime::params::ParamTable;
use beeline_runtime::RuntimeError;

/// Reads and validates the parameters of `config` (see the README's table).
pub fn from_node_config(
    config: &NodeConfig,
) -> Result<(ClassifierSettings, ParamTable), RuntimeError> {
    let mut p = config.params.reader(&config.full_name());
    let ms = |v: f64| (v * 1000.0).round() as i64;
    let support_window_ms = p
        .doc("An event needs min_support neighbours (3x3) within this time before it, else it is noise.")
        .f64_in("support_window_ms", 2.0, 0.01..=1000.0)?;
    let min_support = p
        .doc("Neighbours needed within support_window_ms.")
        .u32_in("min_support", 2, 1..=8)?;
    let plane_window_ms = p
        .doc("Last timestamps of the 5x5 neighbourhood within this time fit the local plane.")
        .f64_in("plane_window_ms", 15.0, 0.1..=1000.0)?;
    let min_plane_points = p
        .doc("Neighbours needed for a plane fit (else the speed is unknown: not fast).")
        .u32_in("min_plane_points", 16, 3..=24)?;
    let min_insect_speed_px_s = p
        .doc("Edges at least this fast are insects (insects cross at hundreds to thousands of px/s; swaying plants at tens to a few hundred).")
        .f64_in("min_insect_speed_px_s", 500.0, 1.0..=1e6)?;
    let insect_memory_ms = p
        .doc("An insect track with no event in its gate for this long ends.")
        .f64_in("insect_memory_ms", 100.0, 0.0..=10_000.0)?;
    let hover_max_ms = p
        .doc("...and one without a fast (flying) event for this long ends: how long a hovering or landed insect is followed.")
        .f64_in("hover_max_ms", 6000.0, 0.0..=600_000.0)?;
    let rest_after_ms = p
        .doc("An insect track without a fast event for this long is at rest (landed or hovering).")
        .f64_in("rest_after_ms", 30.0, 0.0..=10_000.0)?;
    let rest_radius_px = p
        .doc("An event without neighbours this close to the centre of a track at rest is insect and keeps the track alive (a landed insect on a slowly swaying flower fires sparsely); 0 turns it off.")
        .f64_in("rest_radius_px", 5.0, 0.0..=200.0)?;
    let rest_reach_spreads = p
        .doc("...or, when larger, this many times the RMS distance of the track's fast (flying) events from its centre, at most track_radius_px: a large or near insect is followed at rest over its whole blob; 0 keeps rest_radius_px alone.")
        .f64_in("rest_reach_spreads", 2.5, 0.0..=100.0)?;
    let takeoff_radius_px = p
        .doc("A new insect track, once confirmed, ends every insect track within this distance of its first fast event that it moves away from and that has had no fast event for 3 ms: what an insect that took off left behind (its first moves revisit the pixels it sat on, are not fast and leave its track on the flower, which would take the flower's events for insect); 0 turns it off.")
        .f64_in("takeoff_radius_px", 60.0, 0.0..=1000.0)?;
    let slow_drift_max_px = p
        .doc("An insect track whose centre slow (not flying) events have dragged farther than this from where it was at its last fast event ends: a landed insect moves only as far as its flower sways, a track that slides from one swaying plant part to the next goes farther; 0 turns it off.")
        .f64_in("slow_drift_max_px", 80.0, 0.0..=10_000.0)?;
    let revisit_gap_ms = p
        .doc("Supported events at one pixel further apart than this start a new visit (burst) of that pixel.")
        .f64_in("revisit_gap_ms", 30.0, 0.1..=10_000.0)?;
    let revisit_window_ms = p
        .doc("A fast event at a pixel visited before, the previous visit ending at most this long ago, is not flying insect (plants sweep their pixels every sway period); 0 turns the check off.")
        .f64_in("revisit_window_ms", 2000.0, 0.0..=600_000.0)?;
    let track_radius_px = p
        .doc("Gate of an insect track: events this close to its centre belong to it (an insect is a compact blob).")
        .f64_in("track_radius_px", 14.0, 1.0..=200.0)?;
    let confirm_events = p
        .doc("Fast events a candidate track needs to become an insect.")
        .u32_in("confirm_events", 20, 1..=100_000)?;
    let confirm_travel_px = p
        .doc("...and how far its centre must have moved from where it started (an insect translates; plant flicker stays in place).")
        .f64_in("confirm_travel_px", 6.0, 0.0..=1000.0)?;
    let confirm_window_ms = p
        .doc("A candidate track not confirmed within this time is dropped.")
        .f64_in("confirm_window_ms", 100.0, 0.1..=10_000.0)?;
    let confirm_tests = p
        .doc("Successive blob tests a candidate must pass to become an insect (the tests come at each doubling of its fast events).")
        .u32_in("confirm_tests", 2, 1..=16)?;
    let blob_window_ms = p
        .doc("Pixels with an event this recent make up a candidate's blob for the width test.")
        .f64_in("blob_window_ms", 3.0, 0.1..=1000.0)?;
    let max_blob_width_px = p
        .doc("A candidate whose blob is wider than this across its motion (standard deviation) is a plant edge, not an insect.")
        .f64_in("max_blob_width_px", 7.0, 0.1..=1000.0)?;
    let candidate_hold_ms = p
        .doc("Events of a candidate track being tested are held back up to this long (with every event after them) and become insect if it is confirmed; 0 (the default, see the README's figures) turns holding off. Keep it at most half of stereo_depth's window_overlap_ms (16 with its defaults), or depth loses held events.")
        .f64_in("candidate_hold_ms", 0.0, 0.0..=10_000.0)?;
    let max_held_events = p
        .doc("Most events held back at once (bounded memory in bursts); beyond it the oldest go out with the class known so far.")
        .usize_in("max_held_events", 1_000_000, 1..=100_000_000)?;
    let table = p.finish()?;
    Ok((
        ClassifierSettings {
            support_window_us: ms(support_window_ms),
            min_support,
            plane_window_us: ms(plane_window_ms),
            min_plane_points,
            min_insect_speed_px_s,
            insect_memory_us: ms(insect_memory_ms),
            hover_max_us: ms(hover_max_ms),
            rest_after_us: ms(rest_after_ms),
            rest_radius_px,
            rest_reach_spreads,
            takeoff_radius_px,
            slow_drift_max_px,
            revisit_gap_us: ms(revisit_gap_ms),
            revisit_window_us: ms(revisit_window_ms),
            track_radius_px,
            confirm_events,
            confirm_travel_px,
            confirm_window_us: ms(confirm_window_ms),
            confirm_tests,
            blob_window_us: ms(blob_window_ms),
            max_blob_width_px,
            hold_us: ms(candidate_hold_ms),
            max_held_events,
        },
        table,
    ))
}
