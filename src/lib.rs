//! Geometry core of VINECS: cameras, skeletons and kinematics, triangle meshes, the CPU
//! rasteriser, Embree ray casting and distance transforms. Everything here is plain data
//! and plain functions over slices; the burn operators build on it.

pub mod bone_heat;
pub mod camera;
pub mod closest_point;
pub mod decimate;
pub mod distance_transform;
pub mod dual_quaternion_skinning;
pub mod geodesic;
pub mod laplacian;
pub mod lbs;
pub mod mesh;
pub mod mesh_io;
pub mod rasterizer;
pub mod raycast;
pub mod skeleton;
pub mod skinning_joints;
pub mod surface_metrics;
pub mod topology;
pub mod visibility;
pub mod weight_transfer;

pub use camera::Camera;
pub use mesh::TriMesh;
pub use skeleton::{Pose, Skeleton};
