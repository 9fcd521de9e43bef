//! The surface metrics of Sec. 4 live in the geometry core so that every crate (evaluation,
//! template reconstruction) measures with the same code.

pub use vinecs::surface_metrics::*;
