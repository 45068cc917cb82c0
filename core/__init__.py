"""tactile-glances core: the active shape-completion algorithm (numpy/scipy/trimesh only).

Nothing in this package imports mujoco or mink; the physical probe lives in ``sim``.
"""

from __future__ import annotations

__version__ = "0.1.0"

from core.belief import Belief  # noqa: E402
from core.errors import (  # noqa: E402
    ConfigError,
    GridError,
    GroundTruthError,
    HypothesisError,
    MeshError,
    ProbeError,
    ResultsError,
    TactileGlancesError,
    WeightError,
)
from core.explore import Exploration, TouchRecord, explore  # noqa: E402
from core.geometry import (  # noqa: E402
    approach_line,
    approach_lines,
    approach_vector,
    approach_vectors,
    start_voxel,
    surface_voxels,
    traverse,
    traverse_many,
    traverse_many_flat,
)
from core.grid import Grid  # noqa: E402
from core.lazy import lazy_getattr  # noqa: E402
from core.metrics import best_single, jaccard, oracle_weights, upper_bounds  # noqa: E402
from core.observation import Observation, Outcome, Probe  # noqa: E402
from core.optimise import soft_jaccard, soft_jaccard_grad, update_weights  # noqa: E402
from core.probe import IdealProbe  # noqa: E402
from core.strategies import STRATEGIES, Selection, make_strategy  # noqa: E402
from core.truth import PartialTruth  # noqa: E402

# Objects, views and hypotheses need trimesh: loaded on first use so that
# ``import core`` stays light.
_LAZY = {
    "ObjectMesh": "core.objects",
    "list_objects": "core.objects",
    "load_object": "core.objects",
    "load_mesh": "core.objects",
    "load_meshes": "core.objects",
    "resolve_object": "core.objects",
    "ground_truth_voxels": "core.voxelize",
    "Camera": "core.view",
    "DepthView": "core.view",
    "default_camera": "core.view",
    "render_depth_view": "core.view",
    "HypothesisSet": "core.hypotheses.files",
    "Prepared": "core.pipeline",
    "generate_hypotheses": "core.hypotheses.generator",
    "load_hypotheses": "core.hypotheses.files",
    "prepare": "core.pipeline",
    "save_hypotheses": "core.hypotheses.files",
}


__getattr__ = lazy_getattr(__name__, _LAZY, globals())


__all__ = [
    "__version__",
    *_LAZY,
    "STRATEGIES",
    "Belief",
    "Exploration",
    "IdealProbe",
    "PartialTruth",
    "Selection",
    "TouchRecord",
    "approach_line",
    "approach_lines",
    "approach_vector",
    "approach_vectors",
    "best_single",
    "explore",
    "jaccard",
    "make_strategy",
    "oracle_weights",
    "soft_jaccard",
    "soft_jaccard_grad",
    "start_voxel",
    "surface_voxels",
    "traverse",
    "traverse_many",
    "traverse_many_flat",
    "update_weights",
    "upper_bounds",
    "ConfigError",
    "Grid",
    "GridError",
    "GroundTruthError",
    "HypothesisError",
    "MeshError",
    "Observation",
    "Outcome",
    "Probe",
    "ProbeError",
    "ResultsError",
    "TactileGlancesError",
    "WeightError",
]
