"""StreamTransport: one Planner.Stream call at a time, driven by non-blocking calls and polled events
(client/chunk_transport.h, client/grpc_stream_transport.cc), so a robot's control loop never waits on the
network.

Each call has a reader thread that iterates the responses and queues them as events; gRPC's own thread
consumes the call's outbox as its request iterator. A call that is replaced (open() again) or closed is
abandoned: its later events are never reported.

Used by one thread (the control loop); the threads it starts are its own.
"""
import queue
import threading
import time

import grpc

from sparseplan._stubs import planner_pb2
from sparseplan.errors import Internal, Unavailable, from_rpc_error

OPENED, CHUNK, CLOSED = "opened", "chunk", "closed"


class Event:
    """What the transport received. kind OPENED: `opened` (SessionOpened); CHUNK: `chunk`
    (ActionChunkReply); CLOSED: `error` (a SparseplanError: why the stream ended). `received`: when, on
    the transport's clock (seconds)."""
    __slots__ = ("kind", "opened", "chunk", "error", "received")

    def __init__(self, kind, received, opened=None, chunk=None, error=None):
        self.kind, self.received, self.opened, self.chunk, self.error = kind, received, opened, chunk, error


_END = object()  # ends a call's request iterator (half-close)


class _Call:
    """One Planner.Stream call: its outbox, its events and its reader thread."""

    def __init__(self, stub, open_session, metadata, wait_for_ready, clock):
        self.outbox = queue.SimpleQueue()
        self.events = queue.SimpleQueue()
        self._clock = clock
        self._lock = threading.Lock()
        self._call = None        # the grpc call, once started (guarded by _lock)
        self._cancelled = False  # (guarded by _lock)
        self.opened = threading.Event()  # the server answered the open
        self.outbox.put(planner_pb2.StreamRequest(open=open_session))
        self.reader = threading.Thread(target=self._read, args=(stub, metadata, wait_for_ready), daemon=True,
                                       name="sparseplan-stream-reader")
        self.reader.start()

    def _requests(self):
        while True:
            item = self.outbox.get()
            if item is _END:
                return
            yield item

    def _push(self, kind, **fields):
        self.events.put(Event(kind, self._clock(), **fields))

    def _read(self, stub, metadata, wait_for_ready):
        try:
            call = stub.Stream(self._requests(), metadata=metadata, wait_for_ready=wait_for_ready)
            with self._lock:
                self._call = call
                cancelled = self._cancelled
            if cancelled:
                call.cancel()
            first = True
            for response in call:
                kind = response.WhichOneof("kind")
                if first and kind != "opened":
                    self._push(CLOSED, error=Internal("the server's first message was not 'opened'",
                                                      rpc="Planner.Stream"))
                    call.cancel()
                    return
                first = False
                if kind == "opened":
                    self.opened.set()
                    self._push(OPENED, opened=response.opened)
                elif kind == "chunk":
                    self._push(CHUNK, chunk=response.chunk)
            self._push(CLOSED, error=Unavailable("the server ended the stream", rpc="Planner.Stream"))
        except grpc.RpcError as e:
            self._push(CLOSED, error=from_rpc_error(e, "Planner.Stream"))
        except Exception as e:  # a broken request or channel: still an event, never a dead thread
            self._push(CLOSED, error=Internal("%s: %s" % (type(e).__name__, e), rpc="Planner.Stream"))
        finally:
            self.outbox.put(_END)  # gRPC's request thread must not wait on the outbox forever

    def half_close(self):
        self.outbox.put(_END)

    def cancel(self):
        with self._lock:
            self._cancelled = True
            call = self._call
        if call is not None:
            call.cancel()
        self.outbox.put(_END)


class StreamTransport:
    """Planner.Stream over a PlannerStub, one call at a time. Non-blocking except close()."""

    def __init__(self, stub, metadata=(), wait_for_ready=True, clock=time.monotonic):
        self._stub = stub
        self._metadata = tuple(metadata)
        self._wait_for_ready = wait_for_ready
        self._clock = clock
        self._current = None

    def open(self, open_session):
        """Starts a new stream whose first message is `open_session`, abandoning the current one. The
        outcome arrives as an OPENED or CLOSED event."""
        if self._current is not None:
            self._current.cancel()
        self._current = _Call(self._stub, open_session, self._metadata, self._wait_for_ready, self._clock)

    def send(self, observation):
        """Queues a StreamObservation on the current stream (a failure arrives as CLOSED).
        REQUIRES: OPENED was reported for the current stream."""
        if self._current is not None:
            self._current.outbox.put(planner_pb2.StreamRequest(observation=observation))

    def poll(self):
        """The current stream's next Event, or None when none is ready."""
        if self._current is None:
            return None
        try:
            return self._current.events.get_nowait()
        except queue.Empty:
            return None

    def close(self, timeout=2.0):
        """Ends the current stream: half-closes it so the server can finish with OK, and cancels it when it
        lingers past `timeout` seconds. Blocks at most about `timeout`. No event is reported after."""
        call, self._current = self._current, None
        if call is None:
            return
        if not call.opened.is_set():  # still waiting for its session: nothing to finish
            call.cancel()
            call.reader.join(1.0)
            return
        call.half_close()
        call.reader.join(timeout)
        if call.reader.is_alive():
            call.cancel()
            call.reader.join(1.0)
