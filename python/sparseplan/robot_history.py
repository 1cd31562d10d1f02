"""RobotHistory: what a stream session remembers of its episode, by timestep (client/robot_history.h).

The recent frames (as Observation messages, with their capture time on the robot's clock) and the action
executed at each step. From them it builds what carries history: the observation of a stored frame, the
actions executed between two observations, and OpenSession.history when a broken session is re-opened.

Not thread-safe: owned by one StreamSession, used on the control loop's thread.
"""
from sparseplan._stubs import planner_pb2, types_pb2


class RobotHistory:
    def __init__(self):
        self._frames = {}    # timestep -> (Observation, captured seconds)
        self._executed = {}  # timestep -> [action_dim floats]

    def add_frame(self, t, observation, captured):
        """Stores the frame (an Observation whose timestep is t) captured at `captured` seconds."""
        self._frames[t] = (observation, captured)

    def add_executed(self, t, action):
        """Stores the action executed at timestep t."""
        self._executed[t] = list(action)

    def empty(self):
        return not self._frames

    def latest_timestep(self):
        """The newest stored frame's timestep. REQUIRES: not empty()."""
        return max(self._frames)

    def observation(self, t):
        """The Observation of the frame at t. REQUIRES: stored (KeyError otherwise)."""
        return self._frames[t][0]

    def captured(self, t):
        """When the frame at t was captured (seconds on the robot's clock)."""
        return self._frames[t][1]

    def executed_actions(self, start, end):
        """The actions executed at timesteps [start, end) as a (end - start, A) FloatArray.
        REQUIRES: start < end and every one of them stored (KeyError otherwise)."""
        rows = [self._executed[s] for s in range(start, end)]
        return types_pb2.FloatArray(shape=[len(rows), len(rows[0])], values=[v for row in rows for v in row])

    def resume_history(self, end, num_hist, frameskip):
        """OpenSession.history for a re-opened session: up to num_hist frames ending at `end`, frameskip
        apart, with the actions executed between the first and `end`. It reaches back only while the
        earlier frame and every action from it on are still stored (at least `end`'s frame)."""
        stamps = [end]
        while len(stamps) < num_hist:
            prev = stamps[-1] - frameskip
            if prev < 0 or prev not in self._frames:
                break
            if any(s not in self._executed for s in range(prev, prev + frameskip)):
                break
            stamps.append(prev)
        stamps.reverse()
        history = planner_pb2.History(observations=[self.observation(t) for t in stamps])
        # Present even when empty (one frame has no actions between frames), as the C++ robot sends it.
        history.executed_actions.SetInParent()
        if len(stamps) > 1:
            history.executed_actions.CopyFrom(self.executed_actions(stamps[0], end))
        return history

    def prune(self, frames_from, actions_from):
        """Forgets the frames before timestep `frames_from` and the actions before `actions_from`."""
        for t in [t for t in self._frames if t < frames_from]:
            del self._frames[t]
        for t in [t for t in self._executed if t < actions_from]:
            del self._executed[t]
