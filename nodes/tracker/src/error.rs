//! The error type of the tracker.

/// Everything that stops the tracker from starting.
#[derive(Debug, thiserror::Error)]
pub enum TrackerError {
    /// A Savitzky–Golay window that cannot hold the polynomial.
    #[error("savgol_window = {window} with savgol_order = {order}: the window must be odd and longer than the order")]
    SavitzkyGolayWindow { window: usize, order: usize },
    /// A filter window that is even (it would not be centred on its sample).
    #[error("{name} = {value}: the window must be odd so it is centred on its sample")]
    EvenWindow { name: &'static str, value: usize },
    /// A resampling spacing that is not positive.
    #[error("spacing_m = {spacing_m}: the resampling spacing must be a positive length")]
    InvalidSpacing { spacing_m: f64 },
    /// A longest resampling interval that is not positive.
    #[error("max_interval_ms = {max_interval_ms}: the longest time between curve points must be positive")]
    InvalidInterval { max_interval_ms: f64 },
    /// A gap shorter than the time the link distance reaches: a cluster would close
    /// while points could still link to it.
    #[error("gap_ms = {gap_ms} is shorter than the link reach in time, link_distance_mod / time_scale_mod_per_ms = {reach_ms} ms")]
    GapShorterThanLinkReach { gap_ms: f64, reach_ms: f64 },
}
