//! Differentiable operators of VINECS as burn backend extensions, with nvdiffrast's small
//! surface: skin (`lbs`), rasterise (no gradient), interpolate (gradients for attributes and
//! positions), plus the silhouette loss that reads the raster.

mod host;
pub mod interpolate;
#[cfg(feature = "wgpu")]
mod interpolate_cube;
pub mod lbs;
mod lbs_cpu;
#[cfg(feature = "wgpu")]
mod lbs_cube;
pub mod rasterize;
#[cfg(feature = "wgpu")]
mod rasterize_cube;
pub mod silhouette;

pub use host::Topology;
pub use interpolate::interpolate;
pub use lbs::{lbs, lbs_composite};
pub use rasterize::rasterize;
pub use silhouette::{SilhouetteTarget, SilhouetteTargets, silhouette_loss};
