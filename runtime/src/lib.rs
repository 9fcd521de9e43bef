//! Poses a character exported by VINECS (`export --format onnx`) without burn: the exported
//! SkinNet runs in tract, and linear blend skinning, forward kinematics and the positional
//! encoding are a few lines of glam here.
//!
//! ```no_run
//! use vinecs_runtime::Character;
//! let character = Character::open("export".as_ref())?;
//! let rotations = vec![[0.0f32; 3]; character.joint_count()];
//! let vertices = character.pose_from(&rotations, [0.0, 0.0, 0.0])?;
//! # Ok::<(), vinecs_runtime::RuntimeError>(())
//! ```

pub mod animate;
pub mod character;
pub mod encoding;
pub mod error;
pub mod graph;
pub mod limits;
pub mod manifest;
pub mod motion;
pub mod ply;
pub mod skeleton;

pub use character::Character;
pub use error::RuntimeError;
pub use manifest::Manifest;
pub use skeleton::Pose;
