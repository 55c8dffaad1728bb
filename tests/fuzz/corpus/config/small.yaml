correspondence: kdtree
kernel:
  type: huber
  huber: {delta: 0.2}
pipeline:
  min_range: 1
  max_range: 50
  deskew: true
  time_source: azimuth
  registration:
    max_iterations: 5
