//! The pure algorithms of the registration: no I/O, no clock.

pub mod extract;
pub mod locate;
pub mod mask;
pub mod rings;
pub mod similarity;
pub mod symmetry;
pub mod triangulate;
