//! The PNG figures of the commands: meshes rendered with per-vertex colours (weights painted
//! by joint, errors by a colour map), colour bars, captions above panels and grids of them.

pub mod labels;
pub mod meshes;
