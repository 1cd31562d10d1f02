"""ActionQueue: the robot's planned actions by timestep, and the aggregate functions that merge
overlapping chunks (client/action_queue.h; LeRobot async inference's action queue and aggregate_fn).

Not thread-safe: the control loop owns it.
"""
from sparseplan.errors import InvalidArgument

# name -> (weight of the queued action, weight of the new one)
AGGREGATE_FUNCTIONS = {
    "weighted_average": (0.3, 0.7),  # the default
    "latest_only": (0.0, 1.0),
    "average": (0.5, 0.5),
    "conservative": (0.7, 0.3),
}


def aggregate_weights(name, field="aggregate"):
    """(old, new) weights of an aggregate function; InvalidArgument naming `field` for unknown names."""
    if name not in AGGREGATE_FUNCTIONS:
        raise InvalidArgument("%s: unknown aggregate function %r (expected %s)" %
                              (field, name, ", ".join(AGGREGATE_FUNCTIONS)))
    return AGGREGATE_FUNCTIONS[name]


class MergeStats:
    """What one merge did, in rows of the chunk."""
    __slots__ = ("added", "merged", "stale")

    def __init__(self):
        self.added = 0   # rows for timesteps that had no queued action
        self.merged = 0  # rows combined with a queued action
        self.stale = 0   # rows for timesteps already executed (dropped)


class ActionQueue:
    """Queued actions (lists of action_dim floats) keyed by timestep, all at or after next_timestep."""

    def __init__(self, action_dim, aggregate="weighted_average"):
        if action_dim <= 0:
            raise InvalidArgument("action_dim: must be > 0, got %r" % action_dim)
        self.action_dim = action_dim
        self.aggregate = aggregate
        self._old, self._new = aggregate_weights(aggregate)
        self._queue = {}  # timestep -> [action_dim floats]
        self.next_timestep = 0  # the timestep the next pop_next executes

    def merge(self, start, rows):
        """Merges a chunk whose row i ((action_dim) floats) is the action for timestep start + i.

        Rows before next_timestep are stale and dropped; rows for queued timesteps are combined with the
        queued action by the aggregate function; the others are added. Queued actions past the chunk's
        end stay. Returns MergeStats.
        """
        stats = MergeStats()
        for i, row in enumerate(rows):
            t = start + i
            if t < self.next_timestep:
                stats.stale += 1
                continue
            row = [float(v) for v in row]
            queued = self._queue.get(t)
            if queued is None:
                self._queue[t] = row
                stats.added += 1
            else:
                self._queue[t] = [self._old * q + self._new * v for q, v in zip(queued, row)]
                stats.merged += 1
        return stats

    def pop_next(self):
        """The action for next_timestep, removed (None when none is queued: an underrun); next_timestep
        advances by one either way."""
        action = self._queue.pop(self.next_timestep, None)
        self.next_timestep += 1
        return action

    def head(self, start, max_rows):
        """The queued actions for start, start + 1, ... (at most max_rows), up to the first timestep with
        none: the head the robot executes in order (real-time chunking)."""
        out = []
        t = start
        while len(out) < max_rows and t in self._queue:
            out.append(list(self._queue[t]))
            t += 1
        return out

    def find(self, timestep):
        """The queued action for `timestep`, or None."""
        return self._queue.get(timestep)

    def __len__(self):
        return len(self._queue)
