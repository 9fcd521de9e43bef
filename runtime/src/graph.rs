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
    /// Loads `path` with input `k` of shape `inputs[k]` (float32); the graph must take exactly
    /// those inputs and give a first output of shape `output` (what character.json says), so
    /// that another graph in its place is an error here, not a failure inside tract.
    pub fn load(path: &Path, inputs: &[Vec<usize>], output: &[usize]) -> Result<Graph, RuntimeError> {
        if !path.is_file() {
            return Err(RuntimeError::file(path, "missing (the export directory is incomplete)"));
        }
        let tract = |e: TractError| RuntimeError::graph(path, e);
        let other_graph =
            |message: String| RuntimeError::file(path, format!("{message} (another graph in its place?)"));
        let load = || -> Result<Arc<TypedRunnableModel>, RuntimeError> {
            let mut model = tract_onnx::onnx().model_for_path(path).map_err(tract)?;
            let declared = model.input_outlets().map_err(tract)?.len();
            if declared != inputs.len() {
                return Err(other_graph(format!(
                    "the graph takes {declared} inputs; character.json describes {}",
                    inputs.len()
                )));
            }
            let cannot_take = |e: TractError| {
                other_graph(format!(
                    "the graph cannot take inputs of shapes {inputs:?}, as character.json describes: {e}"
                ))
            };
            for (k, shape) in inputs.iter().enumerate() {
                model = model.with_input_fact(k, f32::fact(shape.as_slice()).into()).map_err(cannot_take)?;
            }
            let model = model.into_optimized().map_err(cannot_take)?;
            let found = model.output_fact(0).map_err(tract)?.shape.as_concrete().map(|s| s.to_vec());
            if found.as_deref() != Some(output) {
                return Err(other_graph(format!(
                    "for inputs of shapes {inputs:?} the graph's first output has shape {found:?}; character.json describes {output:?}"
                )));
            }
            model.into_runnable().map_err(tract)
        };
        let plan = guarded(path, load)??;
        Ok(Graph { path: path.to_path_buf(), plan })
    }

    /// The graph's file.
    pub fn path(&self) -> &Path {
        &self.path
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
        guarded(&self.path, run)?.map_err(|e| RuntimeError::graph(&self.path, e))
    }
}

/// `work` with a panic inside tract (it indexes without checks on some malformed graphs)
/// turned into an error naming the graph.
fn guarded<T>(path: &Path, work: impl FnOnce() -> T) -> Result<T, RuntimeError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)).map_err(|panic| {
        let what = panic
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| panic.downcast_ref::<&str>().copied())
            .unwrap_or("a panic");
        RuntimeError::file(path, format!("the ONNX runtime (tract) stopped on this graph: {what}"))
    })
}
