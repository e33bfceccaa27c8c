//! Whole-or-nothing file output: a reader never sees a half-written file.

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};

/// Writes `bytes` to `path` atomically: to a temporary file in the same folder, flushed to
/// disk, then renamed over `path`. The folder is created if missing. On any error the
/// temporary file is removed and `path` is left as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let (dir, name) = folder_and_name(path, "output path")?;
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|source| Error::Io {
        path: dir.clone(),
        source,
    })?;
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    Ok(())
}

/// Fills the output folder `dir` whole or not at all: `fill` writes into a fresh temporary
/// folder beside it; on success an earlier `dir` is removed and the temporary folder renamed
/// into its place, on failure the temporary folder is removed and an earlier `dir` is left as
/// it was — never a mix of two runs, never half of one.
pub fn fill_dir_atomically<T>(dir: &Path, fill: impl FnOnce(&Path) -> Result<T>) -> Result<T> {
    let io = |path: &Path, source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let (parent, name) = folder_and_name(dir, "output folder")?;
    std::fs::create_dir_all(&parent).map_err(|e| io(&parent, e))?;
    let tmp = parent.join(format!(".{name}.partial{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| io(&tmp, e))?;
    let value = match fill(&tmp) {
        Ok(v) => v,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
    };
    if dir.exists() {
        if let Err(e) = std::fs::remove_dir_all(dir) {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(io(dir, e));
        }
    }
    std::fs::rename(&tmp, dir).map_err(|e| io(dir, e))?;
    Ok(value)
}

/// The folder `path` is in (`.` for a bare name) and its last component; `what` names it in
/// the error when it has none (`/`, `..`).
fn folder_and_name(path: &Path, what: &str) -> Result<(std::path::PathBuf, String)> {
    let name = path
        .file_name()
        .ok_or_else(|| Error::InvalidArgument {
            name: what.into(),
            message: format!("`{}` has no name to write to", path.display()),
        })?
        .to_string_lossy()
        .into_owned();
    let folder = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    Ok((folder, name))
}
