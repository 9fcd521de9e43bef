//! The plausible ranges of what the runtime reads (poses, manifests, meshes): beyond them a
//! value is a unit or sign mistake, refused where it is read.

/// Longest axis-angle rotation a pose may hold, radians. Trackers write angles within a few
/// turns; beyond some 10^4 radians an f32 angle keeps no precision and the rotation turns to
/// NaN, so what is longer is a unit or sign mistake, refused where it is read.
pub const MAX_ROTATION_RADIANS: f32 = 1000.0;
/// Largest coordinate a position (a root translation, a joint offset, a vertex) may have, in
/// the capture's metres: 10 km, far beyond any capture volume, near where f32 positions lose
/// millimetres.
pub const MAX_COORDINATE: f32 = 1.0e4;
