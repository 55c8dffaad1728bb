// SPDX-License-Identifier: MIT
#pragma once
/// PKO, Probabilistic Kernel Optimisation (Choi et al., IEEE RA-L 2025): a Huber (or Cauchy)
/// kernel whose scale alpha is chosen per frame by matching the kernel-induced density
/// Q(x; alpha) = w(x; alpha) / Z(alpha) to the density P of the normalised residuals x = r / s,
/// s = std(r) / 6, by Jensen-Shannon divergence on a fixed grid (DESIGN.md, appendix "PKO").
///
/// Same criterion as the reference (kernel/pko_reference.hpp: same s, same candidates, same Z,
/// same mixture model with the first mean pinned at 0, same grid and cost), computed differently:
///  - density: the 3-component mixture is fitted to *all* residuals (or a fixed-stride subsample
///    of at most Config::max_samples), not 100 random ones. The residuals are binned once into a
///    histogram that keeps each bin's count, sum and sum of squares; EM then runs on the bins
///    (responsibilities at the bin mean, M-step from the exact bin moments), so one EM iteration
///    costs ~3 exp() per occupied bin (<= 128) instead of per residual;
///  - warm start: the mixture (in normalised units, hence scale-free) and the alpha index carry
///    over from the previous frame, so EM needs a few iterations and the alpha search scans
///    a window of +-Config::search_radius candidates, sliding while the minimum sits on the
///    window's edge; the first frame (or a failed warm fit) does a cold k-means + EM fit and a
///    full scan;
///  - tables: Q(alpha_i) and Q log Q on the grid are precomputed once per kernel (they do not
///    depend on the data) and shared by copies; the JS cost becomes
///    0.5 mean_k [P log P + Q log Q - (P + Q) log((P + Q) / 2)], one log per grid point;
///  - schedule: the fit runs at iteration 0 (new frame) and, within a registration, again only
///    when the residual spread std(r) moved by more than Config::refit_spread_change since the
///    last fit (the reference refits at every GN iteration);
///  - weight() is Huber's (c / max(r, c), c = alpha s stored), so it costs what Huber costs.
/// Deterministic: no random numbers; same input, same bits.
#include <fastlo/core/assert.hpp>
#include <fastlo/kernel/concept.hpp>
#include <fastlo/kernel/pko_common.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

namespace fastlo::kernel {

/// The 3-component 1-D Gaussian mixture PKO fits, in normalised units x = r / s; component 0 has
/// mean 0 (the inliers).
struct PkoMixture {
  std::array<double, 3> weight{{1.0, 0.0, 0.0}};
  std::array<double, 3> mean{{0.0, 0.0, 0.0}};
  std::array<double, 3> var{{1.0, 1.0, 1.0}};
  double pdf(double x) const {
    double p = 0.0;
    for (int j = 0; j < 3; ++j) p += weight[j] * detail::gaussian_pdf(x, mean[j], var[j]);
    return p;
  }
  bool finite() const {
    for (int j = 0; j < 3; ++j)
      if (!std::isfinite(weight[j]) || !std::isfinite(mean[j]) || !std::isfinite(var[j])) return false;
    return true;
  }
};

/// What the last update() did, for tests, benchmarks and diagnostics.
struct PkoStats {
  bool refit = false;              ///< the mixture was refitted and alpha searched
  bool cold = false;               ///< cold start: k-means initialisation and full scan
  int em_iterations = 0;
  int candidates_evaluated = 0;    ///< JS costs computed
  std::size_t samples = 0;         ///< residuals binned
  int bins_used = 0;               ///< occupied histogram bins
};

/// Parameters of kernel::Pko (BasicPko<Shape>::Config).
struct PkoConfig {
  double alpha_min = 0.1;        ///< candidate set, as the reference (DESIGN.md PKO step 2)
  double alpha_max = 10.0;
  int num_alpha = 100;
  double truncation = 10.0;      ///< Z integrates, and the JS grid spans, [0, truncation]
  /// Residuals binned per fit; above this a fixed stride ceil(n / max_samples) is used.
  /// Binning costs ~2.5 ns a residual. With a 1/3 subsample (1667 of 5000) the cold fit
  /// flipped to the other local optimum of the mixture likelihood on 1 of 12 test mixtures,
  /// so the default keeps every residual of a KITTI-size frame.
  std::size_t max_samples = 8192;
  /// Histogram: bins uniform in sqrt(x) over [0, histogram_cap] (fine near 0 where the inlier
  /// peak is, ~sqrt(x)/8 wide at x), the last bin takes everything beyond.
  int histogram_bins = 128;
  double histogram_cap = 64.0;   ///< in units of s: 64 s = 10.7 std(r)
  int em_cold_iterations = 200;  ///< EM cap for a cold fit
  /// EM budget per frame from the previous frame's mixture (EM continues across frames);
  /// ~2 us an iteration.
  int em_warm_iterations = 5;
  /// EM stops when no weight, mean or sigma (units of s) moves by more than this. alpha is
  /// quantised (candidates ~4.7 % apart); 1e-3 gives the same alpha as 1e-6 on our test
  /// mixtures.
  double em_tolerance = 1e-3;
  bool warm_start = true;        ///< carry mixture and alpha across frames
  int search_radius = 6;         ///< warm alpha search: +-this many candidates, then slide
  /// Refit within a registration (iteration > 0) when std(r) changed by more than this
  /// fraction since the last fit; <= 0 refits at every iteration, as the reference does.
  double refit_spread_change = 0.25;
  std::size_t min_residuals = 16;  ///< fewer residuals: keep the previous alpha and s
  /// Huber threshold (metres) used before the first update.
  double initial_threshold = 0.1;
};

template <class Shape = PkoHuberShape>
class BasicPko {
 public:
  using Config = PkoConfig;

  explicit BasicPko(const Config& cfg = {}) : cfg_(cfg) {
    FASTLO_CHECK(cfg.alpha_min > 0.0 && cfg.alpha_max > cfg.alpha_min,
                 "kernel/pko.hpp: Pko::Config needs 0 < alpha_min < alpha_max");
    FASTLO_CHECK(cfg.num_alpha >= 2, "kernel/pko.hpp: Pko::Config::num_alpha must be >= 2");
    FASTLO_CHECK(cfg.truncation > 0.0, "kernel/pko.hpp: Pko::Config::truncation must be > 0");
    FASTLO_CHECK(cfg.histogram_bins >= 8 && cfg.histogram_cap > 0.0,
                 "kernel/pko.hpp: Pko::Config needs histogram_bins >= 8 and histogram_cap > 0");
    FASTLO_CHECK(cfg.max_samples >= 1 && cfg.search_radius >= 1 && cfg.em_cold_iterations >= 1 &&
                     cfg.em_warm_iterations >= 1,
                 "kernel/pko.hpp: Pko::Config needs max_samples, search_radius and the EM "
                 "iteration caps >= 1");
    FASTLO_CHECK(cfg.initial_threshold > 0.0,
                 "kernel/pko.hpp: Pko::Config::initial_threshold must be > 0");
    tables_ = std::make_shared<const Tables>(cfg_);
    const auto nb = static_cast<std::size_t>(cfg_.histogram_bins);
    cnt_.resize(nb);
    s1_.resize(nb);
    s2_.resize(nb);
    bin_n_.reserve(nb);
    bin_s1_.reserve(nb);
    bin_s2_.reserve(nb);
    bin_m_.reserve(nb);
    reset();
  }

  /// IRLS weight of an absolute residual in metres: Shape's weight at c = alpha s.
  double weight(double abs_residual) const { return Shape::metric_weight(abs_residual, p_); }

  /// The solver's hook: once per GN iteration, before weights; iteration 0 starts a frame.
  void update(const double* abs_residuals, std::size_t n, int iteration) {
    stats_ = PkoStats{};
    if (n < cfg_.min_residuals || abs_residuals == nullptr) return;
    double mean = 0.0, sd = 0.0;
    if (!spread(abs_residuals, n, mean, sd)) return;
    if (iteration <= 0 || !have_scale_) {
      scale_ = sd / 6.0;
      have_scale_ = true;
    } else if (cfg_.refit_spread_change > 0.0 &&
               std::abs(sd - fit_sd_) <= cfg_.refit_spread_change * fit_sd_) {
      return;
    }
    fit_sd_ = sd;
    refit(abs_residuals, n);
  }

  /// Forget the previous frames (next update is a cold start) and return to the initial state.
  void reset() {
    alpha_index_ = -1;
    have_fit_ = false;
    have_scale_ = false;
    alpha_ = 1.0;
    scale_ = cfg_.initial_threshold;
    fit_sd_ = 0.0;
    mix_ = PkoMixture{};
    stats_ = PkoStats{};
    set_threshold();
  }

  /// The selected alpha (normalised units; one of the candidates once updated).
  double alpha() const { return alpha_; }
  /// s = std(r) / 6 in metres, from the first iteration of the current registration.
  double scale() const { return scale_; }
  /// alpha s in metres: the kernel's threshold (Huber's delta, Cauchy's c).
  double threshold() const { return alpha_ * std::max(scale_, detail::kPkoMinScale); }
  /// Inlier noise (metres): sqrt(E[x^2]) s of the component with the highest density at x = 0.
  /// That is the pinned zero-mean component when it carries the inliers; when EM models the
  /// half-normal inlier bulk by a component with a small positive mean instead (the mixture
  /// likelihood has both optima), sqrt(var + mean^2) is still the half-normal's sigma.
  /// Approximate: within ~5 % on 10-40 % outlier mixtures; without outliers the inlier bulk is
  /// split over two components and this underestimates (by ~2x). Meaningless before an update.
  double inlier_sigma() const {
    std::size_t best = 0;
    double best_p = -1.0;
    for (std::size_t j = 0; j < 3; ++j) {
      const double p = mix_.weight[j] * detail::gaussian_pdf(0.0, mix_.mean[j], mix_.var[j]);
      if (p > best_p) {
        best_p = p;
        best = j;
      }
    }
    return std::sqrt(mix_.var[best] + mix_.mean[best] * mix_.mean[best]) *
           std::max(scale_, detail::kPkoMinScale);
  }
  const PkoMixture& mixture() const { return mix_; }
  const PkoStats& last_stats() const { return stats_; }
  const Config& config() const { return cfg_; }
  /// The candidate alphas alpha_0..alpha_N (alpha_0 is never selected).
  const std::vector<double>& candidates() const { return tables_->alpha; }

 private:
  /// Data-independent tables, built once per kernel and shared by its copies.
  struct Tables {
    int n_alpha;                  // candidates 0..n_alpha
    std::vector<double> alpha;    // n_alpha + 1
    std::vector<double> grid;     // kPkoGrid nodes r_k
    std::vector<double> q;        // (n_alpha + 1) x kPkoGrid: w / (Z + eps) + eps
    std::vector<double> qlogq;    // same layout: q log q
    explicit Tables(const Config& c) : n_alpha(c.num_alpha) {
      const auto na = static_cast<std::size_t>(n_alpha) + 1;
      const auto ng = static_cast<std::size_t>(detail::kPkoGrid);
      alpha.resize(na);
      grid.resize(ng);
      q.resize(na * ng);
      qlogq.resize(na * ng);
      const double dr = c.truncation / static_cast<double>(detail::kPkoGrid);
      for (std::size_t k = 0; k < ng; ++k) grid[k] = dr * (1.0 + static_cast<double>(k));
      for (std::size_t i = 0; i < na; ++i) {
        alpha[i] = detail::pko_candidate(static_cast<int>(i), n_alpha, c.alpha_min, c.alpha_max);
        const double z = detail::pko_partition<Shape>(alpha[i], c.truncation);
        for (std::size_t k = 0; k < ng; ++k) {
          const double v = Shape::weight(grid[k], alpha[i]) / (z + detail::kPkoEps) + detail::kPkoEps;
          q[i * ng + k] = v;
          qlogq[i * ng + k] = v * std::log(v);
        }
      }
    }
  };

  void set_threshold() { p_ = Shape::metric_param(threshold()); }

  /// Mean and population std of the residuals; false when they are not finite. Four partial
  /// sums break the add-latency chain (the compiler may not reassociate them itself).
  static bool spread(const double* r, std::size_t n, double& mean, double& sd) {
    const std::size_t n4 = n - n % 4;
    double a0 = 0.0, a1 = 0.0, a2 = 0.0, a3 = 0.0;
    std::size_t i = 0;
    for (; i < n4; i += 4) {
      a0 += r[i];
      a1 += r[i + 1];
      a2 += r[i + 2];
      a3 += r[i + 3];
    }
    for (; i < n; ++i) a0 += r[i];
    mean = ((a0 + a1) + (a2 + a3)) / static_cast<double>(n);
    double b0 = 0.0, b1 = 0.0, b2 = 0.0, b3 = 0.0;
    i = 0;
    for (; i < n4; i += 4) {
      const double d0 = r[i] - mean, d1 = r[i + 1] - mean, d2 = r[i + 2] - mean,
                   d3 = r[i + 3] - mean;
      b0 += d0 * d0;
      b1 += d1 * d1;
      b2 += d2 * d2;
      b3 += d3 * d3;
    }
    for (; i < n; ++i) b0 += (r[i] - mean) * (r[i] - mean);
    sd = std::sqrt(((b0 + b1) + (b2 + b3)) / static_cast<double>(n));
    return std::isfinite(mean) && std::isfinite(sd);
  }

  void refit(const double* r, std::size_t n) {
    stats_.refit = true;
    build_histogram(r, n);
    if (bin_n_.empty()) return;
    bool ok = false;
    if (cfg_.warm_start && have_fit_) {
      // From the previous frame's mixture. Consecutive frames are alike, so a few iterations
      // per frame track the optimum: EM continues across frames, at a bounded cost per frame.
      PkoMixture m = mix_;
      em(m, cfg_.em_warm_iterations);
      ok = m.finite();
      if (ok) mix_ = m;
    }
    const bool cold = !ok;
    if (cold) {
      PkoMixture m = kmeans_init();
      em(m, cfg_.em_cold_iterations);
      if (!m.finite()) return;  // keep the previous alpha; cannot happen with finite input
      mix_ = m;
    }
    stats_.cold = cold;
    have_fit_ = true;
    select_alpha(cold || !cfg_.warm_start || alpha_index_ < 1);
    set_threshold();
  }

  /// Bins x = |r| / s by sqrt(x), keeping count, sum and sum of squares per bin, then compacts
  /// the occupied bins. Two passes: bin indices first (vectorises), then the scatter.
  /// Non-finite residuals are skipped.
  void build_histogram(const double* r, std::size_t n) {
    std::fill(cnt_.begin(), cnt_.end(), 0.0);
    std::fill(s1_.begin(), s1_.end(), 0.0);
    std::fill(s2_.begin(), s2_.end(), 0.0);
    const double inv_s = 1.0 / std::max(scale_, detail::kPkoMinScale);
    const double last = static_cast<double>(cfg_.histogram_bins - 1);
    const double k = static_cast<double>(cfg_.histogram_bins) / std::sqrt(cfg_.histogram_cap);
    const std::size_t stride = (n + cfg_.max_samples - 1) / cfg_.max_samples;
    const std::size_t m = (n + stride - 1) / stride;
    xs_.resize(m);
    idx_.resize(m);
    for (std::size_t i = 0; i < m; ++i) {
      const double x = std::abs(r[i * stride]) * inv_s;
      xs_[i] = x;
      // NaN compares false and becomes the last bin here; it is dropped below.
      idx_[i] = static_cast<std::int32_t>(std::min(last, std::sqrt(x) * k));
    }
    std::size_t used = 0;
    for (std::size_t i = 0; i < m; ++i) {
      const double x = xs_[i];
      if (!(x < std::numeric_limits<double>::max())) continue;
      const auto b = static_cast<std::size_t>(idx_[i]);
      cnt_[b] += 1.0;
      s1_[b] += x;
      s2_[b] += x * x;
      ++used;
    }
    stats_.samples = used;
    bin_n_.clear();
    bin_s1_.clear();
    bin_s2_.clear();
    bin_m_.clear();
    total_ = 0.0;
    for (std::size_t b = 0; b < cnt_.size(); ++b) {
      if (cnt_[b] == 0.0) continue;
      bin_n_.push_back(cnt_[b]);
      bin_s1_.push_back(s1_[b]);
      bin_s2_.push_back(s2_[b]);
      bin_m_.push_back(s1_[b] / cnt_[b]);
      total_ += cnt_[b];
    }
    stats_.bins_used = static_cast<int>(bin_n_.size());
  }

  /// Deterministic cold start: unpinned means at the 50 % and 90 % quantiles, weighted k-means
  /// on the bins (mean 0 pinned, as the reference), then the data variance for every component
  /// and the cluster fractions as weights (as the reference).
  PkoMixture kmeans_init() const {
    const std::size_t nb = bin_n_.size();
    std::array<double, 3> mu{{0.0, quantile(0.5), quantile(0.9)}};
    if (!(mu[2] > mu[1])) mu[2] = mu[1] + 1.0;
    std::array<double, 3> cn{}, cs{};
    std::vector<int> assign(nb, -1);
    for (int round = 0; round < 100; ++round) {
      bool changed = false;
      for (std::size_t b = 0; b < nb; ++b) {
        int best = 0;
        double bd = std::abs(bin_m_[b] - mu[0]);
        for (int j = 1; j < 3; ++j) {
          const double d = std::abs(bin_m_[b] - mu[static_cast<std::size_t>(j)]);
          if (d < bd) {
            bd = d;
            best = j;
          }
        }
        if (assign[b] != best) changed = true;
        assign[b] = best;
      }
      if (!changed) break;
      cn = {};
      cs = {};
      for (std::size_t b = 0; b < nb; ++b) {
        cn[static_cast<std::size_t>(assign[b])] += bin_n_[b];
        cs[static_cast<std::size_t>(assign[b])] += bin_s1_[b];
      }
      for (std::size_t j = 1; j < 3; ++j)
        if (cn[j] > 0.0) mu[j] = cs[j] / cn[j];
    }
    cn = {};
    for (std::size_t b = 0; b < nb; ++b) cn[static_cast<std::size_t>(assign[b])] += bin_n_[b];
    double s1 = 0.0, s2 = 0.0;
    for (std::size_t b = 0; b < nb; ++b) {
      s1 += bin_s1_[b];
      s2 += bin_s2_[b];
    }
    const double m = s1 / total_;
    const double v = std::max(s2 / total_ - m * m, kVarFloor);
    PkoMixture out;
    for (std::size_t j = 0; j < 3; ++j) {
      out.weight[j] = cn[j] / total_;
      out.mean[j] = mu[j];
      out.var[j] = v;
    }
    out.mean[0] = 0.0;
    return out;
  }

  /// The value below which a fraction q of the binned residuals lies (bin means).
  double quantile(double q) const {
    const double target = q * total_;
    double acc = 0.0;
    for (std::size_t b = 0; b < bin_n_.size(); ++b) {
      acc += bin_n_[b];
      if (acc >= target) return bin_m_[b];
    }
    return bin_m_.back();
  }

  /// EM on the binned data, at most `cap` iterations or until no weight, mean or sigma moves by
  /// em_tolerance; returns the last change (NaN if the fit broke down).
  /// Responsibilities are evaluated at each bin's mean (log-sum-exp, so no underflow); the
  /// M-step uses the bins' exact moments, var_j = sum g S2 / N_j - mu_j^2.
  double em(PkoMixture& m, int cap) {
    double change = std::numeric_limits<double>::infinity();
    const std::size_t nb = bin_n_.size();
    constexpr double kLog2Pi = 1.8378770664093454835606594728112;
    for (int it = 0; it < cap; ++it) {
      std::array<double, 3> lc{}, h{};
      for (std::size_t j = 0; j < 3; ++j) {
        lc[j] = m.weight[j] > 0.0 ? std::log(m.weight[j]) - 0.5 * (kLog2Pi + std::log(m.var[j]))
                                  : -std::numeric_limits<double>::infinity();
        h[j] = 0.5 / m.var[j];
      }
      std::array<double, 3> nk{}, sk{}, qk{};
      for (std::size_t b = 0; b < nb; ++b) {
        const double x = bin_m_[b];
        std::array<double, 3> e;
        for (std::size_t j = 0; j < 3; ++j) {
          const double d = x - m.mean[j];
          e[j] = lc[j] - d * d * h[j];
        }
        const double emax = std::max(e[0], std::max(e[1], e[2]));
        double sum = 0.0;
        for (std::size_t j = 0; j < 3; ++j) {
          e[j] = std::exp(e[j] - emax);
          sum += e[j];
        }
        const double inv = 1.0 / sum;
        for (std::size_t j = 0; j < 3; ++j) {
          const double g = e[j] * inv;
          nk[j] += g * bin_n_[b];
          sk[j] += g * bin_s1_[b];
          qk[j] += g * bin_s2_[b];
        }
      }
      ++stats_.em_iterations;
      PkoMixture next = m;
      change = 0.0;
      for (std::size_t j = 0; j < 3; ++j) {
        if (nk[j] <= 1e-12 * total_) {
          next.weight[j] = 0.0;
        } else {
          next.weight[j] = nk[j] / total_;
          const double mu = j == 0 ? 0.0 : sk[j] / nk[j];
          next.mean[j] = mu;
          next.var[j] = std::max(qk[j] / nk[j] - mu * mu, kVarFloor);
        }
        change = std::max(change, std::abs(next.weight[j] - m.weight[j]));
        change = std::max(change, std::abs(next.mean[j] - m.mean[j]));
        change = std::max(change, std::abs(std::sqrt(next.var[j]) - std::sqrt(m.var[j])));
      }
      m = next;
      if (!(change >= cfg_.em_tolerance)) break;  // also stops on NaN; the caller checks
    }
    return change;
  }

  /// P on the grid, then the argmin of the JS cost: a full scan, or a window around the previous
  /// alpha that slides while the minimum lies on its edge.
  void select_alpha(bool full) {
    const Tables& t = *tables_;
    const auto ng = static_cast<std::size_t>(detail::kPkoGrid);
    for (std::size_t k = 0; k < ng; ++k) {
      const double p = mix_.pdf(t.grid[k]) + detail::kPkoEps;
      p_grid_[k] = p;
      plogp_[k] = p * std::log(p);
    }
    int best = -1;
    double best_cost = std::numeric_limits<double>::infinity();
    auto eval = [&](int i) {
      const double c = cost(i);
      ++stats_.candidates_evaluated;
      if (c < best_cost || (c == best_cost && i < best)) {
        best_cost = c;
        best = i;
      }
    };
    if (full) {
      for (int i = 1; i <= t.n_alpha; ++i) eval(i);
    } else {
      int lo = std::max(1, alpha_index_ - cfg_.search_radius);
      int hi = std::min(t.n_alpha, alpha_index_ + cfg_.search_radius);
      for (int i = lo; i <= hi; ++i) eval(i);
      while (best == lo && lo > 1) {
        const int nlo = std::max(1, lo - cfg_.search_radius);
        for (int i = nlo; i < lo; ++i) eval(i);
        lo = nlo;
      }
      while (best == hi && hi < t.n_alpha) {
        const int nhi = std::min(t.n_alpha, hi + cfg_.search_radius);
        for (int i = hi + 1; i <= nhi; ++i) eval(i);
        hi = nhi;
      }
    }
    if (best < 1) return;
    alpha_index_ = best;
    alpha_ = t.alpha[static_cast<std::size_t>(best)];
  }

  /// JS(P || Q_i) averaged over the grid; P log P and Q log Q are precomputed, so one log per
  /// node: 0.5 [P log P + Q log Q - (P + Q) log((P + Q) / 2)].
  double cost(int i) const {
    const Tables& t = *tables_;
    const auto ng = static_cast<std::size_t>(detail::kPkoGrid);
    const double* q = t.q.data() + static_cast<std::size_t>(i) * ng;
    const double* qlq = t.qlogq.data() + static_cast<std::size_t>(i) * ng;
    double acc = 0.0;
    for (std::size_t k = 0; k < ng; ++k) {
      const double s = p_grid_[k] + q[k];
      acc += plogp_[k] + qlq[k] - s * std::log(0.5 * s);
    }
    return 0.5 * acc / static_cast<double>(ng);
  }

  static constexpr double kVarFloor = 1e-6;  // as the reference

  Config cfg_;
  std::shared_ptr<const Tables> tables_;
  // State carried across frames.
  PkoMixture mix_;
  int alpha_index_ = -1;
  bool have_fit_ = false;
  // State of the current registration.
  bool have_scale_ = false;
  double scale_ = 0.1;
  double fit_sd_ = 0.0;
  double alpha_ = 1.0;
  double p_ = 0.1;
  // Scratch, sized once.
  std::vector<double> cnt_, s1_, s2_, xs_;
  std::vector<std::int32_t> idx_;
  std::vector<double> bin_n_, bin_s1_, bin_s2_, bin_m_;
  double total_ = 0.0;
  std::array<double, detail::kPkoGrid> p_grid_{}, plogp_{};
  PkoStats stats_;
};

/// PKO over the Huber kernel, the reference's configuration.
using Pko = BasicPko<PkoHuberShape>;
/// PKO over the Cauchy kernel.
using PkoCauchy = BasicPko<PkoCauchyShape>;

}  // namespace fastlo::kernel
