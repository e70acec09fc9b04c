//! Off-line commands of `hikd` as library functions (JSON in, JSON out), so that the binary
//! stays thin and tests can drive the same code. Cold paths: they allocate freely.

pub mod capsules;
pub mod drive;
pub mod fit;
pub mod hqp;
pub mod kinematics;
pub mod matrix;
pub mod meshes;
pub mod plot;
pub mod simulate;

/// The text of an input file and how errors name it.
pub(crate) fn read_input(path: &std::path::Path) -> Result<(String, String), OfflineError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| OfflineError::Io { file: file.clone(), reason: e.to_string() })?;
    Ok((text, file))
}

/// JSON text as a document, or an input error at `$`.
pub(crate) fn json_doc(text: &str, file: &str) -> Result<serde_json::Value, OfflineError> {
    serde_json::from_str(text).map_err(|e| input_err(file, "$", format!("not JSON: {e}")))
}

/// An [`OfflineError::Input`] for `file` at JSON path `key`.
pub(crate) fn input_err(
    file: &str,
    key: impl Into<String>,
    reason: impl Into<String>,
) -> OfflineError {
    OfflineError::Input { file: file.to_owned(), key: key.into(), reason: reason.into() }
}

/// Why an off-line command failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OfflineError {
    /// The input file could not be read.
    #[error("{file}: cannot read: {reason}")]
    Io {
        /// File name.
        file: String,
        /// OS error.
        reason: String,
    },
    /// The input is not JSON, or not of the expected schema.
    #[error("{file}: {key}: {reason}")]
    Input {
        /// File name.
        file: String,
        /// JSON path of the bad value.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// The robot model could not be read.
    #[error(transparent)]
    Urdf(#[from] crate::model::UrdfError),
}
