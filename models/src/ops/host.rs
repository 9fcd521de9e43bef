//! Moving tensors between burn and plain slices for the operators whose forward and backward
//! run as host loops (ndarray, and for now also the ops that have no CubeCL kernel).

#![allow(deprecated)] // burn 0.22 deprecates ndarray in favour of flex; the product card targets ndarray.

use std::sync::Arc;

use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, TensorMetadata};
use burn::tensor::TensorData;

/// The values of a float tensor of backend `B`. ndarray tensors in standard layout are
/// borrowed in place (burn's `into_data` copies element by element, which costs more than
/// the skinning itself); anything else is read back.
// Only ndarray tensors are borrowed or copied in place; other backends are read back.
#[cfg_attr(not(feature = "ndarray"), allow(dead_code))]
pub(crate) enum Floats<'a> {
    Borrowed(&'a [f32]),
    /// An ndarray tensor in another layout (a broadcast or transposed view), copied in
    /// row-major order by ndarray's iterator.
    Owned(Vec<f32>),
    Read(TensorData),
}

impl Floats<'_> {
    pub(crate) fn of<B: Backend>(tensor: &FloatTensor<B>) -> Floats<'_> {
        #[cfg(feature = "ndarray")]
        {
            use burn::backend::ndarray::NdArrayTensor;
            if let Some(NdArrayTensor::F32(storage)) = (tensor as &dyn std::any::Any).downcast_ref::<NdArrayTensor>() {
                let view = storage.view();
                return match view.to_slice() {
                    Some(values) => Floats::Borrowed(values),
                    None => Floats::Owned(view.iter().copied().collect()),
                };
            }
        }
        Floats::Read(
            burn::backend::read_sync(B::float_into_data(tensor.clone()))
                .expect("reading a tensor back from its device"),
        )
    }

    pub(crate) fn slice(&self) -> &[f32] {
        match self {
            Floats::Borrowed(values) => values,
            Floats::Owned(values) => values,
            Floats::Read(data) => data.as_slice::<f32>().expect("the operators work on f32 tensors"),
        }
    }
}

pub(crate) fn shape<B: Backend>(tensor: &FloatTensor<B>) -> Vec<usize> {
    tensor.shape().to_vec()
}

pub(crate) fn tensor<B: Backend>(values: Vec<f32>, shape: Vec<usize>, device: &B::Device) -> FloatTensor<B> {
    B::float_from_data(TensorData::new(values, shape), device)
}

/// Triangles of a mesh and its edges with their one or two faces, shared by the rasteriser,
/// the interpolator and the silhouette loss. Built once per template.
#[derive(Debug)]
pub struct Topology {
    pub faces: Vec<[u32; 3]>,
    /// `(a, b, face, other face or u32::MAX on an open boundary)` with `a < b`.
    pub edges: Vec<(u32, u32, u32, u32)>,
}

impl Topology {
    pub fn new(faces: Vec<[u32; 3]>) -> Arc<Topology> {
        let mut by_edge: std::collections::HashMap<(u32, u32), (u32, u32)> =
            std::collections::HashMap::with_capacity(faces.len() * 3 / 2);
        for (f, tri) in faces.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                let key = (a.min(b), a.max(b));
                by_edge.entry(key).and_modify(|e| e.1 = f as u32).or_insert((f as u32, u32::MAX));
            }
        }
        let mut edges: Vec<(u32, u32, u32, u32)> = by_edge.into_iter().map(|((a, b), (f, g))| (a, b, f, g)).collect();
        edges.sort_unstable();
        Arc::new(Topology { faces, edges })
    }
}
