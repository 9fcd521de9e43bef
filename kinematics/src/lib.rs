//! The one definition of how a character moves, shared by the geometry core (`vinecs`, which
//! trains and evaluates) and the burn-free runtime (`vinecs-runtime`, which poses exported
//! characters): forward kinematics and the normalised pose in the convention of
//! docs/DATASET.md, linear blend skinning, and the positional encoding of canonical points.
//! It depends on glam only, so that the runtime stays free of burn and Embree; both crates
//! wrap these functions in their own types (the core's skeleton with names, the runtime's
//! with checked manifest entries) and compute with them, never with copies.

pub mod encoding;
pub mod kinematics;
pub mod lbs;
pub mod motion;

pub use encoding::encode_point;
pub use kinematics::{
    axis_angle_to_quat, forward_kinematics, heading, normalized_pose, quat_to_axis_angle, skinning_transforms,
};
pub use lbs::blend_point;
pub use motion::{MotionFrame, clip_window, motion_feature_count, motion_features, motion_groups};
