//! The binary PLY files of an export: the template the exporter writes (float positions,
//! optional float normals and byte colours, triangle faces as `list uchar int`) and the posed
//! meshes `animate` writes. The reader accepts exactly that layout and bounds every count by
//! the file's length, so a damaged file gives an error, never a huge allocation.

use std::io::{BufWriter, Write};
use std::path::Path;

use crate::error::RuntimeError;
use crate::limits::MAX_COORDINATE;

/// A triangle mesh with optional per-vertex normals and colours in `[0, 1]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    pub positions: Vec<[f32; 3]>,
    pub normals: Option<Vec<[f32; 3]>>,
    pub colors: Option<Vec<[f32; 3]>>,
    pub faces: Vec<[u32; 3]>,
}

const HEADER_LIMIT: usize = 4096;

pub fn read_ply(path: &Path) -> Result<Mesh, RuntimeError> {
    let error = |message: String| RuntimeError::file(path, message);
    let bytes = std::fs::read(path).map_err(|e| error(format!("cannot read: {e}")))?;
    let end_marker = b"end_header\n";
    let header_end = bytes[..bytes.len().min(HEADER_LIMIT)]
        .windows(end_marker.len())
        .position(|w| w == end_marker)
        .ok_or_else(|| error(format!("not a PLY file (no `end_header` line in the first {HEADER_LIMIT} bytes)")))?
        + end_marker.len();
    let header = std::str::from_utf8(&bytes[..header_end]).map_err(|_| error("the PLY header is not text".into()))?;
    let lines: Vec<&str> = header.lines().collect();
    if lines.first() != Some(&"ply") || lines.get(1) != Some(&"format binary_little_endian 1.0") {
        return Err(error(
            "expected a binary little-endian PLY file (`ply`, `format binary_little_endian 1.0`)".into(),
        ));
    }
    let (mut vertices, mut faces) = (None, None);
    let mut vertex_properties = Vec::new();
    let mut face_property = None;
    let mut current = "";
    for line in &lines[2..] {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["comment", ..] | ["end_header"] => {}
            ["element", name, count] => {
                let count: usize =
                    count.parse().map_err(|_| error(format!("element `{name}`: count `{count}` is not a number")))?;
                match *name {
                    "vertex" => vertices = Some(count),
                    "face" => faces = Some(count),
                    other => return Err(error(format!("unexpected element `{other}` (expected vertex and face)"))),
                }
                current = name;
            }
            ["property", "list", count, index, name] if current == "face" => {
                face_property = Some((count.to_string(), index.to_string(), name.to_string()))
            }
            ["property", kind, name] if current == "vertex" => {
                vertex_properties.push((kind.to_string(), name.to_string()))
            }
            _ => return Err(error(format!("unexpected header line `{line}`"))),
        }
    }
    let expected =
        |names: &[&str], kind: &str| names.iter().map(|n| (kind.to_string(), n.to_string())).collect::<Vec<_>>();
    let positions_layout = expected(&["x", "y", "z"], "float");
    let normals_layout = expected(&["nx", "ny", "nz"], "float");
    let colors_layout = expected(&["red", "green", "blue"], "uchar");
    let mut rest = vertex_properties.as_slice();
    if !rest.starts_with(&positions_layout) {
        return Err(error("vertex properties must start with `float x`, `float y`, `float z`".into()));
    }
    rest = &rest[3..];
    let has_normals = rest.starts_with(&normals_layout);
    if has_normals {
        rest = &rest[3..];
    }
    let has_colors = rest.starts_with(&colors_layout);
    if has_colors {
        rest = &rest[3..];
    }
    if !rest.is_empty() {
        return Err(error(format!(
            "unexpected vertex properties {rest:?} (x y z, then optional nx ny nz and red green blue)"
        )));
    }
    if face_property.as_ref().map(|(c, i, n)| (c.as_str(), i.as_str(), n.as_str()))
        != Some(("uchar", "int", "vertex_indices"))
    {
        return Err(error("faces must be `property list uchar int vertex_indices`".into()));
    }
    let (vertices, faces) = (
        vertices.ok_or_else(|| error("no vertex element".into()))?,
        faces.ok_or_else(|| error("no face element".into()))?,
    );
    let vertex_size = 12 + if has_normals { 12 } else { 0 } + if has_colors { 3 } else { 0 };
    let body = &bytes[header_end..];
    let needed = vertices.checked_mul(vertex_size).and_then(|v| faces.checked_mul(13).and_then(|f| v.checked_add(f)));
    if needed != Some(body.len()) {
        return Err(error(format!(
            "{vertices} vertices and {faces} triangles need {} bytes after the header, the file has {}",
            needed.map_or("more than addressable".to_string(), |n| n.to_string()),
            body.len()
        )));
    }
    let float = |at: usize| f32::from_le_bytes(body[at..at + 4].try_into().expect("4 bytes"));
    let vec3 = |at: usize| [float(at), float(at + 4), float(at + 8)];
    let mut mesh = Mesh {
        positions: Vec::with_capacity(vertices),
        normals: has_normals.then(|| Vec::with_capacity(vertices)),
        colors: has_colors.then(|| Vec::with_capacity(vertices)),
        faces: Vec::with_capacity(faces),
    };
    for v in 0..vertices {
        let at = v * vertex_size;
        let position = vec3(at);
        if !position.iter().all(|x| x.abs() <= MAX_COORDINATE) {
            return Err(error(format!(
                "vertex {v}: position {position:?} is not finite within {MAX_COORDINATE} m of the origin"
            )));
        }
        mesh.positions.push(position);
        if let Some(normals) = &mut mesh.normals {
            normals.push(vec3(at + 12));
        }
        if let Some(colors) = &mut mesh.colors {
            let c = at + if has_normals { 24 } else { 12 };
            colors.push([0, 1, 2].map(|k| body[c + k] as f32 / 255.0));
        }
    }
    let faces_start = vertices * vertex_size;
    for f in 0..faces {
        let at = faces_start + 13 * f;
        if body[at] != 3 {
            return Err(error(format!("face {f} has {} corners (triangles only)", body[at])));
        }
        let mut face = [0u32; 3];
        for (k, corner) in face.iter_mut().enumerate() {
            let index = i32::from_le_bytes(body[at + 1 + 4 * k..at + 5 + 4 * k].try_into().expect("4 bytes"));
            if index < 0 || index as usize >= vertices {
                return Err(error(format!("face {f} refers to vertex {index}, but there are {vertices} vertices")));
            }
            *corner = index as u32;
        }
        mesh.faces.push(face);
    }
    Ok(mesh)
}

/// Writes positions and faces (no normals or colours) as binary little-endian PLY; refuses
/// non-finite positions, which no reader could use (the caller names what produced them).
pub fn write_ply(path: &Path, positions: &[[f32; 3]], faces: &[[u32; 3]]) -> Result<(), RuntimeError> {
    if let Some(v) = positions.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(RuntimeError::file(
            path,
            format!("not written: vertex {v} is {:?}, not a finite position", positions[v]),
        ));
    }
    let write = || -> std::io::Result<()> {
        let mut w = BufWriter::new(std::fs::File::create(path)?);
        writeln!(w, "ply\nformat binary_little_endian 1.0\nelement vertex {}", positions.len())?;
        writeln!(w, "property float x\nproperty float y\nproperty float z")?;
        writeln!(w, "element face {}\nproperty list uchar int vertex_indices\nend_header", faces.len())?;
        for p in positions {
            for v in p {
                w.write_all(&v.to_le_bytes())?;
            }
        }
        for f in faces {
            w.write_all(&[3])?;
            for &i in f {
                w.write_all(&(i as i32).to_le_bytes())?;
            }
        }
        w.flush()
    };
    write().map_err(|e| RuntimeError::file(path, format!("cannot write: {e}")))
}
