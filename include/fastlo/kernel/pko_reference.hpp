// SPDX-License-Identifier: MIT
#pragma once
/// A faithful reproduction of PKO as the reference implementation (93won/lidar_odometry,
/// AdaptiveMEstimator + its ICP loop) computes it, step by step as in DESIGN.md's appendix. It is
/// the baseline our kernel::Pko is tested and benchmarked against; it is not meant for production
/// use (it costs ~0.5 ms per Gauss-Newton iteration, see docs/kernels.md).
///
/// Kept as in the reference, on purpose: s = std(r)/6 from the first iteration (population std,
/// summed over the sorted residuals); 100 residuals drawn by std::shuffle with std::mt19937(42);
/// k-means with the first mean pinned at 0 and the other means picked by a second mt19937(42);
/// EM with at most 100 iterations, variance floor 1e-6, stop when the unpinned means move less
/// than 1e-6 in total; the mixture pdf re-evaluated for every candidate; a full scan of all
/// candidates at every GN iteration. The shuffle and the integer distribution are the standard
/// library's, so the exact sample (not the algorithm) depends on the library (libstdc++ here).
/// Deviations: the k-means loop, which the reference runs until exact equality, is capped at 1000
/// rounds (never reached in practice).
#include <fastlo/kernel/concept.hpp>
#include <fastlo/kernel/pko_common.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

namespace fastlo::kernel {

/// The reference's parameters (its KITTI configuration: robust_estimation in config/kitti.yaml).
struct PkoReferenceConfig {
  double alpha_min = 0.1;      ///< min_scale_factor; alpha_0, never selected
  double alpha_max = 10.0;     ///< max_scale_factor
  int num_alpha = 100;         ///< num_alpha_segments N: candidates alpha_1..alpha_N
  double truncation = 10.0;    ///< truncated_threshold: Z integrates and the grid spans [0, 10]
  int gmm_components = 3;      ///< first one pinned at mean 0
  int sample_size = 100;       ///< gmm_sample_size; <= 0 means max(100, 10 % of n) up to 10,000
  unsigned seed = 42;          ///< fixed seed of the sample and of the k-means initialisation
  /// The older reference version: within one registration alpha may only decrease (candidates
  /// >= the previous alpha* are skipped; the first iteration starts from alpha_max).
  bool monotone = false;
};

/// A 1-D Gaussian mixture in normalised residual units (x = r / s).
struct PkoReferenceMixture {
  std::vector<double> weights, means, variances;
  double pdf(double x) const {
    double p = 0.0;
    for (std::size_t m = 0; m < weights.size(); ++m)
      p += weights[m] * detail::gaussian_pdf(x, means[m], variances[m]);
    return p;
  }
};

namespace detail {

/// The reference's alpha selection for normalised residuals x (one call = one GN iteration).
/// Holds the candidate and partition tables, which the reference also builds once.
template <class Shape = PkoHuberShape>
class PkoReferenceSolver {
 public:
  explicit PkoReferenceSolver(const PkoReferenceConfig& cfg = {}) : cfg_(cfg) {
    const int n = std::max(cfg_.num_alpha, 1);
    candidates_.resize(static_cast<std::size_t>(n) + 1);
    partition_.resize(candidates_.size());
    for (int i = 0; i <= n; ++i) {
      candidates_[static_cast<std::size_t>(i)] = pko_candidate(i, n, cfg_.alpha_min, cfg_.alpha_max);
      partition_[static_cast<std::size_t>(i)] =
          pko_partition<Shape>(candidates_[static_cast<std::size_t>(i)], cfg_.truncation);
    }
  }

  /// alpha* = argmin over alpha_1..alpha_N (those < alpha_cap) of the JS cost; alpha_min when
  /// no cost is finite (the reference's fallback). Empty input returns 1 (the reference's value).
  double select(const double* x, std::size_t n, double alpha_cap = std::numeric_limits<double>::infinity()) {
    if (n == 0) return 1.0;
    fit_gmm(x, n);
    double best_alpha = cfg_.alpha_min;
    double best_cost = std::numeric_limits<double>::max();
    for (std::size_t i = 1; i < candidates_.size(); ++i) {
      if (candidates_[i] >= alpha_cap) continue;
      const double c = js_cost(i);
      if (c < best_cost) {
        best_cost = c;
        best_alpha = candidates_[i];
      }
    }
    return best_alpha;
  }

  const PkoReferenceMixture& mixture() const { return gmm_; }
  const std::vector<double>& candidates() const { return candidates_; }
  const std::vector<double>& partition() const { return partition_; }

 private:
  void fit_gmm(const double* x, std::size_t n_all) {
    const int k_comp = std::max(cfg_.gmm_components, 1);
    const auto kc = static_cast<std::size_t>(k_comp);
    int n = static_cast<int>(n_all);
    int sample_size = cfg_.sample_size;
    if (sample_size <= 0) sample_size = std::min(std::max(100, static_cast<int>(n * 0.1)), 10000);
    if (sample_size > n) sample_size = n;

    indices_.resize(n_all);
    std::iota(indices_.begin(), indices_.end(), 0);
    std::mt19937 g(cfg_.seed);
    std::shuffle(indices_.begin(), indices_.end(), g);
    std::vector<double> data(static_cast<std::size_t>(sample_size));
    for (int i = 0; i < sample_size; ++i)
      data[static_cast<std::size_t>(i)] = x[indices_[static_cast<std::size_t>(i)]];
    n = sample_size;
    const auto un = static_cast<std::size_t>(n);

    // k-means, first mean pinned at 0, the others seeded with random samples.
    std::mt19937 gen(cfg_.seed);
    std::uniform_int_distribution<> dis(0, n - 1);
    gmm_.means.assign(kc, 0.0);
    for (std::size_t j = 1; j < kc; ++j) gmm_.means[j] = data[static_cast<std::size_t>(dis(gen))];
    std::vector<int> clusters(un);
    std::vector<double> new_means(kc);
    for (int round = 0; round < 1000; ++round) {
      for (std::size_t i = 0; i < un; ++i) {
        double min_dist = std::numeric_limits<double>::max();
        int idx = 0;
        for (int j = 0; j < k_comp; ++j) {
          const double d = std::abs(data[i] - gmm_.means[static_cast<std::size_t>(j)]);
          if (d < min_dist) {
            min_dist = d;
            idx = j;
          }
        }
        clusters[i] = idx;
      }
      std::fill(new_means.begin(), new_means.end(), 0.0);
      std::vector<int> counts(kc, 0);
      for (std::size_t i = 0; i < un; ++i) {
        new_means[static_cast<std::size_t>(clusters[i])] += data[i];
        counts[static_cast<std::size_t>(clusters[i])]++;
      }
      for (std::size_t j = 0; j < kc; ++j) {
        if (j == 0)
          new_means[j] = 0.0;
        else if (counts[j] > 0)
          new_means[j] /= static_cast<double>(counts[j]);
      }
      if (gmm_.means == new_means) break;
      new_means[0] = 0.0;
      gmm_.means = new_means;
    }

    const double mean_of_data = std::accumulate(data.begin(), data.end(), 0.0) / static_cast<double>(un);
    double var0 = 0.0;
    for (double v : data) var0 += std::pow(v - mean_of_data, 2);
    var0 /= static_cast<double>(un);
    gmm_.variances.assign(kc, var0);
    std::vector<int> cluster_counts(kc, 0);
    for (std::size_t i = 0; i < un; ++i) cluster_counts[static_cast<std::size_t>(clusters[i])]++;
    gmm_.weights.resize(kc);
    for (std::size_t j = 0; j < kc; ++j)
      gmm_.weights[j] = static_cast<double>(cluster_counts[j]) / static_cast<double>(un);

    // EM, as the reference: <= 100 iterations, variance floor 1e-6, stop on the unpinned means.
    std::vector<std::vector<double>> resp(un, std::vector<double>(kc));
    for (int iter = 0; iter < 100; ++iter) {
      for (std::size_t i = 0; i < un; ++i) {
        double sum = 0.0;
        for (std::size_t j = 0; j < kc; ++j) {
          resp[i][j] = gmm_.weights[j] * gaussian_pdf(data[i], gmm_.means[j], gmm_.variances[j]);
          sum += resp[i][j];
        }
        for (std::size_t j = 0; j < kc; ++j) resp[i][j] /= sum;
      }
      std::vector<double> nk(kc, 0.0), w(kc), mu(kc, 0.0), var(kc, 0.0);
      for (std::size_t j = 0; j < kc; ++j)
        for (std::size_t i = 0; i < un; ++i) nk[j] += resp[i][j];
      for (std::size_t j = 0; j < kc; ++j) {
        w[j] = nk[j] / static_cast<double>(un);
        if (j != 0) {
          for (std::size_t i = 0; i < un; ++i) mu[j] += resp[i][j] * data[i];
          mu[j] /= nk[j];
        }
        for (std::size_t i = 0; i < un; ++i) {
          const double d = data[i] - mu[j];
          var[j] += resp[i][j] * d * d;
        }
        var[j] /= nk[j];
        var[j] = std::max(var[j], 1e-6);
      }
      double change = 0.0;
      for (std::size_t j = 1; j < kc; ++j) change += std::abs(mu[j] - gmm_.means[j]);
      gmm_.weights = w;
      mu[0] = 0.0;
      gmm_.means = mu;
      gmm_.variances = var;
      if (change < 1e-6) break;
    }
  }

  /// PKO step 5 for candidate i, with P re-evaluated per candidate as in the reference.
  double js_cost(std::size_t i) const {
    const double dr = cfg_.truncation / static_cast<double>(kPkoGrid);
    const double alpha = candidates_[i];
    const double z = partition_[i];
    if (z < kPkoEps) return std::numeric_limits<double>::max();
    double cost = 0.0, cnt = 0.0;
    for (int k = 0; k < kPkoGrid; ++k) {
      const double r = dr * (1.0 + static_cast<double>(k));
      const double p = gmm_.pdf(r) + kPkoEps;
      const double q = Shape::weight(r, alpha) / (z + kPkoEps) + kPkoEps;
      const double m = 0.5 * (p + q);
      const double jsd = 0.5 * (p * std::log(p / m) + q * std::log(q / m));
      if (std::isnan(jsd)) continue;
      cost += jsd;
      cnt += 1.0;
    }
    if (cnt == 0.0) return std::numeric_limits<double>::max();
    return cost / cnt;
  }

  PkoReferenceConfig cfg_;
  std::vector<double> candidates_, partition_;
  std::vector<int> indices_;
  PkoReferenceMixture gmm_;
};

/// One-shot form: the reference's alpha* for normalised residuals x (builds the tables each call).
template <class Shape = PkoHuberShape>
double pko_reference_alpha(const double* x, std::size_t n, const PkoReferenceConfig& cfg = {},
                           PkoReferenceMixture* mixture = nullptr) {
  PkoReferenceSolver<Shape> solver(cfg);
  const double a = solver.select(x, n);
  if (mixture) *mixture = solver.mixture();
  return a;
}

/// s = std(r) / 6 exactly as the reference's ICP loop computes it (sorted copy, population std).
inline double pko_reference_scale(const double* r, std::size_t n, std::vector<double>& scratch) {
  if (n == 0) return 1.0;
  scratch.assign(r, r + n);
  std::sort(scratch.begin(), scratch.end());
  const double mean = std::accumulate(scratch.begin(), scratch.end(), 0.0) / static_cast<double>(n);
  double var = 0.0;
  for (double v : scratch) var += (v - mean) * (v - mean);
  var /= static_cast<double>(n);
  return std::sqrt(var) / 6.0;
}

}  // namespace detail

/// The reference's PKO as a kernel: at iteration 0 s = std(r)/6; at every iteration the GMM is
/// refitted and all candidates scanned; weight(r) = w(r / s; alpha*) = Huber with c = alpha* s.
template <class Shape = PkoHuberShape>
class BasicPkoReference {
 public:
  using Config = PkoReferenceConfig;
  explicit BasicPkoReference(const Config& cfg = {}) : cfg_(cfg), solver_(cfg) { set_threshold(); }

  double weight(double abs_residual) const { return Shape::metric_weight(abs_residual, p_); }

  void update(const double* abs_residuals, std::size_t n, int iteration) {
    if (n == 0) return;
    if (iteration == 0) {
      scale_ = detail::pko_reference_scale(abs_residuals, n, scratch_);
      alpha_cap_ = cfg_.alpha_max;
    }
    const double s = std::max(scale_, detail::kPkoMinScale);
    x_.resize(n);
    for (std::size_t i = 0; i < n; ++i) x_[i] = abs_residuals[i] / s;
    alpha_ = solver_.select(x_.data(), n,
                            cfg_.monotone ? alpha_cap_ : std::numeric_limits<double>::infinity());
    alpha_cap_ = alpha_;
    set_threshold();
  }

  double alpha() const { return alpha_; }
  /// s in metres (the reference's residual_normalization_scale, unfloored).
  double scale() const { return scale_; }
  /// alpha* s in metres: the Huber threshold actually applied.
  double threshold() const { return alpha_ * std::max(scale_, detail::kPkoMinScale); }
  const PkoReferenceMixture& mixture() const { return solver_.mixture(); }

 private:
  void set_threshold() { p_ = Shape::metric_param(threshold()); }

  Config cfg_;
  detail::PkoReferenceSolver<Shape> solver_;
  double scale_ = 1.0;   // the reference's initial residual_normalization_scale
  double alpha_ = 0.1;   // the reference's initial m_last_scale_factor (min_scale_factor)
  double alpha_cap_ = 10.0;
  double p_ = 0.0;
  std::vector<double> x_, scratch_;
};

using PkoReference = BasicPkoReference<PkoHuberShape>;
using PkoReferenceCauchy = BasicPkoReference<PkoCauchyShape>;

}  // namespace fastlo::kernel
