# Keys of configs/simulate.yaml (every `gcdata simulate` flag sets one of them).
# The defaults, written from gcdata.simulate.job.SimulateConfig (each is set there, once); every key is validated on load.
workers: 1                     # parallel worker processes (1: in this process; 0: one per CPU core, at most one per asset; ray: tasks in flight, 0 = as many as the cluster's CPUs allow)
worker_max_jobs: 20            # jobs a worker process does before it is replaced (0: never)
kernel_cache: null             # folder whose .drjit holds Dr.Jit's compiled kernels, shared by the workers (default: $GCDATA_KERNEL_CACHE, else your home)
engine: local                  # where the per-asset work runs: local (processes on this machine) or ray (a Ray cluster: pip install 'garmentcrafter-toolkit[ray]')
address: null                  # ray: the cluster to join (e.g. auto, or HEAD:6379); default: a Ray instance started on this machine for the run
retries: 2                     # ray: times a task whose worker died (crash, out of memory) runs again elsewhere
devices: null                  # local: GPUs to pin workers to, comma-separated (e.g. 0,1): one worker process per device, which sees only it (CUDA_VISIBLE_DEVICES); replaces workers
task: recon                    # pair types, comma-separated: recon (progressive reconstruction pairs), edit (editing pairs); recon,edit makes the joint dataset
edits: 2                       # edit: edits per asset (each a region removed; without edit_share, edit pairs make up edits / (1 + edits) of a joint index)
edit_kinds: [part, local]      # edit: kinds drawn in turn, part (a whole component or material) and local (a region cut through the cloth)
edit_share: null               # joint dataset: index.jsonl thins the more plentiful kind so that edit pairs are about this share (null: every pair; each asset's pairs.jsonl keeps all)
edit_thickness: 0.02           # edit: a local cut removes the surfaces this far behind the first one (normalised units)
trajectory: zigzag             # which rendered trajectory the loop follows: zigzag or circular
random_views: 4                # rendered random views processed after the trajectory
seed: 0                        # seeds the surface samples of the final Chamfer / coverage report
force: false                   # redo assets whose pairs are complete
report_samples: 50000          # surface samples for the final Chamfer / coverage report (0: no report)
coverage_threshold: 0.01       # coverage: fraction of surface samples within this distance of a point (normalised units)
progressive:                   # the progressive engine's measures
  splat_radius_scale: 1.0      # surfel radius multiplier; 0 = nearest-pixel splat (no gap closing)
  grazing_cos_min: 0.5         # surfel radius grows as 1/cos(view angle) down to this cosine
  depth_tolerance: 0.004       # surfels this close behind the front one blend
  cull_backfaces: true         # points facing away from the camera are not drawn (they still occlude)
  coverage_test: true          # known only where surfels surround the pixel centre (no silhouette growth)
  merge_border_px: 3           # known region eroded by this many pixels before merging (overlap)
  align_depth: true            # scale/shift fit of new depth to the warped depth on the overlap
  min_overlap_px: 200          # fewest overlap pixels for the depth fit
  outlier_removal: true        # statistical outlier removal of new points
  outlier_k: 20                # neighbours of the outlier statistic
  outlier_std_ratio: 1.5       # outlier threshold: mean + this many standard deviations
  open_hole_detection: true    # regions seen through openings are not merged
  open_hole_epsilon: 0.85      # fraction of boundary pixels nearer than the region's mean depth
  depth_edge_threshold: 0.03   # depth jump between neighbours that makes an edge
  min_hole_px: 20              # smallest open hole, pixels
  free_space_check: true       # known only where the pixel's ray crosses space earlier views saw empty
  free_space_samples: 16       # samples along each ray of the free-space check
  free_space_margin: 0.02      # distance in front of the surface left unchecked
  free_space_reach: 0.6        # how far in front of the surface the ray is checked
  free_space_tolerance: 0.005  # a sample is seen empty this far in front of an observed depth
  carve_new_points: false      # new points are not merged where an earlier view saw empty space (outside its silhouette, or in front of its depth by more than carve_tolerance); `gceval run` turns it on
  carve_views: input           # the views whose empty space carves new points: the input view only, or every earlier step too
  carve_tolerance: 0.01        # a new point is carved this far in front of a view's depth
  carve_border_px: 2           # a carving view's silhouette grown, and its depth taken as the nearest within, this many pixels (rims and depth edges carve nothing)
  clip_far_depth: true         # at the steps below, merge only depth nearer than the origin
  clip_far_azimuths_deg: [120.0, -120.0] # azimuths (degrees) of the far-depth clipping
