#include "server/json_gateway.h"

#include <string_view>
#include <utility>

#include "absl/cleanup/cleanup.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "httplib.h"
#include "server/error_text.h"
#include "server/json_mapping.h"
#include "server/model_description.h"
#include "server/planning_call.h"
#include "server/status_mapping.h"
#include "server/web_view.h"
#include "server/web_view_page.h"

namespace sparseplan::server {
namespace {

using httplib::Request;
using httplib::Response;

constexpr char kJson[] = "application/json";

// Writes `status` as the error body under its HTTP code (or `http_code` when given).
void WriteStatus(const absl::Status& status, Response& res, int http_code = 0) {
  res.status = http_code > 0 ? http_code : ToHttpStatus(status.code());
  const int64_t retry = RetryAfterSeconds(status);
  if (retry >= 0) res.set_header("Retry-After", std::to_string(retry));
  res.set_content(StatusJson(status), kJson);
}

// The caller in gRPC's peer notation ("ipv4:127.0.0.1:5000"), so logs and fairness keys look alike.
std::string PeerOf(const Request& req) {
  const bool v6 = req.remote_addr.find(':') != std::string::npos;
  return v6 ? absl::StrCat("ipv6:[", req.remote_addr, "]:", req.remote_port)
            : absl::StrCat("ipv4:", req.remote_addr, ":", req.remote_port);
}

// X-Deadline-Ms: milliseconds from receipt, like a gRPC client's timeout.
absl::Status ParseDeadline(const Request& req, absl::Time received, absl::Time* deadline) {
  if (!req.has_header("X-Deadline-Ms")) return absl::OkStatus();
  const std::string value = req.get_header_value("X-Deadline-Ms");
  int64_t ms = 0;
  if (!absl::SimpleAtoi(value, &ms) || ms <= 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "X-Deadline-Ms: expected a positive whole number of milliseconds, got ", ErrorValue(value)));
  }
  *deadline = received + absl::Milliseconds(ms);
  return absl::OkStatus();
}

// The URL's query parameters. Not req.params: httplib also merges form-encoded bodies into those,
// and `curl -d` labels every body form-encoded.
httplib::Params QueryOf(const Request& req) {
  httplib::Params query;
  const size_t q = req.target.find('?');
  if (q != std::string::npos) httplib::detail::parse_query_text(req.target.substr(q + 1), query);
  return query;
}

// Query parameters are checked as strictly as bodies: `allowed` is the one a route takes ("" none).
absl::Status CheckQuery(const Request& req, const std::string& allowed) {
  for (const auto& [key, value] : QueryOf(req)) {
    if (key == allowed) continue;
    return absl::InvalidArgumentError(absl::StrCat("query parameter ", ErrorValue(key), ": not accepted by ",
                                                   req.method, " ", req.path,
                                                   allowed.empty() ? "" : " (only '" + allowed + "')"));
  }
  return absl::OkStatus();
}

// A handler's response as JSON, or its error.
template <typename Message>
absl::StatusOr<std::string> JsonOf(const absl::StatusOr<Message>& response) {
  if (!response.ok()) return response.status();
  return PrintJson(*response);
}

// Rank and Plan: parse, then `run` (RankCall or PlanCall, which note what the call imagined).
template <typename Req, typename Resp>
absl::StatusOr<std::string> RunPlanning(PlannerCore& core,
                                        absl::StatusOr<Resp> (*run)(PlannerCore&, const Req&, CallContext,
                                                                    RpcRecord*),
                                        const std::string& body, const CallContext& call, RpcRecord* rec) {
  Req request;
  if (absl::Status st = ParseJsonBody(body, &request); !st.ok()) return st;
  return JsonOf(run(core, request, call, rec));
}

// A route's handler; `body` is the request body (empty for GET).
using BodyHandler = std::function<void(const Request&, Response&, const std::string& body)>;

// Registers `handler` for `method` ("GET" or "POST") on `pattern`, and 405 answers for the other
// methods. POST bodies are read through a content reader rather than by httplib: httplib would parse
// bodies labelled form-encoded (curl -d labels every body so) as form fields and refuse those over
// 8 KiB; read here, every body is just JSON, up to the listener's limit.
void Route(httplib::Server& server, std::string_view method, const std::string& pattern,
           BodyHandler handler) {
  const std::string allow(method);
  auto not_allowed = [allow](const Request& req, Response& res) {
    WriteStatus(absl::UnimplementedError(
                    absl::StrCat(req.method, " ", req.path, ": method not allowed; use ", allow)),
                res, 405);
    res.set_header("Allow", allow);
  };
  if (method == "POST") {
    // Bodiless POSTs (no Content-Length) take the plain handler, the rest the content reader.
    server.Post(pattern, httplib::Server::Handler(
                             [handler](const Request& req, Response& res) { handler(req, res, req.body); }));
    server.Post(pattern,
                httplib::Server::HandlerWithContentReader(
                    [handler](const Request& req, Response& res, const httplib::ContentReader& reader) {
                      std::string body;
                      const bool read = reader([&body](const char* data, size_t n) {
                        body.append(data, n);
                        return true;
                      });
                      // httplib sets 413 when the body exceeds the limit (the error handler
                      // words it); a POST without Content-Length reads as an empty body.
                      if (read || (res.status != 413 && body.empty())) return handler(req, res, body);
                      if (res.status != 413) res.status = 400;
                    }));
    server.Get(pattern, not_allowed);
  } else {
    server.Get(pattern, [handler](const Request& req, Response& res) { handler(req, res, ""); });
    server.Post(pattern, not_allowed);
  }
  server.Put(pattern, not_allowed);
  server.Patch(pattern, not_allowed);
  server.Delete(pattern, not_allowed);
}

}  // namespace

absl::StatusOr<std::unique_ptr<JsonGateway>> JsonGateway::Start(const HttpListenerOptions& options,
                                                                PlannerCore& core, ModelRepository& models,
                                                                const Admission& admission,
                                                                RpcObserver observer) {
  auto gateway = std::unique_ptr<JsonGateway>(new JsonGateway(core, models, admission, std::move(observer)));
  const size_t max_body = options.max_body_bytes;
  HttpListenerOptions listen = options;
  // What the listener refuses itself (bad framing, over-size body, head timeout) reads like our errors.
  listen.error_body = [](const absl::Status& st) {
    return std::make_pair(std::string(kJson), StatusJson(st));
  };
  auto listener = HttpListener::Start(listen, [raw = gateway.get(), max_body](httplib::Server& server) {
    raw->Install(server);
    // Answers httplib produced itself (no route, body over the limit, unparsable request) get the
    // same JSON error shape as ours; bodies a handler already wrote are left alone.
    server.set_error_handler(
        httplib::Server::HandlerWithResponse([max_body](const Request& req, Response& res) {
          if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
          absl::Status st;
          if (res.status == 404) {
            st = absl::NotFoundError(absl::StrCat("no route for ", req.method, " ", req.path));
          } else if (res.status == 413) {
            st = absl::ResourceExhaustedError(absl::StrCat("request body: larger than the limit of ",
                                                           max_body, " bytes (--max-message-bytes)"));
          } else if (res.status == 400) {
            st = absl::InvalidArgumentError("malformed HTTP request or incomplete body");
          } else {
            st = absl::UnknownError(absl::StrCat("HTTP ", res.status));
          }
          WriteStatus(st, res, res.status);
          return httplib::Server::HandlerResponse::Handled;
        }));
    server.set_exception_handler([](const Request&, Response& res, std::exception_ptr) {
      WriteStatus(absl::InternalError("internal error while serving the request"), res);
    });
  });
  if (!listener.ok()) return listener.status();
  gateway->listener_ = std::move(*listener);
  return gateway;
}

JsonGateway::~JsonGateway() { Shutdown(absl::Now()); }

void JsonGateway::Shutdown(absl::Time deadline) {
  {
    absl::MutexLock lock(&mu_);
    auto idle = [this]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) { return in_flight_ == 0; };
    mu_.AwaitWithDeadline(absl::Condition(&idle), deadline);
  }
  cancel_all_ = true;
  if (listener_) listener_->Stop();
}

void JsonGateway::Install(httplib::Server& server) {
  Route(server, "POST", "/v1/planner:rank",
        [this](const Request& req, Response& res, const std::string& body) {
          Serve("Rank", Role::kPlanning, "", req, res, [&](const CallContext& call, RpcRecord* rec) {
            return RunPlanning(core_, &RankCall, body, call, rec);
          });
        });
  Route(server, "POST", "/v1/planner:plan",
        [this](const Request& req, Response& res, const std::string& body) {
          Serve("Plan", Role::kPlanning, "", req, res, [&](const CallContext& call, RpcRecord* rec) {
            return RunPlanning(core_, &PlanCall, body, call, rec);
          });
        });
  Route(server, "POST", "/v1/planner:stream", [](const Request&, Response& res, const std::string&) {
    WriteStatus(absl::UnimplementedError("Planner.Stream is served over gRPC only; over HTTP use "
                                         "/v1/planner:rank or /v1/planner:plan with the recent history"),
                res);
  });
  Route(server, "GET", "/v1/models", [this](const Request& req, Response& res, const std::string&) {
    Serve("Models.List", Role::kPlanning, "", req, res,
          [&](const CallContext&, RpcRecord*) { return PrintJson(ListModels(models_)); });
  });
  Route(server, "GET", R"(/v1/models/([^/:]+))",
        [this](const Request& req, Response& res, const std::string&) {
          Serve("Models.Describe", Role::kPlanning, "version", req, res,
                [&](const CallContext&, RpcRecord* rec) -> absl::StatusOr<std::string> {
                  rec->model = req.matches[1];
                  const httplib::Params query = QueryOf(req);
                  const auto version = query.find("version");
                  return JsonOf(
                      DescribeModel(models_, rec->model, version == query.end() ? "" : version->second));
                });
        });
  Route(server, "POST", "/v1/models:load",
        [this](const Request& req, Response& res, const std::string& body) {
          Serve("Models.Load", Role::kAdmin, "", req, res,
                [&](const CallContext&, RpcRecord* rec) -> absl::StatusOr<std::string> {
                  v1::LoadModelRequest request;
                  if (absl::Status st = ParseJsonBody(body, &request); !st.ok()) return st;
                  rec->model = request.name();
                  return JsonOf(LoadModel(models_, request.name(), request.version()));
                });
        });
  Route(server, "POST", "/v1/models:unload",
        [this](const Request& req, Response& res, const std::string& body) {
          Serve("Models.Unload", Role::kAdmin, "", req, res,
                [&](const CallContext&, RpcRecord* rec) -> absl::StatusOr<std::string> {
                  v1::UnloadModelRequest request;
                  if (absl::Status st = ParseJsonBody(body, &request); !st.ok()) return st;
                  rec->model = request.model().name();
                  if (absl::Status st = models_.Unload(request.model().name(), request.model().version());
                      !st.ok()) {
                    return st;
                  }
                  return PrintJson(v1::UnloadModelResponse());
                });
        });
  // The live web view: a static page, and the JSON it polls.
  Route(server, "GET", "/view", [](const Request&, Response& res, const std::string&) {
    res.status = 200;
    res.set_header("Content-Security-Policy", kWebViewContentSecurityPolicy);
    res.set_header("Referrer-Policy", "no-referrer");  // a ?key= never leaves in a Referer
    res.set_header("X-Content-Type-Options", "nosniff");
    res.set_header("Cache-Control", "no-store");
    const std::string_view page = WebViewPage();
    res.set_content(page.data(), page.size(), "text/html; charset=utf-8");
  });
  Route(server, "GET", "/v1/view/sessions", [this](const Request& req, Response& res, const std::string&) {
    ServeView(req, res,
              [&]() -> absl::StatusOr<std::string> { return ViewSessionsJson(core_.sessions(), models_); });
  });
  Route(server, "GET", R"(/v1/view/sessions/(.+))",
        [this](const Request& req, Response& res, const std::string&) {
          ServeView(req, res, [&] { return ViewSessionJson(core_.sessions(), req.matches[1]); });
        });
}

void JsonGateway::ServeView(const Request& req, Response& res,
                            const std::function<absl::StatusOr<std::string>()>& body) {
  absl::Status st = admission_.Authorize(
      ExtractApiKey(req.get_header_value("x-api-key"), req.get_header_value("authorization")),
      Role::kPlanning);
  if (st.ok()) st = CheckQuery(req, "");
  if (st.ok()) {
    absl::StatusOr<std::string> json = body();
    if (json.ok()) {
      res.status = 200;
      res.set_header("Cache-Control", "no-store");
      res.set_content(std::move(*json), kJson);
      return;
    }
    st = json.status();
  }
  WriteStatus(st, res);
}

void JsonGateway::Serve(const char* method, Role role, const char* allowed_query, const Request& req,
                        Response& res, const CallBody& body) {
  CallRecorder recorder(method, PeerOf(req), observer_);
  const absl::Time received = absl::Now();
  {
    absl::MutexLock lock(&mu_);
    ++in_flight_;
  }
  absl::Cleanup done = [this] {
    absl::MutexLock lock(&mu_);
    --in_flight_;
  };
  // The same order of checks as the gRPC services: who, then whether we serve, then what.
  absl::Status st = admission_.Admit(
      ExtractApiKey(req.get_header_value("x-api-key"), req.get_header_value("authorization")), role);
  CallContext call;
  call.client_id = recorder.record().peer;
  call.cancelled = [this] { return cancel_all_.load(); };
  if (st.ok()) st = CheckQuery(req, allowed_query);
  if (st.ok()) st = ParseDeadline(req, received, &call.deadline);
  if (st.ok()) {
    absl::StatusOr<std::string> json = body(call, &recorder.record());
    if (json.ok()) {
      res.status = 200;
      res.set_content(std::move(*json), kJson);
    } else {
      st = json.status();
    }
  }
  if (!st.ok()) WriteStatus(st, res);
  recorder.Report(st.code());
}

}  // namespace sparseplan::server
