# fastlo_kitti configuration: KITTI odometry (Velodyne HDL-64E, 10 Hz, ~120k points a scan).
# Every key is optional: a key left out keeps the value shown here (the built-in KITTI defaults,
# fastlo::app::kitti_defaults()). Unknown keys, wrong types and out-of-range values are errors
# that name the key. Paths are never read from here, only from the command line.
# Format of each comment: meaning [unit] (allowed values). Default: the value written.

# Correspondence policy (map): surfel = 2-level hashed voxel map with precomputed planes, O(1)
# lookup; kdtree = k-NN plane fit in chunked KD-trees. (surfel | kdtree). --correspondence wins.
correspondence: surfel

kernel:
  # Robust kernel of the IRLS weights. (pko | huber | cauchy | geman-mcclure | tukey | welsch | l2)
  # --kernel wins. Only the parameters of the chosen kernel are used.
  type: huber
  huber:
    delta: 0.1          # Huber threshold: weight 1 below, delta/|r| above [m] (> 0)
  cauchy:
    c: 0.1              # Cauchy scale: weight 1/2 at |r| = c [m] (> 0)
  geman_mcclure:
    c: 0.1              # Geman-McClure scale: weight 1/4 at |r| = c [m] (> 0)
  tukey:
    c: 0.2              # Tukey cut-off: weight 0 beyond c [m] (> 0)
  welsch:
    c: 0.1              # Welsch scale: weight exp(-1/2) at |r| = c [m] (> 0)
  pko:                  # PKO adaptive Huber (Choi et al., RA-L 2025; docs/kernels.md)
    alpha_min: 0.1      # smallest candidate threshold, in units of s = std(r)/6 [-] (> 0)
    alpha_max: 10       # largest candidate threshold [-] (> alpha_min)
    num_alpha: 100      # number of candidate thresholds [-] (integer >= 2)
    truncation: 10      # the densities are compared on [0, truncation] [-] (> 0)
    max_samples: 8192   # residuals binned per fit; more are subsampled by a fixed stride [-] (>= 1)
    histogram_bins: 128 # bins of the residual histogram (uniform in sqrt) [-] (integer >= 8)
    histogram_cap: 64   # histogram range, in units of s [-] (> 0)
    em_cold_iterations: 200   # EM iteration cap for a cold mixture fit [-] (>= 1)
    em_warm_iterations: 5     # EM iterations per frame when warm-started [-] (>= 1)
    em_tolerance: 0.001       # EM stops when no parameter moves more than this [s units] (> 0)
    warm_start: true          # carry the mixture and alpha across frames (true | false)
    search_radius: 6          # warm alpha search window, +- candidates [-] (>= 1)
    refit_spread_change: 0.25 # refit within a registration when std(r) changes by this fraction;
                              # <= 0 refits every iteration [-] (finite)
    min_residuals: 16         # fewer residuals: keep the previous alpha [-] (>= 1)
    initial_threshold: 0.1    # Huber threshold before the first fit [m] (> 0)

reader:
  # KITTI's HDL-64E intrinsic bias: rotate every point by this angle about the horizontal axis
  # perpendicular to its direction (raises its elevation), as KISS-ICP and CT-ICP do [deg]
  # (-10 .. 10; 0 = points as stored). Used for .bin files only.
  vertical_correction_deg: 0.205
  max_points: 20000000  # a scan file with more points than this is rejected [points] (>= 1)

pipeline:
  min_range: 2.5        # points closer than this are dropped (the car itself) [m] (>= 0)
  max_range: 100        # points farther than this are dropped [m] (> min_range)
  voxel_size: 0.5       # frame voxel: one point per voxel goes to the map [m] (> 0)
  source_voxel_size: 1.5  # coarser voxel of the points that are registered [m] (> 0)
  spread_sources: off   # a planar source voxel registers as its points' mean with their spread:
                        # auto = on for the surfel map (auto | on | off)
  max_points_per_voxel: 20  # raw points per frame voxel whose statistics reach the map [-] (>= 1)
  # Motion compensation with the constant-velocity model. KITTI odometry scans are already
  # motion-compensated, so off. (true | false)
  deskew: false
  deskew_iterations: 3  # refinement: deskew again, halfway towards the frame's own registered
                        # motion, and register again, while that moves a point 10 m away by
                        # more than deskew_tolerance at an end of the sweep; 0 = the
                        # constant-velocity deskew only [-] (0-100)
  deskew_tolerance: 0.005  # ... [m] (> 0)
  deskew_refine_iterations: 3  # Gauss-Newton iterations of each refinement's registration [-] (>= 1)
  time_source: auto     # per-point time for deskew: auto = the point's time field if the format
                        # has one, else azimuth if spinning (auto | point | azimuth | none)
  spinning: true        # the sensor spins (azimuth gives time when points carry none) (true | false)
  frame_period: 0.1     # scan period when there are no stamps (times.txt) [s] (> 0)
  reserve_map_voxels: 131072  # map tables sized for this many voxels up front (no rehash mid-frame) [-] (>= 0)
  reserve_scan_points: 131072  # frame buffers allocated up front for scans this large (no page faults in the first frames) [points] (>= 0)
  keyframe_distance: 0.5   # map update after this much motion since the last keyframe [m] (>= 0)
  keyframe_angle_deg: 5    # ... or this much rotation [deg] (>= 0)
  min_points: 100       # fewer points after preprocessing: the frame is not registered [-] (>= 1)
  max_prediction_deviation: 5        # registrations farther than this from the prediction are
                                     # rejected [m] (> 0)
  max_prediction_deviation_rot: 0.5  # ... or rotated more than this from it [rad] (> 0)
  registration:         # point-to-plane Gauss-Newton ICP
    max_iterations: 15  # Gauss-Newton iterations per frame [-] (1 .. 10000)
    reweight_iterations: 10  # adaptive kernels (pko): IRLS re-weightings of each linearisation before
                             # its step; 0 = one per step, as fixed kernels have [-] (0 .. 10000)
    translation_tolerance: 0.00001  # converged when the update moves less than this [m] (>= 0)
    rotation_tolerance: 0.00001     # ... and rotates less than this [rad] (>= 0)
    max_correspondence_distance: 1  # residual gate of the first iteration [m] (> 0)
    min_correspondence_distance: 0.1  # lower clamp of the adaptive gate [m] (> 0, <= max)
    gate_sigmas: 3      # later gates: this many robust sigmas of the residuals; 0 = fixed [-] (>= 0)
    min_matches: 30     # fewer matches: registration fails, pose = prediction [-] (>= 1)
    lm_lambda: 0        # Levenberg-Marquardt damping; 0 = Gauss-Newton [-] (>= 0)
    degeneracy_threshold: 0.002  # scaled eigenvalue per unit weight below this is degenerate [-] (>= 0)
    weight_by_quality: true      # multiply kernel weights by the plane's planarity (true | false)
    chunk_size: 512     # points per reduction chunk (fixes the summation order) [-] (>= 1)

surfel_map:             # used with correspondence: surfel
  voxel_size: 0.5       # level-0 voxel edge [m] (> 0)
  cell_factor: 3        # level-1 cell = cell_factor^3 level-0 voxels [-] (1 .. 64)
  max_points_per_voxel: 20  # points counted per level-0 voxel [-] (>= 1)
  min_points: 6         # a surfel needs this many points [-] (>= 1)
  min_voxels: 3         # ... in at least this many level-0 voxels [-] (>= 1)
  min_planarity: 0.1    # (l1 - l0) / l2 of the cell's eigenvalues must reach this [-] (0 .. 1)
  max_thickness: 0.08   # sqrt(l0): plane thickness limit [m] (> 0)
  max_flatness: 0.1     # sqrt(l0 / l1): rejects cells straddling an edge [-] (> 0)
  max_range: 100        # cells farther than this from the sensor are pruned [m] (> 0)
  neighbor_margin: 0.3  # probe the neighbouring cell within this of a cell face; its plane must
                        # pass within this of the point [m] (>= 0)
  nonplanar_weight: 0.25  # a point whose own cell has no planar surfel probes the nearer
                        # neighbour on every axis, however far from the face; planes found beyond
                        # neighbor_margin count with quality x this; 0 = off [-] (0 .. 1)
  accept_residual: 0.05 # own-cell residual below this is accepted without probing [m] (>= 0)
  neighborhood_fallback: true  # cells too sparse for a plane use their 3x3x3 neighbourhood's
                               # plane (true | false)
  tile_size: 32         # pruning tile edge [m] (> 0)
  weak_weight: 0        # cells failing the planarity test still answer, as weak planes of quality
                        # planarity * min(1, max_thickness^2 / l0) * weak_weight; 0 = off [-] (>= 0)
  weak_min_planarity: 0.1  # ... when (l1 - l0) / l2 reaches this (lines, blobs never) [-] (0 .. 1)

kdtree_map:             # used with correspondence: kdtree
  voxel_size: 0.5       # map points are voxel-downsampled at this edge [m] (> 0)
  max_range: 100        # points farther than this from the sensor are pruned [m] (> 0)
  k: 5                  # neighbours per plane fit [-] (3 .. 32)
  max_neighbor_distance: 1  # neighbours (and the query's nearest point) within this [m] (> 0)
  max_plane_thickness: 0.1  # sqrt(l0) limit of the neighbours' plane [m] (> 0)
  max_flatness: 0.15    # sqrt(l0 / l1) limit [-] (> 0)
  min_planarity: 0      # (l1 - l0) / l2 must reach this [-] (0 .. 1)
  chunk_size: 8         # edge of the cubes that own one KD-tree each [m] (> 0, >= max_neighbor_distance)
  leaf_size: 16         # nanoflann leaf size [-] (>= 1)
  rebuild_pending: 32   # rebuild a chunk's tree once this many points wait unindexed [-] (>= 0)
  cache_planes: true    # fit one plane per map point at insert time (true | false)
  weak_weight: 0        # neighbourhoods failing the tests above are weak planes of quality
                        # planarity * min(1, max_plane_thickness^2 / l0) * weak_weight;
                        # 0 = off [-] (>= 0)
  weak_min_planarity: 0.1  # ... when (l1 - l0) / l2 reaches this [-] (0 .. 1)

loop_closure:           # fastlo::Slam (docs/loop_closure.md); used only when method is not off
  # Place recognition for loop closure: off = odometry only; scancontext = Scan Context (Kim &
  # Kim, IROS 2018); iris = LiDAR Iris (Wang et al., IROS 2020). With a method, the optimised
  # trajectory is written next to each pose file as <stem>_optimized<ext>.
  # (off | scancontext | iris) --loop-closure wins.
  method: off
  min_keyframe_gap: 50  # loop candidates are at least this many keyframes older [-] (>= 1)
  num_candidates: 10    # nearest retrieval keys compared with the full descriptor [-] (>= 1)
  max_verifications: 3  # candidates verified by ICP per keyframe, best first [-] (>= 1)
  min_keyframes_between_loops: 10  # keyframes not searched after an accepted loop [-] (>= 0)
  keyframe_voxel_size: 0.5  # stored keyframe points are downsampled to this (memory) [m] (> 0)
  # Pose-graph odometry edges: standard deviation per sqrt(metre) of keyframe spacing; smaller
  # trusts the odometry more and lets a loop bend the trajectory less.
  odometry_sigma_translation: 0.03  # [m] (> 0)
  odometry_sigma_rotation_deg: 0.2  # [deg] (> 0)
  scancontext:          # used with method: scancontext
    accept_distance: 0.35  # verify candidates at or below this descriptor distance [-] (0 .. 1)
    max_range: 80       # outer radius of the 20 rings [m] (> 1, the descriptor's min range)
    sensor_height: 2    # added to every point's z so that cell heights are positive [m] (finite)
  iris:                 # used with method: iris
    accept_distance: 0.3   # verify candidates at or below this Hamming distance [-] (0 .. 1)
    max_range: 80       # range of the 80 image rows [m] (> 1, the descriptor's min range)
    min_z: -1.5         # lower edge of the 8 one-metre height bands, sensor frame [m] (finite)
  verification:         # ICP of the keyframe against a map around the candidate
    neighbor_keyframes: 5  # that map: the candidate and this many keyframes each side [-] (>= 0)
    min_inlier_ratio: 0.5  # accept: at least this share of points matched at the end [-] (0 .. 1)
    max_rms: 0.1        # accept: RMS point-to-plane residual of those at most this [m] (> 0)
    max_translation: 10 # accept: revisit offset (the ICP translation) at most this [m] (> 0)
