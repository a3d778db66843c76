# helimap-position-fix (docs/position-fix.md): every option with its default.
reference: shared  # the map registered against: the shared map as it stood when the nav was last GOOD, or a map file (shared | file)
prior_map: ""  # reference: file: a vehicle map or shared map (.hmap)
rate_hz: 4  # fixes per second while the nav is DEGRADED in [0.01, 100]
always: false  # fix while GOOD too (published, not fused: a check of the map and of the nav)
refresh_s: 10  # reference shared, always: take the replica again this often while GOOD in [0.1, 3600]
max_extrapolation_ms: 50  # never extrapolate a pose further in [0, 10000]
pending_limit_s: 0.5  # drop a batch that waited this long for its poses in [0.01, 600]
fixer:
  window_s: 1  # register the end points of this last time (two passes of the sweep) in [0.01, 60]
  field_margin_m: 12  # the distance field reaches this far beyond the window's need in [0, 1000]
  field:
    cell_m: 0.25  # distance field grid spacing in [0.01, 10]
    truncation_m: 2  # distances beyond this read as this in [0.01, 100]
    occupied_above: 0  # a reference leaf is occupied above this value in [-1e+09, 1e+09]
    max_cells: 8388608  # refuse a field needing more grid points in [8, 1e+09]
  registration:
    max_offset_m: 3  # horizontal search radius around the prediction in [0, 100]
    max_offset_down_m: 1  # vertical search radius in [0, 100]
    coarse_step_m: 0.5  # coarse search step in [0.05, 10]
    inlier_m: 0.5  # an end point this close to the map's surface fits in [0.01, 10]
    min_inlier_ratio: 0.6  # fewer fitting end points: too_few_inliers in [0, 1]
    min_points: 40  # fewer end points: too_few_points in [4, 1e+07]
    max_points: 1500  # more are subsampled evenly in [4, 1e+07]
    max_iterations: 15  # Gauss-Newton iterations in [1, 1000]
    prior_sigma_m: 3  # the weak prior on the offset (a direction not seen keeps it) in [0.01, 1000]
    point_sigma_m: 0.15  # an end point's distance from its cell's plane, one sigma in [0.001, 10]
    independent_cell_m: 1  # end points in one cell this big count as one in [0.01, 100]
    min_facing_cells: 3  # a horizontal direction is known when this many cells face it in [0, 1e+06]
    max_sigma_m: 0.5  # degenerate when a horizontal sigma exceeds this in [0.001, 100]
    ambiguity_ratio: 1.05  # ambiguous when a far local minimum costs less than this times the best in [1, 100]
