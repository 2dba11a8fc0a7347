//! The one content-addressed cache of everything `sdt` fits: skills of both models, the learned
//! fields of the benchmark obstacles and the Panda's robot field.
//!
//! An entry is a directory whose files record the key they were made for: the sha256 of
//! everything that determines the result (format version, trainer revision, settings, data).
//! [`fit_or_load`] looks the entry up with the kind's own reader; on a miss it fits the value and
//! writes the entry's files into a staging directory first, then renames them into place with
//! the file that carries the key last, so an interrupted write never leaves an entry that
//! passes for finished. An entry that claims the key but does not load is never used: it is
//! fitted again, and why it could not be read goes to the fit and into [`Fetched::replaced`].
//! The skills record it in their provenance (and the command line says so); the obstacle and
//! robot fields do not yet.

use std::ffi::OsString;
use std::path::Path;

use anyhow::{Context, Result};
use sha2::{Digest, Sha256};

/// Builds a cache key: sha256 over text, bytes and `f64`s (little-endian), in order.
#[derive(Debug, Clone)]
pub struct KeyHasher(Sha256);

impl KeyHasher {
    /// A key that starts with `text` (the kind, its format version, its settings).
    pub fn new(text: &str) -> Self {
        Self(Sha256::new()).text(text)
    }

    /// Adds `text`.
    #[must_use]
    pub fn text(mut self, text: &str) -> Self {
        self.0.update(text.as_bytes());
        self
    }

    /// Adds raw bytes (a robot description, a mesh).
    #[must_use]
    pub fn bytes(mut self, bytes: &[u8]) -> Self {
        self.0.update(bytes);
        self
    }

    /// Adds numbers, each as its 8 little-endian bytes (the data a model was trained on).
    #[must_use]
    pub fn floats<'a>(mut self, values: impl IntoIterator<Item = &'a f64>) -> Self {
        for v in values {
            self.0.update(v.to_le_bytes());
        }
        self
    }

    /// The key: 64 lowercase hex digits.
    pub fn hex(self) -> String {
        self.0
            .finalize()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }
}

/// What a cache directory holds for a key, as the kind's reader found it.
#[derive(Debug)]
pub enum Cached<T> {
    /// A readable entry made for this key.
    Hit(T),
    /// Nothing there, or an entry of another key (stale: fitted over).
    Absent,
    /// Files that claim this key, or cannot be told apart, but do not load: why.
    Unreadable(String),
}

/// What [`fit_or_load`] returns.
#[derive(Debug)]
pub struct Fetched<T> {
    /// The value, loaded or fitted.
    pub value: T,
    /// Whether it came from the cache.
    pub cached: bool,
    /// When it was fitted over an entry that claimed its key but did not load: why that one
    /// did not.
    pub replaced: Option<String>,
}

/// The value of the entry in `dir`: read by `look_up`, or else made by `fit` (told why the
/// entry there could not be used, if it claimed the key) and written by `store` into a staging
/// directory whose files are then renamed into `dir`, `marker` (the file recording the key)
/// last. A failing `fit` or `store` leaves `dir` as it was.
pub fn fit_or_load<T>(
    dir: &Path,
    marker: &str,
    look_up: impl FnOnce(&Path) -> Cached<T>,
    fit: impl FnOnce(Option<&str>) -> Result<T>,
    store: impl FnOnce(&Path, &T) -> Result<()>,
) -> Result<Fetched<T>> {
    let replaced = match look_up(dir) {
        Cached::Hit(value) => {
            return Ok(Fetched {
                value,
                cached: true,
                replaced: None,
            });
        }
        Cached::Absent => None,
        Cached::Unreadable(why) => Some(why),
    };
    let value = fit(replaced.as_deref())?;
    let parent = dir
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    let staging = tempfile::Builder::new()
        .prefix(".sdt-cache-")
        .tempdir_in(parent)
        .with_context(|| format!("staging a cache entry in {}", parent.display()))?;
    store(staging.path(), &value)?;
    install(staging.path(), dir, marker)
        .with_context(|| format!("installing the cache entry {}", dir.display()))?;
    Ok(Fetched {
        value,
        cached: false,
        replaced,
    })
}

/// Renames every entry of `staging` into `dir` (replacing what is there under the same name),
/// the one named `marker` last.
fn install(staging: &Path, dir: &Path, marker: &str) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let names: Vec<OsString> = std::fs::read_dir(staging)?
        .map(|e| e.map(|e| e.file_name()))
        .collect::<std::io::Result<_>>()?;
    for name in install_order(names, marker) {
        let to = dir.join(&name);
        if to.is_dir() {
            std::fs::remove_dir_all(&to)?;
        }
        std::fs::rename(staging.join(&name), &to)?;
    }
    Ok(())
}

/// The order entries are installed in: by name, the marker last.
fn install_order(mut names: Vec<OsString>, marker: &str) -> Vec<OsString> {
    names.sort_by_key(|n| (n == marker, n.clone()));
    names
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// A toy kind: `value.txt` holds the value, `key.txt` (the marker) the key.
    fn look_up(key: &str) -> impl FnOnce(&Path) -> Cached<String> + '_ {
        move |dir| match std::fs::read_to_string(dir.join("key.txt")) {
            Err(_) => Cached::Absent,
            Ok(k) if k != key => Cached::Absent,
            Ok(_) => match std::fs::read_to_string(dir.join("value.txt")) {
                Ok(v) if !v.is_empty() => Cached::Hit(v),
                Ok(_) => Cached::Unreadable("value.txt is empty".into()),
                Err(e) => Cached::Unreadable(e.to_string()),
            },
        }
    }

    fn store(key: &str) -> impl FnOnce(&Path, &String) -> Result<()> + '_ {
        move |dir, v| {
            std::fs::write(dir.join("value.txt"), v)?;
            std::fs::write(dir.join("key.txt"), key)?;
            Ok(())
        }
    }

    #[test]
    fn an_entry_is_fitted_once_then_loaded_and_refitted_when_damaged() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("kind").join("entry");
        let fits = Cell::new(0);
        let fit = |why: Option<&str>| {
            fits.set(fits.get() + 1);
            Ok(format!("fit {} ({why:?})", fits.get()))
        };
        let first = fit_or_load(&dir, "key.txt", look_up("k1"), fit, store("k1")).unwrap();
        assert!(!first.cached && first.replaced.is_none());
        assert_eq!(first.value, "fit 1 (None)");
        let again = fit_or_load(&dir, "key.txt", look_up("k1"), fit, store("k1")).unwrap();
        assert!(again.cached);
        assert_eq!((again.value.as_str(), fits.get()), ("fit 1 (None)", 1));
        // Another key is a miss and replaces the entry.
        let other = fit_or_load(&dir, "key.txt", look_up("k2"), fit, store("k2")).unwrap();
        assert!(!other.cached && other.replaced.is_none());
        // A damaged entry under the key is refitted, and the reason reaches the fit.
        std::fs::write(dir.join("value.txt"), "").unwrap();
        let redone = fit_or_load(&dir, "key.txt", look_up("k2"), fit, store("k2")).unwrap();
        assert_eq!(redone.replaced.as_deref(), Some("value.txt is empty"));
        assert_eq!(redone.value, "fit 3 (Some(\"value.txt is empty\"))");
        // Nothing but the entry is left behind: no staging directories.
        let left: Vec<_> = std::fs::read_dir(dir.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, ["entry"]);
    }

    #[test]
    fn a_failing_store_leaves_the_old_entry_in_place() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("entry");
        fit_or_load(
            &dir,
            "key.txt",
            look_up("k1"),
            |_| Ok("old".to_string()),
            store("k1"),
        )
        .unwrap();
        let failed = fit_or_load(
            &dir,
            "key.txt",
            look_up("k2"),
            |_| Ok("new".to_string()),
            |stage: &Path, _: &String| {
                std::fs::write(stage.join("value.txt"), "half")?;
                anyhow::bail!("the disk is full")
            },
        );
        assert!(failed.is_err());
        assert_eq!(
            std::fs::read_to_string(dir.join("value.txt")).unwrap(),
            "old"
        );
        assert_eq!(std::fs::read_to_string(dir.join("key.txt")).unwrap(), "k1");
    }

    #[test]
    fn the_marker_is_installed_last() {
        let staging = tempfile::tempdir().unwrap();
        for name in ["a.txt", "model.json", "z.safetensors"] {
            std::fs::write(staging.path().join(name), name).unwrap();
        }
        std::fs::create_dir(staging.path().join("link0")).unwrap();
        let names: Vec<OsString> = std::fs::read_dir(staging.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(
            install_order(names, "model.json"),
            ["a.txt", "link0", "z.safetensors", "model.json"].map(OsString::from)
        );
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("entry");
        std::fs::create_dir_all(dir.join("link0")).unwrap();
        std::fs::write(dir.join("link0/old.txt"), "stale").unwrap();
        install(staging.path(), &dir, "model.json").unwrap();
        assert!(!dir.join("link0/old.txt").exists());
        assert_eq!(
            std::fs::read_to_string(dir.join("model.json")).unwrap(),
            "model.json"
        );
    }

    #[test]
    fn keys_hash_the_parts_in_order() {
        let key = KeyHasher::new("kind v1 ")
            .bytes(b"abc")
            .floats(&[1.5, -0.0])
            .hex();
        let mut h = Sha256::new();
        h.update(b"kind v1 abc");
        h.update(1.5f64.to_le_bytes());
        h.update((-0.0f64).to_le_bytes());
        let direct: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(key, direct);
        assert_eq!(key.len(), 64);
        assert_ne!(key, KeyHasher::new("kind v1 ").bytes(b"abd").hex());
    }
}
