# placement_node: serves EvaluatePlacement (evaluate_placement) and the OptimizePlacement action
# (optimize_placement), and publishes each result's anchors, pairs and heatmap for RViz.
/**/placement_node:
  ros__parameters:
    environments_directory: package://uwb_placement/config/environments
    sigma_m: 0.1                 # LOS TDOA noise std (m) when a request leaves sigma at 0
    pair_kind: disjoint          # optimizer pair set when a request leaves pairs empty
    heatmap_resolution_m: 0.1    # when a request leaves heatmap_resolution at 0
    max_heatmap_cells: 250000    # larger heatmap requests are refused with the reason
    restarts: 8                  # random starts searched per anchor count (besides two informed ones)
    budget_s: 120.0              # wall-clock time of a goal that leaves budget_s at 0 (s)
    workers: 0                   # processes a goal searches on; 0: one per core
    max_memory_mb: 0             # goals estimated to need more are aborted; 0: 80% of the memory available
    max_duration_s: 600.0        # goals whose least estimated run time here is longer are aborted
    marker_scale_m: 0.25         # anchor sphere diameter in RViz
