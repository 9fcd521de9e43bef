//! Skeletool motions (`Skeletool Motion File V1.0`): one line per frame, the frame index then
//! one value per DOF in the skeleton's DOF order (root translation DOFs in metres, angles in
//! radians).

use std::fmt::Write;
use std::path::Path;

use super::error::{SkeletoolError, read_text, write_text};
use super::text::Lines;

pub const MOTION_HEADER: &str = "Skeletool Motion File V1.0";

#[derive(Clone, Debug, PartialEq)]
pub struct SkeletoolMotion {
    /// Frame index and DOF values, in file order; indices are unique.
    pub frames: Vec<(u32, Vec<f64>)>,
}

impl SkeletoolMotion {
    /// Reads a motion whose rows must have `dof_count` values.
    pub fn read(file: &Path, dof_count: usize) -> Result<SkeletoolMotion, SkeletoolError> {
        Self::parse(file, &read_text(file)?, dof_count)
    }

    pub fn parse(file: &Path, text: &str, dof_count: usize) -> Result<SkeletoolMotion, SkeletoolError> {
        let mut lines = Lines::new(file, text);
        lines.header(MOTION_HEADER)?;
        let mut frames: Vec<(u32, Vec<f64>)> = Vec::new();
        let mut seen = std::collections::HashMap::new();
        while !lines.is_done() {
            let mut f = lines.next("a frame")?;
            let index: f64 = f.number("a frame index")?;
            if index < 0.0 || index.fract() != 0.0 || index > u32::MAX as f64 {
                return Err(SkeletoolError::syntax(file, f.line, "a frame index (a whole number >= 0)", index));
            }
            let index = index as u32;
            if let Some(first) = seen.insert(index, f.line) {
                return Err(f.error(format!("frame {index} appears twice (first on line {first})")));
            }
            let values: Vec<f64> = (0..dof_count)
                .map(|d| f.number(&format!("{dof_count} DOF values (value {} of frame {index})", d + 1)))
                .collect::<Result<_, _>>()?;
            if f.remaining() > 0 {
                return Err(SkeletoolError::syntax(
                    file,
                    f.line,
                    format!("{dof_count} DOF values, one per DOF of the skeleton"),
                    format!("{} values", dof_count + f.remaining()),
                ));
            }
            frames.push((index, values));
        }
        if frames.is_empty() {
            return Err(SkeletoolError::file(file, "expected at least one frame after the header"));
        }
        Ok(SkeletoolMotion { frames })
    }

    pub fn frame(&self, index: u32) -> Option<&[f64]> {
        self.frames.iter().find(|(i, _)| *i == index).map(|(_, v)| v.as_slice())
    }

    pub fn to_text(&self) -> String {
        let mut s = String::new();
        writeln!(s, "{MOTION_HEADER}").unwrap();
        for (index, values) in &self.frames {
            write!(s, "{index}").unwrap();
            for v in values {
                write!(s, " {v}").unwrap();
            }
            writeln!(s).unwrap();
        }
        s
    }

    pub fn write(&self, file: &Path) -> Result<(), SkeletoolError> {
        write_text(file, &self.to_text())
    }
}
