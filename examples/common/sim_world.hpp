// SPDX-License-Identifier: MIT
#pragma once
/// The simulator's procedural world: ground, city blocks, street furniture, vegetation, and a
/// ray caster over a uniform 2-D grid (Amanatides and Woo, "A fast voxel traversal algorithm for
/// ray tracing", Eurographics 1987, in 2-D: cells are vertical columns).
///
/// Three layouts (WorldConfig::layout). The city (below); a highway (WorldConfig::highway, and
/// HighwayLayout for its cross-section): a road of long straights and wide curves with guard
/// rails, a median barrier, gantries, overpasses and embankments in open land; a campus
/// (WorldConfig::campus): low buildings, trees, benches, walls and covered walkways around a
/// closed walking route (route()).
///
/// City layout (metres, world frame, z up): streets run along x = i * P and y = j * P with
/// P = block_size + street_width, i in [0, blocks_x], j in [0, blocks_y]; block (i, j) fills
/// [i P + W/2, (i+1) P - W/2] x [j P + W/2, (j+1) P - W/2]. Open land (margin) surrounds the
/// city. The ground is a continuous piecewise-planar heightfield (two triangles per ground cell),
/// so ground_height() and the ray caster agree exactly.
///
/// Everything is built once in the constructor from (config, seed), each block, kerb and clutter
/// object from its own SplitMix64 stream keyed by (seed, item): the same pair always gives the
/// same world, bit for bit, with one build; another compiler may round differently (FMA), which
/// moves coordinates by ulps but keeps the layout.
#include "sim_path.hpp"
#include "sim_rng.hpp"

#include <fastlo/core/types.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace fastlo::sim {

/// Axis-aligned box (buildings, cars, walls, bushes).
struct Box {
  Vec3d lo = Vec3d::Zero();
  Vec3d hi = Vec3d::Zero();
  float reflectivity = 0.5f;
};
/// Vertical cylinder with a top cap (poles, trunks).
struct Cylinder {
  double cx = 0, cy = 0, radius = 0.1, z0 = 0, z1 = 1;
  float reflectivity = 0.5f;
};
/// Sphere (tree crowns: clusters of them make non-planar clutter).
struct Sphere {
  Vec3d center = Vec3d::Zero();
  double radius = 0.5;
  float reflectivity = 0.2f;
};

/// Result of a ray cast: distance along the unit direction, outward surface normal, material.
struct Hit {
  double t = 0.0;
  Vec3d normal = Vec3d::UnitZ();
  float reflectivity = 0.0f;
};

/// Continuous piecewise-planar heightfield on a square grid: vertex heights h(i, j) at
/// (x0 + i c, y0 + j c); each cell is split along its (0,0)-(1,1) diagonal into two triangles.
class Ground {
 public:
  Ground() : heights_(4, 0.0) {}
  Ground(double x0, double y0, double cell, int nx, int ny, std::vector<double> heights,
         float reflectivity)
      : x0_(x0),
        y0_(y0),
        cell_(cell),
        nx_(nx),
        ny_(ny),
        heights_(std::move(heights)),
        reflectivity_(reflectivity) {
    if (nx < 1 || ny < 1 || cell <= 0.0 ||
        heights_.size() != static_cast<std::size_t>(nx + 1) * static_cast<std::size_t>(ny + 1)) {
      throw std::invalid_argument("sim_world.hpp: Ground: bad grid size or height count");
    }
  }
  double x0() const { return x0_; }
  double y0() const { return y0_; }
  double cell() const { return cell_; }
  int nx() const { return nx_; }
  int ny() const { return ny_; }
  float reflectivity() const { return reflectivity_; }
  double vertex(int i, int j) const {
    return heights_[static_cast<std::size_t>(j) * static_cast<std::size_t>(nx_ + 1) +
                    static_cast<std::size_t>(i)];
  }

  /// Height of the surface at (x, y); outside the grid the border is extended flat-wise
  /// (coordinates clamped), so the function is continuous everywhere.
  double height(double x, double y) const {
    double u = (x - x0_) / cell_;
    double v = (y - y0_) / cell_;
    u = std::clamp(u, 0.0, static_cast<double>(nx_));
    v = std::clamp(v, 0.0, static_cast<double>(ny_));
    const int i = std::min(static_cast<int>(u), nx_ - 1);
    const int j = std::min(static_cast<int>(v), ny_ - 1);
    const double fu = u - i;
    const double fv = v - j;
    const double h00 = vertex(i, j), h10 = vertex(i + 1, j), h01 = vertex(i, j + 1),
                 h11 = vertex(i + 1, j + 1);
    if (fu >= fv) return h00 + (h10 - h00) * fu + (h11 - h10) * fv;
    return h00 + (h11 - h01) * fu + (h01 - h00) * fv;
  }

  /// Highest vertex of ground cell (gx, gy): an upper bound of the surface there.
  double cell_max(int gx, int gy) const {
    return std::max(std::max(vertex(gx, gy), vertex(gx + 1, gy)),
                    std::max(vertex(gx, gy + 1), vertex(gx + 1, gy + 1)));
  }

  /// A lower bound of the surface over an axis-aligned rectangle (minimum over the vertices of
  /// every cell it touches; a piecewise-linear surface attains its minimum at a vertex).
  double min_over(double xa, double xb, double ya, double yb) const {
    const int i0 = clamp_index((xa - x0_) / cell_, nx_ - 1);
    const int i1 = clamp_index((xb - x0_) / cell_, nx_ - 1) + 1;
    const int j0 = clamp_index((ya - y0_) / cell_, ny_ - 1);
    const int j1 = clamp_index((yb - y0_) / cell_, ny_ - 1) + 1;
    double m = std::numeric_limits<double>::infinity();
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) m = std::min(m, vertex(i, j));
    return m;
  }

  /// Intersect a ray with the two triangles of ground cell (gx, gy). Updates t_best (and the
  /// normal) when a hit nearer than t_best exists; returns whether it did.
  bool intersect_cell(int gx, int gy, const Vec3d& o, const Vec3d& d, double& t_best,
                      Vec3d& normal) const {
    const double cx = x0_ + gx * cell_;
    const double cy = y0_ + gy * cell_;
    const double h00 = vertex(gx, gy), h10 = vertex(gx + 1, gy), h01 = vertex(gx, gy + 1),
                 h11 = vertex(gx + 1, gy + 1);
    const double u0 = (o.x() - cx) / cell_, v0 = (o.y() - cy) / cell_;
    const double du = d.x() / cell_, dv = d.y() / cell_;
    bool found = false;
    for (int tri = 0; tri < 2; ++tri) {
      // z = h00 + a u + b v on this triangle.
      const double a = tri == 0 ? h10 - h00 : h11 - h01;
      const double b = tri == 0 ? h11 - h10 : h01 - h00;
      const double den = d.z() - a * du - b * dv;
      if (den == 0.0) continue;
      const double t = (h00 + a * u0 + b * v0 - o.z()) / den;
      if (!(t > kMinT) || t >= t_best) continue;
      const double u = u0 + t * du, v = v0 + t * dv;
      constexpr double kTol = 1e-12;
      if (u < -kTol || u > 1.0 + kTol || v < -kTol || v > 1.0 + kTol) continue;
      if (tri == 0 ? (u < v - kTol) : (u > v + kTol)) continue;
      t_best = t;
      normal = Vec3d(-a / cell_, -b / cell_, 1.0).normalized();
      found = true;
    }
    return found;
  }

  static constexpr double kMinT = 1e-9;

 private:
  static int clamp_index(double f, int hi) {
    if (!(f > 0.0)) return 0;
    return std::min(static_cast<int>(f), hi);
  }
  double x0_ = -1e6, y0_ = -1e6, cell_ = 2e6;
  int nx_ = 1, ny_ = 1;
  std::vector<double> heights_;
  float reflectivity_ = 0.15f;
};

/// Ray-primitive tests. Each takes a unit direction d (and, for boxes, its componentwise inverse),
/// and replaces (best, n, refl) when it finds a hit with kMinT < t < best. A ray starting inside
/// a box or sphere does not hit it (the sensor never is inside one).
/// Slab test; a ray starting inside a box does not hit it.
inline bool intersect(const Box& b, const Vec3d& o, const Vec3d& d, const Vec3d& inv, double& best,
                      Vec3d& n, float& refl) {
  double tn = -std::numeric_limits<double>::infinity();
  double tf = std::numeric_limits<double>::infinity();
  int axis = 0;
  for (int a = 0; a < 3; ++a) {
    double t0 = (b.lo[a] - o[a]) * inv[a], t1 = (b.hi[a] - o[a]) * inv[a];
    if (t0 > t1) std::swap(t0, t1);
    if (t0 > tn) {
      tn = t0;
      axis = a;
    }
    tf = std::min(tf, t1);
  }
  if (!(tn <= tf) || !(tn > Ground::kMinT) || tn >= best) return false;
  best = tn;
  n = Vec3d::Zero();
  n[axis] = d[axis] > 0.0 ? -1.0 : 1.0;
  refl = b.reflectivity;
  return true;
}

inline bool intersect(const Cylinder& c, const Vec3d& o, const Vec3d& d, double& best, Vec3d& n,
                      float& refl) {
  bool found = false;
  const double ox = o.x() - c.cx, oy = o.y() - c.cy;
  const double a = d.x() * d.x() + d.y() * d.y();
  if (a > 0.0) {
    const double b = ox * d.x() + oy * d.y();
    const double cc = ox * ox + oy * oy - c.radius * c.radius;
    const double disc = b * b - a * cc;
    if (disc >= 0.0) {
      const double t = (-b - std::sqrt(disc)) / a;
      const double z = o.z() + t * d.z();
      if (t > Ground::kMinT && t < best && z >= c.z0 && z <= c.z1) {
        best = t;
        n = Vec3d(ox + t * d.x(), oy + t * d.y(), 0.0) / c.radius;
        refl = c.reflectivity;
        found = true;
      }
    }
  }
  if (d.z() < 0.0 && o.z() > c.z1) {  // top cap, seen from above
    const double t = (c.z1 - o.z()) / d.z();
    const double hx = ox + t * d.x(), hy = oy + t * d.y();
    if (t > Ground::kMinT && t < best && hx * hx + hy * hy <= c.radius * c.radius) {
      best = t;
      n = Vec3d::UnitZ();
      refl = c.reflectivity;
      found = true;
    }
  }
  return found;
}

inline bool intersect(const Sphere& s, const Vec3d& o, const Vec3d& d, double& best, Vec3d& n,
                      float& refl) {
  const Vec3d oc = o - s.center;
  const double b = oc.dot(d);
  const double c = oc.squaredNorm() - s.radius * s.radius;
  const double disc = b * b - c;
  if (disc < 0.0) return false;
  const double t = -b - std::sqrt(disc);
  if (!(t > Ground::kMinT) || t >= best) return false;
  best = t;
  n = (oc + t * d) / s.radius;
  refl = s.reflectivity;
  return true;
}

/// Which procedural world to build.
enum class Layout { city, highway, campus };

/// What to put in the world. Defaults: a 6 x 6 block city (~460 m square) with 130 m of open
/// land around it, gentle slopes (+-1.5 m, <= ~6 %).
struct WorldConfig {
  int blocks_x = 6;
  int blocks_y = 6;
  double block_size = 60.0;       ///< m, square blocks
  double street_width = 16.0;     ///< m, kerb to kerb (incl. parking lanes)
  double margin = 130.0;          ///< m of open land around the city (or half-size without a city)
  double ground_amplitude = 1.5;  ///< m; 0 gives a flat ground at z = 0
  double ground_wavelength = 180.0;  ///< m, of the smooth function sampled at the ground vertices
  double ground_cell = 8.0;        ///< m, heightfield triangle size; integer multiple of grid_cell
  double grid_cell = 4.0;          ///< m, ray-casting grid
  bool city = true;                ///< blocks with buildings / parks and street furniture
  double park_fraction = 0.2;      ///< share of blocks that are parks (trees, walls, hedges)
  double pole_spacing = 22.0;      ///< m, mean, on each kerb
  double car_density = 0.5;        ///< probability that a parking slot is taken
  double tree_probability = 0.35;  ///< per kerb slot of ~18 m
  bool clutter = true;             ///< scattered trees, bushes, sheds and walls on the open land
  double clutter_density = 12.0;   ///< objects per hectare of open land
  Layout layout = Layout::city;    ///< highway and campus ignore the city fields above
  double highway_length = 3000.0;  ///< m of road (highway), from its start at the origin
  double route_length = 150.0;     ///< m, the campus's closed walking route (its polygon)
  /// User primitives, added after the procedural ones (e.g. a test wall).
  std::vector<Box> extra_boxes;
  std::vector<Cylinder> extra_cylinders;
  std::vector<Sphere> extra_spheres;

  /// A flat, empty ground plane z = 0 of (2 margin)^2 around the origin.
  static WorldConfig ground_only(double half_size = 130.0) {
    WorldConfig c;
    c.city = false;
    c.clutter = false;
    c.ground_amplitude = 0.0;
    c.margin = half_size;
    return c;
  }

  /// A highway of `length` metres of road (plus open land `margin` beside it). Its ground is
  /// finer than the city's: the embankments and ditches are a few metres wide.
  static WorldConfig highway(double length = 3000.0) {
    WorldConfig c;
    c.layout = Layout::highway;
    c.city = false;
    c.clutter = false;
    c.highway_length = length;
    c.ground_amplitude = 1.5;
    c.ground_wavelength = 400.0;
    c.ground_cell = 2.0;
    c.grid_cell = 2.0;
    return c;
  }

  /// A campus around a closed walking route of `route_length` metres, for a MID360-like sensor
  /// (40 m range): open land `margin` beyond the campus.
  static WorldConfig campus(double route_length = 150.0) {
    WorldConfig c;
    c.layout = Layout::campus;
    c.city = false;
    c.clutter = false;
    c.route_length = route_length;
    c.margin = 60.0;
    c.ground_amplitude = 0.6;
    c.ground_wavelength = 120.0;
    c.ground_cell = 4.0;
    c.grid_cell = 2.0;
    return c;
  }
};

/// The highway's road: its centre line (the median) and cross-section. Traffic keeps right:
/// driving along the road (increasing arc length), the carriageway is on the right (lateral
/// offsets < 0), lane 0 next to the median. Offsets from the centre line, outwards: median
/// barrier (0.25), inner shoulder to 1.3, `lanes` lanes of 3.5 m, a 2.5 m outer shoulder to
/// edge(), the guard rail's beam at rail() and its posts just behind it, a flat verge to
/// edge() + 2, then the embankment (1:2) down to the land, a ditch, and the land.
struct HighwayLayout {
  Path road;
  int lanes = 3;              ///< per carriageway
  std::vector<double> level;  ///< road surface height at each segment's start and end
  static constexpr double kLaneWidth = 3.5;
  static constexpr double kInner = 1.3;  ///< m from the centre line to lane 0's inner edge

  /// Lateral offset of lane `lane`'s centre on the carriageway for increasing arc length.
  double lane_offset(int lane) const { return -(kInner + kLaneWidth * (lane + 0.5)); }
  double edge() const { return kInner + kLaneWidth * lanes + 2.5; }
  double rail() const { return edge() + 0.6; }
  /// Road surface height at arc length s: flat along each straight, a smooth step along each
  /// curve (so the rails and the median of a straight are single boxes).
  double surface(double s) const {
    const std::size_t k = road.segment_at(s);
    const PathSegment& g = road.segments()[k];
    const double u = std::clamp((s - g.s0) / g.length, 0.0, 1.0);
    return level[2 * k] + (level[2 * k + 1] - level[2 * k]) * u * u * (3.0 - 2.0 * u);
  }
};

/// A band of a path segment: lateral offsets [da, db], heights [z0, z1] above the ground at
/// each piece's centre (standing: from below the ground up to z1), cut into axis-aligned pieces
/// whose footprints deviate from the band by at most `step` and are at most max_piece long.
struct Band {
  double da = 0.0, db = 0.0, z0 = 0.0, z1 = 1.0;
  float refl = 0.5f;
  double step = 0.05;
  double max_piece = 1e9;
  bool standing = false;
};

/// The world: primitives plus the grid that accelerates ray casting.
class World {
 public:
  World(const WorldConfig& cfg, std::uint64_t seed) : cfg_(cfg), seed_(seed) {
    validate();
    SplitMix64 rng = stream(0, 0, 0);
    if (cfg_.layout == Layout::highway) build_road();
    if (cfg_.layout == Layout::campus) build_route();
    build_ground(rng);
    if (cfg_.city) build_city();
    if (cfg_.clutter) build_clutter();
    if (cfg_.layout == Layout::highway) build_highway();
    if (cfg_.layout == Layout::campus) build_campus();
    boxes_.insert(boxes_.end(), cfg_.extra_boxes.begin(), cfg_.extra_boxes.end());
    cylinders_.insert(cylinders_.end(), cfg_.extra_cylinders.begin(), cfg_.extra_cylinders.end());
    spheres_.insert(spheres_.end(), cfg_.extra_spheres.begin(), cfg_.extra_spheres.end());
    build_grid();
  }

  const WorldConfig& config() const { return cfg_; }
  std::uint64_t seed() const { return seed_; }
  const Ground& ground() const { return ground_; }
  double ground_height(double x, double y) const { return ground_.height(x, y); }
  const std::vector<Box>& boxes() const { return boxes_; }
  const std::vector<Cylinder>& cylinders() const { return cylinders_; }
  const std::vector<Sphere>& spheres() const { return spheres_; }
  /// The highway's road (empty road unless Layout::highway).
  const HighwayLayout& highway() const { return highway_; }
  /// The campus's walking route: a closed polygon, counter-clockwise (empty unless
  /// Layout::campus).
  const std::vector<Vec2d>& route() const { return route_; }

  /// Street spacing P = block_size + street_width.
  double street_pitch() const { return cfg_.block_size + cfg_.street_width; }
  /// Centre of the street crossing (i, j): (i P, j P).
  Vec2d crossing(int i, int j) const { return Vec2d(i * street_pitch(), j * street_pitch()); }
  /// Extent of the ray-casting grid (= the ground's extent).
  double min_x() const { return gx0_; }
  double min_y() const { return gy0_; }
  double max_x() const { return gx0_ + nx_ * cell_; }
  double max_y() const { return gy0_ + ny_ * cell_; }

  /// Distance along the unit direction to the first surface within (0, max_range).
  bool raycast(const Vec3d& o, const Vec3d& dir, double max_range, double& hit_t) const {
    Hit h;
    if (!raycast(o, dir, max_range, h)) return false;
    hit_t = h.t;
    return true;
  }

  /// As above, with the surface normal and reflectivity of the hit.
  bool raycast(const Vec3d& o, const Vec3d& d, double max_range, Hit& hit) const {
    // Clip the ray's xy projection to the grid (slab test).
    double t0 = 0.0, t1 = max_range;
    const double lo[2] = {gx0_, gy0_};
    const double hi[2] = {max_x(), max_y()};
    for (int a = 0; a < 2; ++a) {
      if (d[a] == 0.0) {
        if (o[a] < lo[a] || o[a] > hi[a]) return false;
        continue;
      }
      double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
    if (t0 > t1) return false;

    const Vec3d inv(1.0 / d.x(), 1.0 / d.y(), 1.0 / d.z());
    const double px = o.x() + t0 * d.x(), py = o.y() + t0 * d.y();
    int cx = std::clamp(static_cast<int>(std::floor((px - gx0_) / cell_)), 0, nx_ - 1);
    int cy = std::clamp(static_cast<int>(std::floor((py - gy0_) / cell_)), 0, ny_ - 1);
    const int sx = d.x() > 0.0 ? 1 : -1, sy = d.y() > 0.0 ? 1 : -1;
    constexpr double kInf = std::numeric_limits<double>::infinity();
    double tnx = d.x() != 0.0 ? (gx0_ + (cx + (sx > 0)) * cell_ - o.x()) / d.x() : kInf;
    double tny = d.y() != 0.0 ? (gy0_ + (cy + (sy > 0)) * cell_ - o.y()) / d.y() : kInf;
    const double dtx = d.x() != 0.0 ? cell_ / std::abs(d.x()) : kInf;
    const double dty = d.y() != 0.0 ? cell_ / std::abs(d.y()) : kInf;

    double best = max_range;
    Vec3d best_n = Vec3d::UnitZ();
    float best_r = 0.0f;
    bool found = false;
    double t_enter = t0;
    for (;;) {
      const double t_exit = std::min(std::min(tnx, tny), t1);
      const std::size_t c = static_cast<std::size_t>(cy) * static_cast<std::size_t>(nx_) +
                            static_cast<std::size_t>(cx);
      const double za = o.z() + t_enter * d.z(), zb = o.z() + t_exit * d.z();
      if (std::min(za, zb) <= cell_top_[c]) {
        if (ground_.intersect_cell(cx / ratio_, cy / ratio_, o, d, best, best_n)) {
          best_r = ground_.reflectivity();
          found = true;
        }
        for (std::uint32_t k = cell_start_[c]; k < cell_start_[c + 1]; ++k) {
          if (test_item(cell_items_[k], o, d, inv, best, best_n, best_r)) found = true;
        }
      }
      if (found && best <= t_exit) break;
      if (t_exit >= t1) break;
      if (d.z() >= 0.0 && zb > world_top_) break;
      if (tnx < tny) {
        cx += sx;
        t_enter = tnx;
        tnx += dtx;
        if (cx < 0 || cx >= nx_) break;
      } else {
        cy += sy;
        t_enter = tny;
        tny += dty;
        if (cy < 0 || cy >= ny_) break;
      }
    }
    if (!found) return false;
    hit.t = best;
    hit.normal = best_n;
    hit.reflectivity = best_r;
    return true;
  }

 private:
  static constexpr std::uint32_t kTypeShift = 30;
  static constexpr std::uint32_t kIndexMask = (1u << kTypeShift) - 1u;
  enum : std::uint32_t { kBox = 0, kCyl = 1, kSph = 2 };

  void validate() const {
    const auto fail = [](const std::string& what) {
      throw std::invalid_argument("sim_world.hpp: WorldConfig: " + what);
    };
    if (cfg_.grid_cell <= 0.0 || cfg_.ground_cell <= 0.0) fail("cell sizes must be > 0");
    const double ratio = cfg_.ground_cell / cfg_.grid_cell;
    if (std::abs(ratio - std::round(ratio)) > 1e-9 || ratio < 1.0)
      fail("ground_cell must be an integer multiple of grid_cell");
    if (cfg_.city && (cfg_.blocks_x < 1 || cfg_.blocks_y < 1)) fail("blocks_x/y must be >= 1");
    if (cfg_.block_size <= 0.0 || cfg_.street_width <= 0.0) fail("sizes must be > 0");
    if (cfg_.margin < 0.0) fail("margin must be >= 0");
  }

  // ---- ground ----
  void build_ground(SplitMix64& rng) {
    const double g = cfg_.ground_cell;
    double xa, xb, ya, yb;
    if (cfg_.layout != Layout::city) {
      layout_bounds(xa, xb, ya, yb);
    } else if (cfg_.city) {
      const double half_w = 0.5 * cfg_.street_width;
      xa = -half_w - cfg_.margin;
      ya = -half_w - cfg_.margin;
      xb = cfg_.blocks_x * street_pitch() + half_w + cfg_.margin;
      yb = cfg_.blocks_y * street_pitch() + half_w + cfg_.margin;
    } else {
      xa = ya = -cfg_.margin;
      xb = yb = cfg_.margin;
    }
    // The grid (= ground) must hold every user primitive: outside it rays see nothing.
    const auto extend = [&](double x0, double x1, double y0, double y1) {
      xa = std::min(xa, x0 - 1.0);
      ya = std::min(ya, y0 - 1.0);
      xb = std::max(xb, x1 + 1.0);
      yb = std::max(yb, y1 + 1.0);
    };
    for (const Box& b : cfg_.extra_boxes) extend(b.lo.x(), b.hi.x(), b.lo.y(), b.hi.y());
    for (const Cylinder& c : cfg_.extra_cylinders)
      extend(c.cx - c.radius, c.cx + c.radius, c.cy - c.radius, c.cy + c.radius);
    for (const Sphere& c : cfg_.extra_spheres)
      extend(c.center.x() - c.radius, c.center.x() + c.radius, c.center.y() - c.radius,
             c.center.y() + c.radius);
    xa = std::floor(xa / g) * g;
    ya = std::floor(ya / g) * g;
    const int ngx = std::max(1, static_cast<int>(std::ceil((xb - xa) / g)));
    const int ngy = std::max(1, static_cast<int>(std::ceil((yb - ya) / g)));
    // Smooth function: a product of sines plus one oblique wave, random phases and direction.
    const double two_pi = 6.283185307179586;
    const double p1 = rng.uniform(0.0, two_pi), p2 = rng.uniform(0.0, two_pi),
                 p3 = rng.uniform(0.0, two_pi), beta = rng.uniform(0.0, two_pi);
    const double lam = cfg_.ground_wavelength, amp = cfg_.ground_amplitude;
    const auto land = [&](double x, double y) {
      double z = 0.0;
      if (amp != 0.0) {
        z = amp *
            (0.6 * std::sin(two_pi * x / lam + p1) * std::sin(two_pi * y / (1.3 * lam) + p2) +
             0.4 * std::sin(two_pi * (x * std::cos(beta) + y * std::sin(beta)) / (0.7 * lam) + p3));
      }
      return z;
    };
    if (cfg_.layout == Layout::highway) set_road_levels(land);
    std::vector<double> h(static_cast<std::size_t>(ngx + 1) * static_cast<std::size_t>(ngy + 1));
    for (int j = 0; j <= ngy; ++j) {
      for (int i = 0; i <= ngx; ++i) {
        const double x = xa + i * g, y = ya + j * g;
        double z = land(x, y);
        if (cfg_.layout == Layout::highway) z = road_profile(x, y, z);
        h[static_cast<std::size_t>(j) * static_cast<std::size_t>(ngx + 1) +
          static_cast<std::size_t>(i)] = z;
      }
    }
    ground_ = Ground(xa, ya, g, ngx, ngy, std::move(h), 0.15f);
  }

  // ---- primitives placed on the ground ----
  /// A box standing on the ground: its base reaches below the lowest ground under it.
  void add_standing_box(double xa, double xb, double ya, double yb, double height, float refl) {
    if (xa > xb) std::swap(xa, xb);
    if (ya > yb) std::swap(ya, yb);
    const double base = ground_.min_over(xa, xb, ya, yb) - 0.3;
    const double top = ground_.height(0.5 * (xa + xb), 0.5 * (ya + yb)) + height;
    boxes_.push_back(Box{Vec3d(xa, ya, base), Vec3d(xb, yb, top), refl});
  }
  void add_pole(double x, double y, double radius, double height, float refl) {
    const double g = ground_.height(x, y);
    cylinders_.push_back(Cylinder{x, y, radius, g - 0.3, g + height, refl});
  }
  /// Reflectivity in [a, b). Every random draw of world building is its own statement (or a
  /// declarator, or a braced-init element): argument evaluation order is unspecified, and GCC
  /// and Clang differ.
  static float material(SplitMix64& rng, double a, double b) {
    return static_cast<float>(rng.uniform(a, b));
  }
  /// A tree: trunk plus a crown of 8-16 overlapping spheres (non-planar clutter).
  void add_tree(double x, double y, SplitMix64& rng) {
    const double g = ground_.height(x, y);
    const double crown_z = g + rng.uniform(3.5, 6.0);
    const double spread = rng.uniform(1.2, 2.2);
    const double trunk_r = rng.uniform(0.12, 0.25);
    const float trunk_refl = material(rng, 0.15, 0.3);
    cylinders_.push_back(Cylinder{x, y, trunk_r, g - 0.3, crown_z, trunk_refl});
    const int n = rng.integer(8, 16);
    for (int k = 0; k < n; ++k) {
      const double dx = rng.uniform(-spread, spread);
      const double dy = rng.uniform(-spread, spread);
      const double dz = rng.uniform(-0.6 * spread, 0.8 * spread);
      const double r = rng.uniform(0.45, 1.1);
      spheres_.push_back(Sphere{Vec3d(x + dx, y + dy, crown_z + dz), r, material(rng, 0.08, 0.25)});
    }
  }
  /// A bush: 3-6 small random boxes.
  void add_bush(double x, double y, SplitMix64& rng) {
    const int n = rng.integer(3, 6);
    for (int k = 0; k < n; ++k) {
      const double cx = x + rng.uniform(-0.8, 0.8), cy = y + rng.uniform(-0.8, 0.8);
      const double sx = rng.uniform(0.2, 0.6), sy = rng.uniform(0.2, 0.6);
      const double h = rng.uniform(0.4, 1.3);
      add_standing_box(cx - sx, cx + sx, cy - sy, cy + sy, h, material(rng, 0.1, 0.25));
    }
  }

  /// An independent random stream per item (block, kerb, clutter object): a rounding
  /// difference (e.g. FMA contraction by another compiler) that changes how many numbers one
  /// item draws cannot reshuffle the rest of the world, and block (i, j) stays the same when the
  /// city grows.
  SplitMix64 stream(std::uint64_t kind, int a, int b) const {
    return SplitMix64(
        counter_hash(seed_, kind, static_cast<std::uint64_t>(a), static_cast<std::uint64_t>(b)));
  }

  void build_city() {
    const double P = street_pitch(), W = cfg_.street_width, L = cfg_.block_size;
    for (int j = 0; j < cfg_.blocks_y; ++j) {
      for (int i = 0; i < cfg_.blocks_x; ++i) {
        const double bx0 = i * P + 0.5 * W, by0 = j * P + 0.5 * W;
        SplitMix64 rng = stream(1, i, j);
        if (rng.chance(cfg_.park_fraction)) {
          build_park(bx0, by0, L, rng);
        } else {
          build_buildings(bx0, by0, L, rng);
        }
      }
    }
    // Street furniture along every block frontage: x-streets (along y = j P) and y-streets.
    for (int dir = 0; dir < 2; ++dir) {
      const int n_streets = dir == 0 ? cfg_.blocks_y + 1 : cfg_.blocks_x + 1;
      const int n_segments = dir == 0 ? cfg_.blocks_x : cfg_.blocks_y;
      for (int s = 0; s < n_streets; ++s) {
        for (int k = 0; k < n_segments; ++k) {
          for (int side = -1; side <= 1; side += 2) {
            SplitMix64 rng = stream(2 + static_cast<std::uint64_t>(dir), s, 2 * k + (side > 0));
            build_kerb(dir, s * P, k * P + 0.5 * W, (k + 1) * P - 0.5 * W, side, rng);
          }
        }
      }
    }
  }

  /// Buildings along the four sides of a block: varied width, depth, set-back and height, with
  /// occasional gaps and alleys.
  void build_buildings(double bx0, double by0, double L, SplitMix64& rng) {
    const Vec2d origin[4] = {{bx0, by0}, {bx0 + L, by0}, {bx0 + L, by0 + L}, {bx0, by0 + L}};
    const Vec2d along[4] = {{1, 0}, {0, 1}, {-1, 0}, {0, -1}};
    const Vec2d inward[4] = {{0, 1}, {-1, 0}, {0, -1}, {1, 0}};
    for (int s = 0; s < 4; ++s) {
      double u = rng.uniform(0.0, 3.0);
      while (u < L - 4.0) {
        const double w = std::min(rng.uniform(8.0, 22.0), L - u);
        const double depth = std::min(rng.uniform(10.0, 22.0), 0.5 * L - 1.0);
        const double setback = rng.uniform(0.5, 3.0);
        const double height = rng.chance(0.1) ? rng.uniform(30.0, 45.0) : rng.uniform(6.0, 26.0);
        const Vec2d a = origin[s] + along[s] * u + inward[s] * setback;
        const Vec2d b = origin[s] + along[s] * (u + w) + inward[s] * (setback + depth);
        add_standing_box(a.x(), b.x(), a.y(), b.y(), height, material(rng, 0.2, 0.6));
        u += w;
        const double r = rng.uniform();
        if (r < 0.1) {
          u += rng.uniform(6.0, 10.0);  // alley
        } else if (r < 0.45) {
          u += rng.uniform(1.5, 5.0);
        }
      }
    }
  }

  /// A park: perimeter walls and hedges with gaps, trees, maybe a pavilion.
  void build_park(double bx0, double by0, double L, SplitMix64& rng) {
    const Vec2d origin[4] = {{bx0, by0}, {bx0 + L, by0}, {bx0 + L, by0 + L}, {bx0, by0 + L}};
    const Vec2d along[4] = {{1, 0}, {0, 1}, {-1, 0}, {0, -1}};
    const Vec2d inward[4] = {{0, 1}, {-1, 0}, {0, -1}, {1, 0}};
    for (int s = 0; s < 4; ++s) {
      double u = rng.uniform(0.0, 4.0);
      while (u < L - 3.0) {
        const double len = std::min(rng.uniform(5.0, 15.0), L - u);
        if (rng.chance(0.6)) {
          const Vec2d a = origin[s] + along[s] * u + inward[s] * 1.0;
          const Vec2d b = origin[s] + along[s] * (u + len) + inward[s] * 1.35;
          const double h = rng.uniform(0.8, 1.8);
          add_standing_box(a.x(), b.x(), a.y(), b.y(), h, material(rng, 0.3, 0.6));
        } else {
          for (double v = u; v < u + len; v += rng.uniform(1.5, 3.0)) {
            const Vec2d c = origin[s] + along[s] * v + inward[s] * 1.5;
            add_bush(c.x(), c.y(), rng);
          }
        }
        u += len + rng.uniform(2.0, 6.0);
      }
    }
    const int trees = rng.integer(6, 14);
    for (int k = 0; k < trees; ++k) {
      const double x = bx0 + rng.uniform(5.0, L - 5.0);
      const double y = by0 + rng.uniform(5.0, L - 5.0);
      add_tree(x, y, rng);
    }
    if (rng.chance(0.5)) {
      const double cx = bx0 + rng.uniform(15.0, L - 15.0), cy = by0 + rng.uniform(15.0, L - 15.0);
      add_standing_box(cx - 3.0, cx + 3.0, cy - 2.0, cy + 2.0, rng.uniform(2.5, 4.0), 0.4f);
    }
  }

  /// Poles, parked cars and trees on one kerb of a street segment. dir 0: street along x at
  /// y = c; dir 1: along y at x = c. The segment spans [s0, s1] along the street.
  void build_kerb(int dir, double c, double s0, double s1, int side, SplitMix64& rng) {
    const double W = cfg_.street_width;
    const auto xy = [&](double along, double lateral) {
      return dir == 0 ? Vec2d(along, c + side * lateral) : Vec2d(c + side * lateral, along);
    };
    // Poles (street lamps, signs).
    for (double s = s0 + 2.0 + rng.uniform(0.0, 0.5 * cfg_.pole_spacing); s < s1 - 2.0;
         s += cfg_.pole_spacing * rng.uniform(0.7, 1.3)) {
      const Vec2d p = xy(s, 0.5 * W - 0.6);
      const double radius = rng.uniform(0.08, 0.2);
      add_pole(p.x(), p.y(), radius, rng.uniform(4.5, 9.0), 0.5f);
    }
    // Parked cars (and some vans) in the parking lane.
    for (double s = s0 + 3.0; s + 5.6 < s1 - 3.0;) {
      if (rng.chance(cfg_.car_density)) {
        const bool van = rng.chance(0.12);
        const double len = van ? rng.uniform(5.0, 5.6) : rng.uniform(4.0, 4.9);
        const double wid = van ? 2.0 : rng.uniform(1.7, 1.9);
        const double hgt = van ? rng.uniform(2.1, 2.5) : rng.uniform(1.35, 1.6);
        const Vec2d a = xy(s, 0.5 * W - 2.0 - 0.5 * wid);
        const Vec2d b = xy(s + len, 0.5 * W - 2.0 + 0.5 * wid);
        add_standing_box(a.x(), b.x(), a.y(), b.y(), hgt, material(rng, 0.3, 0.9));
        s += len + rng.uniform(0.8, 2.5);
      } else {
        s += rng.uniform(3.0, 7.0);
      }
    }
    // Trees on the pavement.
    for (double s = s0 + rng.uniform(3.0, 10.0); s < s1 - 3.0; s += rng.uniform(12.0, 24.0)) {
      if (!rng.chance(cfg_.tree_probability)) continue;
      const Vec2d p = xy(s, 0.5 * W + 1.2);
      add_tree(p.x(), p.y(), rng);
    }
  }

  /// Scattered objects on the open land around the city (or everywhere without a city).
  void build_clutter() {
    const double xa = ground_.x0(), ya = ground_.y0();
    const double xb = xa + ground_.nx() * ground_.cell(), yb = ya + ground_.ny() * ground_.cell();
    const double half_w = 0.5 * cfg_.street_width;
    const double cxa = -half_w - 3.0, cya = -half_w - 3.0;
    const double cxb = cfg_.blocks_x * street_pitch() + half_w + 3.0;
    const double cyb = cfg_.blocks_y * street_pitch() + half_w + 3.0;
    const double area = (xb - xa) * (yb - ya);
    const int n = static_cast<int>(area / 10000.0 * cfg_.clutter_density);
    for (int k = 0; k < n; ++k) {
      SplitMix64 rng = stream(4, k, 0);
      // Inset by the largest object (a 20 m wall) so everything stays on the grid.
      const double x = rng.uniform(xa + 22.0, xb - 22.0), y = rng.uniform(ya + 22.0, yb - 22.0);
      const double kind = rng.uniform();
      // Keep out of the city: reach = how far the object may extend from (x, y).
      const double reach = kind < 0.45 ? 3.5 : kind < 0.7 ? 1.5 : kind < 0.85 ? 5.0 : 20.5;
      if (cfg_.city && x > cxa - reach && x < cxb + reach && y > cya - reach && y < cyb + reach)
        continue;
      if (kind < 0.45) {
        add_tree(x, y, rng);
      } else if (kind < 0.7) {
        add_bush(x, y, rng);
      } else if (kind < 0.85) {
        const double sx = rng.uniform(1.5, 5.0), sy = rng.uniform(1.5, 5.0);
        const double h = rng.uniform(2.0, 5.0);
        add_standing_box(x - sx, x + sx, y - sy, y + sy, h, material(rng, 0.2, 0.6));
      } else {
        const double len = rng.uniform(6.0, 20.0);
        if (rng.chance(0.5)) {
          add_standing_box(x, x + len, y, y + 0.3, rng.uniform(1.0, 2.5), 0.4f);
        } else {
          add_standing_box(x, x + 0.3, y, y + len, rng.uniform(1.0, 2.5), 0.4f);
        }
      }
    }
  }

  // ---- grid ----
  void build_grid() {
    cell_ = cfg_.grid_cell;
    ratio_ = static_cast<int>(std::lround(cfg_.ground_cell / cfg_.grid_cell));
    gx0_ = ground_.x0();
    gy0_ = ground_.y0();
    nx_ = ground_.nx() * ratio_;
    ny_ = ground_.ny() * ratio_;
    const std::size_t ncell = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_);
    if (boxes_.size() > kIndexMask || cylinders_.size() > kIndexMask ||
        spheres_.size() > kIndexMask)
      throw std::length_error("sim_world.hpp: too many primitives for the grid's index");
    cell_top_.assign(ncell, -std::numeric_limits<double>::infinity());
    world_top_ = -std::numeric_limits<double>::infinity();
    for (int cy = 0; cy < ny_; ++cy)
      for (int cx = 0; cx < nx_; ++cx) {
        const double g = ground_.cell_max(cx / ratio_, cy / ratio_);
        cell_top_[static_cast<std::size_t>(cy) * static_cast<std::size_t>(nx_) +
                  static_cast<std::size_t>(cx)] = g;
        world_top_ = std::max(world_top_, g);
      }
    // Two passes (count, fill) into a compressed row layout, items in primitive order.
    std::vector<std::uint32_t> count(ncell + 1, 0), fill;
    const auto for_each = [&](auto&& visit) {
      for (std::size_t k = 0; k < boxes_.size(); ++k) {
        const Box& b = boxes_[k];
        visit(b.lo.x(), b.hi.x(), b.lo.y(), b.hi.y(), b.hi.z(),
              (kBox << kTypeShift) | static_cast<std::uint32_t>(k));
      }
      for (std::size_t k = 0; k < cylinders_.size(); ++k) {
        const Cylinder& c = cylinders_[k];
        visit(c.cx - c.radius, c.cx + c.radius, c.cy - c.radius, c.cy + c.radius, c.z1,
              (kCyl << kTypeShift) | static_cast<std::uint32_t>(k));
      }
      for (std::size_t k = 0; k < spheres_.size(); ++k) {
        const Sphere& s = spheres_[k];
        visit(s.center.x() - s.radius, s.center.x() + s.radius, s.center.y() - s.radius,
              s.center.y() + s.radius, s.center.z() + s.radius,
              (kSph << kTypeShift) | static_cast<std::uint32_t>(k));
      }
    };
    const auto cell_range = [&](double a, double b, double origin, int n, int& i0, int& i1) {
      i0 = std::clamp(static_cast<int>(std::floor((a - origin) / cell_)), 0, n - 1);
      i1 = std::clamp(static_cast<int>(std::floor((b - origin) / cell_)), 0, n - 1);
    };
    for (int pass = 0; pass < 2; ++pass) {
      for_each([&](double xa, double xb, double ya, double yb, double top, std::uint32_t id) {
        if (xb < gx0_ || xa > max_x() || yb < gy0_ || ya > max_y()) return;
        int i0, i1, j0, j1;
        cell_range(xa, xb, gx0_, nx_, i0, i1);
        cell_range(ya, yb, gy0_, ny_, j0, j1);
        world_top_ = std::max(world_top_, top);
        for (int j = j0; j <= j1; ++j)
          for (int i = i0; i <= i1; ++i) {
            const std::size_t c = static_cast<std::size_t>(j) * static_cast<std::size_t>(nx_) +
                                  static_cast<std::size_t>(i);
            if (pass == 0) {
              ++count[c + 1];
              cell_top_[c] = std::max(cell_top_[c], top);
            } else {
              cell_items_[fill[c]++] = id;
            }
          }
      });
      if (pass == 0) {
        for (std::size_t c = 0; c < ncell; ++c) count[c + 1] += count[c];
        cell_start_ = count;
        fill.assign(count.begin(), count.end() - 1);
        cell_items_.assign(count[ncell], 0u);
      }
    }
  }

  bool test_item(std::uint32_t id, const Vec3d& o, const Vec3d& d, const Vec3d& inv, double& best,
                 Vec3d& n, float& refl) const {
    const std::uint32_t k = id & kIndexMask;
    switch (id >> kTypeShift) {
      case kBox:
        return intersect(boxes_[k], o, d, inv, best, n, refl);
      case kCyl:
        return intersect(cylinders_[k], o, d, best, n, refl);
      default:
        return intersect(spheres_[k], o, d, best, n, refl);
    }
  }

  // ---- highway and campus layouts (sim_world_highway.hpp, sim_world_campus.hpp) ----
  void layout_bounds(double& xa, double& xb, double& ya, double& yb) const;
  void build_road();
  double road_profile(double x, double y, double land) const;
  void build_highway();
  template <class Land>
  void set_road_levels(const Land& land);
  void add_band(const PathSegment& g, double sa, double sb, const Band& band);
  static Vec2d on_segment(const PathSegment& g, double s, double d);
  void add_rails(std::size_t k);
  void add_straight_features(std::size_t k, SplitMix64& rng);
  void add_gantry(const PathSegment& g, double s, SplitMix64& rng);
  void add_overpass(const PathSegment& g, double s);
  void add_sign(const PathSegment& g, double s, int side);
  void add_lamps(std::size_t k, SplitMix64& rng);
  void add_highway_scenery(SplitMix64& rng, int chunk);
  /// m beyond the route that the campus fills (buildings up to 45 m away, and their depth).
  static constexpr double kCampusReach = 70.0;

 public:
  /// m, the longest tangent a walk's rounded corner of the campus route may have.
  static constexpr double kCornerTangent = 3.5;

 private:
  void build_route();
  bool try_route(SplitMix64& rng, int turns);
  double route_clearance(double xa, double xb, double ya, double yb) const;
  void build_campus();
  void add_campus_buildings();
  void add_walkway(std::size_t e, SplitMix64& rng);
  void add_route_side(std::size_t e, SplitMix64& rng);
  void add_bench(const Vec2d& c, const Vec2d& along, SplitMix64& rng);
  bool place_if_clear(double xa, double xb, double ya, double yb, double clearance);

  WorldConfig cfg_;
  std::uint64_t seed_ = 0;
  HighwayLayout highway_;
  std::vector<Vec2d> route_;
  std::vector<Box> footprints_;  ///< campus: what is placed so far (no overlaps)
  Ground ground_;
  std::vector<Box> boxes_;
  std::vector<Cylinder> cylinders_;
  std::vector<Sphere> spheres_;
  // Grid.
  double gx0_ = 0, gy0_ = 0, cell_ = 4.0;
  int nx_ = 0, ny_ = 0, ratio_ = 1;
  std::vector<std::uint32_t> cell_start_;
  std::vector<std::uint32_t> cell_items_;
  std::vector<double> cell_top_;
  double world_top_ = 0.0;
};

}  // namespace fastlo::sim

#include "sim_world_campus.hpp"
#include "sim_world_highway.hpp"
