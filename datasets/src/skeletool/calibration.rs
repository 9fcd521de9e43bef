//! Skeletool camera calibrations (`Skeletool Camera Calibration File V1.0`): per camera
//! `name`, `sensor w h`, `size w h`, `animated 0|1`, `intrinsic` (row-major 4x4, K in its
//! top-left 3x3), `extrinsic` (row-major 4x4 world -> camera, translation in millimetres) and
//! `radial k1 [k2 [k3]]`.
//!
//! They become cameras of the capture format with K, R and the radial coefficients as written
//! and t in metres: the camera axes (x right, y down, z forward) are OpenCV's in both.

use std::fmt::Write;
use std::path::Path;

use glam::{Mat3, Vec3};
use vinecs::Camera;

use super::error::{SkeletoolError, read_text, write_text};
use super::text::{Fields, Lines};

pub const CALIBRATION_HEADER: &str = "Skeletool Camera Calibration File V1.0";

/// Tolerance on R^T R - I and on the fixed entries of the matrices.
const MATRIX_TOLERANCE: f64 = 1e-4;

#[derive(Clone, Debug, PartialEq)]
pub struct CalibratedCamera {
    pub name: String,
    pub sensor: [f64; 2],
    pub size: [u32; 2],
    /// Row-major.
    pub intrinsic: [f64; 16],
    /// Row-major, world -> camera, translation in millimetres.
    pub extrinsic: [f64; 16],
    pub radial: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    pub cameras: Vec<CalibratedCamera>,
}

impl Calibration {
    pub fn read(file: &Path) -> Result<Calibration, SkeletoolError> {
        Self::parse(file, &read_text(file)?)
    }

    pub fn parse(file: &Path, text: &str) -> Result<Calibration, SkeletoolError> {
        let mut lines = Lines::new(file, text);
        lines.header(CALIBRATION_HEADER)?;
        let mut cameras: Vec<CalibratedCamera> = Vec::new();
        while !lines.is_done() {
            let mut f = keyed(&mut lines, "name")?;
            let name = f.word("a camera name")?.to_string();
            f.end()?;
            if cameras.iter().any(|c| c.name == name) {
                return Err(f.error(format!("camera `{name}` is defined twice")));
            }
            let mut f = keyed(&mut lines, "sensor")?;
            let sensor = [f.number("a sensor width")?, f.number("a sensor height")?];
            f.end()?;
            let mut f = keyed(&mut lines, "size")?;
            let size: [u32; 2] = [f.parse("an image width in pixels")?, f.parse("an image height in pixels")?];
            f.end()?;
            if size.contains(&0) {
                return Err(f.error("image sizes must be positive"));
            }
            let mut f = keyed(&mut lines, "animated")?;
            match f.word("`0` or `1`")? {
                "0" => {}
                "1" => return Err(f.error("animated cameras are not supported (expected `animated 0`)")),
                other => return Err(SkeletoolError::syntax(file, f.line, "`0` or `1`", format!("`{other}`"))),
            }
            f.end()?;
            let intrinsic = matrix(&mut lines, "intrinsic")?;
            let extrinsic = matrix(&mut lines, "extrinsic")?;
            let mut f = keyed(&mut lines, "radial")?;
            let mut radial = Vec::new();
            while f.remaining() > 0 {
                radial.push(f.number("a radial distortion coefficient")?);
            }
            if radial.iter().skip(3).any(|&k| k != 0.0) {
                return Err(f.error("at most three radial coefficients (k1 k2 k3) are supported"));
            }
            cameras.push(CalibratedCamera { name, sensor, size, intrinsic, extrinsic, radial });
        }
        if cameras.is_empty() {
            return Err(SkeletoolError::file(file, "expected at least one camera after the header"));
        }
        Ok(Calibration { cameras })
    }

    pub fn to_text(&self) -> String {
        let mut s = String::new();
        writeln!(s, "{CALIBRATION_HEADER}").unwrap();
        let join = |v: &[f64]| v.iter().map(f64::to_string).collect::<Vec<_>>().join(" ");
        for c in &self.cameras {
            writeln!(s, "name {}", c.name).unwrap();
            writeln!(s, "  sensor {} {}", c.sensor[0], c.sensor[1]).unwrap();
            writeln!(s, "  size {} {}", c.size[0], c.size[1]).unwrap();
            writeln!(s, "  animated 0").unwrap();
            writeln!(s, "  intrinsic {}", join(&c.intrinsic)).unwrap();
            writeln!(s, "  extrinsic {}", join(&c.extrinsic)).unwrap();
            writeln!(s, "  radial {}", join(&c.radial)).unwrap();
        }
        s
    }

    pub fn write(&self, file: &Path) -> Result<(), SkeletoolError> {
        write_text(file, &self.to_text())
    }

    /// The cameras in the capture format's convention; `file` names the calibration in errors.
    pub fn to_cameras(&self, file: &Path) -> Result<Vec<Camera>, SkeletoolError> {
        self.cameras.iter().map(|c| c.to_camera(file)).collect()
    }
}

impl CalibratedCamera {
    pub fn to_camera(&self, file: &Path) -> Result<Camera, SkeletoolError> {
        let err = |what: &str| SkeletoolError::file(file, format!("camera `{}`: {what}", self.name));
        let k = |r: usize, c: usize| self.intrinsic[4 * r + c];
        let e = |r: usize, c: usize| self.extrinsic[4 * r + c];
        let near = |a: f64, b: f64| (a - b).abs() <= MATRIX_TOLERANCE;
        if !(near(k(1, 0), 0.0) && near(k(2, 0), 0.0) && near(k(2, 1), 0.0) && near(k(2, 2), 1.0)) {
            return Err(err("expected an intrinsic matrix whose top-left 3x3 is [[fx s cx] [0 fy cy] [0 0 1]]"));
        }
        if k(0, 0) <= 0.0 || k(1, 1) <= 0.0 {
            return Err(err("expected positive focal lengths in the intrinsic matrix"));
        }
        if !(near(e(3, 0), 0.0) && near(e(3, 1), 0.0) && near(e(3, 2), 0.0) && near(e(3, 3), 1.0)) {
            return Err(err("expected an extrinsic matrix whose last row is 0 0 0 1"));
        }
        let rows: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| e(r, c)));
        let mut worst = 0.0f64;
        let mut det = 0.0;
        for a in 0..3 {
            for b in 0..3 {
                let dot: f64 = (0..3).map(|i| rows[i][a] * rows[i][b]).sum();
                worst = worst.max((dot - if a == b { 1.0 } else { 0.0 }).abs());
            }
            det += rows[0][a]
                * (rows[1][(a + 1) % 3] * rows[2][(a + 2) % 3] - rows[1][(a + 2) % 3] * rows[2][(a + 1) % 3]);
        }
        if worst > 1e-3 || det <= 0.0 {
            return Err(err("expected a rotation (orthonormal, determinant +1) in the extrinsic matrix"));
        }
        let f = |x: f64| x as f32;
        let rotation = Mat3::from_cols_array_2d(&rows.map(|r| r.map(f))).transpose();
        let radial = |i: usize| self.radial.get(i).copied().unwrap_or(0.0) as f32;
        Ok(Camera {
            name: self.name.clone(),
            width: self.size[0],
            height: self.size[1],
            fx: f(k(0, 0)),
            fy: f(k(1, 1)),
            cx: f(k(0, 2)),
            cy: f(k(1, 2)),
            skew: f(k(0, 1)),
            rotation,
            translation: Vec3::new(f(e(0, 3) / 1000.0), f(e(1, 3) / 1000.0), f(e(2, 3) / 1000.0)),
            distortion: [radial(0), radial(1), 0.0, 0.0, radial(2)],
        })
    }

    /// The calibration of a capture camera (tangential distortion cannot be written).
    pub fn from_camera(camera: &Camera) -> CalibratedCamera {
        let r = camera.rotation.transpose().to_cols_array_2d().map(|row| row.map(|x| x as f64));
        let t = camera.translation.to_array().map(|x| x as f64 * 1000.0);
        let intrinsic = [
            camera.fx as f64,
            camera.skew as f64,
            camera.cx as f64,
            0.0,
            0.0,
            camera.fy as f64,
            camera.cy as f64,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
        ];
        let mut extrinsic = [0.0; 16];
        for i in 0..3 {
            extrinsic[4 * i..4 * i + 3].copy_from_slice(&r[i]);
            extrinsic[4 * i + 3] = t[i];
        }
        extrinsic[15] = 1.0;
        let [k1, k2, _, _, k3] = camera.distortion.map(|k| k as f64);
        CalibratedCamera {
            name: camera.name.clone(),
            sensor: [camera.width as f64, camera.height as f64],
            size: [camera.width, camera.height],
            intrinsic,
            extrinsic,
            radial: vec![k1, k2, k3],
        }
    }
}

/// The next line, which must start with `key`.
fn keyed<'a>(lines: &mut Lines<'a>, key: &str) -> Result<Fields<'a>, SkeletoolError> {
    let file = lines.file();
    let mut f = lines.next(&format!("`{key} ...`"))?;
    let word = f.word(&format!("`{key} ...`"))?;
    if word != key {
        return Err(SkeletoolError::syntax(file, f.line, format!("`{key} ...`"), f.quoted()));
    }
    Ok(f)
}

/// A 4x4 matrix after `key`, on its line or on the lines that follow.
fn matrix(lines: &mut Lines, key: &str) -> Result<[f64; 16], SkeletoolError> {
    let mut f = keyed(lines, key)?;
    let mut values = Vec::with_capacity(16);
    let what = format!("16 numbers of the {key} matrix");
    loop {
        while f.remaining() > 0 && values.len() < 16 {
            values.push(f.number(&what)?);
        }
        f.end()?;
        if values.len() == 16 {
            break;
        }
        f = lines.next(&what)?;
    }
    Ok(values.try_into().expect("16 values"))
}
