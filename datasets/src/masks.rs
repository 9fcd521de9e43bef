//! Foreground masks: read from `masks/`, or keyed against the subject's background colour
//! with a small morphological clean-up.

use vinecs::distance_transform::SilhouetteDistances;

use crate::capture::{Capture, read_gray};
use crate::error::CaptureError;
use crate::key_options::KeyOptions;

/// A binary foreground mask, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Mask {
    pub width: usize,
    pub height: usize,
    pub data: Vec<bool>,
}

impl Mask {
    pub fn foreground_count(&self) -> usize {
        self.data.iter().filter(|&&m| m).count()
    }

    pub fn distances(&self) -> SilhouetteDistances {
        SilhouetteDistances::new(&self.data, self.width, self.height)
    }

    /// Intersection over union with another mask of the same size.
    pub fn iou(&self, other: &Mask) -> f32 {
        let (mut inter, mut union) = (0usize, 0usize);
        for (&a, &b) in self.data.iter().zip(&other.data) {
            inter += (a && b) as usize;
            union += (a || b) as usize;
        }
        if union == 0 { 1.0 } else { inter as f32 / union as f32 }
    }

    /// Square structuring element of the given radius: erosion (`keep = all`) or dilation.
    fn morph(&self, radius: usize, erode: bool) -> Mask {
        let (w, h) = (self.width, self.height);
        // Separable: rows, then columns.
        let pass = |src: &[bool], horizontal: bool| -> Vec<bool> {
            let mut out = vec![false; w * h];
            for y in 0..h {
                for x in 0..w {
                    let (pos, len) = if horizontal { (x, w) } else { (y, h) };
                    let lo = pos.saturating_sub(radius);
                    let hi = (pos + radius).min(len - 1);
                    let at = |k: usize| {
                        if horizontal { src[y * w + k] } else { src[k * w + x] }
                    };
                    out[y * w + x] = if erode { (lo..=hi).all(at) } else { (lo..=hi).any(at) };
                }
            }
            out
        };
        let rows = pass(&self.data, true);
        Mask { width: w, height: h, data: pass(&rows, false) }
    }

    /// Opening (removes foreground specks) then closing (fills small holes).
    pub fn cleaned(&self, radius: usize) -> Mask {
        if radius == 0 {
            return self.clone();
        }
        self.morph(radius, true).morph(radius, false).morph(radius, false).morph(radius, true)
    }
}

/// Foreground where the colour differs from `key` by more than the tolerance.
pub fn key_mask(image: &image::RgbImage, key: [u8; 3], options: &KeyOptions) -> Mask {
    let limit = options.tolerance * options.tolerance;
    let data = image
        .pixels()
        .map(|p| {
            let d: f32 = (0..3).map(|c| (p.0[c] as f32 - key[c] as f32).powi(2)).sum();
            d > limit
        })
        .collect();
    Mask { width: image.width() as usize, height: image.height() as usize, data }.cleaned(options.clean_radius)
}

impl Capture {
    /// The foreground mask of a camera and frame: from `masks/` (> 127 is foreground) when
    /// the capture has it, otherwise keyed against `background` with the capture's
    /// [`KeyOptions`].
    pub fn mask(&self, camera: usize, frame: u32) -> Result<Mask, CaptureError> {
        let cam = &self.cameras[camera];
        if self.has_masks {
            let gray = read_gray(&self.mask_path(camera, frame), cam)?;
            return Ok(Mask {
                width: cam.width as usize,
                height: cam.height as usize,
                data: gray.pixels().map(|p| p.0[0] > 127).collect(),
            });
        }
        let background = self.subject.background.expect("Capture::open requires a key colour without masks/");
        Ok(key_mask(&self.image(camera, frame)?, background, self.key_options()))
    }

    /// The file a mask is derived from: the mask itself, or the image when keying.
    pub fn mask_source_path(&self, camera: usize, frame: u32) -> std::path::PathBuf {
        if self.has_masks { self.mask_path(camera, frame) } else { self.image_path(camera, frame) }
    }

    /// How a mask is made, as text for cache keys: thresholded from `masks/`, or keyed
    /// with the background colour and the capture's [`KeyOptions`].
    pub fn mask_recipe(&self) -> String {
        let key = self.key_options();
        match (self.has_masks, self.subject.background) {
            (true, _) => "mask > 127".to_string(),
            (false, background) => {
                format!("keyed background={background:?} tolerance={} clean_radius={}", key.tolerance, key.clean_radius)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keying_with_cleanup_removes_specks_and_fills_holes() {
        let key = [0u8, 255, 0];
        let mut image = image::RgbImage::from_pixel(20, 20, image::Rgb(key));
        for y in 5..15 {
            for x in 5..15 {
                image.put_pixel(x, y, image::Rgb([200, 100, 50]));
            }
        }
        image.put_pixel(10, 10, image::Rgb(key)); // a pinhole
        image.put_pixel(1, 1, image::Rgb([10, 10, 10])); // a speck
        let mask = key_mask(&image, key, &KeyOptions::default());
        assert!(mask.data[10 * 20 + 10], "pinhole filled");
        assert!(!mask.data[20 + 1], "speck removed");
        assert_eq!(mask.foreground_count(), 100);
        let raw = key_mask(&image, key, &KeyOptions { clean_radius: 0, ..KeyOptions::default() });
        assert_eq!(raw.foreground_count(), 100);
    }
}
