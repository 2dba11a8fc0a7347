//! Atomic file writes.

use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically: into a temporary file in the same directory, flushed to
/// disk, then renamed over `path`. Creates the parent directory if needed. The file gets the
/// permissions of any newly created file (`0o666` less the umask), not a temporary file's
/// owner-only `0o600`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir)?;
    let mut builder = tempfile::Builder::new();
    builder.prefix(".sdt-").suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder.tempfile_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// Writes a command's outputs into `out` together or not at all: `produce` writes them into a
/// fresh staging directory inside `out`, and only when it succeeds are they renamed into `out`
/// (each rename atomic). When it fails, `out` keeps what it held before and the staging
/// directory is removed. Returns the paths written.
pub fn write_together<E: From<std::io::Error>>(
    out: &Path,
    produce: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<Vec<std::path::PathBuf>, E> {
    std::fs::create_dir_all(out)?;
    let staging = tempfile::Builder::new()
        .prefix(".sdt-staging-")
        .tempdir_in(out)?;
    produce(staging.path())?;
    let mut written = Vec::new();
    for entry in std::fs::read_dir(staging.path())? {
        let from = entry?.path();
        if let Some(name) = from.file_name() {
            let to = out.join(name);
            std::fs::rename(&from, &to)?;
            written.push(to);
        }
    }
    written.sort();
    Ok(written)
}

/// Checks before any computing that `out` is, or can be made, a directory this process can
/// write files into (creating it if needed), so that a bad `--out` fails first, not last.
pub fn check_output_dir(out: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(out)?;
    tempfile::Builder::new()
        .prefix(".sdt-probe-")
        .tempfile_in(out)
        .map(drop)
}

/// Writes a rollout log as an MCAP file, atomically.
pub fn write_log(path: &Path, log: &formats::mcap_log::RolloutLog) -> anyhow::Result<()> {
    use anyhow::Context;
    let bytes = formats::mcap_log::encode(log)?;
    write_atomic(path, &bytes).with_context(|| format!("writing {}", path.display()))
}

/// Reads a rollout log from an MCAP file.
pub fn read_log(path: &Path) -> anyhow::Result<formats::mcap_log::RolloutLog> {
    use anyhow::Context;
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    formats::mcap_log::decode(&bytes).with_context(|| format!("decoding {}", path.display()))
}

/// Reads a trajectory CSV file; errors name the file.
pub fn read_trajectory(
    path: &Path,
) -> Result<formats::trajectory_csv::TrajectoryFile, formats::trajectory_csv::CsvError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| {
        formats::trajectory_csv::CsvError::new(&name, 0, "-", format!("cannot read the file: {e}"))
    })?;
    formats::trajectory_csv::parse(&text, &name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_replace_whole_files_and_leave_no_temporaries() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("nested/out.json");
        write_atomic(&path, b"first version, longer").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        let names: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("out.json")]);
    }

    #[test]
    fn outputs_appear_together_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        write_atomic(&out.join("a.json"), b"old").unwrap();
        // A failure after the first file: nothing of the new set appears, the old file stays.
        let failed = write_together(&out, |stage| {
            write_atomic(&stage.join("a.json"), b"new")?;
            write_atomic(&stage.join("b.svg"), b"new")?;
            Err(std::io::Error::other("the figure failed"))
        });
        assert!(failed.is_err());
        let names = |d: &Path| {
            let mut v: Vec<String> = std::fs::read_dir(d)
                .unwrap()
                .map(|e| e.unwrap().file_name().into_string().unwrap())
                .collect();
            v.sort();
            v
        };
        assert_eq!(names(&out), vec!["a.json"]);
        assert_eq!(std::fs::read(out.join("a.json")).unwrap(), b"old");
        // A success: both appear, replacing the old one, and no staging directory is left.
        let written = write_together(&out, |stage| {
            write_atomic(&stage.join("a.json"), b"new")?;
            write_atomic(&stage.join("b.svg"), b"new")
        })
        .unwrap();
        assert_eq!(written, vec![out.join("a.json"), out.join("b.svg")]);
        assert_eq!(names(&out), vec!["a.json", "b.svg"]);
        assert_eq!(std::fs::read(out.join("a.json")).unwrap(), b"new");
    }

    #[test]
    fn a_file_in_the_way_of_the_output_directory_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("taken");
        std::fs::write(&file, b"x").unwrap();
        assert!(check_output_dir(&file).is_err());
        assert!(check_output_dir(&dir.path().join("new/nested")).is_ok());
        assert_eq!(
            std::fs::read_dir(dir.path().join("new/nested"))
                .unwrap()
                .count(),
            0
        );
    }

    #[cfg(unix)]
    #[test]
    fn written_files_have_the_permissions_of_any_new_file() {
        // A file made by File::create gets 0o666 less the umask; so must ours (it used to be
        // the temporary file's 0o600).
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let reference = dir.path().join("reference");
        std::fs::File::create(&reference).unwrap();
        let ours = dir.path().join("ours.json");
        write_atomic(&ours, b"{}").unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&ours), mode(&reference));
    }
}
