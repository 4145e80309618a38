//! The node's parameters.

use crate::core::{CorrelatorConfig, MatchParams};
use crate::error::DepthError;
use beeline_runtime::node::NodeConfig;
use beeline_runtime::params::ParamTable;
use beeline_runtime::RuntimeError;

/// Default of `fallback_candidate_bins`: an insect sitting on a swaying flower moves
/// ≈ 5 cm/s, ≈ 0.05 px/ms at 1 m, so the same edge can reach the left and the right pixel
/// many milliseconds apart; 5 bins recovered most of those events on the simulator's small
/// seeds without costing points of cruising insects (README, Figures).
const FALLBACK_CANDIDATE_BINS: u32 = 5;

/// Parameters of stereo_depth (see the README's table).
#[derive(Debug, Clone, PartialEq)]
pub struct DepthConfig {
    /// Length of the yt/xt images (ms); the unit of work.
    pub window_ms: f64,
    /// Overlap of consecutive windows (ms): half of it is context on each side.
    pub window_overlap_ms: f64,
    /// Time bin of the yt/xt images (µs).
    pub time_bin_us: u32,
    /// Side of the square xt neighbourhood (columns and time bins), odd.
    pub neighbourhood_px: u32,
    /// A pairing is accepted when its neighbourhoods overlap in more pixels than this.
    pub min_overlaps: u32,
    /// Nearest depth searched (m): sets the largest disparity.
    pub min_depth_m: f64,
    /// Farthest depth searched (m): sets the smallest disparity.
    pub max_depth_m: f64,
    /// Right events this many time bins from the left event's bin are candidates too.
    pub candidate_bins: u32,
    /// A left event without a candidate within `candidate_bins` looks this many bins away.
    pub fallback_candidate_bins: u32,
    /// Pair events of equal polarity only.
    pub match_polarity: bool,
    /// Take a unique candidate pair directly.
    pub accept_unique_pairs: bool,
    /// Require the chosen right event to choose the same disparity back.
    pub left_right_check: bool,
    /// Largest difference between the left's and the right's choice (px).
    pub left_right_tolerance_px: u32,
    /// Refine disparities to sub-pixel precision.
    pub subpixel_disparity: bool,
    /// Most events buffered per camera; more are dropped and counted.
    pub max_buffered_events: usize,
    /// Windows go on without a camera that lags the other by this much (ms).
    pub max_camera_lag_ms: f64,
    /// `header.frame_id` of the outputs; empty: the left camera_info's frame.
    pub frame_id: String,
}

impl DepthConfig {
    /// Reads and validates the parameters of `config`.
    pub fn from_node_config(config: &NodeConfig) -> Result<(Self, ParamTable), RuntimeError> {
        let node = config.full_name();
        let mut p = config.params.reader(&node);
        let window_ms = p
            .doc("Length of the yt/xt images, the unit of work (the paper: 1024 ms).")
            .f64_in("window_ms", 1024.0, 10.0..=60_000.0)?;
        let window_overlap_ms = p
            .doc(
                "Overlap of consecutive windows; half is context on each side of the emitted span.",
            )
            .f64_in("window_overlap_ms", 32.0, 0.0..=30_000.0)?;
        let time_bin_us =
            p.doc("Time bin of the yt/xt images.")
                .u32_in("time_bin_us", 1000, 10..=100_000)?;
        let neighbourhood_px = p
            .doc("Side of the square xt neighbourhood compared between candidates (odd; the paper: 19).")
            .u32_in("neighbourhood_px", 19, 3..=101)?;
        let min_overlaps = p
            .doc("A pairing is accepted when its neighbourhoods overlap in more pixels than this (the paper: 5).")
            .u32_in("min_overlaps", 5, 0..=10_000)?;
        let min_depth_m = p
            .doc("Nearest depth searched; sets the largest disparity.")
            .f64_in("min_depth_m", 0.25, 0.01..=1_000.0)?;
        let max_depth_m = p
            .doc("Farthest depth searched; sets the smallest disparity.")
            .f64_in("max_depth_m", 10.0, 0.01..=10_000.0)?;
        let candidate_bins = p
            .doc("Right events this many time bins before or after the left event's bin are candidates too (0: the same yt pixel, the paper).")
            .u32_in("candidate_bins", 1, 0..=10)?;
        let fallback_candidate_bins = p
            .doc("A left event without a candidate within candidate_bins looks this many bins away (slow edges reach the two pixel grids far apart in time); at most neighbourhood_px / 2, no fallback when <= candidate_bins.")
            .u32_in("fallback_candidate_bins", FALLBACK_CANDIDATE_BINS, 0..=50)?;
        let match_polarity = p
            .doc("Pair events of equal polarity only (leading and trailing edges of an insect differ in polarity).")
            .bool_or("match_polarity", true)?;
        let accept_unique_pairs = p
            .doc(
                "Take a unique candidate pair directly, without the overlap threshold (the paper).",
            )
            .bool_or("accept_unique_pairs", true)?;
        let left_right_check = p
            .doc("Require the chosen right event to choose the same disparity back.")
            .bool_or("left_right_check", true)?;
        let left_right_tolerance_px = p
            .doc("Largest difference between the left's and the right's choice of disparity.")
            .u32_in("left_right_tolerance_px", 1, 0..=100)?;
        let subpixel_disparity = p
            .doc("Refine disparities from the overlaps at d-1 and d+1 (equiangular fit).")
            .bool_or("subpixel_disparity", true)?;
        let max_buffered_events = p
            .doc("Most events buffered per camera (one window); more are dropped and counted.")
            .usize_in("max_buffered_events", 8_000_000, 1_000..=500_000_000)?;
        let max_camera_lag_ms = p
            .doc("Windows go on without a camera that lags the other by this much event time.")
            .f64_in("max_camera_lag_ms", 4096.0, 1.0..=600_000.0)?;
        let frame_id = p
            .doc("header.frame_id of the outputs; empty: the left camera_info's frame_id.")
            .string_or("frame_id", "")?;
        let table = p.finish()?;
        let depth = DepthConfig {
            window_ms,
            window_overlap_ms,
            time_bin_us,
            neighbourhood_px,
            min_overlaps,
            min_depth_m,
            max_depth_m,
            candidate_bins,
            fallback_candidate_bins,
            match_polarity,
            accept_unique_pairs,
            left_right_check,
            left_right_tolerance_px,
            subpixel_disparity,
            max_buffered_events,
            max_camera_lag_ms,
            frame_id,
        };
        depth.validate(&node).map_err(|e| RuntimeError::NodeStart {
            node: node.clone(),
            source: Box::new(e),
        })?;
        Ok((depth, table))
    }

    /// Checks the parameters against each other.
    pub fn validate(&self, node: &str) -> Result<(), DepthError> {
        let fail = |name: &'static str, value: String, problem: String| DepthError::Config {
            node: node.to_string(),
            name,
            value,
            problem,
        };
        if self.neighbourhood_px.is_multiple_of(2) {
            return Err(fail(
                "neighbourhood_px",
                self.neighbourhood_px.to_string(),
                "must be odd, so that the neighbourhood has a centre".into(),
            ));
        }
        let reach_ms = f64::from(self.neighbourhood_px / 2) * f64::from(self.time_bin_us) / 1000.0;
        if self.window_overlap_ms < 2.0 * reach_ms {
            return Err(fail(
                "window_overlap_ms",
                self.window_overlap_ms.to_string(),
                format!(
                    "must be at least 2 x {reach_ms} ms (the time reach of the neighbourhood on each side, neighbourhood_px / 2 x time_bin_us), so no event is matched without its context"
                ),
            ));
        }
        if self.window_overlap_ms >= self.window_ms / 2.0 {
            return Err(fail(
                "window_overlap_ms",
                self.window_overlap_ms.to_string(),
                format!("must be below half of window_ms = {} ms", self.window_ms),
            ));
        }
        if self.fallback_candidate_bins > self.neighbourhood_px / 2 {
            return Err(fail(
                "fallback_candidate_bins",
                self.fallback_candidate_bins.to_string(),
                format!(
                    "must be at most neighbourhood_px / 2 = {} bins, so that candidates lie within the window's context",
                    self.neighbourhood_px / 2
                ),
            ));
        }
        if self.max_depth_m <= self.min_depth_m {
            return Err(fail(
                "max_depth_m",
                self.max_depth_m.to_string(),
                format!("must exceed min_depth_m = {} m", self.min_depth_m),
            ));
        }
        Ok(())
    }

    /// The correlator's parameters for a rig of focal length `focal_px`, baseline
    /// `baseline_m` and rectified image `width_px × height_px`.
    pub fn correlator_config(
        &self,
        focal_px: f64,
        baseline_m: f64,
        width_px: u16,
        height_px: u16,
    ) -> CorrelatorConfig {
        let fb = focal_px * baseline_m;
        let min_disparity_px = ((fb / self.max_depth_m).floor() as i32).max(1);
        let max_disparity_px = ((fb / self.min_depth_m).ceil() as i32)
            .min(i32::from(width_px))
            .max(min_disparity_px);
        let overlap_us = ((self.window_overlap_ms * 1000.0).round() as i64) & !1;
        CorrelatorConfig {
            window_us: (self.window_ms * 1000.0).round() as i64,
            overlap_us,
            time_bin_us: i64::from(self.time_bin_us),
            max_buffered_events: self.max_buffered_events,
            max_camera_lag_us: (self.max_camera_lag_ms * 1000.0).round() as i64,
            width_px,
            height_px,
            matching: MatchParams {
                neighbourhood_px: self.neighbourhood_px as u16,
                min_overlaps: self.min_overlaps,
                min_disparity_px,
                max_disparity_px,
                candidate_bins: self.candidate_bins,
                fallback_candidate_bins: self.fallback_candidate_bins,
                match_polarity: self.match_polarity,
                accept_unique_pairs: self.accept_unique_pairs,
                left_right_check: self.left_right_check,
                left_right_tolerance_px: self.left_right_tolerance_px as i32,
                subpixel_disparity: self.subpixel_disparity,
            },
        }
    }
}
