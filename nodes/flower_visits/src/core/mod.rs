//! The pure algorithms of the stage: no I/O, no clock.

pub mod detect;
pub mod flowers;
pub mod grid;
pub mod ground;
pub mod index;
pub mod query;
pub mod tracks;
pub mod transform;
pub mod visits;
