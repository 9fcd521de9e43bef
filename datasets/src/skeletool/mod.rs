//! The Skeletool text formats of the MPI performance-capture tools, in which DynaCap (and
//! DeepCap, DDC, ASH, TriHuman) captures are released: characters, skeletons, motions,
//! skins and camera calibrations, with strict readers (errors name the file, the line and
//! what was expected), writers, and their conversion into the capture format.
//!
//! Skeletool worlds are y-up and in millimetres; converted data is in metres and keeps the
//! world's axes, so a converted capture has `up` = +y.

pub mod actor;
pub mod calibration;
pub mod character;
pub mod convert;
pub mod error;
pub mod motion;
pub mod skeleton;
pub mod skin;
mod text;
pub mod textured_obj;

pub use actor::SkeletoolCharacter;
pub use calibration::Calibration;
pub use character::CharacterFile;
pub use convert::Conversion;
pub use error::SkeletoolError;
pub use motion::SkeletoolMotion;
pub use skeleton::{JointType, SkeletoolSkeleton};
pub use skin::{BoneRule, SkeletoolSkin};
