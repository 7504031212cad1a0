//! State files: an estimator's checkpoint in a versioned JSON envelope, written atomically.
//!
//! A [`StateFile`] is `{"format": "slam-state", "version": N, "backend": "ekf", "steps": K,
//! "payload": {...}}`: the payload is the back end's own state (see
//! [`crate::online::Checkpoint`]); `version` is the layout version of that payload, so a file
//! of another layout is refused with a message instead of being misread.
//!
//! Numbers are exact: serde_json writes the shortest decimal that parses back to the same
//! `f64` (Ryu, Adams, PLDI 2018) and this crate enables serde_json's `float_roundtrip`
//! parser, so every finite `f64` comes back bit for bit. JSON has no NaN or infinity; a state
//! holding one cannot be written (the encoder checks the bytes parse back before they replace
//! a file).
//!
//! [`write_atomic`] replaces a file the way databases do (write a temporary file in the same
//! directory, `fsync` it, `rename` it over the target, `fsync` the directory; see the SQLite
//! notes on atomic commit and Pillai et al., *All file systems are not created equal*, OSDI
//! 2014): a crash at any point leaves either the old file or the new one, never a mix.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result};

/// The `format` field of every state file.
pub const STATE_FORMAT: &str = "slam-state";

/// A back end's checkpoint with what identifies it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateFile<P> {
    /// Always [`STATE_FORMAT`].
    pub format: String,
    /// Layout version of `payload` (the back end's [`crate::online::Checkpoint::STATE_VERSION`]).
    pub version: u32,
    /// Name of the back end that wrote it ([`crate::OnlineSlam::name`]).
    pub backend: String,
    /// Number of steps the estimator had consumed when it was saved: where to resume a log.
    pub steps: u64,
    /// The back end's state.
    pub payload: P,
}

/// The identifying fields of a state file, read without its payload (to pick the back end
/// that reads the rest).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct StateHeader {
    /// See [`StateFile::format`].
    pub format: String,
    /// See [`StateFile::version`].
    pub version: u32,
    /// See [`StateFile::backend`].
    pub backend: String,
    /// See [`StateFile::steps`].
    pub steps: u64,
}

/// What a reader expects of a state file.
#[derive(Debug, Clone, Copy)]
pub struct Expected<'a> {
    /// Back-end names whose files the reader understands.
    pub backends: &'a [&'a str],
    /// The payload layout version it reads.
    pub version: u32,
}

fn state_error(source: &str, reason: impl Into<String>) -> CoreError {
    CoreError::StateFile {
        path: source.to_string(),
        reason: reason.into(),
    }
}

impl StateHeader {
    /// Parse the header of the state file `bytes` (`source` names them in errors) and check
    /// that it is a state file.
    pub fn parse(bytes: &[u8], source: &str) -> Result<Self> {
        #[derive(Deserialize)]
        struct Probe {
            format: Option<String>,
        }
        let probe: Probe = serde_json::from_slice(bytes).map_err(|e| state_error(source, format!("not JSON: {e}")))?;
        match probe.format.as_deref() {
            Some(STATE_FORMAT) => {}
            Some(other) => {
                return Err(state_error(
                    source,
                    format!("format is `{other}`, not `{STATE_FORMAT}`"),
                ));
            }
            None => {
                return Err(state_error(
                    source,
                    format!("no `format` field: not a {STATE_FORMAT} file"),
                ));
            }
        }
        // Unknown fields (the payload) are skipped.
        serde_json::from_slice(bytes).map_err(|e| state_error(source, e.to_string()))
    }

    /// Check the back end and version against what the reader expects.
    pub fn check(&self, source: &str, expected: Expected<'_>) -> Result<()> {
        if !expected.backends.contains(&self.backend.as_str()) {
            return Err(state_error(
                source,
                format!(
                    "written by back end `{}`, this reader takes {}",
                    self.backend,
                    expected.backends.join(", ")
                ),
            ));
        }
        if self.version != expected.version {
            return Err(state_error(
                source,
                format!(
                    "`{}` state version {}, this build reads version {}",
                    self.backend, self.version, expected.version
                ),
            ));
        }
        Ok(())
    }
}

impl<P: Serialize + DeserializeOwned> StateFile<P> {
    /// A state file of `backend` at version `version` after `steps` steps.
    pub fn new(backend: &str, version: u32, steps: u64, payload: P) -> Self {
        Self {
            format: STATE_FORMAT.into(),
            version,
            backend: backend.into(),
            steps,
            payload,
        }
    }

    /// The JSON bytes, checked to decode again (a NaN or infinity, which JSON cannot hold,
    /// is an error here rather than a file that cannot be read later).
    pub fn encode(&self) -> Result<Vec<u8>> {
        let what = format!("new `{}` state", self.backend);
        let bytes = serde_json::to_vec(self).map_err(|e| state_error(&what, e.to_string()))?;
        Self::decode(
            &bytes,
            &what,
            Expected {
                backends: &[self.backend.as_str()],
                version: self.version,
            },
        )
        .map_err(|e| state_error(&what, format!("does not read back ({e}); a non-finite number?")))?;
        Ok(bytes)
    }

    /// Decode a state file, refusing another format, back end or version with a message
    /// that says which.
    pub fn decode(bytes: &[u8], source: &str, expected: Expected<'_>) -> Result<Self> {
        StateHeader::parse(bytes, source)?.check(source, expected)?;
        serde_json::from_slice(bytes).map_err(|e| state_error(source, format!("payload: {e}")))
    }
}

/// Read a whole state file.
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| state_error(&path.display().to_string(), e.to_string()))
}

/// Replace `path` by `bytes` atomically; see [`write_atomic_with`].
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |file| file.write_all(bytes))
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// A temporary name next to `path`: `.NAME.tmp-PID-N`.
fn temporary_path(path: &Path) -> Result<PathBuf> {
    let name = path
        .file_name()
        .ok_or_else(|| state_error(&path.display().to_string(), "not a file name"))?;
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let temp = format!(".{}.tmp-{}-{n}", name.to_string_lossy(), std::process::id());
    Ok(path.with_file_name(temp))
}

/// Replace `path` atomically by what `write` puts into a fresh file: `write` fills a
/// temporary file in the same directory, which is flushed to disk (`fsync`) and renamed over
/// `path`; then the directory is flushed so the rename itself is durable. When anything
/// fails, the temporary file is removed and `path` is untouched (it is never opened for
/// writing). Errors are the state-file kind ([`CoreError::StateFile`]); [`replace_file`] is
/// the same for any output file, with I/O errors.
pub fn write_atomic_with(path: &Path, write: impl FnOnce(&mut File) -> std::io::Result<()>) -> Result<()> {
    replace_file(path, write).map_err(|e| state_error(&path.display().to_string(), e.to_string()))
}

/// Replace the output file `path` by `bytes` atomically ([`replace_file`]).
pub fn write_file(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    replace_file(path, |file| file.write_all(bytes))
}

/// [`write_atomic_with`] for any output file: the error is the I/O error of the stage that
/// failed (creating the temporary file, writing, `fsync`, renaming), its message prefixed with
/// the stage.
pub fn replace_file(path: &Path, write: impl FnOnce(&mut File) -> std::io::Result<()>) -> std::io::Result<()> {
    let temp =
        temporary_path(path).map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e.to_string()))?;
    let fail = |stage: &str, e: std::io::Error| {
        // Best effort: the temporary file may not exist yet.
        let _ = std::fs::remove_file(&temp);
        std::io::Error::new(e.kind(), format!("{stage}: {e}"))
    };
    let mut file = File::options()
        .write(true)
        .create_new(true)
        .open(&temp)
        .map_err(|e| fail("create temporary file", e))?;
    write(&mut file).map_err(|e| fail("write", e))?;
    file.sync_all().map_err(|e| fail("fsync", e))?;
    drop(file);
    std::fs::rename(&temp, path).map_err(|e| fail("rename", e))?;
    sync_directory(path).map_err(|e| std::io::Error::new(e.kind(), format!("fsync directory: {e}")))
}

/// Flush the directory entry of `path` (the rename) to disk. Only Unix can open a directory
/// for this; elsewhere the rename is left to the file system.
fn sync_directory(path: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        File::open(dir)?.sync_all()
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use proptest::prelude::*;

    fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("slam-persist-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn atomic_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = scratch_dir("replace");
        let path = dir.join("state.json");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second, longer").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second, longer");
        assert_eq!(entries(&dir), vec!["state.json".to_string()]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_write_leaves_the_previous_file_intact() {
        let dir = scratch_dir("fail");
        let path = dir.join("state.json");
        write_atomic(&path, b"{\"good\": 1}").unwrap();
        // The writer dies half way: part of the new content is in the temporary file.
        let err = write_atomic_with(&path, |f| {
            f.write_all(b"{\"half")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert!(
            matches!(&err, CoreError::StateFile { path: p, reason } if p.ends_with("state.json") && reason.contains("disk full")),
            "{err}"
        );
        assert_eq!(std::fs::read(&path).unwrap(), b"{\"good\": 1}");
        assert_eq!(entries(&dir), vec!["state.json".to_string()], "temporary removed");
        // A directory that does not exist: an error naming the file, nothing created.
        let missing = dir.join("no/such/dir/state.json");
        let err = write_atomic(&missing, b"x").unwrap_err().to_string();
        assert!(err.contains("no/such/dir/state.json"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_target_is_never_opened_for_writing() {
        // A read-only target cannot be opened for writing, yet it is replaced: the new
        // content goes to a new file that is renamed over it.
        let dir = scratch_dir("readonly");
        let path = dir.join("state.json");
        std::fs::write(&path, b"old").unwrap();
        let mut perms = std::fs::metadata(&path).unwrap().permissions();
        perms.set_readonly(true);
        std::fs::set_permissions(&path, perms).unwrap();
        write_atomic(&path, b"new").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    struct Payload {
        values: Vec<f64>,
    }

    const EXPECT: Expected<'static> = Expected {
        backends: &["ekf"],
        version: 2,
    };

    #[test]
    fn the_envelope_refuses_other_formats_back_ends_and_versions() {
        let file = StateFile::new(
            "ekf",
            2,
            7,
            Payload {
                values: vec![0.1, -3.5],
            },
        );
        let bytes = file.encode().unwrap();
        assert_eq!(StateFile::<Payload>::decode(&bytes, "s.json", EXPECT).unwrap(), file);
        let header = StateHeader::parse(&bytes, "s.json").unwrap();
        assert_eq!((header.backend.as_str(), header.version, header.steps), ("ekf", 2, 7));

        let other_backend = StateFile::new("graph", 2, 7, file.payload.clone()).encode().unwrap();
        let err = StateFile::<Payload>::decode(&other_backend, "s.json", EXPECT)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("s.json") && err.contains("`graph`") && err.contains("ekf"),
            "{err}"
        );

        let old = StateFile::new("ekf", 1, 7, file.payload.clone()).encode().unwrap();
        let err = StateFile::<Payload>::decode(&old, "s.json", EXPECT)
            .unwrap_err()
            .to_string();
        assert!(err.contains("version 1") && err.contains("reads version 2"), "{err}");

        let err = StateFile::<Payload>::decode(br#"{"steps": []}"#, "log.json", EXPECT)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("log.json") && err.contains("not a slam-state file"),
            "{err}"
        );
        let err = StateFile::<Payload>::decode(b"{\"format\": \"slam-state\", ", "cut.json", EXPECT)
            .unwrap_err()
            .to_string();
        assert!(err.contains("cut.json"), "{err}");
        let bad_payload = br#"{"format":"slam-state","version":2,"backend":"ekf","steps":1,"payload":{"values":"x"}}"#;
        let err = StateFile::<Payload>::decode(bad_payload, "p.json", EXPECT)
            .unwrap_err()
            .to_string();
        assert!(err.contains("payload"), "{err}");
    }

    #[test]
    fn a_non_finite_number_cannot_be_saved() {
        let file = StateFile::new(
            "ekf",
            2,
            0,
            Payload {
                values: vec![1.0, f64::NAN],
            },
        );
        let err = file.encode().unwrap_err().to_string();
        assert!(err.contains("non-finite"), "{err}");
    }

    #[test]
    fn extreme_floats_round_trip_exactly() {
        let values = vec![
            0.0,
            -0.0,
            f64::MIN_POSITIVE,
            f64::MIN_POSITIVE / 3.0, // subnormal
            f64::from_bits(1),       // smallest subnormal
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            0.1 + 0.2,
            std::f64::consts::PI,
            1.0 / 3.0,
            2.0f64.powi(53) + 2.0,
        ];
        let bytes = StateFile::new("ekf", 2, 0, Payload { values: values.clone() })
            .encode()
            .unwrap();
        let back = StateFile::<Payload>::decode(&bytes, "x", EXPECT).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back.payload.values), bits(&values));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// Any finite f64 (drawn by bit pattern, so every exponent is covered) survives
        /// the state file bit for bit.
        #[test]
        fn every_finite_float_round_trips(bits in proptest::collection::vec(any::<u64>(), 1..32)) {
            let values: Vec<f64> = bits.iter().map(|b| f64::from_bits(*b)).filter(|v| v.is_finite()).collect();
            let bytes = StateFile::new("ekf", 2, 0, Payload { values: values.clone() }).encode().unwrap();
            let back = StateFile::<Payload>::decode(&bytes, "x", EXPECT).unwrap();
            let got: Vec<u64> = back.payload.values.iter().map(|v| v.to_bits()).collect();
            let want: Vec<u64> = values.iter().map(|v| v.to_bits()).collect();
            prop_assert_eq!(got, want);
        }
    }
}
