"""Shared fixtures: the benchmark data folder beside the repository, and the `slam` binary
built from the same sources (the reference the bindings must equal)."""

import os
import pathlib
import shutil

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]


def data_dir() -> pathlib.Path:
    """`$SLAM_DATA_DIR`, else `../shared/data` beside the repository."""
    return pathlib.Path(os.environ.get("SLAM_DATA_DIR", ROOT.parent / "shared" / "data"))


@pytest.fixture
def data_file():
    """A file of the data folder, or a skip that says it is absent."""

    def get(relative: str) -> pathlib.Path:
        path = data_dir() / relative
        if not path.is_file():
            pytest.skip(f"{path} is absent (the data folder is not beside this clone)")
        return path

    return get


@pytest.fixture
def slam_bin() -> pathlib.Path:
    """The `slam` command-line binary: `$SLAM_BIN`, else target/release or target/debug."""
    given = os.environ.get("SLAM_BIN")
    candidates = [pathlib.Path(given)] if given else []
    candidates += [ROOT / "target" / "release" / "slam", ROOT / "target" / "debug" / "slam"]
    for path in candidates:
        if path.is_file():
            return path
    found = shutil.which("slam")
    if found:
        return pathlib.Path(found)
    pytest.skip("no slam binary (set SLAM_BIN or run `cargo build --release`)")
