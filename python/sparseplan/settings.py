"""Planning settings: how to imagine (drop ratio or latency budget, selector, seed) and CEM's knobs.

Zero / None fields are left to the server, whose defaults are given beside each field (proto/
sparseplan/v1/types.proto). Every function that takes settings accepts a Settings, a dict of its fields
(with "cem" a Cem or a dict), a sparseplan.v1.PlanningSettings message, or None (all defaults).
"""
import dataclasses
from typing import Optional

from sparseplan._stubs import types_pb2
from sparseplan.errors import InvalidArgument


@dataclasses.dataclass
class Cem:
    """The cross-entropy method's knobs (Plan, and Stream sessions without candidates)."""
    horizon: int = 0          # planned steps, each frameskip raw actions; 0: 5
    samples: int = 0          # candidates per iteration; 0: 100
    topk: int = 0             # elites; 0: 10
    iterations: int = 0       # 0: 10
    init_sigma: float = 0.0   # initial spread in normalized action units; 0: 1.0
    warm_start: bool = False  # sessions only: start from the previous plan, shifted
    execute_steps: int = 0    # planned steps returned; 0: all

    def to_proto(self):
        return types_pb2.CemSettings(**dataclasses.asdict(self))


@dataclasses.dataclass
class Settings:
    """How to imagine. Give drop_ratio or latency_budget_ms, not both; neither means drop ratio 0.5."""
    drop_ratio: Optional[float] = None         # fraction of patch tokens dropped, in [0, 1)
    latency_budget_ms: Optional[float] = None  # the server picks the smallest drop ratio that fits
    selector: str = ""                         # full, random (default), fixed, lhs, attention
    seed: int = 0                              # sampling seed (token subsets, CEM)
    alpha: Optional[float] = None              # proprio weight in the cost; None: the model's
    cem: Optional[Cem] = None                  # None: the server's CEM defaults

    def to_proto(self):
        out = types_pb2.PlanningSettings(selector=self.selector, seed=int(self.seed))
        if self.drop_ratio is not None:
            out.drop_ratio = float(self.drop_ratio)
        if self.latency_budget_ms is not None:
            out.latency_budget_ms = float(self.latency_budget_ms)
        if self.alpha is not None:
            out.alpha = float(self.alpha)
        if self.cem is not None:
            out.cem.CopyFrom(_cem(self.cem).to_proto())
        return out


def _cem(value):
    if isinstance(value, Cem):
        return value
    if isinstance(value, dict):
        try:
            return Cem(**value)
        except TypeError as e:
            raise InvalidArgument("settings.cem: %s" % e) from None
    raise InvalidArgument("settings.cem: expected a Cem or a dict, got %s" % type(value).__name__)


def settings_proto(settings):
    """The PlanningSettings message of `settings` (see the module docstring); InvalidArgument for others."""
    if settings is None:
        return types_pb2.PlanningSettings()
    if isinstance(settings, types_pb2.PlanningSettings):
        out = types_pb2.PlanningSettings()
        out.CopyFrom(settings)
        return out
    if isinstance(settings, dict):
        try:
            settings = Settings(**settings)
        except TypeError as e:
            raise InvalidArgument("settings: %s" % e) from None
    if isinstance(settings, Settings):
        return settings.to_proto()
    raise InvalidArgument("settings: expected Settings, a dict or PlanningSettings, got %s" %
                          type(settings).__name__)
