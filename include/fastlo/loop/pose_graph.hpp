// SPDX-License-Identifier: MIT
#pragma once
/// SE(3) pose-graph optimisation and map correction.
///
/// Nodes are poses T_i (T_world_sensor); an edge (i, j) measures T_ij = T_i^-1 T_j with
/// information Omega. The error is e_ij = log(Z_ij^-1 T_i^-1 T_j) in the (rho, phi) tangent
/// convention of core/lie.hpp. Poses are perturbed on the right, T_i <- T_i exp(d_i), which gives
/// the exact first-order Jacobians (Barfoot, "State Estimation for Robotics", sec. 7.1.6)
///   de/dd_j =  J_r^-1(e),   de/dd_i = -J_r^-1(e) Ad(T_j^-1 T_i).
/// The normal equations are solved by Levenberg-Marquardt on a sparse 6N x 6N system
/// (Eigen::SimplicialLDLT; symbolic analysis once per graph structure, values written straight
/// into the factorised matrix). Loop edges may be robust: iteratively reweighted least squares
/// with a Cauchy or Huber kernel on the Mahalanobis norm sqrt(e^T Omega e), with optional
/// graduated non-convexity (Yang et al., "Graduated Non-Convexity for Robust Spatial
/// Perception", RA-L 2020): the kernel scale starts at the largest initial robust residual and
/// shrinks to robust_scale, so a true loop after large drift is first pulled in rather than
/// rejected for its large initial residual, while a loop inconsistent with the rest ends up with
/// a tiny weight. Single-threaded and deterministic.
#include <fastlo/core/assert.hpp>
#include <fastlo/core/lie.hpp>
#include <fastlo/core/types.hpp>

#include <Eigen/OrderingMethods>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <utility>
#include <vector>

namespace fastlo::loop {

class PoseGraph {
 public:
  enum class Kernel { kNone, kHuber, kCauchy };

  struct Options {
    /// Levenberg-Marquardt iterations in total (over all graduation stages).
    int max_iterations = 50;
    /// Stop a stage when the relative cost decrease of an accepted step is below this, or when
    /// the largest update component is below 1e-3 of it.
    double convergence_threshold = 1e-6;
    /// Kernel applied to edges added with robust = true.
    Kernel kernel = Kernel::kCauchy;
    /// Kernel scale on the Mahalanobis norm. With correct information a true edge's norm is
    /// ~sqrt(6) = 2.4 on average; 3 keeps those at weight >= 0.5 under Cauchy.
    double robust_scale = 3.0;
    /// Graduated non-convexity on the robust scale (see the file comment).
    bool graduated = true;
    /// Scale divisor between graduation stages.
    double graduation_factor = 4.0;
    /// Iterations per intermediate graduation stage (the last stage runs to convergence).
    int iterations_per_stage = 2;
    /// Initial Levenberg-Marquardt damping (relative to the Hessian diagonal).
    double initial_lambda = 1e-5;
  };

  enum class Status {
    kConverged,      ///< the last stage met convergence_threshold
    kMaxIterations,  ///< stopped at max_iterations
    kNothingToDo,    ///< no free node or no edge
    kFailed          ///< the factorisation failed (singular system: a node without edges?)
  };

  struct Result {
    Status status = Status::kNothingToDo;
    int iterations = 0;
    /// 0.5 sum rho(e^T Omega e) at the final kernel scale, before and after.
    double initial_cost = 0.0;
    double final_cost = 0.0;
    /// Final IRLS weight of every edge, in add_edge order (1 for non-robust edges); a robust
    /// edge well below 0.1 was effectively rejected as an outlier.
    std::vector<double> edge_weights;
    bool converged() const { return status == Status::kConverged; }
  };

  struct Edge {
    std::size_t i = 0, j = 0;
    SE3d measurement = SE3d::Identity();  ///< Z_ij, measured T_i^-1 T_j
    Mat6d information = Mat6d::Identity();
    bool robust = false;
  };

  /// Add a node with its initial pose T_world_node; returns its index.
  std::size_t add_node(const SE3d& initial) {
    poses_.push_back(initial);
    fixed_.push_back(false);
    structure_dirty_ = true;
    return poses_.size() - 1;
  }

  /// Add an edge measuring T_i_j = T_i^-1 T_j (e.g. odometry: T_i_j = T_odom_i^-1 T_odom_j;
  /// a loop from LoopEdge: add_edge(e.match, e.query, e.T_match_query, e.information, true)).
  void add_edge(std::size_t i, std::size_t j, const SE3d& T_i_j_measured, const Mat6d& information,
                bool robust = false) {
    FASTLO_CHECK(i < poses_.size() && j < poses_.size(), "PoseGraph::add_edge: no such node");
    FASTLO_CHECK(i != j, "PoseGraph::add_edge: an edge needs two different nodes");
    FASTLO_CHECK(information.allFinite(), "PoseGraph::add_edge: information is not finite");
    Edge e;
    e.i = i;
    e.j = j;
    e.measurement = T_i_j_measured;
    e.information = 0.5 * (information + information.transpose());
    e.robust = robust;
    edges_.push_back(e);
    structure_dirty_ = true;
  }

  /// Hold node i at its current pose (the gauge). When no node is fixed, optimize() fixes node 0.
  void fix(std::size_t i, bool fixed = true) {
    FASTLO_CHECK(i < poses_.size(), "PoseGraph::fix: no such node");
    if (fixed_[i] != fixed) structure_dirty_ = true;
    fixed_[i] = fixed;
  }
  bool is_fixed(std::size_t i) const { return fixed_.at(i); }

  void set_pose(std::size_t i, const SE3d& T) { poses_.at(i) = T; }
  const SE3d& pose(std::size_t i) const { return poses_.at(i); }
  const std::vector<SE3d>& poses() const { return poses_; }
  const std::vector<Edge>& edges() const { return edges_; }
  std::size_t num_nodes() const { return poses_.size(); }
  std::size_t num_edges() const { return edges_.size(); }

  /// Error of edge k at the current poses, e = log(Z^-1 T_i^-1 T_j).
  Vec6d edge_error(std::size_t k) const {
    const Edge& e = edges_.at(k);
    return se3::log(se3::inverse(e.measurement) * se3::inverse(poses_[e.i]) * poses_[e.j]);
  }

  /// Error e = log(Z^-1 T_i^-1 T_j) and its Jacobians with respect to right perturbations
  /// T_i exp(d_i), T_j exp(d_j) (see the file comment).
  static void linearize_edge(const SE3d& T_i, const SE3d& T_j, const SE3d& Z, Vec6d& error,
                             Mat6d& J_i, Mat6d& J_j) {
    const SE3d T_ij = se3::inverse(T_i) * T_j;
    error = se3::log(se3::inverse(Z) * T_ij);
    J_j = se3::right_jacobian_inverse(error);
    J_i = -J_j * se3::adjoint(se3::inverse(T_ij));
  }

  Result optimize() { return optimize(Options{}); }

  Result optimize(const Options& options) {
    Result result;
    result.edge_weights.assign(edges_.size(), 1.0);
    if (std::none_of(fixed_.begin(), fixed_.end(), [](bool f) { return f; }) && !poses_.empty()) {
      fix(0);
    }
    if (structure_dirty_ || !solver_.analyzed) build_structure();
    if (num_free_ == 0 || edges_.empty()) return result;

    const double final_scale = options.robust_scale;
    double scale = final_scale;
    bool any_robust = options.kernel != Kernel::kNone &&
                      std::any_of(edges_.begin(), edges_.end(), [](const Edge& e) { return e.robust; });
    if (any_robust && options.graduated) {
      double max_norm = 0.0;
      for (std::size_t k = 0; k < edges_.size(); ++k) {
        if (!edges_[k].robust) continue;
        const Vec6d err = edge_error(k);
        max_norm = std::max(max_norm, std::sqrt(std::max(0.0, err.dot(edges_[k].information * err))));
      }
      scale = std::max(final_scale, max_norm);
    }
    result.initial_cost = cost(options.kernel, final_scale);

    double lambda = options.initial_lambda;
    int it = 0;
    bool converged = false;
    while (true) {
      // One graduation stage at `scale`.
      // Intermediate stages only move the weights along; the last one runs to convergence.
      bool stage_done = false;
      const bool last_stage = scale <= final_scale;
      int stage_it = 0;
      while (!stage_done && it < options.max_iterations &&
             (last_stage || stage_it < options.iterations_per_stage)) {
        ++stage_it;
        linearize(options.kernel, scale);
        const double current = cost(options.kernel, scale);
        bool accepted = false;
        for (int attempt = 0; attempt < 10 && !accepted; ++attempt) {
          fill_matrix(lambda);
          solver_.ldlt->factorize(H_);
          if (solver_.ldlt->info() != Eigen::Success) {
            if (attempt == 9) {
              result.status = Status::kFailed;
              finish(result, options.kernel, final_scale, it);
              return result;
            }
            lambda *= 10.0;
            continue;
          }
          const Eigen::VectorXd dx = solver_.ldlt->solve(-b_);
          const std::vector<SE3d> backup = poses_;
          apply(dx);
          const double next = cost(options.kernel, scale);
          if (next <= current) {
            accepted = true;
            lambda = std::max(lambda / 3.0, 1e-12);
            const double rel = (current - next) / std::max(current, 1e-300);
            const double step = dx.cwiseAbs().maxCoeff();
            if (rel < options.convergence_threshold ||
                step < 1e-3 * options.convergence_threshold) {
              stage_done = true;
            }
          } else {
            poses_ = backup;
            lambda *= 4.0;
          }
        }
        ++it;
        // No decreasing step even with heavy damping: at a minimum to working precision.
        if (!accepted) stage_done = true;
      }
      if (last_stage || it >= options.max_iterations) {
        converged = stage_done;
        break;
      }
      scale = std::max(final_scale, scale / options.graduation_factor);
    }
    result.status = converged ? Status::kConverged : Status::kMaxIterations;
    finish(result, options.kernel, final_scale, it);
    return result;
  }

 private:
  static double robust_weight(Kernel k, double s2, double c) {
    switch (k) {
      case Kernel::kCauchy:
        return 1.0 / (1.0 + s2 / (c * c));
      case Kernel::kHuber: {
        const double s = std::sqrt(s2);
        return s <= c ? 1.0 : c / s;
      }
      case Kernel::kNone:
        break;
    }
    return 1.0;
  }
  /// rho(s^2) with rho(s^2) ~= s^2 near zero.
  static double robust_rho(Kernel k, double s2, double c) {
    switch (k) {
      case Kernel::kCauchy:
        return c * c * std::log1p(s2 / (c * c));
      case Kernel::kHuber: {
        const double s = std::sqrt(s2);
        return s <= c ? s2 : 2.0 * c * s - c * c;
      }
      case Kernel::kNone:
        break;
    }
    return s2;
  }

  double cost(Kernel kernel, double scale) const {
    double total = 0.0;
    for (std::size_t k = 0; k < edges_.size(); ++k) {
      const Vec6d err = edge_error(k);
      const double s2 = err.dot(edges_[k].information * err);
      total += edges_[k].robust ? robust_rho(kernel, s2, scale) : s2;
    }
    return 0.5 * total;
  }

  void finish(Result& r, Kernel kernel, double scale, int iterations) const {
    r.iterations = iterations;
    r.final_cost = cost(kernel, scale);
    for (std::size_t k = 0; k < edges_.size(); ++k) {
      if (!edges_[k].robust) continue;
      const Vec6d err = edge_error(k);
      r.edge_weights[k] = robust_weight(kernel, err.dot(edges_[k].information * err), scale);
    }
  }

  /// Variable numbering, block pattern, symbolic factorisation and value offsets.
  void build_structure() {
    const std::size_t n = poses_.size();
    // Fill-reducing order from AMD on the node graph (6x smaller than the scalar system, and
    // the same elimination order a scalar AMD would find for 6x6 blocks); the pattern is built
    // already permuted, so the solver runs with the natural order.
    std::vector<std::int64_t> free_id(n, -1);
    std::size_t nf = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (!fixed_[i]) free_id[i] = static_cast<std::int64_t>(nf++);
    }
    var_.assign(n, -1);
    num_free_ = nf;
    if (nf > 0) {
      std::vector<Eigen::Triplet<double>> adj;
      adj.reserve(nf + 2 * edges_.size());
      for (std::size_t v = 0; v < nf; ++v) {
        adj.emplace_back(static_cast<int>(v), static_cast<int>(v), 1.0);
      }
      for (const Edge& e : edges_) {
        const std::int64_t a = free_id[e.i], b = free_id[e.j];
        if (a < 0 || b < 0) continue;
        adj.emplace_back(static_cast<int>(a), static_cast<int>(b), 1.0);
        adj.emplace_back(static_cast<int>(b), static_cast<int>(a), 1.0);
      }
      Eigen::SparseMatrix<double> graph(static_cast<Eigen::Index>(nf), static_cast<Eigen::Index>(nf));
      graph.setFromTriplets(adj.begin(), adj.end());
      Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> perm;
      Eigen::AMDOrdering<int> amd;
      amd(graph, perm);
      // An ordering's output is P^-1 (Eigen factorises A twisted by its inverse), so
      // perm.indices()[new] = old; invert it to number the variables.
      std::vector<std::int64_t> position(nf);
      for (Eigen::Index k = 0; k < perm.indices().size(); ++k) {
        position[static_cast<std::size_t>(perm.indices()[k])] = k;
      }
      for (std::size_t i = 0; i < n; ++i) {
        if (free_id[i] >= 0) var_[i] = position[static_cast<std::size_t>(free_id[i])];
      }
    }
    // Off-diagonal blocks (a < b in variable order), one per connected free pair.
    std::map<std::pair<std::int64_t, std::int64_t>, std::size_t> pair_index;
    edge_block_.assign(edges_.size(), kNoBlock);
    for (std::size_t k = 0; k < edges_.size(); ++k) {
      const std::int64_t a = var_[edges_[k].i], b = var_[edges_[k].j];
      if (a < 0 || b < 0) continue;
      const auto key = std::make_pair(std::min(a, b), std::max(a, b));
      auto it = pair_index.find(key);
      if (it == pair_index.end()) it = pair_index.emplace(key, pair_index.size()).first;
      edge_block_[k] = it->second;
    }
    block_pos_.assign(pair_index.size(), {0, 0});
    for (const auto& [key, idx] : pair_index) block_pos_[idx] = key;

    const Eigen::Index dim = static_cast<Eigen::Index>(6 * num_free_);
    std::vector<Eigen::Triplet<double>> trip;
    trip.reserve(num_free_ * 21 + block_pos_.size() * 36);
    for (std::size_t v = 0; v < num_free_; ++v) {
      for (int c = 0; c < 6; ++c) {
        for (int r = 0; r <= c; ++r) {
          trip.emplace_back(static_cast<Eigen::Index>(6 * v + r), static_cast<Eigen::Index>(6 * v + c), 1.0);
        }
      }
    }
    for (const auto& [a, b] : block_pos_) {
      for (int c = 0; c < 6; ++c) {
        for (int r = 0; r < 6; ++r) {
          trip.emplace_back(static_cast<Eigen::Index>(6 * a + r), static_cast<Eigen::Index>(6 * b + c), 1.0);
        }
      }
    }
    H_.resize(dim, dim);
    H_.setFromTriplets(trip.begin(), trip.end());
    H_.makeCompressed();
    // Offsets: for block (rowblock, colblock) and local column c, the index of local row 0.
    auto offset = [&](std::int64_t rb, std::int64_t cb, int c) {
      const Eigen::Index col = static_cast<Eigen::Index>(6 * cb + c);
      const Eigen::Index row = static_cast<Eigen::Index>(6 * rb);
      const int* begin = H_.innerIndexPtr() + H_.outerIndexPtr()[col];
      const int* end = H_.innerIndexPtr() + H_.outerIndexPtr()[col + 1];
      const int* p = std::lower_bound(begin, end, static_cast<int>(row));
      return static_cast<std::size_t>(p - H_.innerIndexPtr());
    };
    diag_offset_.assign(num_free_ * 6, 0);
    for (std::size_t v = 0; v < num_free_; ++v) {
      for (int c = 0; c < 6; ++c) diag_offset_[v * 6 + static_cast<std::size_t>(c)] = offset(static_cast<std::int64_t>(v), static_cast<std::int64_t>(v), c);
    }
    off_offset_.assign(block_pos_.size() * 6, 0);
    for (std::size_t k = 0; k < block_pos_.size(); ++k) {
      for (int c = 0; c < 6; ++c) off_offset_[k * 6 + static_cast<std::size_t>(c)] = offset(block_pos_[k].first, block_pos_[k].second, c);
    }
    solver_.ldlt->analyzePattern(H_);
    solver_.analyzed = true;
    diag_.assign(num_free_, Mat6d::Zero());
    off_.assign(block_pos_.size(), Mat6d::Zero());
    b_.resize(dim);
    structure_dirty_ = false;
  }

  /// Accumulate the IRLS-weighted Gauss-Newton blocks at the current poses.
  void linearize(Kernel kernel, double scale) {
    for (Mat6d& m : diag_) m.setZero();
    for (Mat6d& m : off_) m.setZero();
    b_.setZero();
    for (std::size_t k = 0; k < edges_.size(); ++k) {
      const Edge& e = edges_[k];
      const std::int64_t a = var_[e.i], b = var_[e.j];
      if (a < 0 && b < 0) continue;
      Vec6d err;
      Mat6d Ji, Jj;
      linearize_edge(poses_[e.i], poses_[e.j], e.measurement, err, Ji, Jj);
      const double s2 = err.dot(e.information * err);
      const double w = e.robust ? robust_weight(kernel, s2, scale) : 1.0;
      const Mat6d W = w * e.information;
      const Vec6d We = W * err;
      if (a >= 0) {
        const Mat6d JiT_W = Ji.transpose() * W;
        diag_[static_cast<std::size_t>(a)].noalias() += JiT_W * Ji;
        b_.segment<6>(6 * a).noalias() += Ji.transpose() * We;
        if (b >= 0) {
          const std::size_t blk = edge_block_[k];
          if (a < b) {
            off_[blk].noalias() += JiT_W * Jj;
          } else {
            off_[blk].noalias() += Jj.transpose() * W * Ji;
          }
        }
      }
      if (b >= 0) {
        diag_[static_cast<std::size_t>(b)].noalias() += Jj.transpose() * W * Jj;
        b_.segment<6>(6 * b).noalias() += Jj.transpose() * We;
      }
    }
  }

  /// Write H + lambda * diag(H) into the pattern's upper triangle.
  void fill_matrix(double lambda) {
    double* val = H_.valuePtr();
    for (std::size_t v = 0; v < num_free_; ++v) {
      const Mat6d& D = diag_[v];
      for (int c = 0; c < 6; ++c) {
        double* col = val + diag_offset_[v * 6 + static_cast<std::size_t>(c)];
        for (int r = 0; r < c; ++r) col[r] = D(r, c);
        col[c] = D(c, c) * (1.0 + lambda) + 1e-12;
      }
    }
    for (std::size_t k = 0; k < off_.size(); ++k) {
      const Mat6d& B = off_[k];
      for (int c = 0; c < 6; ++c) {
        double* col = val + off_offset_[k * 6 + static_cast<std::size_t>(c)];
        for (int r = 0; r < 6; ++r) col[r] = B(r, c);
      }
    }
  }

  void apply(const Eigen::VectorXd& dx) {
    for (std::size_t i = 0; i < poses_.size(); ++i) {
      if (var_[i] < 0) continue;
      const Vec6d d = dx.segment<6>(6 * var_[i]);
      poses_[i] = poses_[i] * se3::exp(d);
      poses_[i].linear() = so3::normalize(poses_[i].linear());
    }
  }

  static constexpr std::size_t kNoBlock = std::numeric_limits<std::size_t>::max();

  std::vector<SE3d> poses_;
  std::vector<bool> fixed_;
  std::vector<Edge> edges_;

  bool structure_dirty_ = true;
  std::vector<std::int64_t> var_;
  std::size_t num_free_ = 0;
  std::vector<std::size_t> edge_block_;
  std::vector<std::pair<std::int64_t, std::int64_t>> block_pos_;
  std::vector<std::size_t> diag_offset_, off_offset_;
  std::vector<Mat6d> diag_, off_;
  Eigen::VectorXd b_;
  Eigen::SparseMatrix<double> H_;
  /// Eigen's solvers are not copyable; a copied graph re-analyses its pattern on first use.
  struct SolverHolder {
    using Ldlt = Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Upper,
                                      Eigen::NaturalOrdering<int>>;
    std::unique_ptr<Ldlt> ldlt = std::make_unique<Ldlt>();
    bool analyzed = false;
    SolverHolder() = default;
    SolverHolder(const SolverHolder&) : ldlt(std::make_unique<Ldlt>()) {}
    SolverHolder& operator=(const SolverHolder&) {
      ldlt = std::make_unique<Ldlt>();
      analyzed = false;
      return *this;
    }
    SolverHolder(SolverHolder&&) noexcept = default;
    SolverHolder& operator=(SolverHolder&&) noexcept = default;
  };
  SolverHolder solver_;
};

/// Per-keyframe rigid corrections after an optimisation.
struct MapCorrection {
  /// C_k = T_new_k * T_old_k^-1: a world point p that keyframe k contributed moves to C_k p, and
  /// a pose T the odometry expressed relative to keyframe k becomes C_k T.
  std::vector<SE3d> corrections;
  /// Largest translation (m) and rotation (rad) among the corrections, so the caller can decide
  /// between shifting its map in place and rebuilding it.
  double max_translation = 0.0;
  double max_rotation = 0.0;
};

/// Corrections that carry each keyframe from its old pose to its optimised one.
inline MapCorrection map_corrections(const std::vector<SE3d>& old_poses,
                                     const std::vector<SE3d>& new_poses) {
  FASTLO_CHECK(old_poses.size() == new_poses.size(),
               "map_corrections: old and new pose lists differ in length");
  MapCorrection out;
  out.corrections.reserve(old_poses.size());
  for (std::size_t k = 0; k < old_poses.size(); ++k) {
    const SE3d C = new_poses[k] * se3::inverse(old_poses[k]);
    out.max_translation = std::max(out.max_translation, C.translation().norm());
    out.max_rotation = std::max(out.max_rotation, se3::angle(C));
    out.corrections.push_back(C);
  }
  return out;
}

/// Move world points that keyframe k contributed: p -> C_k p.
inline void apply_correction(const SE3d& correction, Cloud& world_points) {
  const Eigen::Matrix3f R = correction.linear().cast<float>();
  const Vec3f t = correction.translation().cast<float>();
  for (Vec3f& p : world_points) p = R * p + t;
}

}  // namespace fastlo::loop
