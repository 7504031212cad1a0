//! Helpers shared by the integration tests on the public datasets.

use slam::core::Log;
use slam::sim::datasets::DatasetKind;

/// The dataset `kind` from `$SLAM_DATA_DIR` or `../shared/data`, or `None` (with the reason
/// printed) where the folder is absent, so that the test skips instead of failing on a
/// fresh clone.
pub fn dataset(kind: DatasetKind) -> Option<Log> {
    match slam::core::datasets::dataset_path(kind.default_folder()) {
        Ok(dir) => Some(kind.load(&dir).expect("the dataset loads")),
        Err(reason) => {
            println!("skipping: {reason}");
            None
        }
    }
}
