// sparseplan: the command-line client of a planning server.
//
//   sparseplan health
//   sparseplan models list | describe NAME [--model-version V] | load NAME [--model-version V] |
//                   unload NAME [--model-version V]
//   sparseplan rank --image obs.png --goal goal.png --candidates chunks.json [--json]
//   sparseplan plan --image t0.png --image t5.png --executed-actions a.json --goal goal.png --samples 64
//
//   sparseplan --version
//
// Global flags (--target, --api-key, --tls-*, --deadline-s, --json) may come before or after the command.
// Output is a table, or the response in protobuf's JSON mapping with --json. Exit codes: 0 OK, 1 the call
// failed (or health is not SERVING), 2 bad usage.
#include <cstdlib>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "cli/command_line.h"
#include "client/float_array_json.h"
#include "client/image_codec.h"
#include "client/planner_client.h"
#include "google/protobuf/util/json_util.h"

namespace {

namespace client = sparseplan::client;
namespace v1 = sparseplan::v1;

struct CliFlags {
  client::PlannerClientOptions channel;
  double deadline_s = 30;
  bool json = false;
  std::string service;                    // health
  std::string model_name, model_version;  // models describe/load/unload
  // rank / plan
  std::string model;
  std::vector<std::string> images, proprio;
  std::string goal, goal_proprio, candidates, executed_actions;
  std::optional<int64_t> timestep;
  int horizon = 0, samples = 0, topk = 0, iterations = 0, execute_steps = 0;
  std::optional<float> drop_ratio, alpha;
  std::optional<double> latency_budget_ms;
  std::string selector;
  uint64_t seed = 0;
};

int Fail(const std::string& message, int code = 1) {
  std::cerr << "sparseplan: " << message << "\n";
  return code;
}

int FailStatus(const absl::Status& status) {
  std::string hint;
  if (status.code() == absl::StatusCode::kUnauthenticated) hint = " (check --api-key or $SPARSEPLAN_API_KEY)";
  if (status.code() == absl::StatusCode::kPermissionDenied) hint = " (this call needs an admin key)";
  return Fail(absl::StrCat(status.ToString(), hint));
}

void PrintJson(const google::protobuf::Message& message) {
  std::string out;
  google::protobuf::util::JsonPrintOptions o;
  o.add_whitespace = true;
  o.always_print_primitive_fields = true;
  o.preserve_proto_field_names = true;
  (void)google::protobuf::util::MessageToJsonString(message, &out, o);
  std::cout << out;
  if (out.empty() || out.back() != '\n') std::cout << "\n";
}

// "0.1,0.2" -> {0.1, 0.2}; `field` names the flag in errors.
absl::StatusOr<std::vector<float>> ParseFloats(const std::string& text, const std::string& field) {
  std::vector<float> out;
  for (absl::string_view part : absl::StrSplit(text, ',', absl::SkipWhitespace())) {
    float v;
    if (!absl::SimpleAtof(part, &v)) {
      return absl::InvalidArgumentError(absl::StrCat(field, ": '", part, "' is not a number"));
    }
    out.push_back(v);
  }
  return out;
}

void PrintModel(const v1::ModelDescription& m) {
  std::cout << absl::StrFormat(
      "%s v%s  %s  image %d px, %d patches, num_hist %d, frameskip %d, action %d-d [", m.name(), m.version(),
      m.state(), m.image_size(), m.num_patches(), m.num_hist(), m.frameskip(), m.action_dim());
  for (int i = 0; i < m.action_low_size(); ++i) {
    std::cout << (i ? ", " : "") << m.action_low(i) << ".."
              << (i < m.action_high_size() ? m.action_high(i) : 0);
  }
  std::cout << absl::StrFormat(
      "], proprio %d-d, encoder %s, %s pos embedding, depth %d, alpha %g, source %s\n", m.proprio_dim(),
      m.encoder_variant(), m.pos_embedding(), m.predictor_depth(), m.alpha(), m.source());
}

void PrintTimings(const v1::ServerTimings& t, const v1::ImaginationReport& r, const std::string& version) {
  std::cout << absl::StrFormat(
      "model version %s; drop ratio %.2f (%d of %d tokens, %s%s); predictor calls %d\n", version,
      r.drop_ratio(), r.tokens_kept(), r.tokens_total(), r.selector(),
      r.chosen_by_budget() ? ", chosen by the latency budget" : "", r.predictor_calls());
  std::cout << absl::StrFormat("server ms: queue %.2f  decode %.2f  encode %.2f  imagine %.2f  total %.2f\n",
                               t.queue_ms(), t.decode_ms(), t.encode_ms(), t.imagine_ms(), t.total_ms());
}

void PrintChunk(const v1::ActionChunk& c) {
  const int64_t rows = c.actions().shape_size() == 2 ? c.actions().shape(0) : 0;
  const int64_t A = c.actions().shape_size() == 2 ? c.actions().shape(1) : 0;
  std::cout << absl::StrFormat("chunk: %d actions from timestep %d, predicted cost %.6g\n", rows,
                               c.start_timestep(), c.cost());
  std::cout << "  timestep  action\n";
  for (int64_t i = 0; i < rows; ++i) {
    std::cout << absl::StrFormat("  %8d ", c.start_timestep() + i);
    for (int64_t a = 0; a < A; ++a) std::cout << absl::StrFormat(" %+.4f", c.actions().values(i * A + a));
    std::cout << "\n";
  }
}

// History, goal and settings shared by rank and plan.
absl::Status BuildInputs(client::PlannerClient& planner, const CliFlags& f, v1::History* history,
                         v1::Goal* goal, v1::PlanningSettings* settings, v1::ModelRef* ref, int* frameskip) {
  ref->set_name(f.model.empty() ? "default" : f.model);
  auto model = planner.DescribeModel(*ref);
  if (!model.ok()) return model.status();
  *frameskip = model->frameskip();
  const int n = static_cast<int>(f.images.size());
  if (!f.proprio.empty() && static_cast<int>(f.proprio.size()) != n) {
    return absl::InvalidArgumentError(absl::StrCat("--proprio: given ", f.proprio.size(), " times for ", n,
                                                   " --image frames (once per frame, or never for zeros)"));
  }
  const int64_t last = f.timestep.value_or(static_cast<int64_t>(n - 1) * model->frameskip());
  if (last - static_cast<int64_t>(n - 1) * model->frameskip() < 0) {
    return absl::InvalidArgumentError(absl::StrCat("--timestep: ", last, " is too small for ", n, " frames ",
                                                   model->frameskip(), " steps apart"));
  }
  for (int i = 0; i < n; ++i) {
    const std::string field = absl::StrCat("--image #", i + 1);
    auto image = client::ReadImageFile(f.images[i], field);
    if (!image.ok()) return image.status();
    v1::Observation* obs = history->add_observations();
    *obs->mutable_image() = std::move(*image);
    obs->set_timestep(last - static_cast<int64_t>(n - 1 - i) * model->frameskip());
    if (f.proprio.empty()) {
      for (int p = 0; p < model->proprio_dim(); ++p) obs->add_proprio(0.0f);
    } else {
      auto values = ParseFloats(f.proprio[i], absl::StrCat("--proprio #", i + 1));
      if (!values.ok()) return values.status();
      obs->mutable_proprio()->Add(values->begin(), values->end());
    }
  }
  if (n > 1) {
    if (f.executed_actions.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("--executed-actions: required with ", n, " --image frames: a JSON array of ",
                       (n - 1) * model->frameskip(), " x ", model->action_dim(), " raw actions"));
    }
    auto actions =
        client::ReadFloatArrayJson(f.executed_actions, 2, "--executed-actions", "executed_actions");
    if (!actions.ok()) return actions.status();
    *history->mutable_executed_actions() = std::move(*actions);
  }
  auto goal_image = client::ReadImageFile(f.goal, "--goal");
  if (!goal_image.ok()) return goal_image.status();
  *goal->mutable_image() = std::move(*goal_image);
  if (f.goal_proprio.empty()) {
    for (int p = 0; p < model->proprio_dim(); ++p) goal->add_proprio(0.0f);
  } else {
    auto values = ParseFloats(f.goal_proprio, "--goal-proprio");
    if (!values.ok()) return values.status();
    goal->mutable_proprio()->Add(values->begin(), values->end());
  }
  v1::CemSettings* cem = settings->mutable_cem();
  cem->set_horizon(f.horizon);
  cem->set_samples(f.samples);
  cem->set_topk(f.topk);
  cem->set_iterations(f.iterations);
  cem->set_execute_steps(f.execute_steps);
  if (f.drop_ratio) settings->set_drop_ratio(*f.drop_ratio);
  if (f.latency_budget_ms) settings->set_latency_budget_ms(*f.latency_budget_ms);
  if (f.alpha) settings->set_alpha(*f.alpha);
  settings->set_selector(f.selector);
  settings->set_seed(f.seed);
  return absl::OkStatus();
}

int RunRank(client::PlannerClient& planner, const CliFlags& f) {
  v1::RankRequest request;
  int frameskip = 0;
  if (absl::Status st = BuildInputs(planner, f, request.mutable_history(), request.mutable_goal(),
                                    request.mutable_settings(), request.mutable_model(), &frameskip);
      !st.ok()) {
    return FailStatus(st);
  }
  auto candidates = client::ReadFloatArrayJson(f.candidates, 3, "--candidates", "candidates");
  if (!candidates.ok()) return FailStatus(candidates.status());
  *request.mutable_candidates() = std::move(*candidates);
  auto response = planner.Rank(request);
  if (!response.ok()) return FailStatus(response.status());
  if (f.json) {
    PrintJson(*response);
    return 0;
  }
  std::cout << "  rank  candidate  cost\n";
  for (int i = 0; i < response->ranked_size(); ++i) {
    std::cout << absl::StrFormat("  %4d  %9d  %.6g\n", i + 1, response->ranked(i).index(),
                                 response->ranked(i).cost());
  }
  std::cout << "best ";
  PrintChunk(response->best());
  PrintTimings(response->timings(), response->imagination(), response->model_version());
  return 0;
}

int RunPlan(client::PlannerClient& planner, const CliFlags& f) {
  v1::PlanRequest request;
  int frameskip = 0;
  if (absl::Status st = BuildInputs(planner, f, request.mutable_history(), request.mutable_goal(),
                                    request.mutable_settings(), request.mutable_model(), &frameskip);
      !st.ok()) {
    return FailStatus(st);
  }
  auto response = planner.Plan(request);
  if (!response.ok()) return FailStatus(response.status());
  if (f.json) {
    PrintJson(*response);
    return 0;
  }
  PrintChunk(response->chunk());
  std::cout << "best cost per CEM iteration:";
  for (float c : response->iteration_best_costs()) std::cout << absl::StrFormat(" %.6g", c);
  std::cout << "\n";
  PrintTimings(response->timings(), response->imagination(), response->model_version());
  return 0;
}

void AddPlanningFlags(CLI::App* cmd, CliFlags* f) {
  cmd->add_option("--image", f->images, "observation frame (PNG/JPEG), oldest first, frameskip steps apart")
      ->required();
  cmd->add_option("--proprio", f->proprio, "raw proprio of each --image, comma separated (default zeros)");
  cmd->add_option("--executed-actions", f->executed_actions,
                  "JSON ((frames - 1) * frameskip, action_dim) raw actions between the frames");
  cmd->add_option("--timestep", f->timestep, "timestep of the last frame (default (frames - 1) * frameskip)");
  cmd->add_option("--goal", f->goal, "goal frame (PNG/JPEG)")->required();
  cmd->add_option("--goal-proprio", f->goal_proprio, "goal proprio, comma separated (default zeros)");
  cmd->add_option("--model", f->model, "model name (default: 'default')");
  cmd->add_option("--horizon", f->horizon, "CEM horizon H (0: server default 5)");
  cmd->add_option("--samples", f->samples, "CEM samples (0: server default 100)");
  cmd->add_option("--topk", f->topk, "CEM elites (0: server default 10)");
  cmd->add_option("--iterations", f->iterations, "CEM iterations (0: server default 10)");
  cmd->add_option("--execute-steps", f->execute_steps, "planned steps returned (0: all)");
  cmd->add_option("--drop-ratio", f->drop_ratio, "fraction of patch tokens dropped, in [0, 1)");
  cmd->add_option("--latency-budget-ms", f->latency_budget_ms, "let the server pick the drop ratio");
  cmd->add_option("--alpha", f->alpha, "proprio weight in the cost (default: the model's)");
  cmd->add_option("--selector", f->selector, "full, random, fixed, lhs, attention (default random)");
  cmd->add_option("--seed", f->seed, "sampling seed");
}

}  // namespace

int main(int argc, char** argv) {
  CliFlags f;
  CLI::App app{"sparseplan: command-line client of a sparseplan planning server"};
  app.fallthrough();  // global flags may follow the command
  app.require_subcommand(1);
  app.add_option("--target", f.channel.target,
                 "server host:port, or a gRPC target URI (ipv4:ADDR,ADDR; dns:///NAME:PORT)")
      ->capture_default_str();
  app.add_option("--load-balancing", f.channel.load_balancing,
                 "gRPC policy over the target's addresses: round_robin or pick_first")
      ->check(CLI::IsMember({"round_robin", "pick_first"}))
      ->capture_default_str();
  app.add_option("--api-key", f.channel.api_key, "API key (default: $SPARSEPLAN_API_KEY)");
  app.add_flag("--tls", f.channel.tls, "connect with TLS (system roots unless --tls-ca)");
  app.add_option("--tls-ca", f.channel.tls_ca_file, "PEM CA to verify the server (implies TLS)");
  app.add_option("--tls-cert", f.channel.tls_cert_file, "PEM client certificate (mutual TLS)");
  app.add_option("--tls-key", f.channel.tls_key_file, "PEM client private key (mutual TLS)");
  app.add_option("--tls-server-name", f.channel.tls_server_name, "name expected in the server certificate");
  app.add_option("--deadline-s", f.deadline_s, "deadline per call, retries included")
      ->check(CLI::Range(0.001, 86400.0))
      ->capture_default_str();
  app.add_flag("--json", f.json, "print the response as JSON (protobuf's JSON mapping)");

  CLI::App* health = app.add_subcommand("health", "grpc.health.v1 check: prints SERVING or why not (exit 1)");
  health->add_option("--service", f.service, "service name (default: the whole server)");
  CLI::App* models = app.add_subcommand("models", "the model repository");
  models->require_subcommand(1);
  CLI::App* list = models->add_subcommand("list", "hosted models");
  CLI::App* describe = models->add_subcommand("describe", "one model's shapes, bounds and source");
  describe->add_option("name", f.model_name, "model name")->required();
  describe->add_option("--model-version", f.model_version, "version (default: the latest loaded)");
  CLI::App* load = models->add_subcommand("load", "load (or reload) a model from the repository (admin key)");
  load->add_option("name", f.model_name, "model name")->required();
  load->add_option("--model-version", f.model_version, "version folder (default: the newest)");
  CLI::App* unload = models->add_subcommand("unload", "stop serving a model (admin key)");
  unload->add_option("name", f.model_name, "model name")->required();
  unload->add_option("--model-version", f.model_version, "version (default: every version)");
  CLI::App* rank = app.add_subcommand("rank", "score candidate chunks (a JSON file) against a goal");
  AddPlanningFlags(rank, &f);
  rank->add_option(
          "--candidates", f.candidates,
          "JSON (K, H * frameskip, action_dim) raw actions: nested arrays or {\"shape\", \"values\"}")
      ->required();
  CLI::App* plan = app.add_subcommand("plan", "optimize a chunk with CEM (one MPC step)");
  AddPlanningFlags(plan, &f);
  if (auto exit_status = sparseplan::cli::ParseCommandLine(app, argc, argv, "sparseplan"))
    return *exit_status;

  if (f.channel.api_key.empty()) {
    if (const char* key = std::getenv("SPARSEPLAN_API_KEY")) f.channel.api_key = key;
  }
  f.channel.deadline = absl::Seconds(f.deadline_s);
  auto planner = client::PlannerClient::Create(f.channel);
  if (!planner.ok()) return Fail(std::string(planner.status().message()), 2);

  if (health->parsed()) {
    auto status = (*planner)->Health(f.service);
    if (!status.ok()) return FailStatus(status.status());
    if (f.json) {
      std::cout << "{\"status\": \"" << *status << "\"}\n";
    } else {
      std::cout << *status << "\n";
    }
    return *status == "SERVING" ? 0 : 1;
  }
  if (list->parsed()) {
    auto response = (*planner)->ListModels();
    if (!response.ok()) return FailStatus(response.status());
    if (f.json) {
      PrintJson(*response);
    } else {
      for (const v1::ModelDescription& m : response->models()) PrintModel(m);
    }
    return 0;
  }
  v1::ModelRef ref;
  ref.set_name(f.model_name);
  ref.set_version(f.model_version);
  if (describe->parsed() || load->parsed()) {
    absl::StatusOr<v1::ModelDescription> m;
    if (describe->parsed()) {
      m = (*planner)->DescribeModel(ref);
    } else {
      v1::LoadModelRequest request;
      request.set_name(f.model_name);
      request.set_version(f.model_version);
      m = (*planner)->LoadModel(request);
    }
    if (!m.ok()) return FailStatus(m.status());
    if (f.json) {
      PrintJson(*m);
    } else {
      PrintModel(*m);
    }
    return 0;
  }
  if (unload->parsed()) {
    if (absl::Status st = (*planner)->UnloadModel(ref); !st.ok()) return FailStatus(st);
    if (f.json) {
      std::cout << "{}\n";
    } else {
      std::cout << "unloaded " << f.model_name << (f.model_version.empty() ? "" : " v" + f.model_version)
                << "\n";
    }
    return 0;
  }
  if (rank->parsed()) return RunRank(**planner, f);
  if (plan->parsed()) return RunPlan(**planner, f);
  return Fail("no command", 2);
}
