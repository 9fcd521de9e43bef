//! Silhouette distance transforms cached as two-channel EXR files (`outside`, `inside`)
//! under `<capture>/cache/distance/<camera>/<frame>.exr`, reused while the content of the
//! mask (or image, when keying) and the keying parameters are those they were computed from
//! (`<frame>.exr.source`, [`crate::source_key`]).

use std::path::{Path, PathBuf};

use exr::prelude::*;
// exr's prelude brings its own `Result`; ours carries `CaptureError`.
use std::result::Result;
use vinecs::distance_transform::SilhouetteDistances;

use crate::capture::Capture;
use crate::error::{CaptureError, temporary_path};
use crate::source_key::{is_current, key_path, source_key, store_key};

pub fn write_distances(path: &Path, d: &SilhouetteDistances) -> Result<(), CaptureError> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(|e| CaptureError::io(parent, e))?;
    }
    let w = d.width;
    let pixels = SpecificChannels::build()
        .with_channel("outside")
        .with_channel("inside")
        .with_pixel_fn(|p: Vec2<usize>| (d.outside[p.y() * w + p.x()], d.inside[p.y() * w + p.x()]));
    let tmp = temporary_path(path);
    // One thread: parallel compression writes the blocks in the order they finish, so the
    // same distances would give files that differ from run to run.
    let written = Image::from_channels((d.width, d.height), pixels)
        .write()
        .non_parallel()
        .to_file(&tmp)
        .map_err(|e| CaptureError::content(&tmp, format!("cannot write EXR: {e}")))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| CaptureError::io(path, e)));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// Largest image a distance file may hold (8192 x 8192 pixels): the decoder allocates what
/// the header claims, so a damaged header is refused before decoding.
pub const MAX_DISTANCE_PIXELS: usize = 1 << 26;

pub fn read_distances(path: &Path) -> Result<SilhouetteDistances, CaptureError> {
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .map_err(|e| CaptureError::content(path, format!("cannot read distance EXR header: {e}")))?;
    for header in &meta.headers {
        let size = header.layer_size;
        if size.width().checked_mul(size.height()).is_none_or(|n| n > MAX_DISTANCE_PIXELS) {
            return Err(CaptureError::field(
                path,
                "dataWindow",
                format!("at most {MAX_DISTANCE_PIXELS} pixels"),
                format!("{} x {}", size.width(), size.height()),
            ));
        }
    }
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .specific_channels()
        .required("outside")
        .required("inside")
        .collect_pixels(
            |size, _| (size.width(), vec![0f32; size.area()], vec![0f32; size.area()]),
            |(w, outside, inside), p, (o, i): (f32, f32)| {
                outside[p.y() * *w + p.x()] = o;
                inside[p.y() * *w + p.x()] = i;
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| CaptureError::content(path, format!("cannot read distance EXR: {e}")))?;
    let size = image.layer_data.size;
    let (_, outside, inside) = image.layer_data.channel_data.pixels;
    Ok(SilhouetteDistances { width: size.width(), height: size.height(), outside, inside })
}

impl Capture {
    pub fn distance_cache_path(&self, camera: usize, frame: u32) -> PathBuf {
        self.root.join("cache").join("distance").join(&self.cameras[camera].name).join(format!("{frame:06}.exr"))
    }

    /// Distance transforms of a camera's silhouette at a frame, from the cache when it was
    /// made from the same mask bytes and keying, otherwise computed and (if the folder is
    /// writable) cached.
    pub fn distances(&self, camera: usize, frame: u32) -> Result<SilhouetteDistances, CaptureError> {
        let cache = self.distance_cache_path(camera, frame);
        let source =
            source_key(&[self.mask_source_path(camera, frame)], &format!("distance v1, {}", self.mask_recipe()))?;
        if is_current(&cache, &source) {
            // A cache is a copy of what the mask gives: one that cannot be read is made again.
            match read_distances(&cache) {
                Ok(d) => {
                    let cam = &self.cameras[camera];
                    if (d.width, d.height) == (cam.width as usize, cam.height as usize) {
                        return Ok(d);
                    }
                    tracing::warn!("{}: cached size differs from camera {}; recomputing", cache.display(), cam.name);
                }
                Err(e) => tracing::warn!("{e}; recomputing it from the mask"),
            }
        }
        let d = self.mask(camera, frame)?.distances();
        // The old key goes first, so that it never vouches for a half-replaced file.
        let _ = std::fs::remove_file(key_path(&cache));
        if let Err(e) = write_distances(&cache, &d).and_then(|()| store_key(&cache, &source)) {
            // Once per capture: a read-only capture fails every one of its views the same way.
            if !self.cache_warned.swap(true, std::sync::atomic::Ordering::Relaxed) {
                tracing::warn!("distance transforms not cached (each is computed again when needed): {e}");
            }
        }
        Ok(d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fuzz finding: a header claiming 8 x 536870920 pixels made the decoder allocate
    /// gigabytes before failing.
    #[test]
    fn a_header_claiming_a_huge_image_is_refused_before_decoding() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.exr");
        let d = SilhouetteDistances::new(&[true; 64], 8, 8);
        write_distances(&path, &d).unwrap();
        let mut bytes = std::fs::read(&path).unwrap();
        // dataWindow is a box2i (four i32): set its y max to 2^29.
        let at = bytes.windows(10).position(|w| w == b"dataWindow").unwrap() + b"dataWindow\0box2i\0".len() + 4;
        bytes[at + 12..at + 16].copy_from_slice(&(1i32 << 29).to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let err = read_distances(&path).err().expect("read a huge header").to_string();
        assert!(err.contains("d.exr") && err.contains("dataWindow"), "{err}");
    }

    #[test]
    fn exr_round_trip_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let mask: Vec<bool> = (0..35).map(|i| i % 7 > 2 && i / 7 > 1).collect();
        let d = SilhouetteDistances::new(&mask, 7, 5);
        let path = dir.path().join("a/b.exr");
        write_distances(&path, &d).unwrap();
        let back = read_distances(&path).unwrap();
        assert_eq!((back.width, back.height), (7, 5));
        assert_eq!(back.outside, d.outside);
        assert_eq!(back.inside, d.inside);
    }
}
