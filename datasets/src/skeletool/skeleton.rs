//! Skeletool skeleton definitions (`Skeletool Skeleton Definition V1.0`): joints with one
//! axis each (revolute: rotation about it; prismatic: translation along it), offsets in
//! millimetres in the parent's frame, markers, scaling joints, degrees of freedom (DOFs) that
//! drive joints with weights, and texture entries.
//!
//! A joint's value is the weighted sum of the DOFs that drive it: `value = sum weight * dof`.
//! DOF limits are kept as written and never applied, because real motions exceed them.

use std::fmt::Write;
use std::path::Path;

use super::error::{SkeletoolError, read_text, write_text};
use super::text::{Fields, Lines};

pub const SKELETON_HEADER: &str = "Skeletool Skeleton Definition V1.0";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointType {
    /// Rotates about its axis by its value (radians).
    Revolute,
    /// Translates along its axis by its value (millimetres).
    Prismatic,
}

impl JointType {
    fn name(self) -> &'static str {
        match self {
            JointType::Revolute => "revolute",
            JointType::Prismatic => "prismatic",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct SkeletoolJoint {
    pub name: String,
    pub kind: JointType,
    /// Index of the parent joint, which comes earlier; `None` for the root.
    pub parent: Option<usize>,
    /// Millimetres, in the parent's frame.
    pub offset: [f64; 3],
    /// Non-zero, as written (readers of the value use its direction).
    pub axis: [f64; 3],
    /// Multiplies the offset: the joint sits at `scale * offset` in its parent's frame.
    pub scale: f64,
}

/// A marker as written; markers do not move the skeleton.
#[derive(Clone, Debug, PartialEq)]
pub struct Marker {
    pub name: String,
    pub joint: usize,
    pub kind: String,
    pub offset: [f64; 3],
    /// Size and colour, as written.
    pub appearance: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Dof {
    pub name: String,
    /// `(lo, hi)` as written, or `None` for `nolimits`; informative only.
    pub limits: Option<(f64, f64)>,
    /// The joints this DOF drives, with their weights.
    pub drives: Vec<(usize, f64)>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct SkeletoolSkeleton {
    pub joints: Vec<SkeletoolJoint>,
    pub markers: Vec<Marker>,
    /// Lines of the `scaling joints:` section, verbatim.
    pub scaling_joints: Vec<String>,
    pub dofs: Vec<Dof>,
    /// Lines of the `textureEntries:` section, verbatim.
    pub texture_entries: Vec<String>,
}

impl SkeletoolSkeleton {
    pub fn read(file: &Path) -> Result<SkeletoolSkeleton, SkeletoolError> {
        Self::parse(file, &read_text(file)?)
    }

    /// Parses the text of a skeleton file; `file` names it in errors.
    pub fn parse(file: &Path, text: &str) -> Result<SkeletoolSkeleton, SkeletoolError> {
        let mut lines = Lines::new(file, text);
        lines.header(SKELETON_HEADER)?;
        let joint_count = lines.count("joints:")?;
        let mut joints: Vec<SkeletoolJoint> = Vec::new();
        for _ in 0..joint_count {
            let mut f = lines.next("a joint `name type parent ox oy oz ax ay az scale`")?;
            let name = f.word("a joint name")?.to_string();
            if joints.iter().any(|j| j.name == name) {
                return Err(f.error(format!("joint `{name}` is defined twice")));
            }
            let kind = match f.word("a joint type")? {
                "revolute" => JointType::Revolute,
                "prismatic" => JointType::Prismatic,
                other => {
                    return Err(SkeletoolError::syntax(
                        file,
                        f.line,
                        "`revolute` or `prismatic`",
                        format!("`{other}`"),
                    ));
                }
            };
            let parent_name = f.word("a parent joint name or `none`")?;
            let parent = match parent_name {
                "none" => None,
                name => Some(joints.iter().position(|j| j.name == name).ok_or_else(|| {
                    SkeletoolError::syntax(file, f.line, "`none` or the name of an earlier joint", format!("`{name}`"))
                })?),
            };
            let offset = f.vec3("an offset component (mm)")?;
            let axis = f.vec3("an axis component")?;
            if axis.iter().all(|&a| a == 0.0) {
                return Err(SkeletoolError::syntax(file, f.line, "a non-zero axis", "0 0 0"));
            }
            let scale = f.number("a joint scale")?;
            f.end()?;
            joints.push(SkeletoolJoint { name, kind, parent, offset, axis, scale });
        }
        if joint_count > 0 && joints.iter().filter(|j| j.parent.is_none()).count() != 1 {
            return Err(SkeletoolError::file(file, "expected exactly one root joint (parent `none`)"));
        }
        let joint_index = |f: &Fields, name: &str| {
            joints
                .iter()
                .position(|j| j.name == name)
                .ok_or_else(|| SkeletoolError::syntax(file, f.line, "the name of a joint", format!("`{name}`")))
        };

        let marker_count = lines.count("markers:")?;
        let mut markers = Vec::new();
        for _ in 0..marker_count {
            let mut f = lines.next("a marker `name joint type ox oy oz size colour`")?;
            let name = f.word("a marker name")?.to_string();
            let joint_name = f.word("the marker's joint")?;
            let joint = joint_index(&f, joint_name)?;
            let kind = f.word("a marker type")?.to_string();
            let offset = f.vec3("a marker offset component (mm)")?;
            let mut appearance = Vec::new();
            while f.remaining() > 0 {
                appearance.push(f.number("a marker size or colour component")?);
            }
            if appearance.is_empty() {
                return Err(SkeletoolError::syntax(file, f.line, "a marker size and colour", "the end of the line"));
            }
            markers.push(Marker { name, joint, kind, offset, appearance });
        }

        let scaling_count = lines.count("scaling joints:")?;
        let mut scaling_joints = Vec::new();
        for _ in 0..scaling_count {
            scaling_joints.push(lines.next("a scaling joint line")?.text.to_string());
        }

        let dof_count = lines.count("dofs:")?;
        let mut dofs: Vec<Dof> = Vec::new();
        for _ in 0..dof_count {
            let mut f = lines.next("a DOF `name count`")?;
            let name = f.word("a DOF name")?.to_string();
            if dofs.iter().any(|d| d.name == name) {
                return Err(f.error(format!("DOF `{name}` is defined twice")));
            }
            let count: usize = f.parse("the number of joints the DOF drives")?;
            // The limits follow on the same line or on the next one.
            let limits = if f.remaining() > 0 {
                read_limits(file, &mut f)?
            } else {
                let mut g = lines.next("`limits lo hi` or `nolimits`")?;
                read_limits(file, &mut g)?
            };
            let mut drives = Vec::new();
            for _ in 0..count {
                let mut g = lines.next("a driven joint `joint weight`")?;
                let joint_name = g.word("a joint name")?;
                let joint = joint_index(&g, joint_name)?;
                let weight = g.number("a DOF weight")?;
                g.end()?;
                drives.push((joint, weight));
            }
            dofs.push(Dof { name, limits, drives });
        }

        let texture_count = lines.count("textureEntries:")?;
        let mut texture_entries = Vec::new();
        for _ in 0..texture_count {
            texture_entries.push(lines.next("a texture entry line")?.text.to_string());
        }
        if let Some(extra) = lines.peek() {
            let f = lines.next("")?;
            return Err(SkeletoolError::syntax(file, f.line, "the end of the file", format!("`{extra}`")));
        }
        Ok(SkeletoolSkeleton { joints, markers, scaling_joints, dofs, texture_entries })
    }

    pub fn find(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Every joint's value for one frame of DOF values: the weighted sum of its DOFs.
    pub fn joint_values(&self, dofs: &[f64]) -> Vec<f64> {
        let mut values = vec![0.0; self.joints.len()];
        for (dof, &value) in self.dofs.iter().zip(dofs) {
            for &(joint, weight) in &dof.drives {
                values[joint] += weight * value;
            }
        }
        values
    }

    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let v = |a: &[f64; 3]| format!("{} {} {}", a[0], a[1], a[2]);
        writeln!(s, "{SKELETON_HEADER}").unwrap();
        writeln!(s, "joints: {}", self.joints.len()).unwrap();
        for j in &self.joints {
            let parent = j.parent.map_or("none", |p| self.joints[p].name.as_str());
            writeln!(s, "{} {} {} {} {} {}", j.name, j.kind.name(), parent, v(&j.offset), v(&j.axis), j.scale).unwrap();
        }
        writeln!(s, "markers: {}", self.markers.len()).unwrap();
        for m in &self.markers {
            let appearance: Vec<String> = m.appearance.iter().map(f64::to_string).collect();
            writeln!(
                s,
                "{} {} {} {} {}",
                m.name,
                self.joints[m.joint].name,
                m.kind,
                v(&m.offset),
                appearance.join(" ")
            )
            .unwrap();
        }
        writeln!(s, "scaling joints: {}", self.scaling_joints.len()).unwrap();
        for line in &self.scaling_joints {
            writeln!(s, "{line}").unwrap();
        }
        writeln!(s, "dofs: {}", self.dofs.len()).unwrap();
        for d in &self.dofs {
            writeln!(s, "{} {}", d.name, d.drives.len()).unwrap();
            match d.limits {
                Some((lo, hi)) => writeln!(s, "\tlimits {lo} {hi}").unwrap(),
                None => writeln!(s, "\tnolimits").unwrap(),
            }
            for &(joint, weight) in &d.drives {
                writeln!(s, "\t{} {weight}", self.joints[joint].name).unwrap();
            }
        }
        writeln!(s, "textureEntries: {}", self.texture_entries.len()).unwrap();
        for line in &self.texture_entries {
            writeln!(s, "{line}").unwrap();
        }
        s
    }

    pub fn write(&self, file: &Path) -> Result<(), SkeletoolError> {
        write_text(file, &self.to_text())
    }
}

fn read_limits(file: &Path, f: &mut Fields) -> Result<Option<(f64, f64)>, SkeletoolError> {
    let limits = match f.word("`limits lo hi` or `nolimits`")? {
        "nolimits" => None,
        "limits" => Some((f.number("a lower limit")?, f.number("an upper limit")?)),
        other => {
            return Err(SkeletoolError::syntax(file, f.line, "`limits lo hi` or `nolimits`", format!("`{other}`")));
        }
    };
    f.end()?;
    Ok(limits)
}
