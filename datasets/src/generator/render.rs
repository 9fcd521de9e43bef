//! Rendering a posed character for synthetic captures: Lambert shading with one directional
//! light and ambient over the key colour, plus the foreground mask and the parsing map.

use glam::{Vec2, Vec3};
use image::{GrayImage, Luma, Rgb, RgbImage};
use vinecs::Camera;
use vinecs::rasterizer::{rasterize, triangle_at};

use crate::gltf_character::Character;

/// Parsing label ids written by the generator, in `subject.json`'s `parsing_labels` order.
pub const PARSING_LABELS: [&str; 3] = ["background", "skin", "clothing"];
const SKIN: u8 = 1;
const CLOTHING: u8 = 2;

/// Material names that mark skin, when a character's materials separate skin from clothes.
const SKIN_MATERIAL_WORDS: [&str; 5] = ["skin", "face", "head", "hand", "body_skin"];

pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

pub fn linear_to_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.0031308 { c * 12.92 } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 }
}

/// Kovac et al. (2003) RGB skin-colour rule, for characters whose single material paints
/// skin and clothes into one texture.
fn looks_like_skin(srgb: Vec3) -> bool {
    let [r, g, b] = (srgb * 255.0).to_array();
    let (max, min) = (r.max(g).max(b), r.min(g).min(b));
    r > 95.0 && g > 40.0 && b > 20.0 && max - min > 15.0 && (r - g).abs() > 15.0 && r > g && r > b
}

/// Surface colour and parsing labels of a character.
pub struct Appearance<'a> {
    character: &'a Character,
    /// Label per material, or `None` to classify texels by colour.
    material_labels: Option<Vec<u8>>,
}

impl<'a> Appearance<'a> {
    pub fn new(character: &'a Character) -> Appearance<'a> {
        let labels: Vec<u8> = character
            .materials
            .iter()
            .map(|m| {
                let name = m.name.to_lowercase();
                if SKIN_MATERIAL_WORDS.iter().any(|w| name.contains(w)) { SKIN } else { CLOTHING }
            })
            .collect();
        let used: std::collections::BTreeSet<u32> = character.face_materials.iter().copied().collect();
        let separates_skin =
            used.iter().any(|&m| labels[m as usize] == SKIN) && used.iter().any(|&m| labels[m as usize] == CLOTHING);
        Appearance { character, material_labels: separates_skin.then_some(labels) }
    }

    /// sRGB albedo at barycentrics `b` (weights of the face's three corners).
    pub fn albedo(&self, face: usize, b: [f32; 3]) -> Vec3 {
        let c = self.character;
        let material = &c.materials[c.face_materials[face] as usize];
        let corners = c.mesh.faces[face];
        let factor =
            Vec3::new(material.base_color[0], material.base_color[1], material.base_color[2]).map(linear_to_srgb);
        let interpolate2 = |values: &[Vec2]| corners.iter().zip(b).map(|(&i, w)| values[i as usize] * w).sum::<Vec2>();
        let interpolate3 = |values: &[Vec3]| corners.iter().zip(b).map(|(&i, w)| values[i as usize] * w).sum::<Vec3>();
        let base = match (&material.texture, &c.uvs, &c.mesh.colors) {
            (Some(texture), Some(uvs), _) => sample_texture(texture, interpolate2(uvs)),
            (_, _, Some(colors)) => interpolate3(colors),
            _ => Vec3::ONE,
        };
        base * factor
    }

    pub fn label(&self, face: usize, albedo: Vec3) -> u8 {
        match &self.material_labels {
            Some(labels) => labels[self.character.face_materials[face] as usize],
            None if looks_like_skin(albedo) => SKIN,
            None => CLOTHING,
        }
    }

    /// sRGB albedo at each vertex (the first face that uses it decides the material).
    pub fn vertex_albedo(&self) -> Vec<Vec3> {
        let c = self.character;
        let mut colors = vec![Vec3::ONE; c.mesh.vertex_count()];
        let mut done = vec![false; colors.len()];
        for (f, face) in c.mesh.faces.iter().enumerate() {
            for (k, &v) in face.iter().enumerate() {
                if !done[v as usize] {
                    let mut b = [0.0; 3];
                    b[k] = 1.0;
                    colors[v as usize] = self.albedo(f, b);
                    done[v as usize] = true;
                }
            }
        }
        colors
    }
}

/// Bilinear sRGB lookup with wrap-around, glTF's default sampler.
fn sample_texture(texture: &image::RgbaImage, uv: Vec2) -> Vec3 {
    let (w, h) = (texture.width() as i64, texture.height() as i64);
    let x = uv.x * w as f32 - 0.5;
    let y = uv.y * h as f32 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let texel = |dx: i64, dy: i64| {
        let p = texture.get_pixel((x0 as i64 + dx).rem_euclid(w) as u32, (y0 as i64 + dy).rem_euclid(h) as u32);
        Vec3::new(p.0[0] as f32, p.0[1] as f32, p.0[2] as f32) / 255.0
    };
    (texel(0, 0) * (1.0 - fx) + texel(1, 0) * fx) * (1.0 - fy) + (texel(0, 1) * (1.0 - fx) + texel(1, 1) * fx) * fy
}

/// Light and background of a synthetic capture.
#[derive(Clone, Copy, Debug)]
pub struct Lighting {
    /// Unit direction towards the light.
    pub to_light: Vec3,
    pub ambient: f32,
    pub background: [u8; 3],
}

pub struct RenderedView {
    pub rgb: RgbImage,
    pub mask: GrayImage,
    pub parsing: GrayImage,
}

/// Renders posed vertices (same topology as the character) into one camera.
pub fn render_view(
    appearance: &Appearance,
    posed: &[Vec3],
    normals: &[Vec3],
    camera: &Camera,
    lighting: &Lighting,
    depth_range: (f32, f32),
) -> RenderedView {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let clip: Vec<[f32; 4]> = posed.iter().map(|&p| camera.clip(p, depth_range.0, depth_range.1)).collect();
    let faces = &appearance.character.mesh.faces;
    let raster = rasterize(&clip, faces, w, h);
    let mut rgb = RgbImage::from_pixel(camera.width, camera.height, Rgb(lighting.background));
    let mut mask = GrayImage::new(camera.width, camera.height);
    let mut parsing = GrayImage::new(camera.width, camera.height);
    let eye = camera.centre();
    for (k, pixel) in raster.iter().enumerate() {
        let Some(face) = triangle_at(pixel) else {
            continue;
        };
        let face = face as usize;
        let b = [pixel[0], pixel[1], 1.0 - pixel[0] - pixel[1]];
        let corners = faces[face];
        let point: Vec3 = corners.iter().zip(b).map(|(&i, w)| posed[i as usize] * w).sum();
        let mut normal: Vec3 =
            corners.iter().zip(b).map(|(&i, w)| normals[i as usize] * w).sum::<Vec3>().normalize_or_zero();
        // Both facings are drawn; shade the side that faces the camera.
        if normal.dot(eye - point) < 0.0 {
            normal = -normal;
        }
        let albedo = appearance.albedo(face, b);
        let shade = lighting.ambient + (1.0 - lighting.ambient) * normal.dot(lighting.to_light).max(0.0);
        let color = albedo.map(srgb_to_linear) * shade;
        let (x, y) = ((k % w) as u32, (k / w) as u32);
        rgb.put_pixel(x, y, Rgb(color.to_array().map(|c| (linear_to_srgb(c) * 255.0).round() as u8)));
        mask.put_pixel(x, y, Luma([255]));
        parsing.put_pixel(x, y, Luma([appearance.label(face, albedo)]));
    }
    RenderedView { rgb, mask, parsing }
}
