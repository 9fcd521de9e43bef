//! Textured Wavefront OBJ meshes with their MTL materials (`Kd`, `map_Kd`), as Skeletool
//! characters ship them. Corners that pair one position with different texture coordinates
//! become separate vertices (so that every vertex has one uv); each remembers the OBJ
//! position it came from, which is what skin files number.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};

use super::SkeletoolError;
use crate::gltf_character::Material;

#[derive(Clone, Debug)]
pub struct TexturedObj {
    /// The `v` positions as written, in file order.
    pub obj_positions: Vec<Vec3>,
    /// Index into `obj_positions` of every (split) vertex.
    pub vertex_source: Vec<usize>,
    /// Texture coordinate of every vertex, with v pointing down the image (glTF's convention).
    pub uvs: Option<Vec<Vec2>>,
    /// Triangles over the split vertices (polygons are fanned).
    pub faces: Vec<[u32; 3]>,
    pub face_materials: Vec<u32>,
    /// The MTL materials in order of first use, then a white default one.
    pub materials: Vec<Material>,
}

impl TexturedObj {
    pub fn read(file: &Path) -> Result<TexturedObj, SkeletoolError> {
        let text = std::fs::read_to_string(file).map_err(|e| SkeletoolError::io(file, e))?;
        let dir = file.parent().unwrap_or(Path::new("."));
        let mut obj_positions = Vec::new();
        let mut texcoords: Vec<Vec2> = Vec::new();
        let mut corner_index = std::collections::HashMap::new();
        let mut vertex_source = Vec::new();
        let mut vertex_uv: Vec<Option<usize>> = Vec::new();
        let mut faces = Vec::new();
        let mut face_materials = Vec::new();
        let mut library: Vec<Material> = Vec::new();
        let mut materials: Vec<Material> = Vec::new();
        let mut current: Option<u32> = None;
        for (number, line) in text.lines().enumerate() {
            let number = number + 1;
            let line = line.split('#').next().unwrap_or("").trim();
            let mut tokens = line.split_whitespace();
            let Some(key) = tokens.next() else { continue };
            let rest: Vec<&str> = tokens.collect();
            let numbers = |count: usize, what: &str| -> Result<Vec<f32>, SkeletoolError> {
                if rest.len() < count {
                    return Err(SkeletoolError::syntax(file, number, what, format!("`{line}`")));
                }
                rest[..count]
                    .iter()
                    .map(|t| {
                        t.parse::<f32>()
                            .ok()
                            .filter(|x| x.is_finite())
                            .ok_or_else(|| SkeletoolError::syntax(file, number, what, format!("`{t}`")))
                    })
                    .collect()
            };
            match key {
                "v" => {
                    let p = numbers(3, "`v x y z`")?;
                    obj_positions.push(Vec3::new(p[0], p[1], p[2]));
                }
                "vt" => {
                    let t = numbers(2, "`vt u v`")?;
                    texcoords.push(Vec2::new(t[0], 1.0 - t[1]));
                }
                "mtllib" => {
                    let name = rest.join(" ");
                    library.extend(read_mtl(&dir.join(&name))?);
                }
                "usemtl" => {
                    let name = rest.join(" ");
                    let index = match materials.iter().position(|m| m.name == name) {
                        Some(i) => i,
                        None => {
                            let m = library.iter().find(|m| m.name == name).cloned().ok_or_else(|| {
                                SkeletoolError::syntax(file, number, "a material of the mtllib", format!("`{name}`"))
                            })?;
                            materials.push(m);
                            materials.len() - 1
                        }
                    };
                    current = Some(index as u32);
                }
                "f" => {
                    if rest.len() < 3 {
                        return Err(SkeletoolError::syntax(
                            file,
                            number,
                            "a face with at least 3 corners",
                            format!("`{line}`"),
                        ));
                    }
                    let mut corners = Vec::with_capacity(rest.len());
                    for token in &rest {
                        let mut parts = token.split('/');
                        let resolve =
                            |part: Option<&str>, count: usize, what: &str| -> Result<Option<usize>, SkeletoolError> {
                                let Some(part) = part.filter(|p| !p.is_empty()) else { return Ok(None) };
                                let bad = || SkeletoolError::syntax(file, number, what, format!("`{token}`"));
                                let i: i64 = part.parse().map_err(|_| bad())?;
                                let i = if i < 0 { count as i64 + i } else { i - 1 };
                                if i < 0 || i as usize >= count {
                                    return Err(bad());
                                }
                                Ok(Some(i as usize))
                            };
                        let v = resolve(parts.next(), obj_positions.len(), "a position index of an earlier `v`")?
                            .ok_or_else(|| {
                                SkeletoolError::syntax(file, number, "a position index", format!("`{token}`"))
                            })?;
                        let t = resolve(parts.next(), texcoords.len(), "a texture index of an earlier `vt`")?;
                        let key = (v, t);
                        let index = *corner_index.entry(key).or_insert_with(|| {
                            vertex_source.push(v);
                            vertex_uv.push(t);
                            vertex_source.len() - 1
                        });
                        corners.push(index as u32);
                    }
                    for k in 1..corners.len() - 1 {
                        faces.push([corners[0], corners[k], corners[k + 1]]);
                        face_materials.push(current.unwrap_or(u32::MAX));
                    }
                }
                _ => {}
            }
        }
        if faces.is_empty() {
            return Err(SkeletoolError::file(file, "expected at least one face"));
        }
        // Faces before any `usemtl` use the default material, listed last.
        let default = materials.len() as u32;
        face_materials.iter_mut().filter(|m| **m == u32::MAX).for_each(|m| *m = default);
        materials.push(Material { name: "default".into(), base_color: [1.0; 4], texture: None });
        let uvs =
            vertex_uv.iter().all(Option::is_some).then(|| vertex_uv.iter().map(|t| texcoords[t.unwrap()]).collect());
        Ok(TexturedObj { obj_positions, vertex_source, uvs, faces, face_materials, materials })
    }
}

/// The materials of an MTL file; textures are read relative to it.
fn read_mtl(file: &Path) -> Result<Vec<Material>, SkeletoolError> {
    let text = std::fs::read_to_string(file).map_err(|e| SkeletoolError::io(file, e))?;
    let dir = file.parent().unwrap_or(Path::new("."));
    let mut materials: Vec<Material> = Vec::new();
    for (number, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        let mut tokens = line.split_whitespace();
        let Some(key) = tokens.next() else { continue };
        let rest: Vec<&str> = tokens.collect();
        match key {
            "newmtl" => materials.push(Material { name: rest.join(" "), base_color: [1.0; 4], texture: None }),
            "Kd" | "map_Kd" if materials.is_empty() => {
                return Err(SkeletoolError::syntax(file, number + 1, "`newmtl` before", format!("`{line}`")));
            }
            "Kd" => {
                let c: Vec<f32> = rest.iter().take(3).filter_map(|t| t.parse().ok()).collect();
                if c.len() != 3 {
                    return Err(SkeletoolError::syntax(file, number + 1, "`Kd r g b`", format!("`{line}`")));
                }
                // MTL colours are sRGB-like display values; the renderer's factor is linear.
                let linear = c.iter().map(|&x| crate::generator::render::srgb_to_linear(x)).collect::<Vec<_>>();
                let material = materials.last_mut().unwrap();
                if material.texture.is_none() {
                    material.base_color = [linear[0], linear[1], linear[2], 1.0];
                }
            }
            "map_Kd" => {
                // The path is the last token (options such as `-s` come before it).
                let name =
                    rest.last().ok_or_else(|| SkeletoolError::syntax(file, number + 1, "a texture path", "nothing"))?;
                let path: PathBuf = dir.join(name);
                let image = image::open(&path)
                    .map_err(|e| SkeletoolError::file(&path, format!("cannot read texture: {e}")))?
                    .to_rgba8();
                // With a texture, `Kd` is the colour of untextured viewers only.
                let material = materials.last_mut().unwrap();
                material.texture = Some(image);
                material.base_color = [1.0; 4];
            }
            _ => {}
        }
    }
    Ok(materials)
}
