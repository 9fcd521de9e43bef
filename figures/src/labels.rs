//! Text on figures: captions above panels, grids of panels, and the font for both (DejaVu
//! Sans, embedded so that figures look the same on every machine; licence in
//! `figures/assets/DejaVuSans-LICENSE.txt`).

use image::{Rgb, RgbImage};
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
pub const FONT_FAMILY: &str = "sans-serif";
const CAPTION_HEIGHT: u32 = 20;

/// Registers the embedded font with plotters (once per process).
pub fn ensure_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if register_font(FONT_FAMILY, FontStyle::Normal, FONT).is_err() {
            tracing::warn!("the embedded font could not be registered; figures will have no text");
        }
    });
}

/// `image` with a white strip above it holding `text`.
pub fn caption(image: &RgbImage, text: &str) -> RgbImage {
    ensure_font();
    let (w, h) = image.dimensions();
    let mut out = RgbImage::from_pixel(w, h + CAPTION_HEIGHT, Rgb([255, 255, 255]));
    image::imageops::overlay(&mut out, image, 0, CAPTION_HEIGHT as i64);
    let (width, height) = out.dimensions();
    let mut raw = out.into_raw();
    {
        let area = BitMapBackend::with_buffer(&mut raw, (width, height)).into_drawing_area();
        let style = TextStyle::from((FONT_FAMILY, 14).into_font()).color(&BLACK);
        // Drawing text cannot fail on an in-memory bitmap except for a missing font, which
        // `ensure_font` has already reported.
        let _ = area.draw_text(text, &style, (4, 3));
        let _ = area.present();
    }
    RgbImage::from_raw(width, height, raw).expect("same size")
}

/// Panels in rows of `columns`, each cell as large as the largest panel.
pub fn grid(panels: &[RgbImage], columns: usize) -> RgbImage {
    let columns = columns.max(1);
    let cell_w = panels.iter().map(|p| p.width()).max().unwrap_or(1);
    let cell_h = panels.iter().map(|p| p.height()).max().unwrap_or(1);
    let rows = panels.len().div_ceil(columns).max(1);
    let mut sheet = RgbImage::from_pixel(
        cell_w * columns.min(panels.len().max(1)) as u32,
        cell_h * rows as u32,
        Rgb([255, 255, 255]),
    );
    for (i, panel) in panels.iter().enumerate() {
        let (x, y) = ((i % columns) as u32 * cell_w, (i / columns) as u32 * cell_h);
        image::imageops::overlay(&mut sheet, panel, x as i64, y as i64);
    }
    sheet
}
