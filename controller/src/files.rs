//! Writing output files without losing data: an output that is one of the run's inputs is
//! refused before anything is written, and whole-file outputs (models, CSV demonstrations,
//! plots, summaries) are written to a temporary file beside the target and renamed over it, so a
//! crash or a full disk never leaves half a file where a good one was.

use std::io::Write;
use std::path::{Path, PathBuf};

/// An output path that resolves to an input of the same run.
#[derive(Debug, thiserror::Error)]
#[error("{flag} {}: this is also {what} ({}); refusing to overwrite an input — choose another output path", .output.display(), .input.display())]
pub struct ClobberError {
    /// The output flag (e.g. `--output`).
    pub flag: String,
    /// The output path as given.
    pub output: PathBuf,
    /// What the input is (e.g. `the demonstration of style a`).
    pub what: String,
    /// The input path as given.
    pub input: PathBuf,
}

/// The path as the file system resolves it: canonical if it exists; else its canonical parent
/// joined with its file name (an output that does not exist yet); else as given.
fn resolved(p: &Path) -> PathBuf {
    if let Ok(c) = std::fs::canonicalize(p) {
        return c;
    }
    let parent = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    match (std::fs::canonicalize(parent), p.file_name()) {
        (Ok(d), Some(n)) => d.join(n),
        _ => p.to_path_buf(),
    }
}

/// True when `a` and `b` name the same file (after resolving `.`/`..`, symbolic links and
/// relative paths; hard links to one file count as the same when both exist).
pub fn same_file(a: &Path, b: &Path) -> bool {
    if resolved(a) == resolved(b) {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    false
}

/// Refuses `output` (given with flag `flag`) when it is the same file as one of `inputs`
/// (`(what it is, path)` pairs).
pub fn check_not_input<'a>(
    flag: &str,
    output: &Path,
    inputs: impl IntoIterator<Item = (String, &'a Path)>,
) -> Result<(), ClobberError> {
    for (what, input) in inputs {
        if same_file(output, input) {
            return Err(ClobberError {
                flag: flag.to_string(),
                output: output.to_path_buf(),
                what,
                input: input.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically: into a temporary file in the same directory, synced,
/// then renamed over `path`. On error `path` is untouched and the temporary file removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "output".into());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_output_that_is_an_input_is_refused_in_any_spelling() {
        let d = tempfile::tempdir().unwrap();
        let input = d.path().join("in.csv");
        std::fs::write(&input, "keep").unwrap();
        let sub = d.path().join("sub");
        std::fs::create_dir(&sub).unwrap();
        for spelling in [input.clone(), sub.join("../in.csv"), d.path().join("./in.csv")] {
            let e = check_not_input("-o", &spelling, [("the demonstration".to_string(), input.as_path())]).unwrap_err();
            assert!(e.to_string().contains("refusing to overwrite an input"), "{e}");
        }
        #[cfg(unix)]
        {
            let link = d.path().join("link.csv");
            std::os::unix::fs::symlink(&input, &link).unwrap();
            assert!(same_file(&link, &input));
        }
        let other = d.path().join("out.csv");
        assert!(check_not_input("-o", &other, [("the demonstration".to_string(), input.as_path())]).is_ok());
        assert_eq!(std::fs::read_to_string(&input).unwrap(), "keep");
    }

    #[test]
    fn an_atomic_write_replaces_the_file_whole_and_leaves_no_temporary() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("m.toml");
        std::fs::write(&p, "old").unwrap();
        write_atomic(&p, b"new contents").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new contents");
        let names: Vec<_> = std::fs::read_dir(d.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "{names:?}");
        // A directory that does not exist: an error, nothing written.
        assert!(write_atomic(&d.path().join("missing/m.toml"), b"x").is_err());
    }
}
