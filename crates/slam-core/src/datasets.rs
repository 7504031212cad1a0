//! Where the public benchmark datasets live.
//!
//! The files are not part of this repository. They are read from the folder named by
//! `$SLAM_DATA_DIR`, or else from `../shared/data` beside the project root, found by
//! walking up from the current directory (so tests, which cargo runs from each crate's
//! folder, and the CLI, run from the project root, find the same folder).

use std::path::{Path, PathBuf};

/// Environment variable that points at the dataset folder.
pub const DATA_DIR_VAR: &str = "SLAM_DATA_DIR";

/// Default dataset folder, relative to the project root.
pub const DEFAULT_DATA_DIR: &str = "../shared/data";

/// The dataset folder: `$SLAM_DATA_DIR` when set; else the first `A/../shared/data` that
/// exists for `A` the current directory or one of its ancestors; else `../shared/data`.
pub fn data_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os(DATA_DIR_VAR) {
        return PathBuf::from(dir);
    }
    let cwd = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
    find_upwards(&cwd).unwrap_or_else(|| PathBuf::from(DEFAULT_DATA_DIR))
}

fn find_upwards(start: &Path) -> Option<PathBuf> {
    start
        .ancestors()
        .map(|a| a.join(DEFAULT_DATA_DIR))
        .find(|candidate| candidate.is_dir())
}

/// A file or folder under the dataset folder, or the reason it is not available (for a
/// test's skip message or a CLI error).
pub fn dataset_path(relative: &str) -> Result<PathBuf, String> {
    let path = data_dir().join(relative);
    if path.exists() {
        Ok(path)
    } else {
        Err(format!(
            "{} not found (set {DATA_DIR_VAR} to the folder holding the public datasets)",
            path.display()
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_files_are_reported_with_the_variable_to_set() {
        let err = dataset_path("no/such/file.g2o").unwrap_err();
        assert!(err.contains("no/such/file.g2o") && err.contains(DATA_DIR_VAR), "{err}");
    }

    #[test]
    fn finds_the_shared_folder_from_a_nested_directory() {
        let root = std::env::temp_dir().join(format!("slam-datasets-test-{}", std::process::id()));
        let nested = root.join("project/crates/slam-x");
        std::fs::create_dir_all(&nested).unwrap();
        std::fs::create_dir_all(root.join("shared/data")).unwrap();
        let found = find_upwards(&nested).unwrap();
        assert_eq!(
            found.canonicalize().unwrap(),
            root.join("shared/data").canonicalize().unwrap()
        );
        std::fs::remove_dir_all(&root).unwrap();
    }
}
