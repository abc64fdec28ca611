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
    /// The caller asked the work to end (the page's Stop, a newer Generate); nothing failed.
    #[error("stopped")]
    Stopped,
    /// The GPU device went away (a driver reset, a GPU process crash, a faulted kernel): work on
    /// it cannot go on, and a new device must be made.
    #[error("device lost: {0}")]
    DeviceLost(String),
    /// Something outside the library failed where it should not (a browser call, a callback
    /// that threw): a bug or an environment problem, not the caller's input.
    #[error("{0}")]
    Internal(String),
}

/// What kind of failure an [`Error`] is: what callers match on (the page tells a Stop from a
/// failure, and a lost device from a bad request, by this, never by the message). The page's
/// TypeScript copy is generated from [`ErrorKind::ALL`] (`web/src/generated/error_kind.ts`, kept
/// equal by a test).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorKind {
    Io,
    Gltf,
    Asset,
    InvalidInput,
    Render,
    Stopped,
    DeviceLost,
    Internal,
}

impl ErrorKind {
    pub const ALL: [ErrorKind; 8] = [
        ErrorKind::Io,
        ErrorKind::Gltf,
        ErrorKind::Asset,
        ErrorKind::InvalidInput,
        ErrorKind::Render,
        ErrorKind::Stopped,
        ErrorKind::DeviceLost,
        ErrorKind::Internal,
    ];

    /// `web/src/generated/error_kind.ts`: the kinds as a TypeScript union and list.
    pub fn typescript() -> String {
        let names: Vec<String> = Self::ALL.iter().map(|k| format!("'{}'", k.name())).collect();
        format!(
            "// Generated from crates/giraf-core/src/error.rs (`ErrorKind::typescript`); do not edit. The test\n\
             // `error::tests::the_page_error_kinds_are_the_rust_ones` keeps it equal.\n\
             /** What kind of failure an error from the wasm is (its `kind` property). */\n\
             export type ErrorKind = {};\n\n\
             export const ERROR_KINDS: readonly ErrorKind[] = [{}];\n",
            names.join(" | "),
            names.join(", ")
        )
    }

    /// The name the page sees (`error.kind` in JavaScript).
    pub fn name(self) -> &'static str {
        match self {
            ErrorKind::Io => "io",
            ErrorKind::Gltf => "gltf",
            ErrorKind::Asset => "asset",
            ErrorKind::InvalidInput => "invalid_input",
            ErrorKind::Render => "render",
            ErrorKind::Stopped => "stopped",
            ErrorKind::DeviceLost => "device_lost",
            ErrorKind::Internal => "internal",
        }
    }
}

impl Error {
    pub fn kind(&self) -> ErrorKind {
        match self {
            Error::Io { .. } => ErrorKind::Io,
            Error::Gltf { .. } => ErrorKind::Gltf,
            Error::Asset { .. } => ErrorKind::Asset,
            Error::InvalidInput(_) => ErrorKind::InvalidInput,
            Error::Render(_) => ErrorKind::Render,
            Error::Stopped => ErrorKind::Stopped,
            Error::DeviceLost(_) => ErrorKind::DeviceLost,
            Error::Internal(_) => ErrorKind::Internal,
        }
    }

    pub fn internal(msg: impl Into<String>) -> Self {
        Error::Internal(msg.into())
    }

    /// A failed tensor read or kernel launch: a poisoned device is a lost one (every later
    /// operation on it fails too); anything else is the backend's own failure.
    pub fn from_execution(e: burn::tensor::ExecutionError, what: &str) -> Self {
        match e {
            burn::tensor::ExecutionError::DevicePoisoned { reason } => {
                Error::DeviceLost(format!("{what}: {reason}"))
            }
            other => Error::Internal(format!("{what}: {other}")),
        }
    }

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

#[cfg(test)]
mod tests {
    use super::*;

    /// The page matches errors by kind: its TypeScript copy of the kinds is generated from this
    /// enum, and must be the committed one (`GIRAF_WRITE_GENERATED=1` rewrites it).
    #[test]
    fn the_page_error_kinds_are_the_rust_ones() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../web/src/generated/error_kind.ts");
        let want = ErrorKind::typescript();
        if std::env::var_os("GIRAF_WRITE_GENERATED").is_some() {
            write_file(path, want.as_bytes()).unwrap();
        }
        let have = std::fs::read_to_string(path).unwrap_or_default();
        assert_eq!(have, want, "{path} is stale: run with GIRAF_WRITE_GENERATED=1");
        for kind in ErrorKind::ALL {
            let json = serde_json::to_string(&kind).unwrap();
            assert_eq!(json, format!("\"{}\"", kind.name()));
        }
    }

    #[test]
    fn every_error_has_its_kind() {
        let cases = [
            (Error::io("f", std::io::Error::other("x")), ErrorKind::Io),
            (Error::gltf("g.glb", "x"), ErrorKind::Gltf),
            (Error::asset("a", "x"), ErrorKind::Asset),
            (Error::invalid("x"), ErrorKind::InvalidInput),
            (Error::Render("x".into()), ErrorKind::Render),
            (Error::Stopped, ErrorKind::Stopped),
            (Error::DeviceLost("x".into()), ErrorKind::DeviceLost),
            (Error::internal("x"), ErrorKind::Internal),
        ];
        assert_eq!(cases.len(), ErrorKind::ALL.len());
        for (e, k) in cases {
            assert_eq!(e.kind(), k, "{e}");
        }
        let poisoned = burn::tensor::ExecutionError::DevicePoisoned { reason: "fault".into() };
        let e = Error::from_execution(poisoned, "reading back");
        assert_eq!(e.kind(), ErrorKind::DeviceLost);
        assert!(e.to_string().contains("reading back: fault"), "{e}");
        let other = Error::from_execution(burn::tensor::ExecutionError::generic("x"), "r");
        assert_eq!(other.kind(), ErrorKind::Internal);
    }
}
