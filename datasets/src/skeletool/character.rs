//! Skeletool character files (`skeletool character file v1.0`): the lines `skeleton`, `mesh`,
//! `skin` and `pose`, each followed by an indented path relative to the character file (a
//! `.skeleton`, an `.obj` with its `.mtl` and texture, a `.skin`, and the rest `.motion`).

use std::fmt::Write;
use std::path::{Path, PathBuf};

use super::error::{SkeletoolError, read_text, write_text};
use super::text::Lines;

pub const CHARACTER_HEADER: &str = "skeletool character file v1.0";
const KEYS: [&str; 4] = ["skeleton", "mesh", "skin", "pose"];

#[derive(Clone, Debug, PartialEq)]
pub struct CharacterFile {
    /// Paths as written, relative to the character file's folder.
    pub skeleton: PathBuf,
    pub mesh: PathBuf,
    pub skin: PathBuf,
    pub pose: PathBuf,
}

impl CharacterFile {
    pub fn read(file: &Path) -> Result<CharacterFile, SkeletoolError> {
        Self::parse(file, &read_text(file)?)
    }

    pub fn parse(file: &Path, text: &str) -> Result<CharacterFile, SkeletoolError> {
        let mut lines = Lines::new(file, text);
        lines.header(CHARACTER_HEADER)?;
        let mut paths: [Option<PathBuf>; 4] = Default::default();
        let expected = "one of `skeleton`, `mesh`, `skin`, `pose`";
        while !lines.is_done() {
            let mut f = lines.next(expected)?;
            let key = f.word(expected)?;
            let slot = KEYS
                .iter()
                .position(|k| *k == key)
                .ok_or_else(|| SkeletoolError::syntax(file, f.line, expected, format!("`{key}`")))?;
            f.end()?;
            if paths[slot].is_some() {
                return Err(f.error(format!("`{key}` is given twice")));
            }
            let path = lines.next(&format!("the indented path of the {key}"))?;
            paths[slot] = Some(PathBuf::from(path.text));
        }
        let [skeleton, mesh, skin, pose] = paths;
        let missing = |key: &str| SkeletoolError::file(file, format!("expected a `{key}` entry"));
        Ok(CharacterFile {
            skeleton: skeleton.ok_or_else(|| missing("skeleton"))?,
            mesh: mesh.ok_or_else(|| missing("mesh"))?,
            skin: skin.ok_or_else(|| missing("skin"))?,
            pose: pose.ok_or_else(|| missing("pose"))?,
        })
    }

    /// The four paths resolved against the folder of `file`.
    pub fn resolved(&self, file: &Path) -> CharacterFile {
        let dir = file.parent().unwrap_or(Path::new("."));
        CharacterFile {
            skeleton: dir.join(&self.skeleton),
            mesh: dir.join(&self.mesh),
            skin: dir.join(&self.skin),
            pose: dir.join(&self.pose),
        }
    }

    pub fn to_text(&self) -> String {
        let mut s = String::new();
        writeln!(s, "{CHARACTER_HEADER}").unwrap();
        for (key, path) in KEYS.iter().zip([&self.skeleton, &self.mesh, &self.skin, &self.pose]) {
            writeln!(s, "{key}\n  {}", path.display()).unwrap();
        }
        s
    }

    pub fn write(&self, file: &Path) -> Result<(), SkeletoolError> {
        write_text(file, &self.to_text())
    }
}
