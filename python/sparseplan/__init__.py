"""sparseplan: a Python client for the sparseplan planning server (proto/sparseplan/v1).

    import sparseplan
    client = sparseplan.Client("127.0.0.1:50051")
    frame = sparseplan.Frame(image=rgb, proprio=[x, y, vx, vy])      # rgb: (H, W, 3) uint8, or PNG bytes
    goal = sparseplan.Goal(image=goal_rgb, proprio=[gx, gy, 0, 0])
    best = client.rank(frame, goal, candidates).best                 # candidates: (K, H * frameskip, A)
    plan = client.plan(frame, goal, settings=sparseplan.Settings(cem=sparseplan.Cem(samples=32)))
    with client.stream(goal) as session:                              # the async-robot loop
        for step in session.run(sense, max_steps=100):
            robot.apply(step.action)

Modules, one concept each: client (Client), channel (ChannelOptions: TLS, keys, retries, load balancing),
errors (typed errors), frames (Frame, Goal), images, arrays, settings (Settings, Cem), results,
stream (StreamSession, Step, SessionReport), stream_options (StreamOptions), action_queue,
robot_history, stream_transport. The generated protobuf modules are
sparseplan.v1.{types,planner,models}_pb2 (and *_pb2_grpc). Needs python3-grpcio and python3-protobuf;
numpy is optional.
"""
from sparseplan.action_queue import ActionQueue
from sparseplan.channel import ChannelOptions
from sparseplan.client import DEFAULT_MODEL, Client
from sparseplan.errors import (Aborted, AlreadyExists, Cancelled, DataLoss, DeadlineExceeded, FailedPrecondition,
                               Internal, InvalidArgument, NotFound, OutOfRange, PermissionDenied,
                               ResourceExhausted, SparseplanError, Unauthenticated, Unavailable, Unimplemented,
                               Unknown)
from sparseplan.frames import Frame, Goal
from sparseplan.images import encode_png, raw_image
from sparseplan.results import (ActionChunk, Imagination, ModelInfo, PlanResult, RankedCandidate, RankResult,
                                SessionInfo, Timings)
from sparseplan.settings import Cem, Settings
from sparseplan.stream import SessionReport, Step, StreamSession
from sparseplan.stream_options import StreamOptions

__version__ = "0.1.0"

__all__ = [
    "Aborted", "ActionChunk", "ActionQueue", "AlreadyExists", "Cancelled", "Cem", "ChannelOptions", "Client",
    "DEFAULT_MODEL", "DataLoss", "DeadlineExceeded", "FailedPrecondition", "Frame", "Goal", "Imagination",
    "Internal", "InvalidArgument", "ModelInfo", "NotFound", "OutOfRange", "PermissionDenied", "PlanResult",
    "RankResult", "RankedCandidate", "ResourceExhausted", "SessionInfo", "SessionReport", "Settings",
    "SparseplanError", "Step", "StreamOptions", "StreamSession", "Timings", "Unauthenticated", "Unavailable",
    "Unimplemented", "Unknown", "encode_png", "raw_image",
]
