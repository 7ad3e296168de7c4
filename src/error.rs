//! The crate's one error type, grouped by area. Every message is one sentence that says what to do.

use std::path::PathBuf;

/// Anything that stops a command.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A flag or config-file value is impossible.
    #[error("{0}")]
    Config(String),
    /// The environment could not be made.
    #[error(transparent)]
    Env(#[from] iterdiayn_envs::EnvError),
    /// The requested device is not available.
    #[error("{0}")]
    Device(String),
    /// A checkpoint is missing, unreadable or does not fit.
    #[error("{0}")]
    Checkpoint(String),
    /// A value of training (a loss, an action, a weight) is not finite; the text names it.
    #[error("training diverged: {0}")]
    Diverged(String),
    /// A stop signal ended the run after its checkpoint was written; the text says how to go on.
    #[error("{message}")]
    Stopped {
        /// The signal's number (SIGINT 2, SIGTERM 15).
        signal: i32,
        /// What was saved and how to resume.
        message: String,
    },
    /// A file or folder could not be read or written.
    #[error("cannot {action} {path}: {}", os_reason(source))]
    Io {
        /// What was being done, e.g. "write".
        action: &'static str,
        /// The path involved.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
}

impl Error {
    /// An I/O error at `path`.
    pub fn io(action: &'static str, path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Error {
        let path = path.into();
        move |source| Error::Io { action, path, source }
    }
}

/// The operating system's reason for `e` as the middle of a sentence: "no such file or
/// directory", not the standard library's "No such file or directory (os error 2)", whose code
/// tells a reader nothing the words do not.
pub fn os_reason(e: &std::io::Error) -> String {
    let text = e.to_string();
    let Some(code) = e.raw_os_error() else { return text };
    let text = text.strip_suffix(&format!(" (os error {code})")).unwrap_or(&text);
    // The system's words start with a capital only because they start its sentence.
    let mut chars = text.chars();
    match chars.next() {
        Some(first) => first.to_lowercase().chain(chars).collect(),
        None => String::new(),
    }
}

/// What a setting of an unsigned whole type takes, in the words every refusal of a wrong kind of
/// value uses (config and plan files here, flags in `cli`).
pub const WHOLE_NUMBER: &str = "a whole number, 0 or more";

/// What a setting of a floating-point type takes, in the same words.
pub const NUMBER: &str = "a number";

/// `value` refused for `flag`, which takes `wanted` ([`WHOLE_NUMBER`] or [`NUMBER`]): as too large
/// where it is digits alone (so a number of the kind, past its range), else as not of the kind.
/// The one sentence of flags and swept settings alike.
pub fn wrong_kind(flag: &str, value: &str, wanted: &str) -> String {
    if !value.is_empty() && value.bytes().all(|b| b.is_ascii_digit()) {
        format!("{flag} {value} is too large a number for it")
    } else {
        format!("{flag} takes {wanted}, not '{value}'")
    }
}

/// A TOML reader's complaint as one line: the parser's message may run over several ("invalid
/// array" and, beneath it, "expected `]`"), which would break the one sentence an error is. The
/// names of Rust's number types that it expected are said in words.
pub fn toml_reason(e: &toml::de::Error) -> String {
    let lines: Vec<&str> = e.message().lines().map(str::trim).filter(|l| !l.is_empty()).collect();
    let words = [
        ("usize", WHOLE_NUMBER),
        ("u64", WHOLE_NUMBER),
        ("u32", WHOLE_NUMBER),
        ("i64", "a whole number"),
        ("f64", NUMBER),
        ("f32", NUMBER),
    ];
    words.iter().fold(lines.join(": "), |reason, (rust, said)| {
        reason.replace(&format!("expected {rust}"), &format!("expected {said}"))
    })
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_os_reason_reads_as_the_middle_of_a_sentence() {
        let gone = std::fs::read("/nonexistent/iterdiayn-gpu").unwrap_err();
        let said = Error::io("read", "/nonexistent/iterdiayn-gpu")(gone).to_string();
        assert_eq!(said, "cannot read /nonexistent/iterdiayn-gpu: no such file or directory");
        // A reason that is not the system's is kept as it is, its capitals too.
        let ours = std::io::Error::other("MuJoCo's file is a pipe");
        assert_eq!(os_reason(&ours), "MuJoCo's file is a pipe");
        let denied = std::io::Error::from_raw_os_error(libc::EACCES);
        assert_eq!(os_reason(&denied), "permission denied");
    }
}
