#include "core/ops/linear.h"

#include <Eigen/Core>
#include <unsupported/Eigen/SpecialFunctions>

namespace sparseplan {
namespace {
using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstStrided = Eigen::Map<const RowMatrix, 0, Eigen::OuterStride<>>;
using Strided = Eigen::Map<RowMatrix, 0, Eigen::OuterStride<>>;
}  // namespace

void GeluInPlace(float* v, int64_t n) {
  Eigen::Map<Eigen::ArrayXf> a(v, n);
  a = 0.5f * a * (1.0f + (a * 0.70710678118654752f).erf());
}

void LinearRows(const float* x, int64_t m, int64_t ldx, const io::LinearWeights& w, float* y, int64_t ldy,
                Epilogue epilogue) {
  ConstStrided X(x, m, w.in, Eigen::OuterStride<>(ldx));
  Eigen::Map<const RowMatrix> W(w.w.data(), w.out, w.in);
  Strided Y(y, m, w.out, Eigen::OuterStride<>(ldy));
  if (epilogue == Epilogue::kAccumulate) {
    Y.noalias() += X * W.transpose();
  } else {
    Y.noalias() = X * W.transpose();
  }
  if (!w.b.empty()) {
    Eigen::Map<const Eigen::RowVectorXf> b(w.b.data(), w.out);
    Y.rowwise() += b;
  }
  if (epilogue == Epilogue::kGelu) {
    for (int64_t r = 0; r < m; ++r) GeluInPlace(y + r * ldy, w.out);
  }
}

void Linear(ComputePool& pool, const float* x, int64_t m, int64_t ldx, const io::LinearWeights& w, float* y,
            int64_t ldy, Epilogue epilogue) {
  const int64_t blocks = (m + kLinearRowBlock - 1) / kLinearRowBlock;
  pool.ParallelFor(blocks, [&](int64_t b) {
    const int64_t r0 = b * kLinearRowBlock;
    const int64_t rows = std::min(kLinearRowBlock, m - r0);
    LinearRows(x + r0 * ldx, rows, ldx, w, y + r0 * ldy, ldy, epilogue);
  });
}

}  // namespace sparseplan
