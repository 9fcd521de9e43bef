//! The prepared character's folder (`RUN/character/`, or `prepare --out`), one name per file,
//! so that its writer ([`crate::prepare::PreparedCharacter::write`]), its readers
//! ([`crate::character`]) and the template bake ([`crate::template_refinement`]) cannot
//! disagree:
//!
//! ```text
//! template.obj             the template, N vertices (after the template refinement's bake)
//! template_unrefined.obj   the template before the bake (only in runs that refined it)
//! weights.npy              initial weights [N, J] (bone heat)
//! labels.npy               parsing label per vertex [N] (255: unknown)
//! skin.npy, rigid.npy      per-vertex flags [N] (0 / 1)
//! geodesic.npy             geodesic distance from each joint [J, N]
//! character.json           what was prepared, from which capture and frame
//! ```

use std::path::{Path, PathBuf};

/// The files of the prepared character in `root`; it derefs to `root`, so it goes wherever a
/// folder path does.
#[derive(Clone, Debug)]
pub struct CharacterDir {
    pub root: PathBuf,
}

impl std::ops::Deref for CharacterDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.root
    }
}

impl AsRef<Path> for CharacterDir {
    fn as_ref(&self) -> &Path {
        &self.root
    }
}

impl CharacterDir {
    pub const TEMPLATE: &'static str = "template.obj";
    pub const UNREFINED_TEMPLATE: &'static str = "template_unrefined.obj";
    pub const WEIGHTS: &'static str = "weights.npy";
    pub const LABELS: &'static str = "labels.npy";
    pub const SKIN: &'static str = "skin.npy";
    pub const RIGID: &'static str = "rigid.npy";
    pub const GEODESIC: &'static str = "geodesic.npy";
    pub const SUMMARY: &'static str = "character.json";
    /// Every file a prepared character holds (the unrefined template only after a bake).
    pub const FILES: [&'static str; 7] =
        [Self::TEMPLATE, Self::WEIGHTS, Self::LABELS, Self::SKIN, Self::RIGID, Self::GEODESIC, Self::SUMMARY];

    pub fn new(root: &Path) -> CharacterDir {
        CharacterDir { root: root.to_path_buf() }
    }
    pub fn template(&self) -> PathBuf {
        self.root.join(Self::TEMPLATE)
    }
    pub fn unrefined_template(&self) -> PathBuf {
        self.root.join(Self::UNREFINED_TEMPLATE)
    }
    pub fn weights(&self) -> PathBuf {
        self.root.join(Self::WEIGHTS)
    }
    pub fn labels(&self) -> PathBuf {
        self.root.join(Self::LABELS)
    }
    pub fn skin(&self) -> PathBuf {
        self.root.join(Self::SKIN)
    }
    pub fn rigid(&self) -> PathBuf {
        self.root.join(Self::RIGID)
    }
    pub fn geodesic(&self) -> PathBuf {
        self.root.join(Self::GEODESIC)
    }
    pub fn summary(&self) -> PathBuf {
        self.root.join(Self::SUMMARY)
    }
}
