//! The crate's one error type. Every variant names what was being read and what was wrong with it,
//! so a user who hands us a bad file gets told which file and why, never a panic.
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A glTF/GLB file (or byte buffer) is malformed or does not follow the giraf conventions.
    #[error("glTF {source_name}: {problem}")]
    Gltf { source_name: String, problem: String },
    /// A source asset (wheel, OBJ, rig JSON, npz) is missing, corrupt or not what we expect.
    #[error("asset {path}: {problem}")]
    Asset { path: String, problem: String },
    /// A value handed in by the caller is out of range, NaN, empty or inconsistent.
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// The GPU renderer could not be set up or failed.
    #[error("render: {0}")]
    Render(String),
}

impl Error {
    pub fn gltf(source_name: impl Into<String>, problem: impl Into<String>) -> Self {
        Error::Gltf { source_name: source_name.into(), problem: problem.into() }
    }
    pub fn asset(path: impl Into<String>, problem: impl Into<String>) -> Self {
        Error::Asset { path: path.into(), problem: problem.into() }
    }
    pub fn invalid(msg: impl Into<String>) -> Self {
        Error::InvalidInput(msg.into())
    }
    pub fn io(path: impl Into<String>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }

    /// This error as invalid input, with `context` in front ("share link: …"), without
    /// repeating "invalid input:" when it already is one.
    pub fn context(self, context: &str) -> Self {
        match self {
            Error::InvalidInput(m) => Error::InvalidInput(format!("{context}: {m}")),
            other => Error::InvalidInput(format!("{context}: {other}")),
        }
    }
}

/// Reads a whole file, naming it in the error.
#[cfg(not(target_arch = "wasm32"))]
pub fn read_file(path: impl AsRef<std::path::Path>) -> Result<Vec<u8>> {
    let path = path.as_ref();
    std::fs::read(path).map_err(|e| Error::io(path.display().to_string(), e))
}

/// Writes a whole file (creating parent folders), naming it in the error. The bytes go to a
/// temporary file beside it that is then renamed over it, so a process killed mid-write leaves
/// the old file or the new one, never a truncated one (training and corpus runs are resumed
/// from what they wrote).
#[cfg(not(target_arch = "wasm32"))]
pub fn write_file(path: impl AsRef<std::path::Path>, bytes: &[u8]) -> Result<()> {
    let path = path.as_ref();
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir.display().to_string(), e))?;
        }
    }
    let Some(name) = path.file_name() else {
        return Err(Error::invalid(format!("{}: not a file name", path.display())));
    };
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp-{}", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    std::fs::write(&tmp, bytes).map_err(|e| Error::io(path.display().to_string(), e))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path.display().to_string(), e)
    })
}
