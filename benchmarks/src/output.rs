//! Checked writes to stdout and stderr: a closed pipe or a full disk (`rat-bench rollout --json >
//! /dev/full`) ends the command with [`BenchError::Output`] (exit code 6) instead of the panic of
//! `println!`.

use crate::error::BenchError;
use std::io::Write;

fn write(stream: &'static str, text: &str) -> Result<(), BenchError> {
    let result = if stream == "stdout" {
        let mut o = std::io::stdout().lock();
        o.write_all(text.as_bytes()).and_then(|()| o.flush())
    } else {
        let mut o = std::io::stderr().lock();
        o.write_all(text.as_bytes()).and_then(|()| o.flush())
    };
    result.map_err(|source| BenchError::Output { stream, source })
}

/// Writes `text` to stdout as it is.
///
/// # Errors
/// [`BenchError::Output`] when stdout cannot be written.
pub fn out(text: &str) -> Result<(), BenchError> {
    write("stdout", text)
}

/// Writes `line` and a newline to stdout.
///
/// # Errors
/// [`BenchError::Output`] when stdout cannot be written.
pub fn outln(line: &str) -> Result<(), BenchError> {
    write("stdout", &format!("{line}\n"))
}

/// Writes `rat-bench: <message>` to stderr (a note on what was written, a warning).
///
/// # Errors
/// [`BenchError::Output`] when stderr cannot be written.
pub fn note(message: &str) -> Result<(), BenchError> {
    write("stderr", &format!("rat-bench: {message}\n"))
}

/// Writes `rat-bench: warning: <message>` to stderr.
///
/// # Errors
/// [`BenchError::Output`] when stderr cannot be written.
pub fn warn(message: &str) -> Result<(), BenchError> {
    note(&format!("warning: {message}"))
}
