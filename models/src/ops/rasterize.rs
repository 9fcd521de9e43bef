//! `rasterize(clip [V, N, 4], topology, H, W) -> [V, H, W, 4]`: per pixel the perspective-correct
//! barycentrics `u, v`, the depth `z / w` and the triangle id + 1 (0 = empty), as nvdiffrast
//! lays them out. Like nvdiffrast's, it has no gradient: geometry receives gradients through
//! [`super::interpolate`], which recomputes the barycentrics from the clip coordinates.
//!
//! ndarray runs the banded CPU rasteriser of `vinecs::rasterizer` (the trait's default body);
//! the cubecl backend (wgpu) runs the CubeCL kernels of `rasterize_cube.rs`.

#![allow(deprecated)] // burn 0.22 deprecates ndarray in favour of flex; the product card targets ndarray.

use std::sync::Arc;

#[cfg(feature = "ndarray")]
use burn::backend::NdArray;
use burn::backend::autodiff::Autodiff;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, TensorMetadata, backend_extension};
use burn::tensor::Tensor;

use super::host::{Floats, Topology, shape, tensor};

#[backend_extension(Autodiff, NdArray: cfg(feature = "ndarray"), Cube: cfg(feature = "wgpu"), Fusion: cfg(feature = "wgpu"))]
pub trait RasterizeBackend: Backend {
    #[fusion(dtype = clip, shape = burn::tensor::Shape::new([clip[0], *height, *width, 4]))]
    fn rasterize(clip: FloatTensor<Self>, topology: Arc<Topology>, height: usize, width: usize) -> FloatTensor<Self> {
        let dims = shape::<Self>(&clip);
        assert!(dims.len() == 3 && dims[2] == 4, "rasterize: clip must be [V, N, 4], got {dims:?}");
        let device = clip.device();
        let values = Floats::of::<Self>(&clip);
        let points: Vec<[f32; 4]> = values.slice().chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect();
        let raster = vinecs::rasterizer::rasterize_views(&points, dims[1], &topology.faces, width, height);
        tensor::<Self>(raster.into_iter().flatten().collect(), vec![dims[0], height, width, 4], &device)
    }
}

#[cfg(feature = "ndarray")]
impl RasterizeBackend for NdArray {}

/// No gradient flows through the raster, so autodiff runs the inner backend's forward on the
/// detached clip coordinates.
impl<B: Backend + RasterizeBackend, C: CheckpointStrategy> RasterizeBackend for Autodiff<B, C> {
    fn rasterize(clip: FloatTensor<Self>, topology: Arc<Topology>, height: usize, width: usize) -> FloatTensor<Self> {
        use burn::backend::AutodiffBackend;
        let inner = <Self as AutodiffBackend>::inner(clip);
        <Self as AutodiffBackend>::from_inner(B::rasterize(inner, topology, height, width))
    }
}

/// Rasterises `[V, N, 4]` clip coordinates (see `vinecs::Camera::clip`) into `[V, H, W, 4]`.
pub fn rasterize(clip: Tensor<3>, topology: &Arc<Topology>, height: usize, width: usize) -> Tensor<4> {
    Tensor::from_dispatch(<burn::backend::Dispatch as RasterizeBackend>::rasterize(
        clip.into_dispatch(),
        topology.clone(),
        height,
        width,
    ))
}
