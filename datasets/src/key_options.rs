//! How masks are keyed from the images of a capture without `masks/`.

/// Colour keying settings for captures without `masks/`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct KeyOptions {
    /// A pixel is background when its RGB distance (0-255 units) to the key is at most this.
    pub tolerance: f32,
    /// Radius in pixels of the opening then closing that removes specks and pinholes; 0 = none.
    pub clean_radius: usize,
}

impl Default for KeyOptions {
    fn default() -> Self {
        KeyOptions { tolerance: 30.0, clean_radius: 1 }
    }
}
