//! One exported ONNX graph loaded into tract, with its inputs typed for a known point count
//! so that tract optimises it once.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use tract_onnx::prelude::*;
use tract_onnx::tract_core::plan::SimpleState;

use crate::error::RuntimeError;

/// The buffers of one graph's runs ([`Graph::state`]).
pub struct GraphState(TypedSimpleState);

pub struct Graph {
    path: PathBuf,
    plan: Arc<TypedRunnableModel>,
}

impl Graph {
    /// Loads `path` with input `k` of shape `shapes[k]` (float32).
    pub fn load(path: &Path, shapes: &[Vec<usize>]) -> Result<Graph, RuntimeError> {
        if !path.is_file() {
            return Err(RuntimeError::file(path, "missing (the export directory is incomplete)"));
        }
        let load = || -> TractResult<Arc<TypedRunnableModel>> {
            let mut model = tract_onnx::onnx().model_for_path(path)?;
            for (k, shape) in shapes.iter().enumerate() {
                model = model.with_input_fact(k, f32::fact(shape.as_slice()).into())?;
            }
            model.into_optimized()?.into_runnable()
        };
        let plan = load().map_err(|e| RuntimeError::graph(path, e))?;
        Ok(Graph { path: path.to_path_buf(), plan })
    }

    /// Runs the graph on float32 inputs `(values, shape)`; returns its first output, row-major.
    pub fn run(&self, inputs: &[(&[f32], &[usize])]) -> Result<Vec<f32>, RuntimeError> {
        let mut state = self.state()?;
        self.run_in(&mut state, inputs)
    }

    /// A state to run the graph in: [`Graph::run_in`] with the same state again reuses its
    /// buffers and scratch space instead of allocating them on every run.
    pub fn state(&self) -> Result<GraphState, RuntimeError> {
        SimpleState::new(&self.plan).map(GraphState).map_err(|e| RuntimeError::graph(&self.path, e))
    }

    /// [`Graph::run`] in `state` (made by this graph's [`Graph::state`]).
    pub fn run_in(&self, state: &mut GraphState, inputs: &[(&[f32], &[usize])]) -> Result<Vec<f32>, RuntimeError> {
        let tensors: TractResult<TVec<TValue>> =
            inputs.iter().map(|(values, shape)| Ok(Tensor::from_shape(shape, values)?.into())).collect();
        let run = || -> TractResult<Vec<f32>> {
            let outputs = state.0.run(tensors?)?;
            Ok(outputs[0].to_plain_array_view::<f32>()?.iter().copied().collect())
        };
        run().map_err(|e| RuntimeError::graph(&self.path, e))
    }
}
