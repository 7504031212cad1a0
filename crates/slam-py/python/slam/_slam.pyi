"""Type stubs of the native module ``slam._slam`` (see ``slam/__init__.py``)."""

from os import PathLike
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, "PathLike[str]"]
_Vector = npt.ArrayLike
_Matrix = npt.ArrayLike
_F64 = npt.NDArray[np.float64]

class SlamError(ValueError):
    """An input, model or problem the library refused; the message says what and where."""

class Values:
    """Variables and their values: 2-D/3-D poses and points, by integer id per kind."""

    def __init__(self) -> None: ...
    def __len__(self) -> int: ...
    def insert_pose2(self, id: int, pose: _Vector) -> None: ...
    def insert_pose3(self, id: int, pose: _Vector) -> None: ...
    def insert_point2(self, id: int, point: _Vector) -> None: ...
    def insert_point3(self, id: int, point: _Vector) -> None: ...
    def pose2(self, id: int) -> _F64: ...
    def pose3(self, id: int) -> _F64: ...
    def point2(self, id: int) -> _F64: ...
    def poses2(self) -> Tuple[List[int], _F64]: ...
    def poses3(self) -> Tuple[List[int], _F64]: ...
    def points2(self) -> Tuple[List[int], _F64]: ...
    def points3(self) -> Tuple[List[int], _F64]: ...

class Graph:
    """A factor graph of relative-pose, prior and landmark measurements."""

    def __init__(self) -> None: ...
    def __len__(self) -> int: ...
    def add_between(self, i: int, j: int, measurement: _Vector, information_matrix: _Matrix) -> None: ...
    def add_prior(self, i: int, pose: _Vector, information_matrix: _Matrix) -> None: ...
    def add_pose_point(self, i: int, j: int, measured: _Vector, information_matrix: _Matrix) -> None: ...
    def add_range_bearing(
        self, i: int, j: int, range: float, bearing: float, information_matrix: _Matrix
    ) -> None: ...
    def chi2(self, values: Values) -> float: ...

class OptimizeResult:
    """What ``optimize`` returns."""

    values: Values
    initial_chi2: float
    chi2: float
    iterations: int
    converged: bool
    termination: str
    seconds: float
    log: _F64
    outliers: List[int]

class Marginals:
    """Marginal covariances at the values they were computed for: the information is
    factored once, and each call solves only the asked variable's columns. A fixed
    variable (the anchored first pose of a graph without a prior) raises SlamError."""

    def pose2(self, id: int) -> _F64: ...
    def pose3(self, id: int) -> _F64: ...
    def point2(self, id: int) -> _F64: ...
    def point3(self, id: int) -> _F64: ...

def read_graph(path: _Path, format: Optional[str] = None, repair: str = "refuse") -> Tuple[Graph, Values]: ...
def optimize(
    graph: Graph,
    values: Values,
    solver: str = "lm",
    init: str = "file",
    robust: Optional[str] = None,
    robust_factors: str = "loop-closures",
    max_iterations: int = 100,
    relative_tolerance: float = 1e-10,
) -> OptimizeResult: ...
def marginals(graph: Graph, values: Values) -> Marginals: ...
def write_g2o(path: _Path, graph: Graph, values: Values) -> None: ...
def write_tum(path: _Path, values: Values) -> None: ...

class Log:
    """Controls and observations over time, the models, the start, and the truth if any."""

    def __len__(self) -> int: ...
    @staticmethod
    def from_arrays(
        times: Sequence[float],
        controls: _Matrix,
        observations: Sequence[_Matrix],
        motion_noise: Union[Tuple[float, float], Tuple[float, float, float]],
        sensor_noise: Tuple[float, float],
        start: Tuple[float, float, float] = (0.0, 0.0, 0.0),
        start_time: Optional[float] = None,
        start_covariance: Optional[_Matrix] = None,
    ) -> "Log": ...
    def truth_poses(self) -> Optional[_F64]: ...
    def truth_landmarks(self) -> Optional[_F64]: ...
    def write(self, path: _Path) -> None: ...

def simulate(name: str, seed: int = 0) -> Log: ...
def load_dataset(spec: str) -> Log: ...
def read_log(path: _Path) -> Log: ...

class RunResult:
    """What ``run`` returns."""

    backend: str
    poses: _F64
    landmarks: _F64
    pose_covariances: _F64
    landmark_covariances: _F64
    metrics: Dict[str, Optional[float]]

def run(
    log: Log,
    backend: str = "ekf",
    assoc: Optional[str] = None,
    particles: int = 100,
    seed: int = 0,
    existence: Optional[str] = None,
    p0: Optional[float] = None,
    merge: Optional[float] = None,
    hypotheses: Optional[int] = None,
) -> RunResult: ...

def evaluate(
    log: Log,
    poses: _Matrix,
    pose_covariances: Optional[npt.ArrayLike] = None,
    landmarks: Optional[_Matrix] = None,
    ids_withheld: bool = False,
) -> Dict[str, Optional[float]]: ...

class Filter:
    """A back end stepped from Python."""

    def __init__(
        self,
        log: Log,
        backend: str = "ekf",
        assoc: Optional[str] = None,
        particles: int = 100,
        seed: int = 0,
        existence: Optional[str] = None,
        p0: Optional[float] = None,
        merge: Optional[float] = None,
        hypotheses: Optional[int] = None,
    ) -> None: ...
    def step(
        self, time: float, control: Optional[Sequence[float]] = None, observations: Optional[_Matrix] = None
    ) -> None: ...
    @property
    def pose(self) -> Optional[Tuple[float, float, float]]: ...
    @property
    def covariance(self) -> Optional[_F64]: ...
    def landmarks(self) -> _F64: ...
    def poses(self) -> _F64: ...

def normalized_squared_error(errors: _Matrix, covariances: npt.ArrayLike) -> _F64: ...
def chi_square_bounds(dof: int, runs: int, confidence: float = 0.95) -> Tuple[float, float]: ...
