"""StreamOptions: the knobs of a stream session's async-robot loop (StreamSession, sparseplan/stream.py),
each with its meaning and default beside it, and the check a session applies to them (the essentials of
the C++ AsyncRobotOptions, client/async_robot_options.h).
"""
import dataclasses
from typing import Optional, Sequence

from sparseplan.action_queue import aggregate_weights
from sparseplan.errors import InvalidArgument


@dataclasses.dataclass
class StreamOptions:
    """The loop's knobs (the C++ AsyncRobotOptions' essentials). Seconds."""
    threshold: float = 0.5               # g: observe when queue / chunk size <= g; in [0, 1]
    aggregate: str = "weighted_average"  # weighted_average (0.3 old, 0.7 new), latest_only, average, conservative
    control_period: float = 0.05         # one action per period (20 Hz)
    chunk_size: int = 0                  # actions per chunk (OpenSession.chunk_size); 0: the server's H * frameskip
    safe_action: Optional[Sequence[float]] = None  # returned on an underrun and after arrival; None: zeros
    # Each observation's latency budget: how long the queue lasts after it (queued actions x control
    # period; an empty queue: threshold x chunk; before the first chunk: reply_timeout) x this. 0: none
    # (the session's settings decide).
    latency_budget_fraction: float = 0.7
    queued_actions: bool = True          # real-time chunking (see the module docstring)
    reply_timeout: float = 10.0          # an open or observation unanswered this long breaks the stream
    reconnect_initial_backoff: float = 0.1
    reconnect_max_backoff: float = 1.0
    reconnect_timeout: float = 30.0      # no chunk for this long (first one included): DeadlineExceeded
    stop_cost: Optional[float] = None    # arrival threshold on observed_cost; None: the server's; 0: never
    seed: int = 0                        # backoff jitter


def validate_stream_options(o):
    """Raises InvalidArgument naming the first option out of range."""
    checks = [
        ("threshold", 0 <= o.threshold <= 1, "in [0, 1]"),
        ("control_period", o.control_period > 0, "> 0 seconds"),
        ("chunk_size", o.chunk_size >= 0, ">= 0"),
        ("latency_budget_fraction", 0 <= o.latency_budget_fraction <= 1, "in [0, 1]"),
        ("reply_timeout", o.reply_timeout > 0, "> 0 seconds"),
        ("reconnect_initial_backoff", 0 < o.reconnect_initial_backoff <= o.reconnect_max_backoff,
         "in (0, reconnect_max_backoff]"),
        ("reconnect_timeout", o.reconnect_timeout > 0, "> 0 seconds"),
        ("stop_cost", o.stop_cost is None or o.stop_cost >= 0, ">= 0 or None"),
    ]
    for name, ok, expected in checks:
        if not ok:
            raise InvalidArgument("%s: %r, expected %s" % (name, getattr(o, name), expected))
    aggregate_weights(o.aggregate)
