//! Output of the VINECS commands, written whole or not at all.
//!
//! A command that fails half-way must not leave a half-written folder behind: a retry after
//! the user fixed the mistake would then be refused ("output folder is not empty"), and a
//! reader could take the half for a whole. So every command checks its output folder before
//! any work ([`StagedDir::begin`]), writes into a hidden sibling, and renames that into place
//! when everything is written ([`StagedDir::commit`]; single files: [`write_file_whole`]). A
//! staged folder that is never committed is removed on drop.

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{}: {message}", path.display())]
    Refused { path: PathBuf, message: String },
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
}

impl OutputError {
    fn refused(path: &Path, message: impl Into<String>) -> OutputError {
        OutputError::Refused { path: path.to_path_buf(), message: message.into() }
    }

    fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
        move |source| OutputError::Io { path: path.to_path_buf(), source }
    }
}

/// What an existing output folder may hold and still be replaced: `Nothing` (absent or
/// empty only), or the output of an earlier run of the same command, recognised by `is_own`
/// (for example a `character.json` for `export`), which is replaced whole.
pub enum Existing<'a> {
    Nothing,
    Replace { what: &'a str, is_own: &'a dyn Fn(&Path) -> bool },
}

/// An output folder being written: files go into [`StagedDir::path`], a hidden sibling of the
/// final folder, until [`StagedDir::commit`] moves it into place.
#[derive(Debug)]
pub struct StagedDir {
    target: PathBuf,
    staging: PathBuf,
    committed: bool,
}

impl StagedDir {
    /// Checks that `target` may be written (see [`Existing`]) and that its parent folder exists,
    /// then creates the staging folder beside it. `flag` names the option that gave `target`
    /// in errors (for example `--out`).
    pub fn begin(target: &Path, flag: &str, existing: Existing) -> Result<StagedDir, OutputError> {
        if target.as_os_str().is_empty() {
            return Err(OutputError::refused(target, format!("{flag}: an empty path")));
        }
        if target.exists() {
            if !target.is_dir() {
                return Err(OutputError::refused(target, format!("{flag}: exists and is not a folder")));
            }
            let empty = std::fs::read_dir(target).map_err(OutputError::io(target))?.next().is_none();
            match existing {
                _ if empty => {}
                Existing::Replace { is_own, .. } if is_own(target) => {}
                Existing::Replace { what, .. } => {
                    return Err(OutputError::refused(
                        target,
                        format!(
                            "{flag}: the folder is not empty and does not hold {what}; choose a new folder so that nothing is overwritten"
                        ),
                    ));
                }
                Existing::Nothing => {
                    return Err(OutputError::refused(
                        target,
                        format!("{flag}: the folder is not empty; choose a new folder so that nothing is overwritten"),
                    ));
                }
            }
        }
        let parent = parent_of(target);
        if !parent.is_dir() {
            return Err(OutputError::refused(
                target,
                format!("{flag}: the parent folder {} does not exist", parent.display()),
            ));
        }
        let staging = sibling(target, "partial");
        std::fs::create_dir(&staging).map_err(OutputError::io(&staging))?;
        Ok(StagedDir { target: target.to_path_buf(), staging, committed: false })
    }

    /// Where the files go until [`StagedDir::commit`].
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// Moves the staged folder into place, replacing an empty folder or an earlier output
    /// that [`StagedDir::begin`] accepted; returns the final path.
    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        if self.target.exists() {
            // Out of the way first, removed only once the new folder is in place.
            let old = sibling(&self.target, "replaced");
            std::fs::rename(&self.target, &old).map_err(OutputError::io(&self.target))?;
            std::fs::rename(&self.staging, &self.target).map_err(OutputError::io(&self.target))?;
            std::fs::remove_dir_all(&old).map_err(OutputError::io(&old))?;
        } else {
            std::fs::rename(&self.staging, &self.target).map_err(OutputError::io(&self.target))?;
        }
        self.committed = true;
        Ok(self.target.clone())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// Writes `bytes` to `path` whole: into a sibling first, renamed into place.
pub fn write_file_whole(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let temporary = sibling(path, "partial");
    std::fs::write(&temporary, bytes).map_err(OutputError::io(&temporary))?;
    std::fs::rename(&temporary, path).map_err(|e| {
        let _ = std::fs::remove_file(&temporary);
        OutputError::Io { path: path.to_path_buf(), source: e }
    })
}

fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// `.<name>.<what>-<process>-<n>` beside `path`: hidden, and no other writer's.
fn sibling(path: &Path, what: &str) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "output".into());
    parent_of(path).join(format!(".{name}.{what}-{}-{n}", std::process::id()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_appears_only_when_committed() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("capture");
        let staged = StagedDir::begin(&out, "--out", Existing::Nothing).unwrap();
        std::fs::write(staged.path().join("a.txt"), "a").unwrap();
        assert!(!out.exists());
        drop(staged);
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 0, "the staging folder is removed");
        let staged = StagedDir::begin(&out, "--out", Existing::Nothing).unwrap();
        std::fs::write(staged.path().join("a.txt"), "a").unwrap();
        staged.commit().unwrap();
        assert_eq!(std::fs::read_to_string(out.join("a.txt")).unwrap(), "a");
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 1, "nothing beside it");
    }

    #[test]
    fn existing_folders_are_refused_unless_empty_or_an_earlier_output() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("export");
        std::fs::create_dir(&out).unwrap();
        StagedDir::begin(&out, "--out", Existing::Nothing).unwrap().commit().unwrap();
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        let error = StagedDir::begin(&out, "--out", Existing::Nothing).unwrap_err().to_string();
        assert!(error.contains("--out") && error.contains("not empty"), "{error}");
        let own = |dir: &Path| dir.join("character.json").is_file();
        let replace = Existing::Replace { what: "an export (character.json)", is_own: &own };
        let error = StagedDir::begin(&out, "--out", replace).unwrap_err().to_string();
        assert!(error.contains("character.json"), "{error}");
        std::fs::write(out.join("character.json"), "{}").unwrap();
        let staged = StagedDir::begin(&out, "--out", Existing::Replace { what: "an export", is_own: &own }).unwrap();
        std::fs::write(staged.path().join("character.json"), "new").unwrap();
        staged.commit().unwrap();
        assert!(!out.join("notes.txt").exists(), "the earlier output is replaced whole");
        assert_eq!(std::fs::read_to_string(out.join("character.json")).unwrap(), "new");
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 1);
    }

    #[test]
    fn files_and_missing_parents_are_refused_and_files_written_whole() {
        let root = tempfile::tempdir().unwrap();
        let file = root.path().join("file");
        std::fs::write(&file, "x").unwrap();
        let error = StagedDir::begin(&file, "--out", Existing::Nothing).unwrap_err().to_string();
        assert!(error.contains("not a folder"), "{error}");
        let error = StagedDir::begin(&root.path().join("no/such"), "--out", Existing::Nothing).unwrap_err();
        assert!(error.to_string().contains("parent folder"), "{error}");
        write_file_whole(&root.path().join("a.glb"), b"glb").unwrap();
        assert_eq!(std::fs::read(root.path().join("a.glb")).unwrap(), b"glb");
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 2);
    }
}
