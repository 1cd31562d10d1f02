"""What the robot observed and where it wants to go: Frame, Goal, and the History of a one-shot request.

Timesteps count control steps (one raw action each); the frame at t is the state before action t. A
history holds 1..num_hist frames, oldest first, exactly frameskip steps apart, with the
(frames - 1) * frameskip raw actions executed between the first and the last.
"""
import dataclasses
from typing import Any, Optional, Sequence

from sparseplan._stubs import planner_pb2, types_pb2
from sparseplan.arrays import float_array, float_list
from sparseplan.errors import InvalidArgument
from sparseplan.images import image_proto


@dataclasses.dataclass
class Frame:
    """One observation. image: any form sparseplan.images accepts; proprio: the model's proprio_dim raw
    values (PointMaze: x, y, vx, vy); timestep: its control step (None: numbered by the call)."""
    image: Any
    proprio: Sequence[float] = ()
    timestep: Optional[int] = None
    capture_time_us: int = 0  # the robot's clock, informational only

    def to_proto(self, field="observation", timestep=None):
        """The Observation message; `timestep` replaces a None timestep."""
        t = self.timestep if self.timestep is not None else timestep
        if t is None:
            raise InvalidArgument("%s.timestep: missing" % field)
        return types_pb2.Observation(image=image_proto(self.image, field + ".image"),
                                     proprio=float_list(self.proprio, field + ".proprio"), timestep=int(t),
                                     capture_time_us=int(self.capture_time_us))


@dataclasses.dataclass
class Goal:
    """The target: an image and, for models with alpha > 0, the target proprio."""
    image: Any
    proprio: Sequence[float] = ()

    def to_proto(self, field="goal"):
        return types_pb2.Goal(image=image_proto(self.image, field + ".image"),
                              proprio=float_list(self.proprio, field + ".proprio"))


def goal_proto(goal, field="goal"):
    """A Goal message from a Goal, a sparseplan.v1.Goal, or an image alone (no proprio)."""
    if isinstance(goal, types_pb2.Goal):
        out = types_pb2.Goal()
        out.CopyFrom(goal)
        return out
    if not isinstance(goal, Goal):
        goal = Goal(goal)
    return goal.to_proto(field)


def history_proto(frames, executed_actions=None, field="history"):
    """The History message of `frames` (a Frame or a sequence of Frames, oldest first).

    executed_actions: ((len(frames) - 1) * frameskip, A) raw actions, as an array or nested lists; None
    for one frame. When no frame has a timestep, they are numbered 0, frameskip, 2 * frameskip, ... with
    frameskip = rows of executed_actions / (len(frames) - 1). Raises InvalidArgument naming the field.
    """
    if isinstance(frames, (Frame, types_pb2.Observation)):
        frames = [frames]
    frames = list(frames)
    actions = None
    if executed_actions is not None:
        actions = float_array(executed_actions, field + ".executed_actions", ndim=2)
    elif len(frames) > 1:
        raise InvalidArgument("%s.executed_actions: missing; %d frames need the actions executed between them" %
                              (field, len(frames)))
    numbered = [f.timestep is not None if isinstance(f, Frame) else True for f in frames]
    frameskip = 0  # the spacing of frames numbered here
    if not any(numbered) and len(frames) > 1:
        rows = actions.shape[0]
        if rows % (len(frames) - 1) != 0:
            raise InvalidArgument("%s.executed_actions.shape[0]: %d actions do not split into %d equal gaps" %
                                  (field, rows, len(frames) - 1))
        frameskip = rows // (len(frames) - 1)
    elif any(numbered) and not all(numbered):
        raise InvalidArgument("%s.observations: give every frame a timestep, or none" % field)
    history = planner_pb2.History()
    for i, frame in enumerate(frames):
        name = "%s.observations[%d]" % (field, i)
        if isinstance(frame, types_pb2.Observation):
            history.observations.append(frame)
        elif isinstance(frame, Frame):
            history.observations.append(frame.to_proto(name, timestep=i * frameskip))
        else:
            raise InvalidArgument("%s: expected a Frame, got %s" % (name, type(frame).__name__))
    if actions is not None:
        history.executed_actions.CopyFrom(actions)
    return history
