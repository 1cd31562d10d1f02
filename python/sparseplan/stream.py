"""StreamSession: the robot side of a Planner.Stream session in the SmolVLA / LeRobot async pattern
(client/async_robot.h; client/README.md, "The loop").

Timestep t counts the actions executed so far; the frame at t is the state before action t. Every control
period the robot gives the session its current frame (step(), or the run() iterator) and executes the
action the session returns for t:

- When to observe: with no observation outstanding, the frame is sent when queue size / chunk size <= g
  (threshold; chunk size = options.chunk_size, else the length of the chunks received). An empty queue
  makes the observation must-go (sent at once, once per received chunk). Each observation carries the
  actions executed since the previous one, a latency budget (how long the queue lasts, times
  latency_budget_fraction: the server fits its drop ratio and CEM iterations into it) and the head of
  the queue the robot executes before the reply can arrive (real-time chunking: the plan continues
  from where the robot will be).
- Merging: a chunk's row i is for timestep observation timestep + i. Rows for executed timesteps are
  stale and dropped, rows that overlap queued actions are merged by the aggregate function, the rest are
  queued.
- Underruns: with nothing queued the session returns the safe action (zeros) and counts an underrun.
  Acting starts when the first chunk arrives: before it, step() returns None and t stays 0.
- Arrival: once a chunk's observed_cost is below the stop cost (by default the server's, from the
  model's stop.json), the robot has arrived: no more observations, the safe action from then on.
- Resilience: when the stream breaks or an answer is overdue (reply_timeout), the session keeps
  returning queued actions, re-opens with exponential backoff (jittered) and resends its goal and last
  num_hist frames with the actions between them; timesteps keep counting, so no action is executed
  twice. Permanent errors (InvalidArgument, Unauthenticated, NotFound, ...) are raised at once;
  DeadlineExceeded when no chunk came for reconnect_timeout.

Never blocking: chunks are received on a background thread (StreamTransport) and merged into the queue
by the control loop at its next step(), which only polls. step() is for one thread (the control loop).
"""
import dataclasses
import math
import random
import time
from typing import List

from sparseplan._stubs import planner_pb2, types_pb2
from sparseplan.action_queue import ActionQueue
from sparseplan.arrays import float_list
from sparseplan.errors import DeadlineExceeded, FailedPrecondition, Internal, InvalidArgument, SparseplanError
from sparseplan.frames import Frame
from sparseplan.images import image_proto
from sparseplan.results import SessionInfo
from sparseplan.robot_history import RobotHistory
from sparseplan.stream_options import StreamOptions, validate_stream_options
from sparseplan.stream_transport import CHUNK, CLOSED, OPENED


@dataclasses.dataclass(frozen=True)
class Step:
    """The action to execute now, for `timestep`."""
    timestep: int
    action: List[float]
    held: bool = False            # the safe action: an underrun, or holding after arrival
    arrived: bool = False         # held because the robot has arrived (not an underrun)
    chunk_observation: int = -1   # observation timestep of the newest chunk that set it


@dataclasses.dataclass
class SessionReport:
    """What happened so far. Times in milliseconds; latencies on the robot's clock only."""
    steps: int = 0           # actions executed (returned by step())
    underruns: int = 0       # safe actions after the first chunk, before arrival
    observations_sent: int = 0
    must_go_sent: int = 0
    chunks_received: int = 0
    actions_added: int = 0   # rows of received chunks: queued, merged with a queued action, or stale
    actions_merged: int = 0
    actions_stale: int = 0
    queued_actions_sent: int = 0  # rows of queue head the observations carried (real-time chunking)
    reconnects: int = 0           # sessions re-opened after a broken stream
    reconnect_attempts: int = 0
    reply_timeouts: int = 0
    tick_overruns: int = 0        # run(): control periods that started late
    latency_ms: List[float] = dataclasses.field(default_factory=list)       # capture -> its chunk
    server_total_ms: List[float] = dataclasses.field(default_factory=list)  # per chunk, the server's clock
    drop_ratios: List[float] = dataclasses.field(default_factory=list)      # per chunk
    observed_costs: List[float] = dataclasses.field(default_factory=list)   # per chunk; -1: not reported
    arrived_step: int = -1        # steps when the robot arrived; -1: never
    stop_cost: float = 0.0        # the arrival threshold in force; 0: none
    session_id: str = ""
    last_error: str = ""          # the last transient stream error


class _Pending:
    __slots__ = ("timestep", "captured", "sent")

    def __init__(self, timestep, captured, sent):
        self.timestep, self.captured, self.sent = timestep, captured, sent


class StreamSession:
    """A robot's planner session. Create it with Client.stream(); use it as a context manager (or
    close() it). Not thread-safe: one control loop calls step() or iterates run()."""

    def __init__(self, transport, open_session, options=None, clock=time.monotonic):
        """Opens the session on `transport` (StreamTransport or a stand-in with open/send/poll/close) with
        the OpenSession message `open_session`. Non-blocking. Raises InvalidArgument for bad options."""
        self.options = options or StreamOptions()
        validate_stream_options(self.options)
        self._transport = transport
        self._clock = clock
        self._open = planner_pb2.OpenSession()
        self._open.CopyFrom(open_session)
        self._open.chunk_size = self.options.chunk_size
        self._open.ClearField("history")
        self.report = SessionReport(session_id=self._open.session_id,
                                    stop_cost=self.options.stop_cost or 0.0)
        self.info = None  # SessionInfo once the server opened the session
        self._queue = None  # ActionQueue, once the session tells the action size
        self._origin = {}   # timestep -> observation timestep of the chunk that set it
        self._history = RobotHistory()
        self._pending = None
        self._last_sent = -1       # the server's last observation timestep in this stream (-1: none)
        self._started = False      # a chunk arrived: actions are executed
        self._must_go_armed = True
        self._arrived = False
        self._last_chunk_rows = 0
        self._num_hist, self._frameskip = 3, 5
        self._rng = random.Random(self.options.seed)
        self._backoff = self.options.reconnect_initial_backoff
        self._failure = None
        self._closed = False
        now = clock()
        self._transport.open(self._open)
        self._state, self._state_since = "opening", now
        self._disconnected_since = now  # healthy only once a chunk arrives
        self._reconnect_at = now

    # ---- the control loop's calls ----

    def step(self, image, proprio=()):
        """Gives the session the frame of now (image: any form sparseplan.images takes; proprio: raw
        values) and returns the Step to execute for it, or None before the first chunk (nothing to
        execute yet; the timestep does not advance). Never blocks on the network.

        The caller must execute the returned action before its next step(): the session records it as
        executed. Raises the stream's permanent errors (InvalidArgument, Unauthenticated, NotFound, ...)
        and DeadlineExceeded when no chunk came for reconnect_timeout; they end the session, and every
        later call raises the same. A bad image or proprio argument raises InvalidArgument (rpc None) and
        leaves the session as it was.
        """
        if self._failure is not None:
            raise self._failure
        if self._closed:
            raise FailedPrecondition("the session is closed", rpc="Planner.Stream")
        now = self._clock()
        t = self.timestep
        observation = types_pb2.Observation(image=image_proto(image, "image"),
                                            proprio=float_list(proprio, "proprio"), timestep=t,
                                            capture_time_us=int(now * 1e6))
        try:
            return self._advance(t, observation, now)
        except SparseplanError as e:
            self._failure = e
            self._transport.close()
            raise

    def run(self, sense, max_steps, pace=True, sleep=time.sleep):
        """The control loop as an iterator: every control period calls sense() for the current frame (a
        Frame, or an (image, proprio) pair), steps the session, and yields the Step to execute (none before
        the first chunk arrives), until max_steps actions were executed. With `pace`, it sleeps so
        that steps are control_period apart (a late period starts at once; tick_overruns counts them).
        Raises what step() raises."""
        next_tick = self._clock()
        while self.report.steps < max_steps:
            frame = sense()
            if isinstance(frame, Frame):
                image, proprio = frame.image, frame.proprio
            else:
                image, proprio = frame
            step = self.step(image, proprio)
            if step is not None:
                yield step
            if not pace:
                continue
            next_tick += self.options.control_period
            now = self._clock()
            if now > next_tick:
                self.report.tick_overruns += 1
                next_tick = now
            else:
                sleep(next_tick - now)

    def close(self):
        """Ends the stream (half-close; cancelled if the server lingers). Blocks up to about 2 s."""
        if not self._closed:
            self._closed = True
            self._transport.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @property
    def timestep(self):
        """The timestep of the next step() (actions executed so far)."""
        return self._queue.next_timestep if self._queue is not None else 0

    @property
    def started(self):
        """True once the first chunk arrived."""
        return self._started

    @property
    def arrived(self):
        return self._arrived

    @property
    def queue_size(self):
        return len(self._queue) if self._queue is not None else 0

    # ---- the loop, one period ----

    def _advance(self, t, observation, now):
        self._history.add_frame(t, observation, now)
        self._handle_events(now)
        self._check_timeouts(now)
        self._maybe_reconnect(now)
        self._maybe_send(t, now)
        step = self._execute(t) if self._started else None
        self._prune(self.timestep)
        return step

    def _handle_events(self, now):
        while True:
            event = self._transport.poll()
            if event is None:
                return
            if event.kind == OPENED:
                self._opened(event.opened)
            elif event.kind == CHUNK:
                self._chunk(event.chunk, event.received or now)
            elif event.kind == CLOSED:
                if event.error.permanent:
                    raise event.error
                self._stream_broke(event.error, now)

    def _opened(self, opened):
        if self._state != "opening":
            return
        if self._queue is None:
            self._queue = ActionQueue(opened.action_dim, self.options.aggregate)
        elif opened.action_dim != self._queue.action_dim:
            raise FailedPrecondition("the model's action_dim is %d, the session's %d" %
                                     (opened.action_dim, self._queue.action_dim), rpc="Planner.Stream")
        if self.options.safe_action is not None and len(self.options.safe_action) != opened.action_dim:
            raise InvalidArgument("safe_action: %d values, the model's action_dim is %d" %
                                  (len(self.options.safe_action), opened.action_dim))
        proprio = len(self._history.observation(self._history.latest_timestep()).proprio)
        if opened.proprio_dim > 0 and proprio != opened.proprio_dim:
            raise FailedPrecondition("the model's proprio_dim is %d, the robot senses %d" %
                                     (opened.proprio_dim, proprio), rpc="Planner.Stream")
        if opened.num_hist > 0:
            self._num_hist = opened.num_hist
        if opened.frameskip > 0:
            self._frameskip = opened.frameskip
        if self.options.stop_cost is None and math.isfinite(opened.stop_cost) and opened.stop_cost > 0:
            self.report.stop_cost = opened.stop_cost
        if opened.session_id:
            self.report.session_id = opened.session_id
        if self.report.reconnect_attempts > 0:
            self.report.reconnects += 1
        self.info = SessionInfo.from_proto(opened)
        self._state = "open"

    def _chunk(self, reply, received):
        actions = reply.chunk.actions
        dim = self._queue.action_dim if self._queue is not None else 0
        if self._queue is None or len(actions.shape) != 2 or actions.shape[1] != dim or \
                len(actions.values) != actions.shape[0] * dim:
            raise Internal("chunk.actions: not a (T, %d) array" % dim, rpc="Planner.Stream")
        values = list(actions.values)
        rows = [values[i * dim:(i + 1) * dim] for i in range(actions.shape[0])]
        start = reply.chunk.start_timestep
        merged = self._queue.merge(start, rows)
        for ts in range(max(start, self._queue.next_timestep), start + len(rows)):
            self._origin[ts] = reply.observation_timestep
        r = self.report
        r.actions_added += merged.added
        r.actions_merged += merged.merged
        r.actions_stale += merged.stale
        r.chunks_received += 1
        if self._pending is not None and self._pending.timestep == reply.observation_timestep:
            r.latency_ms.append((received - self._pending.captured) * 1000.0)
            self._pending = None
        r.server_total_ms.append(reply.timings.total_ms)
        r.drop_ratios.append(reply.imagination.drop_ratio)
        has_cost = reply.HasField("observed_cost")
        r.observed_costs.append(reply.observed_cost if has_cost else -1.0)
        if not self._arrived and r.stop_cost > 0 and has_cost and math.isfinite(reply.observed_cost) and \
                reply.observed_cost < r.stop_cost:
            self._arrived = True
            r.arrived_step = r.steps
        self._last_chunk_rows = len(rows)
        self._started = True
        self._must_go_armed = True
        self._disconnected_since = None
        self._backoff = self.options.reconnect_initial_backoff

    def _stream_broke(self, error, now):
        self._state = "closed"
        self._pending = None  # its answer, if any, is lost with the stream
        self.report.last_error = str(error)
        self._reconnect_at = now + self._backoff * self._rng.uniform(0.8, 1.2)
        self._backoff = min(self._backoff * 2, self.options.reconnect_max_backoff)
        if self._disconnected_since is None:
            self._disconnected_since = now

    def _check_timeouts(self, now):
        timeout = self.options.reply_timeout
        if self._state == "opening" and now - self._state_since > timeout:
            self.report.reply_timeouts += 1
            self._stream_broke(DeadlineExceeded("the session did not open within %.1f s" % timeout,
                                                rpc="Planner.Stream"), now)
        elif self._state == "open" and self._pending is not None and now - self._pending.sent > timeout:
            self.report.reply_timeouts += 1
            self._stream_broke(DeadlineExceeded("no chunk for the observation at timestep %d within %.1f s" %
                                                (self._pending.timestep, timeout), rpc="Planner.Stream"), now)

    def _maybe_reconnect(self, now):
        if self._disconnected_since is not None and now - self._disconnected_since > self.options.reconnect_timeout:
            last = "; last error: " + self.report.last_error if self.report.last_error else ""
            raise DeadlineExceeded("no chunk for %.1f s%s" % (now - self._disconnected_since, last),
                                   rpc="Planner.Stream")
        if self._state != "closed" or now < self._reconnect_at:
            return
        open_session = planner_pb2.OpenSession()
        open_session.CopyFrom(self._open)
        self._last_sent = -1
        if self._started:
            # The frame just captured ends the resent history; the next observation comes after it.
            end = self._history.latest_timestep()
            open_session.history.CopyFrom(self._history.resume_history(end, self._num_hist, self._frameskip))
            self._last_sent = end
        self.report.reconnect_attempts += 1
        self._transport.open(open_session)
        self._state, self._state_since = "opening", now

    def _chunk_size(self):
        return self.options.chunk_size if self.options.chunk_size > 0 else self._last_chunk_rows

    def _maybe_send(self, t, now):
        if self._arrived or self._state != "open" or self._pending is not None or t <= self._last_sent:
            return
        queued = len(self._queue)
        chunk = self._chunk_size()
        must_go = queued == 0 and self._must_go_armed
        if not must_go and not (chunk <= 0 or queued <= self.options.threshold * chunk):
            return
        message = planner_pb2.StreamObservation()
        message.observation.CopyFrom(self._history.observation(t))
        if 0 <= self._last_sent < t:
            message.executed_actions.CopyFrom(self._history.executed_actions(self._last_sent, t))
        o = self.options
        if o.latency_budget_fraction > 0:
            # How long the robot can wait for this answer: as long as its queue lasts (an empty queue: what
            # a normal observation would have, g x chunk); before the first chunk, the reply timeout.
            wait_ms = o.reply_timeout * 1000.0
            if queued > 0 or chunk > 0:
                lasts = queued if queued > 0 else max(1.0, o.threshold * chunk)
                wait_ms = lasts * o.control_period * 1000.0
            message.latency_budget_ms = min(max(wait_ms * o.latency_budget_fraction, 1.0), 3.6e6)
        if o.queued_actions:
            self._attach_queued_actions(t, chunk, message)
        if must_go:
            self._must_go_armed = False
            self.report.must_go_sent += 1
        self.report.observations_sent += 1
        self._last_sent = t
        self._pending = _Pending(t, self._history.captured(t), now)
        self._transport.send(message)

    def _attach_queued_actions(self, t, chunk, message):
        rows = chunk - 1 if chunk > 1 else 0  # the server plans at least one row itself
        if message.HasField("latency_budget_ms"):
            rows = min(rows, int(math.ceil(message.latency_budget_ms / (self.options.control_period * 1000.0))))
        head = self._queue.head(t, rows)
        if not head:
            return
        message.queued_actions.shape.extend([len(head), self._queue.action_dim])
        message.queued_actions.values.extend(v for row in head for v in row)
        self.report.queued_actions_sent += len(head)

    def _execute(self, t):
        action = self._queue.pop_next()
        held = arrived = False
        origin = -1
        if self._arrived:
            held = arrived = True
            action = self._safe_action()
        elif action is not None:
            origin = self._origin.get(t, -1)
        else:
            self.report.underruns += 1
            held = True
            action = self._safe_action()
        self._history.add_executed(t, action)
        self.report.steps += 1
        return Step(timestep=t, action=action, held=held, arrived=arrived, chunk_observation=origin)

    def _safe_action(self):
        if self.options.safe_action is not None:
            return [float(v) for v in self.options.safe_action]
        return [0.0] * self._queue.action_dim

    def _prune(self, t):
        window = (self._num_hist - 1) * self._frameskip
        keep_actions = min(self._last_sent if self._last_sent >= 0 else t, t - window)
        self._history.prune(t - window, keep_actions)
        for ts in [ts for ts in self._origin if ts < t]:
            del self._origin[ts]
