//! OBJ and PLY reading and writing with vertex colours and normals.
//!
//! Readers accept what the capture format allows (triangles, `v x y z [r g b]`, PLY ascii or
//! binary) and name the file and line of anything else.

use std::fs::File;
use std::io::{self, BufRead, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::mesh::TriMesh;

#[derive(Debug, thiserror::Error)]
pub enum MeshIoError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: io::Error },
    #[error("{path}:{line}: {message}")]
    Parse { path: PathBuf, line: usize, message: String },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    #[error("{path}: unsupported mesh extension (expected .obj or .ply)")]
    Extension { path: PathBuf },
}

/// Longest text line read from a mesh file: far beyond any real OBJ or PLY line, and a bound
/// on what a file without line breaks (a binary blob, a truncated download) makes us hold.
pub const MAX_LINE_BYTES: u64 = 1 << 16;

/// Reads one line of at most [`MAX_LINE_BYTES`] into `line` (cleared first); `Ok(false)` at
/// the end of the file.
fn read_bounded_line(
    reader: &mut impl BufRead,
    line: &mut String,
    path: &Path,
    number: usize,
) -> Result<bool, MeshIoError> {
    line.clear();
    let n = reader.by_ref().take(MAX_LINE_BYTES).read_line(line).map_err(|e| match e.kind() {
        io::ErrorKind::InvalidData => MeshIoError::Parse {
            path: path.to_path_buf(),
            line: number,
            message: "not text (invalid UTF-8); expected a text line".into(),
        },
        _ => MeshIoError::Io { path: path.to_path_buf(), source: e },
    })?;
    if n as u64 == MAX_LINE_BYTES && !line.ends_with('\n') {
        return Err(MeshIoError::Parse {
            path: path.to_path_buf(),
            line: number,
            message: format!("line longer than {MAX_LINE_BYTES} bytes; not a mesh file of this format"),
        });
    }
    Ok(n > 0)
}

/// Writers refuse a mesh with a non-finite position or normal: no reader can use it, and
/// the caller, which knows what produced it, names the cause.
fn check_finite(path: &Path, mesh: &TriMesh) -> Result<(), MeshIoError> {
    let normals = mesh.normals.iter().flatten();
    match mesh.positions.iter().chain(normals).position(|p| !p.is_finite()) {
        None => Ok(()),
        Some(i) => Err(MeshIoError::Invalid {
            path: path.to_path_buf(),
            message: match i < mesh.positions.len() {
                true => format!("not written: vertex {i} is at {}, not a finite position", mesh.positions[i]),
                false => format!("not written: normal {} is not finite", i - mesh.positions.len()),
            },
        }),
    }
}

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> MeshIoError + '_ {
    move |source| MeshIoError::Io { path: path.to_path_buf(), source }
}

/// Reads an `.obj` or `.ply` file and validates it.
pub fn read_mesh(path: &Path) -> Result<TriMesh, MeshIoError> {
    let mesh = match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("obj") => read_obj(path)?,
        Some("ply") => read_ply(path)?,
        _ => {
            return Err(MeshIoError::Extension { path: path.to_path_buf() });
        }
    };
    mesh.validate().map_err(|e| MeshIoError::Invalid { path: path.to_path_buf(), message: e.to_string() })?;
    Ok(mesh)
}

/// Writes an `.obj` or `.ply` file, chosen by extension.
pub fn write_mesh(path: &Path, mesh: &TriMesh) -> Result<(), MeshIoError> {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("obj") => write_obj(path, mesh),
        Some("ply") => write_ply(path, mesh),
        _ => Err(MeshIoError::Extension { path: path.to_path_buf() }),
    }
}

/// A vertex colour in [0, 1], with a little slack for writers that round 1.0 upwards: colours
/// of 0-255 in a float field are an error, not clamped to white.
fn unit_colour(colour: Vec3) -> Result<Vec3, String> {
    match colour.to_array().iter().all(|c| (-1e-3..=1.0 + 1e-3).contains(c)) {
        true => Ok(colour),
        false => Err(format!(
            "vertex colour ({}, {}, {}) outside [0, 1]; expected sRGB in [0, 1] (colours of 0-255 are to be divided by 255)",
            colour.x, colour.y, colour.z
        )),
    }
}

pub fn read_obj(path: &Path) -> Result<TriMesh, MeshIoError> {
    let mut reader = BufReader::new(File::open(path).map_err(io_err(path))?);
    let mut positions = Vec::new();
    let mut colors: Vec<Vec3> = Vec::new();
    let mut normals_in: Vec<Vec3> = Vec::new();
    let mut faces = Vec::new();
    // Normals are kept only when every face corner pairs vertex i with normal i.
    let mut normals_aligned = true;
    let mut line = String::new();
    // One-based number of the line just read.
    let mut number = 0;
    while read_bounded_line(&mut reader, &mut line, path, number + 1)? {
        number += 1;
        let parse = |message: String| MeshIoError::Parse { path: path.to_path_buf(), line: number, message };
        let mut tokens = line.split_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        let rest: Vec<&str> = tokens.collect();
        let floats = |rest: &[&str]| -> Result<Vec<f32>, MeshIoError> {
            rest.iter().map(|t| t.parse::<f32>().map_err(|_| parse(format!("'{t}' is not a number")))).collect()
        };
        match keyword {
            "v" => {
                let values = floats(&rest)?;
                match values.len() {
                    3 | 4 => {}
                    6 => colors.push(unit_colour(Vec3::new(values[3], values[4], values[5])).map_err(parse)?),
                    n => {
                        return Err(parse(format!("vertex has {n} numbers, expected 'v x y z' or 'v x y z r g b'")));
                    }
                }
                if values.len() != 6 && !colors.is_empty() {
                    return Err(parse("vertex without colour in a file whose other vertices have colours".into()));
                }
                positions.push(Vec3::new(values[0], values[1], values[2]));
            }
            "vn" => {
                let values = floats(&rest)?;
                if values.len() != 3 {
                    return Err(parse(format!("normal has {} numbers, expected 3", values.len())));
                }
                normals_in.push(Vec3::new(values[0], values[1], values[2]));
            }
            "f" => {
                if rest.len() != 3 {
                    return Err(parse(format!("face has {} corners; only triangles are accepted", rest.len())));
                }
                let mut face = [0u32; 3];
                for (corner, token) in rest.iter().enumerate() {
                    let mut parts = token.split('/');
                    let v = resolve_obj_index(parts.next().unwrap_or(""), positions.len())
                        .ok_or_else(|| parse(format!("bad vertex index '{token}'")))?;
                    let vn = parts.nth(1).filter(|s| !s.is_empty());
                    match vn.map(|s| resolve_obj_index(s, normals_in.len())) {
                        Some(Some(n)) if n == v => {}
                        Some(None) => return Err(parse(format!("bad normal index '{token}'"))),
                        _ => normals_aligned = false,
                    }
                    face[corner] = v;
                }
                faces.push(face);
            }
            _ => {} // vt, o, g, s, usemtl, mtllib, comments: not part of the geometry we use
        }
    }
    let count = positions.len();
    let colors = (!colors.is_empty()).then_some(colors);
    let normals = (normals_aligned && normals_in.len() == count && count > 0).then_some(normals_in);
    Ok(TriMesh { positions, faces, colors, normals })
}

/// OBJ indices are 1-based; negative ones count back from the last vertex read.
fn resolve_obj_index(token: &str, count: usize) -> Option<u32> {
    let i: i64 = token.parse().ok()?;
    let zero_based = if i > 0 { i - 1 } else { count as i64 + i };
    (0..count as i64).contains(&zero_based).then_some(zero_based as u32)
}

pub fn write_obj(path: &Path, mesh: &TriMesh) -> Result<(), MeshIoError> {
    check_finite(path, mesh)?;
    let mut w = BufWriter::new(File::create(path).map_err(io_err(path))?);
    let result = (|| -> io::Result<()> {
        writeln!(w, "# {} vertices, {} triangles", mesh.positions.len(), mesh.faces.len())?;
        for (i, p) in mesh.positions.iter().enumerate() {
            match &mesh.colors {
                Some(c) => writeln!(w, "v {} {} {} {} {} {}", p.x, p.y, p.z, c[i].x, c[i].y, c[i].z)?,
                None => writeln!(w, "v {} {} {}", p.x, p.y, p.z)?,
            }
        }
        if let Some(normals) = &mesh.normals {
            for n in normals {
                writeln!(w, "vn {} {} {}", n.x, n.y, n.z)?;
            }
        }
        for f in &mesh.faces {
            let [a, b, c] = f.map(|i| i + 1);
            match mesh.normals {
                Some(_) => writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?,
                None => writeln!(w, "f {a} {b} {c}")?,
            }
        }
        w.flush()
    })();
    result.map_err(io_err(path))
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum PlyFormat {
    Ascii,
    BinaryLittle,
    BinaryBig,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum PlyType {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl PlyType {
    fn parse(name: &str) -> Option<PlyType> {
        Some(match name {
            "char" | "int8" => PlyType::I8,
            "uchar" | "uint8" => PlyType::U8,
            "short" | "int16" => PlyType::I16,
            "ushort" | "uint16" => PlyType::U16,
            "int" | "int32" => PlyType::I32,
            "uint" | "uint32" => PlyType::U32,
            "float" | "float32" => PlyType::F32,
            "double" | "float64" => PlyType::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            PlyType::I8 | PlyType::U8 => 1,
            PlyType::I16 | PlyType::U16 => 2,
            PlyType::I32 | PlyType::U32 | PlyType::F32 => 4,
            PlyType::F64 => 8,
        }
    }

    fn decode(self, bytes: &[u8], big: bool) -> f64 {
        macro_rules! num {
            ($t:ty) => {{
                let arr = bytes.try_into().unwrap();
                (if big { <$t>::from_be_bytes(arr) } else { <$t>::from_le_bytes(arr) }) as f64
            }};
        }
        match self {
            PlyType::I8 => bytes[0] as i8 as f64,
            PlyType::U8 => bytes[0] as f64,
            PlyType::I16 => num!(i16),
            PlyType::U16 => num!(u16),
            PlyType::I32 => num!(i32),
            PlyType::U32 => num!(u32),
            PlyType::F32 => num!(f32),
            PlyType::F64 => num!(f64),
        }
    }
}

#[derive(Debug)]
enum PlyProperty {
    Scalar { name: String, ty: PlyType },
    List { name: String, count: PlyType, item: PlyType },
}

struct PlyElement {
    name: String,
    count: usize,
    properties: Vec<PlyProperty>,
}

pub fn read_ply(path: &Path) -> Result<TriMesh, MeshIoError> {
    let mut reader = BufReader::new(File::open(path).map_err(io_err(path))?);
    let mut line_number = 0;
    let mut header_line = |reader: &mut BufReader<File>| -> Result<String, MeshIoError> {
        let mut line = String::new();
        line_number += 1;
        if !read_bounded_line(reader, &mut line, path, line_number)? {
            return Err(MeshIoError::Parse {
                path: path.to_path_buf(),
                line: line_number,
                message: "file ends inside the header".into(),
            });
        }
        Ok(line.trim_end().to_string())
    };
    let parse = |line: usize, message: String| MeshIoError::Parse { path: path.to_path_buf(), line, message };
    if header_line(&mut reader)? != "ply" {
        return Err(parse(1, "not a PLY file (first line must be 'ply')".into()));
    }
    let mut format = None;
    let mut elements: Vec<PlyElement> = Vec::new();
    let mut line_no = 1;
    loop {
        let line = header_line(&mut reader)?;
        line_no += 1;
        let tokens: Vec<&str> = line.split_whitespace().collect();
        match tokens.as_slice() {
            ["end_header"] => break,
            ["format", f, _version] => {
                format = Some(match *f {
                    "ascii" => PlyFormat::Ascii,
                    "binary_little_endian" => PlyFormat::BinaryLittle,
                    "binary_big_endian" => PlyFormat::BinaryBig,
                    other => return Err(parse(line_no, format!("unknown format '{other}'"))),
                })
            }
            ["comment", ..] | ["obj_info", ..] | [] => {}
            ["element", name, count] => {
                let count = count.parse().map_err(|_| parse(line_no, format!("bad element count '{count}'")))?;
                elements.push(PlyElement { name: name.to_string(), count, properties: Vec::new() });
            }
            ["property", "list", count, item, name] => {
                let (Some(count), Some(item)) = (PlyType::parse(count), PlyType::parse(item)) else {
                    return Err(parse(line_no, format!("unknown list types in '{line}'")));
                };
                let element =
                    elements.last_mut().ok_or_else(|| parse(line_no, "property before any element".into()))?;
                element.properties.push(PlyProperty::List { name: name.to_string(), count, item });
            }
            ["property", ty, name] => {
                let ty = PlyType::parse(ty).ok_or_else(|| parse(line_no, format!("unknown property type '{ty}'")))?;
                let element =
                    elements.last_mut().ok_or_else(|| parse(line_no, "property before any element".into()))?;
                element.properties.push(PlyProperty::Scalar { name: name.to_string(), ty });
            }
            _ => return Err(parse(line_no, format!("unexpected header line '{line}'"))),
        }
    }
    let format = format.ok_or_else(|| parse(line_no, "header has no 'format' line".into()))?;
    let mut body = Vec::new();
    reader.read_to_end(&mut body).map_err(io_err(path))?;
    let mut source = PlySource::new(&body, format, line_no);

    let mut mesh = TriMesh::default();
    let mut colors = Vec::new();
    let mut normals = Vec::new();
    for element in &elements {
        for _ in 0..element.count {
            let mut values: Vec<(&str, Vec<f64>)> = Vec::with_capacity(element.properties.len());
            for property in &element.properties {
                match property {
                    PlyProperty::Scalar { name, ty } => {
                        values.push((name, vec![source.next(*ty).map_err(|m| parse(source.line, m))?]))
                    }
                    PlyProperty::List { name, count, item } => {
                        let n = source.next(*count).map_err(|m| parse(source.line, m))? as usize;
                        let items = (0..n)
                            .map(|_| source.next(*item))
                            .collect::<Result<Vec<_>, _>>()
                            .map_err(|m| parse(source.line, m))?;
                        values.push((name, items));
                    }
                }
            }
            source.end_record();
            let get = |key: &str| values.iter().find(|(n, _)| *n == key).map(|(_, v)| v[0]);
            match element.name.as_str() {
                "vertex" => {
                    let (Some(x), Some(y), Some(z)) = (get("x"), get("y"), get("z")) else {
                        return Err(parse(line_no, "vertex element lacks x, y or z".into()));
                    };
                    mesh.positions.push(Vec3::new(x as f32, y as f32, z as f32));
                    if let (Some(nx), Some(ny), Some(nz)) = (get("nx"), get("ny"), get("nz")) {
                        normals.push(Vec3::new(nx as f32, ny as f32, nz as f32));
                    }
                    if let (Some(r), Some(g), Some(b)) = (get("red"), get("green"), get("blue")) {
                        let is_byte = element
                            .properties
                            .iter()
                            .any(|p| matches!(p, PlyProperty::Scalar { name, ty: PlyType::U8 } if name == "red"));
                        let scale = if is_byte { 1.0 / 255.0 } else { 1.0 };
                        let colour = Vec3::new((r * scale) as f32, (g * scale) as f32, (b * scale) as f32);
                        colors.push(unit_colour(colour).map_err(|m| parse(line_no, m))?);
                    }
                }
                "face" => {
                    let Some((_, indices)) =
                        values.iter().find(|(n, _)| *n == "vertex_indices" || *n == "vertex_index")
                    else {
                        return Err(parse(line_no, "face element lacks vertex_indices".into()));
                    };
                    if indices.len() != 3 {
                        return Err(parse(
                            source.line,
                            format!(
                                "face {} has {} corners; only triangles are accepted",
                                mesh.faces.len(),
                                indices.len()
                            ),
                        ));
                    }
                    let mut face = [0u32; 3];
                    for (slot, &index) in face.iter_mut().zip(indices) {
                        // Casting would turn -1 into 0 and 1e12 into u32::MAX without a word.
                        if !(index >= 0.0 && index.fract() == 0.0 && index < u32::MAX as f64) {
                            return Err(parse(
                                source.line,
                                format!(
                                    "face {} has vertex index {index}; expected a whole number from 0",
                                    mesh.faces.len()
                                ),
                            ));
                        }
                        *slot = index as u32;
                    }
                    mesh.faces.push(face);
                }
                _ => {}
            }
        }
    }
    // What the header declares is the whole file: anything after it is damage (a file
    // written twice into one, a download with garbage appended), not part of the mesh.
    let rest = source.unread();
    if rest.iter().any(|b| format != PlyFormat::Ascii || !b.is_ascii_whitespace()) {
        return Err(MeshIoError::Invalid {
            path: path.to_path_buf(),
            message: format!(
                "{} bytes after the last element the header declares (a damaged or concatenated file)",
                rest.len()
            ),
        });
    }
    let count = mesh.positions.len();
    mesh.colors = (colors.len() == count && count > 0).then_some(colors);
    mesh.normals = (normals.len() == count && count > 0).then_some(normals);
    Ok(mesh)
}

/// Reads PLY values one at a time from an ascii or binary body.
struct PlySource<'a> {
    body: &'a [u8],
    offset: usize,
    format: PlyFormat,
    /// Current line (ascii) for error messages; the header's last line for binary.
    line: usize,
    tokens: std::vec::IntoIter<&'a str>,
}

impl<'a> PlySource<'a> {
    fn new(body: &'a [u8], format: PlyFormat, header_lines: usize) -> Self {
        PlySource { body, offset: 0, format, line: header_lines, tokens: Vec::new().into_iter() }
    }

    fn next(&mut self, ty: PlyType) -> Result<f64, String> {
        match self.format {
            PlyFormat::Ascii => {
                if self.tokens.len() == 0 {
                    self.load_line()?;
                }
                let token = self.tokens.next().ok_or("record ends early")?;
                token.parse::<f64>().map_err(|_| format!("'{token}' is not a number"))
            }
            PlyFormat::BinaryLittle | PlyFormat::BinaryBig => {
                let end = self.offset + ty.size();
                let bytes = self.body.get(self.offset..end).ok_or("binary body ends early")?;
                self.offset = end;
                Ok(ty.decode(bytes, self.format == PlyFormat::BinaryBig))
            }
        }
    }

    fn load_line(&mut self) -> Result<(), String> {
        loop {
            if self.offset >= self.body.len() {
                return Err("file ends before all elements were read".into());
            }
            let rest = &self.body[self.offset..];
            let end = rest.iter().position(|&b| b == b'\n').map_or(rest.len(), |p| p + 1);
            self.offset += end;
            self.line += 1;
            let text = std::str::from_utf8(&rest[..end]).map_err(|_| "ascii body is not text".to_string())?;
            let tokens: Vec<&'a str> = text.split_whitespace().collect();
            if !tokens.is_empty() {
                self.tokens = tokens.into_iter();
                return Ok(());
            }
        }
    }

    /// The bytes not read yet.
    fn unread(&self) -> &'a [u8] {
        &self.body[self.offset.min(self.body.len())..]
    }

    /// An ascii record is one line: drop anything left on it.
    fn end_record(&mut self) {
        self.tokens = Vec::new().into_iter();
    }
}

/// Writes binary little-endian PLY with float positions, optional float normals and byte
/// colours.
pub fn write_ply(path: &Path, mesh: &TriMesh) -> Result<(), MeshIoError> {
    check_finite(path, mesh)?;
    let mut w = BufWriter::new(File::create(path).map_err(io_err(path))?);
    let result = (|| -> io::Result<()> {
        writeln!(w, "ply\nformat binary_little_endian 1.0\nelement vertex {}", mesh.positions.len())?;
        writeln!(w, "property float x\nproperty float y\nproperty float z")?;
        if mesh.normals.is_some() {
            writeln!(w, "property float nx\nproperty float ny\nproperty float nz")?;
        }
        if mesh.colors.is_some() {
            writeln!(w, "property uchar red\nproperty uchar green\nproperty uchar blue")?;
        }
        writeln!(w, "element face {}\nproperty list uchar int vertex_indices\nend_header", mesh.faces.len())?;
        for (i, p) in mesh.positions.iter().enumerate() {
            for v in p.to_array() {
                w.write_all(&v.to_le_bytes())?;
            }
            if let Some(normals) = &mesh.normals {
                for v in normals[i].to_array() {
                    w.write_all(&v.to_le_bytes())?;
                }
            }
            if let Some(colors) = &mesh.colors {
                w.write_all(&colors[i].to_array().map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8))?;
            }
        }
        for f in &mesh.faces {
            w.write_all(&[3])?;
            for i in f {
                w.write_all(&(*i as i32).to_le_bytes())?;
            }
        }
        w.flush()
    })();
    result.map_err(io_err(path))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::tests::octahedron;

    fn with_attributes() -> TriMesh {
        let mut mesh = octahedron();
        mesh.colors = Some(mesh.positions.iter().map(|p| (*p * 0.5 + 0.5).clamp(Vec3::ZERO, Vec3::ONE)).collect());
        mesh.compute_normals();
        mesh
    }

    #[test]
    fn obj_and_ply_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let mesh = with_attributes();
        for name in ["m.obj", "m.ply"] {
            let path = dir.path().join(name);
            write_mesh(&path, &mesh).unwrap();
            let back = read_mesh(&path).unwrap();
            assert_eq!(back.faces, mesh.faces, "{name}");
            assert_eq!(back.positions, mesh.positions, "{name}");
            let (c, c0) = (back.colors.unwrap(), mesh.colors.clone().unwrap());
            assert!(c.iter().zip(&c0).all(|(a, b)| (*a - *b).length() < 3e-3), "{name}");
            assert!(back.normals.is_some(), "{name}");
        }
    }

    #[test]
    fn ascii_ply_is_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.ply");
        std::fs::write(&path, "ply\nformat ascii 1.0\ncomment x\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
        let mesh = read_mesh(&path).unwrap();
        assert_eq!(mesh.faces, vec![[0, 1, 2]]);
        assert_eq!(mesh.positions[1], Vec3::X);
    }

    #[test]
    fn errors_name_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("quad.obj");
        std::fs::write(&path, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n").unwrap();
        let err = read_mesh(&path).unwrap_err().to_string();
        assert!(err.contains("quad.obj:5") && err.contains("only triangles"), "{err}");
        std::fs::write(&path, "v 0 0 0\nv 1 0 x\n").unwrap();
        let err = read_mesh(&path).unwrap_err().to_string();
        assert!(err.contains("quad.obj:2") && err.contains("'x'"), "{err}");
        std::fs::write(&path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n").unwrap();
        let err = read_mesh(&path).unwrap_err().to_string();
        assert!(err.contains("quad.obj:4") && err.contains("bad vertex index"), "{err}");
        // Colours of 0-255 where [0, 1] is the format's range.
        std::fs::write(&path, "v 0 0 0 1 1 1\nv 1 0 0 255 0 0\nv 0 1 0 0 0 0\nf 1 2 3\n").unwrap();
        let err = read_mesh(&path).unwrap_err().to_string();
        assert!(err.contains("quad.obj:2") && err.contains("outside [0, 1]"), "{err}");
        let ply = dir.path().join("colours.ply");
        std::fs::write(&ply, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty float red\nproperty float green\nproperty float blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 0 0 0\n1 0 0 200 10 10\n0 1 0 0 0 0\n3 0 1 2\n").unwrap();
        let err = read_mesh(&ply).unwrap_err().to_string();
        assert!(err.contains("colours.ply") && err.contains("outside [0, 1]"), "{err}");
    }

    /// A binary PLY whose faces hold `index` as a signed int.
    fn binary_ply_with_index(index: i32, vertex: [f32; 3]) -> Vec<u8> {
        let mut bytes = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
        for v in [vertex, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
            v.iter().for_each(|c| bytes.extend_from_slice(&c.to_le_bytes()));
        }
        bytes.push(3);
        for i in [index, 1, 2] {
            bytes.extend_from_slice(&i.to_le_bytes());
        }
        bytes
    }

    #[test]
    fn indices_and_values_out_of_range_are_errors_not_casts() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("gt.ply");
        std::fs::write(&path, binary_ply_with_index(0, [0.0; 3])).unwrap();
        assert_eq!(read_mesh(&path).unwrap().faces, vec![[0, 1, 2]]);
        std::fs::write(&path, binary_ply_with_index(-1, [0.0; 3])).unwrap();
        let err = read_mesh(&path).unwrap_err().to_string();
        assert!(err.contains("gt.ply") && err.contains("vertex index -1"), "{err}");
        std::fs::write(&path, binary_ply_with_index(7, [0.0; 3])).unwrap();
        let err = read_mesh(&path).unwrap_err().to_string();
        assert!(err.contains("gt.ply") && err.contains("vertex 7"), "{err}");
        // A value beyond f32 becomes infinite on conversion: named, not passed on.
        std::fs::write(&path, "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n1e300 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
        let err = read_mesh(&path).unwrap_err().to_string();
        assert!(err.contains("gt.ply") && err.contains("finite"), "{err}");
    }

    #[test]
    fn files_without_line_breaks_are_refused_without_reading_them_whole() {
        let dir = tempfile::tempdir().unwrap();
        let blob = vec![b'x'; 3 * MAX_LINE_BYTES as usize];
        for name in ["gt.ply", "mesh.obj"] {
            let path = dir.path().join(name);
            std::fs::write(&path, &blob).unwrap();
            let err = read_mesh(&path).unwrap_err().to_string();
            assert!(err.contains(name) && err.contains("line longer than"), "{err}");
        }
        let path = dir.path().join("binary.obj");
        std::fs::write(&path, [0xffu8, 0xfe, 0x00, b'\n']).unwrap();
        let err = read_mesh(&path).unwrap_err().to_string();
        assert!(err.contains("binary.obj") && err.contains("not text"), "{err}");
    }
}
