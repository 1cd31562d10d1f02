"""The gRPC channel a client talks over, set up as client/planner_client.cc does for robots.

TLS or mutual TLS, message size limits, keepalive pings, fast reconnection after a lost connection,
retries of unary calls on UNAVAILABLE only (gRPC's service config: transparent, within the call's
deadline; never of Planner.Stream, which a session resumes itself), and round_robin load balancing over
every address a target resolves to (dns:///sparseplan-grpc.ns.svc.cluster.local:50051 behind a headless
Kubernetes Service, deploy/README.md, or "ipv4:10.0.0.1:50051,10.0.0.2:50051").
"""
import dataclasses
import json

import grpc

from sparseplan.errors import InvalidArgument, NotFound


@dataclasses.dataclass
class ChannelOptions:
    """Connection settings; the defaults are PlannerClientOptions' (client/planner_client.h). Seconds."""
    target: str = "127.0.0.1:50051"  # host:port, or any gRPC target URI (dns:///host:port, ...)
    api_key: str = ""                # sent as "x-api-key" metadata on every call; empty: none

    # TLS is on when `tls` is set or any tls_* file is given.
    tls: bool = False
    tls_ca_file: str = ""      # PEM roots the server's certificate must chain to; empty: system roots
    tls_cert_file: str = ""    # PEM client certificate chain, for mutual TLS (with tls_key_file)
    tls_key_file: str = ""     # PEM client private key
    tls_server_name: str = ""  # name expected in the server's certificate; empty: the target's host

    timeout: float = 30.0                # default deadline of each unary call (all attempts together)
    max_message_bytes: int = 64 << 20    # largest message sent or received
    keepalive_time: float = 30.0         # ping interval while calls are active; 0: off
    keepalive_timeout: float = 10.0      # a ping unanswered this long breaks the connection

    # Retries of unary calls on UNAVAILABLE (never of Planner.Stream).
    max_attempts: int = 5                # total attempts, 1..5 (gRPC caps at 5); 1 disables retries
    initial_backoff: float = 0.1
    max_backoff: float = 2.0
    backoff_multiplier: float = 2.0
    # Planner.Stream calls wait for the channel to (re)connect instead of failing at once while it is down.
    stream_wait_for_ready: bool = True
    # Backoff between connection attempts after a connection is lost.
    min_reconnect_backoff: float = 0.1
    max_reconnect_backoff: float = 2.0
    # Load-balancing policy over the target's addresses: "round_robin" (calls, Planner.Stream included,
    # spread over every resolved replica; a lost replica's calls move to the others) or "pick_first"
    # (gRPC's own default: every call of the channel to one address).
    load_balancing: str = "round_robin"

    @property
    def tls_enabled(self):
        return bool(self.tls or self.tls_ca_file or self.tls_cert_file)


def validate(options):
    """Raises InvalidArgument naming the option (or options) that is out of range."""
    o = options
    if not o.target:
        raise InvalidArgument("target: empty (expected host:port)")
    if not 1 <= o.max_attempts <= 5:
        raise InvalidArgument("max_attempts: %r outside 1..5" % o.max_attempts)
    if not 0 < o.initial_backoff <= o.max_backoff:
        raise InvalidArgument("initial_backoff, max_backoff: need 0 < initial_backoff <= max_backoff")
    if not o.backoff_multiplier >= 1.0:
        raise InvalidArgument("backoff_multiplier: must be >= 1")
    if o.max_message_bytes <= 0:
        raise InvalidArgument("max_message_bytes: must be > 0")
    if not o.timeout > 0:
        raise InvalidArgument("timeout: must be > 0 seconds")
    if o.keepalive_time < 0 or o.keepalive_timeout <= 0:
        raise InvalidArgument("keepalive_time, keepalive_timeout: need keepalive_time >= 0 and keepalive_timeout > 0")
    if bool(o.tls_cert_file) != bool(o.tls_key_file):
        raise InvalidArgument("tls_cert_file, tls_key_file: give both for mutual TLS, or neither")
    if not 0 < o.min_reconnect_backoff <= o.max_reconnect_backoff:
        raise InvalidArgument("min_reconnect_backoff, max_reconnect_backoff: need 0 < min_reconnect_backoff "
                              "<= max_reconnect_backoff")
    if o.load_balancing not in ("round_robin", "pick_first"):
        raise InvalidArgument("load_balancing: %r is not round_robin or pick_first" % o.load_balancing)


def service_config_json(options):
    """The gRPC service config (JSON) `options` imply: the unary methods' retry policy and the LB policy."""
    names = [{"service": "sparseplan.v1.Planner", "method": "Rank"},
             {"service": "sparseplan.v1.Planner", "method": "Plan"},
             {"service": "sparseplan.v1.Models"},
             {"service": "grpc.health.v1.Health", "method": "Check"}]
    method = {"name": names}
    if options.max_attempts > 1:
        method["retryPolicy"] = {
            "maxAttempts": options.max_attempts,
            "initialBackoff": "%.3fs" % options.initial_backoff,
            "maxBackoff": "%.3fs" % options.max_backoff,
            "backoffMultiplier": options.backoff_multiplier,
            "retryableStatusCodes": ["UNAVAILABLE"],
        }
    config = {"loadBalancingConfig": [{options.load_balancing: {}}], "methodConfig": [method]}
    return json.dumps(config, sort_keys=True)


def _read_pem(path, field):
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise NotFound("%s: cannot read '%s' (%s)" % (field, path, e.strerror)) from None
    if b"-----BEGIN" not in data:
        raise InvalidArgument("%s: '%s' is not a PEM file" % (field, path))
    return data


def make_channel(options):
    """A grpc.Channel with `options`' credentials, limits, keepalive, retries, reconnect backoff and load
    balancing. It connects lazily. Raises InvalidArgument naming a bad option, NotFound for an unreadable
    TLS file."""
    validate(options)
    args = [
        ("grpc.max_send_message_length", options.max_message_bytes),
        ("grpc.max_receive_message_length", options.max_message_bytes),
        ("grpc.service_config", service_config_json(options)),
        ("grpc.enable_retries", 1),
        # After a lost connection (a restarted or replaced server) try again soon, not after gRPC's
        # default 1 s growing to 2 minutes.
        ("grpc.initial_reconnect_backoff_ms", int(options.min_reconnect_backoff * 1000)),
        ("grpc.max_reconnect_backoff_ms", int(options.max_reconnect_backoff * 1000)),
    ]
    if options.keepalive_time > 0:
        args += [("grpc.keepalive_time_ms", int(options.keepalive_time * 1000)),
                 ("grpc.keepalive_timeout_ms", int(options.keepalive_timeout * 1000))]
    if not options.tls_enabled:
        return grpc.insecure_channel(options.target, options=args)
    roots = _read_pem(options.tls_ca_file, "tls_ca_file") if options.tls_ca_file else None
    cert = key = None
    if options.tls_cert_file:
        cert = _read_pem(options.tls_cert_file, "tls_cert_file")
        key = _read_pem(options.tls_key_file, "tls_key_file")
    if options.tls_server_name:
        args.append(("grpc.ssl_target_name_override", options.tls_server_name))
    credentials = grpc.ssl_channel_credentials(root_certificates=roots, private_key=key, certificate_chain=cert)
    return grpc.secure_channel(options.target, credentials, options=args)
