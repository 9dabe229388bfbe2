// The per-frame kernels' helpers (lib/src/kernel.h, internal to the engine): exact at
// every length, the remainders past the vector width included (the CMU channel count,
// 56, and the synthetic models' 12 are multiples of 4 and never reach them).
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <vector>

#include "kernel.h"

namespace phasecast {
namespace {

TEST(Kernel, LanesDotIsTheDotProductAtEveryLength) {
  for (int n = 0; n <= 13; ++n) {
    std::vector<double> a(static_cast<size_t>(n) + 1), b(a.size());
    double expected = 0.0;
    for (int i = 0; i < n; ++i) {  // halves and small integers: every order of summation is exact
      a[static_cast<size_t>(i)] = i + 1.0;
      b[static_cast<size_t>(i)] = 0.5 * (i % 5) - 1.0;
      expected += a[static_cast<size_t>(i)] * b[static_cast<size_t>(i)];
    }
    a[static_cast<size_t>(n)] = b[static_cast<size_t>(n)] = 1e6;  // one past the end: must not be read
    EXPECT_EQ(detail::lanes_dot(a.data(), b.data(), n), expected) << "n = " << n;
  }
}

TEST(Kernel, ColumnsTimesIsTheMatrixVectorProduct) {
  for (int n = 1; n <= 9; ++n)
    for (int J = 1; J <= 5; ++J) {
      Eigen::MatrixXd M(n, J);
      Eigen::VectorXd w(J);
      for (int j = 0; j < J; ++j) {
        w(j) = 0.5 * j - 1.0;
        for (int i = 0; i < n; ++i) M(i, j) = (i * 7 + j * 3) % 11 - 5.0;
      }
      Eigen::VectorXd out = Eigen::VectorXd::Constant(n, 1e6);  // overwritten, not added to
      detail::columns_times(M.data(), w.data(), n, J, out.data());
      const Eigen::VectorXd expected = M * w;
      EXPECT_EQ(out, expected) << "n = " << n << ", J = " << J;
    }
}

}  // namespace
}  // namespace phasecast
