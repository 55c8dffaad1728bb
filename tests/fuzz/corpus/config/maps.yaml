reader:
  vertical_correction_deg: 0.205
  max_points: 1000
surfel_map:
  voxel_size: 0.25
  cell_factor: 2
  neighborhood_fallback: false
kdtree_map:
  k: 7
  chunk_size: 4
  cache_planes: false
kernel:
  pko: {alpha_min: 0.5, alpha_max: 4, num_alpha: 10, warm_start: false}
