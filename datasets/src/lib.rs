//! The VINECS capture format (docs/DATASET.md), glTF characters, and the synthetic capture
//! generator that renders a character into a capture.

pub mod animation;
pub mod capture;
pub mod cli;
pub mod distance_cache;
pub mod dynacap;
pub mod error;
pub mod format;
pub mod frame_range;
pub mod glb_container;
pub mod gltf_character;
pub mod key_options;
pub mod mask_cleanup;
pub mod masks;
pub mod perturb;
pub mod skeletool;
pub mod source_key;
pub mod video;
pub mod weights_file;
pub mod writer;

pub use capture::{Capture, Subject};
pub use error::CaptureError;
pub use gltf_character::Character;
pub use key_options::KeyOptions;
pub use masks::Mask;
pub mod default_capture;
pub mod generator;
