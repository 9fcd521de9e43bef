//! Networks and differentiable operators of VINECS on burn.
//!
//! The backend is chosen at run time through [`ComputeDevice`]; which backends exist is
//! decided at build time by this crate's `ndarray` and `wgpu` features.

pub mod device;
pub mod kinematics;
pub mod nets;
pub mod ops;
pub mod projection;

pub use burn;
pub use device::{ComputeDevice, DeviceError};
