//! The three networks of VINECS (Sec. 3.2-3.3) and the ablation variants of Tab. 2, as burn
//! Modules. All take canonical points through a NeRF-style positional encoding, so they can
//! be queried at any point of the canonical surface, at any mesh resolution.

pub mod albedo_net;
pub mod displacement_net;
pub mod encoding;
pub mod export;
pub mod mlp;
pub mod motion_offset_net;
pub mod shadow_net;
pub mod skin_net;
pub mod static_weights;
pub mod template_offsets;

pub use albedo_net::{AlbedoNet, AlbedoNetConfig};
pub use displacement_net::{DisplacementNet, DisplacementNetConfig};
pub use encoding::PositionalEncoding;
pub use motion_offset_net::{
    MotionOffsetFrameHalf, MotionOffsetNet, MotionOffsetNetConfig, MotionOffsetPointHalf, OffsetSpace,
};
pub use shadow_net::{ShadowNet, ShadowNetConfig};
pub use skin_net::{PoseConditioning, SkinNet, SkinNetConfig};
pub use static_weights::StaticWeights;
pub use template_offsets::TemplateOffsets;
