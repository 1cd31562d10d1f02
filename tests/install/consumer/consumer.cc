// sparseplan-consumer HOST:PORT: a program outside the sparseplan tree, built against the installed
// client (find_package(sparseplan)). Lists the server's models, then ranks three candidate chunks for
// the first one from flat PNG frames. Prints
//   model <name> v<version> <image size> px frameskip <n> action <d>-d source <folder>
//   ranked 3 candidates: best <index> cost <cost> (<tokens kept> of <tokens> tokens)
// and exits 0; on an error prints it on stderr and exits 1 (2 for bad usage).
#include <cstdint>
#include <iostream>
#include <vector>

#include "client/image_codec.h"
#include "client/planner_client.h"

namespace client = sparseplan::client;
namespace v1 = sparseplan::v1;

namespace {

// A flat (size, size, 3) RGB frame of `shade`, as a PNG image.
absl::StatusOr<v1::Image> FlatFrame(int size, uint8_t shade) {
  const std::vector<uint8_t> rgb(static_cast<size_t>(size) * size * 3, shade);
  return client::EncodeImage(rgb, size, size, client::ImageEncoding::kPng);
}

int Fail(const absl::Status& status) {
  std::cerr << "sparseplan-consumer: " << status << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: sparseplan-consumer HOST:PORT\n";
    return 2;
  }
  client::PlannerClientOptions options;
  options.target = argv[1];
  auto planner = client::PlannerClient::Create(options);
  if (!planner.ok()) return Fail(planner.status());

  auto models = (*planner)->ListModels();
  if (!models.ok()) return Fail(models.status());
  if (models->models().empty()) return Fail(absl::NotFoundError("the server hosts no model"));
  for (const v1::ModelDescription& m : models->models()) {
    std::cout << "model " << m.name() << " v" << m.version() << " " << m.image_size() << " px frameskip "
              << m.frameskip() << " action " << m.action_dim() << "-d source " << m.source() << "\n";
  }
  const v1::ModelDescription& model = models->models(0);

  // One observation, a goal, and K = 3 candidates of H = 2 planned steps (2 * frameskip raw actions).
  v1::RankRequest request;
  request.mutable_model()->set_name(model.name());
  v1::Observation* observation = request.mutable_history()->add_observations();
  auto frame = FlatFrame(model.image_size(), 200);
  auto goal = FlatFrame(model.image_size(), 40);
  if (!frame.ok()) return Fail(frame.status());
  if (!goal.ok()) return Fail(goal.status());
  *observation->mutable_image() = *frame;
  observation->set_timestep(0);
  *request.mutable_goal()->mutable_image() = *goal;
  for (int p = 0; p < model.proprio_dim(); ++p) {
    observation->add_proprio(0.0f);
    request.mutable_goal()->add_proprio(0.0f);
  }
  const int K = 3, rows = 2 * model.frameskip(), A = model.action_dim();
  v1::FloatArray* candidates = request.mutable_candidates();
  candidates->add_shape(K);
  candidates->add_shape(rows);
  candidates->add_shape(A);
  for (int k = 0; k < K; ++k) {
    for (int i = 0; i < rows * A; ++i) candidates->add_values(0.1f * static_cast<float>(k));
  }

  auto ranked = (*planner)->Rank(request);
  if (!ranked.ok()) return Fail(ranked.status());
  if (ranked->ranked().empty()) return Fail(absl::InternalError("Rank returned no candidates"));
  std::cout << "ranked " << ranked->ranked_size() << " candidates: best " << ranked->ranked(0).index()
            << " cost " << ranked->ranked(0).cost() << " (" << ranked->imagination().tokens_kept() << " of "
            << ranked->imagination().tokens_total() << " tokens)\n";
  return 0;
}
