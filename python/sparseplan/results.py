"""What the server answers, as plain frozen dataclasses (lists, floats, ints, strings).

Each result keeps the response message it came from in `response` for anything not copied out. Times
are milliseconds of the server's clock; actions are raw (environment) units, (T, A) nested lists.
"""
import dataclasses
from typing import Any, List

from sparseplan.arrays import to_nested, to_numpy


def _copy_fields(cls, message, **overrides):
    """cls built from the same-named fields of `message` (repeated fields as lists), then `overrides`."""
    values = {}
    for f in dataclasses.fields(cls):
        if f.name in overrides or f.name == "response":
            continue
        value = getattr(message, f.name)
        values[f.name] = list(value) if hasattr(value, "__len__") and not isinstance(value, str) else value
    values.update(overrides)
    return cls(**values)


@dataclasses.dataclass(frozen=True)
class Timings:
    """Server-side time of one answer (ServerTimings)."""
    queue_ms: float = 0.0    # waiting for admission and batching
    decode_ms: float = 0.0   # image decode and resize
    encode_ms: float = 0.0   # ViT encoder
    imagine_ms: float = 0.0  # predictor rollouts and costs
    total_ms: float = 0.0    # receipt to response

    @classmethod
    def from_proto(cls, message):
        return _copy_fields(cls, message)


@dataclasses.dataclass(frozen=True)
class Imagination:
    """What the server decided and measured (ImaginationReport)."""
    drop_ratio: float = 0.0        # the ratio actually used
    tokens_kept: int = 0           # S
    tokens_total: int = 0          # P
    selector: str = ""
    chosen_by_budget: bool = False  # picked from a latency budget
    predictor_calls: int = 0
    batched_with: int = 0          # other requests that shared this one's engine calls
    cem_iterations: int = 0        # CEM iterations run (0 for ranking)

    @classmethod
    def from_proto(cls, message):
        return _copy_fields(cls, message)


@dataclasses.dataclass(frozen=True)
class ActionChunk:
    """Actions to execute: row i of `actions` ((T, A) raw actions) is for timestep start_timestep + i."""
    start_timestep: int
    actions: List[List[float]]
    cost: float             # predicted cost against the goal
    candidate_index: int    # the winning candidate of a ranking; -1 for CEM

    @classmethod
    def from_proto(cls, message):
        return cls(start_timestep=int(message.start_timestep), actions=to_nested(message.actions),
                   cost=float(message.cost), candidate_index=int(message.candidate_index))

    def array(self):
        """actions as a (T, A) float32 numpy array. REQUIRES: numpy."""
        return to_numpy(self.actions)


@dataclasses.dataclass(frozen=True)
class RankedCandidate:
    index: int   # into the request's candidates
    cost: float


@dataclasses.dataclass(frozen=True)
class RankResult:
    """Planner.Rank's answer: every candidate, lowest cost first, and the best one as a chunk."""
    ranked: List[RankedCandidate]
    best: ActionChunk  # numbered from the last observation
    imagination: Imagination
    timings: Timings
    model_version: str
    response: Any = dataclasses.field(repr=False, compare=False, default=None)  # sparseplan.v1.RankResponse

    @classmethod
    def from_proto(cls, message):
        return cls(ranked=[RankedCandidate(int(r.index), float(r.cost)) for r in message.ranked],
                   best=ActionChunk.from_proto(message.best),
                   imagination=Imagination.from_proto(message.imagination),
                   timings=Timings.from_proto(message.timings), model_version=message.model_version,
                   response=message)


@dataclasses.dataclass(frozen=True)
class PlanResult:
    """Planner.Plan's answer: the CEM plan, numbered from the last observation."""
    chunk: ActionChunk
    iteration_best_costs: List[float]
    imagination: Imagination
    timings: Timings
    model_version: str
    response: Any = dataclasses.field(repr=False, compare=False, default=None)  # sparseplan.v1.PlanResponse

    @classmethod
    def from_proto(cls, message):
        return cls(chunk=ActionChunk.from_proto(message.chunk),
                   iteration_best_costs=list(message.iteration_best_costs),
                   imagination=Imagination.from_proto(message.imagination),
                   timings=Timings.from_proto(message.timings), model_version=message.model_version,
                   response=message)


@dataclasses.dataclass(frozen=True)
class ModelInfo:
    """A hosted model (ModelDescription)."""
    name: str
    version: str
    state: str            # READY, LOADING, FAILED
    image_size: int
    num_patches: int
    num_hist: int         # frames of history the model takes
    frameskip: int        # raw actions per planned step
    action_dim: int
    proprio_dim: int
    action_low: List[float]
    action_high: List[float]
    encoder_variant: str
    pos_embedding: str
    predictor_depth: int
    alpha: float          # proprio weight in the cost
    source: str           # folder it was loaded from, or "embedded"

    @classmethod
    def from_proto(cls, message):
        return _copy_fields(cls, message)


@dataclasses.dataclass(frozen=True)
class SessionInfo:
    """A Stream session as the server opened it (SessionOpened)."""
    session_id: str
    model_version: str
    num_hist: int
    frameskip: int
    action_dim: int
    proprio_dim: int
    image_size: int
    stop_cost: float  # the model's arrival threshold on observed_cost; 0: none

    @classmethod
    def from_proto(cls, message):
        return _copy_fields(cls, message)

