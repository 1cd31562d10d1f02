"""Typed errors: one exception class per gRPC status code, under SparseplanError.

Every call of the client raises a subclass of SparseplanError, never a bare grpc.RpcError. The class says
what happened (InvalidArgument, ResourceExhausted, Unavailable, ...); the attributes say where:

    try:
        client.rank(...)
    except sparseplan.InvalidArgument as e:
        print(e.field, e.details)        # "candidates.shape[1]", "4 actions per chunk must be ..."
    except sparseplan.ResourceExhausted as e:
        time.sleep(e.retry_after or 1.0)  # seconds, from the server's grpc-retry-pushback-ms

`permanent` is True for the codes another attempt cannot fix (the robot's stream session ends on them at
once, as client/async_robot.cc does); Unavailable, ResourceExhausted, DeadlineExceeded and the like are
transient. Arguments the client itself refuses before any call are InvalidArgument too (rpc is None).
"""
import re

import grpc

# "history.observations[1].image: missing", "candidates: action 2 dim 1 = ...",
# "initial_backoff, max_backoff: need ...": the field paths the server's (and this client's) messages
# start with (server/ names every offending field this way).
_FIELD_PATH = r"[A-Za-z_][A-Za-z0-9_]*(?:\[\d+\])*(?:\.[A-Za-z_][A-Za-z0-9_]*(?:\[\d+\])*)*"
_FIELDS_PREFIX = re.compile(r"^(%s(?:, %s)*): " % (_FIELD_PATH, _FIELD_PATH))


def parse_fields(message):
    """The field paths a status message starts with ("a.b[2]: ..." -> ("a.b[2]",)); () when none."""
    match = _FIELDS_PREFIX.match(message or "")
    return tuple(match.group(1).split(", ")) if match else ()


class SparseplanError(Exception):
    """A failed call. Attributes:

    code:      the grpc.StatusCode
    rpc:       "Planner.Rank", "Models.Describe", ...; None for arguments refused by the client itself
    details:   the server's message, unchanged
    fields:    the field paths the message names first (InvalidArgument and others); () when none
    field:     fields[0], or None
    retry_after: seconds the server asks the caller to wait before retrying (grpc-retry-pushback-ms),
               or None when it sent no hint
    trailing_metadata: the call's trailing metadata as a tuple of (key, value)
    """

    code = grpc.StatusCode.UNKNOWN
    permanent = False  # another attempt with the same request cannot succeed

    def __init__(self, details, rpc=None, code=None, trailing_metadata=()):
        self.details = details or ""
        self.rpc = rpc
        if code is not None:
            self.code = code
        self.trailing_metadata = tuple(trailing_metadata or ())
        self.fields = parse_fields(self.details)
        self.field = self.fields[0] if self.fields else None
        self.retry_after = _retry_after(self.trailing_metadata)
        super().__init__("%s%s: %s" % (rpc + ": " if rpc else "", self.code.name, self.details))


class InvalidArgument(SparseplanError, ValueError):
    """The request (or an argument of the client) is malformed or out of range; `field` names it."""
    code = grpc.StatusCode.INVALID_ARGUMENT
    permanent = True


class OutOfRange(SparseplanError, ValueError):
    code = grpc.StatusCode.OUT_OF_RANGE
    permanent = True


class NotFound(SparseplanError):
    """No such model or version (or an unreadable file given to the client)."""
    code = grpc.StatusCode.NOT_FOUND
    permanent = True


class AlreadyExists(SparseplanError):
    code = grpc.StatusCode.ALREADY_EXISTS
    permanent = True


class PermissionDenied(SparseplanError):
    """The API key may not do this (a planning key on Models.Load/Unload)."""
    code = grpc.StatusCode.PERMISSION_DENIED
    permanent = True


class Unauthenticated(SparseplanError):
    """No API key, or one the server does not know."""
    code = grpc.StatusCode.UNAUTHENTICATED
    permanent = True


class FailedPrecondition(SparseplanError):
    """The server cannot do this in its state (e.g. Models.Load without a model repository)."""
    code = grpc.StatusCode.FAILED_PRECONDITION
    permanent = True


class ResourceExhausted(SparseplanError):
    """Overload (queue full, predicted wait past the deadline: `retry_after` says when to come back), a
    request over the per-request work limit, or a message over the size limit."""
    code = grpc.StatusCode.RESOURCE_EXHAUSTED


class Unavailable(SparseplanError):
    """No server reachable, or it is draining: retry, on another replica if there is one."""
    code = grpc.StatusCode.UNAVAILABLE


class DeadlineExceeded(SparseplanError):
    """The call's deadline passed (or the server predicted it would, and ran nothing)."""
    code = grpc.StatusCode.DEADLINE_EXCEEDED


class Cancelled(SparseplanError):
    code = grpc.StatusCode.CANCELLED


class Aborted(SparseplanError):
    code = grpc.StatusCode.ABORTED


class Unimplemented(SparseplanError):
    code = grpc.StatusCode.UNIMPLEMENTED
    permanent = True


class Internal(SparseplanError):
    code = grpc.StatusCode.INTERNAL


class DataLoss(SparseplanError):
    code = grpc.StatusCode.DATA_LOSS
    permanent = True


class Unknown(SparseplanError):
    code = grpc.StatusCode.UNKNOWN


_BY_CODE = {cls.code: cls for cls in [
    InvalidArgument, OutOfRange, NotFound, AlreadyExists, PermissionDenied, Unauthenticated,
    FailedPrecondition, ResourceExhausted, Unavailable, DeadlineExceeded, Cancelled, Aborted, Unimplemented,
    Internal, DataLoss, Unknown]}


def error_class(code):
    """The SparseplanError subclass of a grpc.StatusCode (Unknown for codes without one)."""
    return _BY_CODE.get(code, Unknown)


def from_rpc_error(error, rpc):
    """The typed error of a grpc.RpcError raised by the call named `rpc` ("Planner.Rank")."""
    code = error.code() if hasattr(error, "code") else grpc.StatusCode.UNKNOWN
    details = error.details() if hasattr(error, "details") else str(error)
    trailing = error.trailing_metadata() if hasattr(error, "trailing_metadata") else ()
    return make_error(code, details, rpc, trailing)


def make_error(code, details, rpc=None, trailing_metadata=()):
    """A typed error with `code` and `details` (the server's message)."""
    cls = error_class(code)
    return cls(details, rpc=rpc, code=code, trailing_metadata=trailing_metadata or ())


def _retry_after(trailing_metadata):
    for key, value in trailing_metadata:
        if key == "grpc-retry-pushback-ms":
            try:
                ms = int(value)
            except (TypeError, ValueError):
                return None
            return ms / 1000.0 if ms >= 0 else None
    return None
