//! Exports a trained VINECS run for use outside burn: ONNX graphs of the networks with a
//! `character.json` that vinecs-runtime (or any ONNX runtime and a few lines of code) reads.

pub mod graph_names;
pub mod onnx_export;

pub use onnx_export::{ExportSummary, export_run};
pub mod glb;
pub mod gltf_export;
pub mod skin_bake;

pub use gltf_export::export_gltf;
