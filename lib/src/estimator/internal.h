// Internal: what the estimator's concept files share beyond the class.
#pragma once

namespace phasecast {

/// The style's mean pose mw = M w over the D channels (M D x J column-major; online_em.cpp).
void style_mean(int D, int J, const double* M, const double* w, double* mw);

}  // namespace phasecast
