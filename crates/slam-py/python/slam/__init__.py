"""SLAM toolkit: EKF SLAM, FastSLAM and graph SLAM with swappable data association.

The numbers are those of the Rust crates of this repository (``slam`` and its members): this
package is a thin layer over it, built with PyO3. See ``README.md`` of the repository.
"""

from ._slam import (
    Filter,
    Graph,
    Log,
    Marginals,
    OptimizeResult,
    RunResult,
    SlamError,
    Values,
    __version__,
    chi_square_bounds,
    evaluate,
    load_dataset,
    marginals,
    normalized_squared_error,
    optimize,
    read_graph,
    read_log,
    run,
    simulate,
    write_g2o,
    write_tum,
)

#: GTSAM's name for the reader (`gtsam.readG2o`); it reads TORO and iSAM files too.
read_g2o = read_graph

__all__ = [
    "Filter",
    "Graph",
    "Log",
    "Marginals",
    "OptimizeResult",
    "RunResult",
    "SlamError",
    "Values",
    "__version__",
    "chi_square_bounds",
    "evaluate",
    "load_dataset",
    "marginals",
    "normalized_squared_error",
    "optimize",
    "read_g2o",
    "read_graph",
    "read_log",
    "run",
    "simulate",
    "write_g2o",
    "write_tum",
]
