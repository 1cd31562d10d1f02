"""Client: a connection to a sparseplan server (Planner, Models, Health), the Python PlannerClient.

    client = sparseplan.Client("127.0.0.1:50051", api_key="KEY")
    result = client.rank(frames, goal, candidates)          # Planner.Rank
    plan = client.plan(frames, goal, settings={"cem": {"samples": 32}})
    with client.stream(goal) as session:                    # Planner.Stream, the async-robot loop
        for step in session.run(sense, max_steps=100):
            robot.apply(step.action)

Thread-safe: calls may run concurrently from many threads over the one channel (a StreamSession itself
belongs to one control loop). Every failed call raises a sparseplan.errors.SparseplanError subclass.
"""
import dataclasses
import math

import grpc

from sparseplan._stubs import health_pb2, health_pb2_grpc, models_pb2, models_pb2_grpc, planner_pb2
from sparseplan._stubs import planner_pb2_grpc, types_pb2
from sparseplan.arrays import float_array
from sparseplan.channel import ChannelOptions, make_channel
from sparseplan.errors import InvalidArgument, from_rpc_error
from sparseplan.frames import goal_proto, history_proto
from sparseplan.results import ModelInfo, PlanResult, RankResult
from sparseplan.settings import settings_proto
from sparseplan.stream import StreamSession
from sparseplan.stream_options import StreamOptions
from sparseplan.stream_transport import StreamTransport

DEFAULT_MODEL = "default"


def _model_ref(model, version):
    if isinstance(model, types_pb2.ModelRef):
        return model
    return types_pb2.ModelRef(name=model or "", version=version or "")


def _fill(options_cls, options, kwargs, what):
    """options_cls from `options` (an instance or None) with the fields in kwargs replaced."""
    options = options if options is not None else options_cls()
    names = {f.name for f in dataclasses.fields(options_cls)}
    unknown = sorted(set(kwargs) - names)
    if unknown:
        raise TypeError("%s: unknown option(s) %s" % (what, ", ".join(unknown)))
    return dataclasses.replace(options, **kwargs)


class Client:
    """A channel to one target and typed wrappers of its calls."""

    def __init__(self, target=None, *, options=None, **kwargs):
        """target: host:port or any gRPC target URI (default 127.0.0.1:50051). options: ChannelOptions;
        keyword arguments override its fields (api_key=, tls_ca_file=, timeout=, load_balancing=, ...).
        The channel connects lazily. Raises InvalidArgument naming a bad option, NotFound for an
        unreadable TLS file, TypeError for an unknown option."""
        if target is not None:
            kwargs["target"] = target
        self.options = _fill(ChannelOptions, options, kwargs, "Client")
        self.channel = make_channel(self.options)
        self._metadata = (("x-api-key", self.options.api_key),) if self.options.api_key else ()
        self._planner = planner_pb2_grpc.PlannerStub(self.channel)
        self._models = models_pb2_grpc.ModelsStub(self.channel)
        self._health = health_pb2_grpc.HealthStub(self.channel)

    def close(self):
        """Closes the channel; calls in flight are cancelled."""
        self.channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def wait_ready(self, timeout=10.0):
        """Blocks until the channel is connected; False when `timeout` seconds pass first."""
        try:
            grpc.channel_ready_future(self.channel).result(timeout=timeout)
            return True
        except grpc.FutureTimeoutError:
            return False

    def _call(self, method, request, rpc, timeout):
        # timeout None: the options' default; math.inf: no deadline.
        if timeout is None:
            timeout = self.options.timeout
        elif timeout <= 0:
            raise InvalidArgument("timeout: must be > 0 seconds, got %r" % timeout)
        try:
            return method(request, timeout=None if math.isinf(timeout) else timeout, metadata=self._metadata)
        except grpc.RpcError as e:
            raise from_rpc_error(e, rpc) from None

    # ---- Planner ----

    def rank(self, frames, goal, candidates, *, executed_actions=None, settings=None, model=DEFAULT_MODEL,
             version="", session_id="", timeout=None):
        """Planner.Rank: scores candidate chunks with the world model, lowest predicted cost first.

        frames: a Frame or a list of Frames (1..num_hist, oldest first, frameskip apart); executed_actions:
        the ((len(frames) - 1) * frameskip, A) actions between them; goal: a Goal or an image;
        candidates: (K, H * frameskip, A) raw actions (numpy array or nested lists); settings: see
        sparseplan.settings; session_id: reuse a session's cached goal encoding; timeout: seconds (None:
        the client's default). Returns a RankResult. Blocks until the answer or the deadline.
        """
        request = planner_pb2.RankRequest(
            model=_model_ref(model, version), history=history_proto(frames, executed_actions),
            goal=goal_proto(goal), candidates=float_array(candidates, "candidates", ndim=3),
            settings=settings_proto(settings), session_id=session_id)
        return RankResult.from_proto(self._call(self._planner.Rank, request, "Planner.Rank", timeout))

    def plan(self, frames, goal, *, executed_actions=None, settings=None, model=DEFAULT_MODEL, version="",
             session_id="", timeout=None):
        """Planner.Plan: one MPC step of CEM from the history towards the goal; arguments as rank().
        Returns a PlanResult. Blocks until the answer or the deadline."""
        request = planner_pb2.PlanRequest(
            model=_model_ref(model, version), history=history_proto(frames, executed_actions),
            goal=goal_proto(goal), settings=settings_proto(settings), session_id=session_id)
        return PlanResult.from_proto(self._call(self._planner.Plan, request, "Planner.Plan", timeout))

    def stream(self, goal, *, settings=None, model=DEFAULT_MODEL, version="", session_id="", options=None,
               **kwargs):
        """Opens a Planner.Stream session towards `goal` and returns its StreamSession (see
        sparseplan.stream: the async-robot loop). options: StreamOptions; keyword arguments override its
        fields (threshold=, control_period=, chunk_size=, aggregate=, ...). Non-blocking: the session opens
        in the background. session_id: client-chosen (logs, resumption); empty: the server makes one."""
        stream_options = _fill(StreamOptions, options, kwargs, "Client.stream")
        open_session = planner_pb2.OpenSession(model=_model_ref(model, version), goal=goal_proto(goal),
                                               settings=settings_proto(settings), session_id=session_id)
        transport = StreamTransport(self._planner, self._metadata, self.options.stream_wait_for_ready)
        return StreamSession(transport, open_session, stream_options)

    # ---- Models ----

    def list_models(self, timeout=None):
        """Models.List: every hosted model version, as ModelInfo."""
        response = self._call(self._models.List, models_pb2.ListModelsRequest(), "Models.List", timeout)
        return [ModelInfo.from_proto(m) for m in response.models]

    def describe_model(self, name=DEFAULT_MODEL, version="", timeout=None):
        """Models.Describe: one model (the latest version when `version` is empty). NotFound if absent."""
        request = models_pb2.DescribeModelRequest(model=_model_ref(name, version))
        return ModelInfo.from_proto(self._call(self._models.Describe, request, "Models.Describe", timeout))

    def load_model(self, name, version="", timeout=None):
        """Models.Load (admin key): loads a version from the server's repository; its ModelInfo."""
        request = models_pb2.LoadModelRequest(name=name, version=version)
        return ModelInfo.from_proto(self._call(self._models.Load, request, "Models.Load", timeout))

    def unload_model(self, name, version="", timeout=None):
        """Models.Unload (admin key)."""
        request = models_pb2.UnloadModelRequest(model=_model_ref(name, version))
        self._call(self._models.Unload, request, "Models.Unload", timeout)

    # ---- Health ----

    def health(self, service="", timeout=None):
        """grpc.health.v1.Health/Check of `service` ("" = the whole server, "sparseplan.v1.Planner"):
        "SERVING", "NOT_SERVING", ... Needs no API key."""
        request = health_pb2.HealthCheckRequest(service=service)
        response = self._call(self._health.Check, request, "Health.Check", timeout)
        return health_pb2.HealthCheckResponse.ServingStatus.Name(response.status)
