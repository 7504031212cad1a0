//! Logs and estimates as JSON files (their serde form).

#![deny(clippy::indexing_slicing)]

use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::{Result, SimError};
use crate::export::{read_text, write_text};

/// Write `value` as JSON to `path`.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string(value).map_err(|source| SimError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    write_text(path, &text)
}

/// Read a JSON document from `path`; the error names the file, line and column.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    serde_json::from_str(&read_text(path)?).map_err(|source| SimError::Json {
        path: path.to_path_buf(),
        source,
    })
}

/// What a run consumed, recorded in the estimate file it writes so that scoring it against
/// another log can be refused ([`InputRecord::check`]).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct InputRecord {
    /// The log's name ([`slam_core::Metadata::name`]).
    pub name: String,
    /// Its number of steps.
    pub steps: usize,
    /// [`slam_core::Log::fingerprint`], 16 hex digits.
    pub fingerprint: String,
}

impl InputRecord {
    /// The record of `log`.
    pub fn of(log: &slam_core::Log) -> Self {
        Self {
            name: log.metadata.name.clone(),
            steps: log.steps.len(),
            fingerprint: format!("{:016x}", log.fingerprint()),
        }
    }

    /// `Ok` when `log` is the input this record describes; otherwise the difference, in
    /// words (`source` names the log).
    pub fn check(&self, log: &slam_core::Log, source: &str) -> std::result::Result<(), String> {
        let other = Self::of(log);
        if other.fingerprint == self.fingerprint {
            return Ok(());
        }
        Err(format!(
            "the estimate was run on `{}` ({} steps, fingerprint {}), and {source} is `{}` ({} steps, fingerprint {}): not the same input",
            self.name, self.steps, self.fingerprint, other.name, other.steps, other.fingerprint
        ))
    }
}

/// An estimate file as `slam run --out` writes it (`estimate.json`): the [`slam_core::Estimate`]'s
/// fields, and `input`, what it was run on. A file without `input` (written by the library,
/// or by an older version) reads with `input: None`; a reader that wants only the estimate
/// can read the same file as a plain [`slam_core::Estimate`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EstimateFile {
    /// The estimate.
    #[serde(flatten)]
    pub estimate: slam_core::Estimate,
    /// What it was run on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input: Option<InputRecord>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_estimate_file_reads_back_and_as_a_plain_estimate() {
        let log = crate::Scenario::Loop.generate(4).unwrap();
        let estimate = slam_core::run_log(&mut crate::DeadReckoning::for_log(&log), &log).unwrap();
        let file = EstimateFile {
            estimate: estimate.clone(),
            input: Some(InputRecord::of(&log)),
        };
        let text = serde_json::to_string(&file).unwrap();
        assert_eq!(serde_json::from_str::<EstimateFile>(&text).unwrap(), file);
        assert_eq!(serde_json::from_str::<slam_core::Estimate>(&text).unwrap(), estimate);
        let plain = serde_json::to_string(&estimate).unwrap();
        assert_eq!(serde_json::from_str::<EstimateFile>(&plain).unwrap().input, None);
        // The same log checks; another seed, or the same log cut short, does not.
        let record = file.input.unwrap();
        assert!(record.check(&log, "loop.json").is_ok());
        let other = crate::Scenario::Loop.generate(5).unwrap();
        let err = record.check(&other, "loop5.json").unwrap_err();
        assert!(err.contains("not the same input"), "{err}");
        let mut short = log.clone();
        short.steps.truncate(100);
        assert!(record.check(&short, "short.json").unwrap_err().contains("100 steps"));
    }
}
