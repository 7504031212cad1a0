//! Where the public benchmark datasets live.

use std::path::PathBuf;

/// Environment variable that points at the dataset folder.
pub const DATA_DIR_VAR: &str = "SLAM_DATA_DIR";

/// Default dataset folder, relative to the project root: the shared data beside the checkout.
pub const DEFAULT_DATA_DIR: &str = "../shared/data";

/// The dataset folder: `$SLAM_DATA_DIR` when set, else `../shared/data` relative to the
/// current directory.
pub fn data_dir() -> PathBuf {
    std::env::var_os(DATA_DIR_VAR)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(DEFAULT_DATA_DIR))
}

/// A file under the dataset folder, or `None` (with the reason, for a skip message)
/// when it is not there.
pub fn dataset_file(relative: &str) -> Result<PathBuf, String> {
    let path = data_dir().join(relative);
    if path.is_file() {
        Ok(path)
    } else {
        Err(format!(
            "{} not found (set {DATA_DIR_VAR} to the folder holding the public datasets)",
            path.display()
        ))
    }
}
