# gcdata simulate: every key is validated on load; every CLI flag sets one of them (`gcdata simulate --help`).
task: recon              # pair types, comma-separated: recon, edit (recon,edit: the joint dataset)
edits: 2                 # edit: edits per asset (without edit_share, edit pairs are edits / (1 + edits) of a joint index)
edit_kinds: [part, local]  # edit: kinds drawn in turn (part: a whole component/material; local: a cut through the cloth)
edit_share: null         # joint index: thin the more plentiful kind to about this share of edit pairs (null: all)
edit_thickness: 0.02     # edit: a local cut removes the surfaces this far behind the first one
trajectory: zigzag       # which rendered trajectory the loop follows: zigzag or circular (its step is the render's)
random_views: 4          # rendered random views processed after the trajectory
seed: 0                  # seeds the surface samples of the final Chamfer/coverage report
force: false             # redo assets whose pairs are complete
workers: 1               # parallel worker processes (1 = in this process)
worker_max_jobs: 20      # assets a worker process simulates before it is replaced (0 = never)
kernel_cache: null       # folder whose .drjit keeps Dr.Jit's compiled kernels, shared by workers (null: $GCDATA_KERNEL_CACHE, else home)
engine: local            # local (processes on this machine) or ray (a Ray cluster: pip install 'garmentcrafter-toolkit[ray]')
address: null            # ray: the cluster to join (auto, HEAD:6379); null: a Ray instance started for the run
retries: 2               # ray: times a task whose worker died runs again on another worker
devices: null            # local: GPUs to pin one worker each to (0,1,...: CUDA_VISIBLE_DEVICES); replaces workers
report_samples: 50000    # surface samples for the final report (0 = no report)
coverage_threshold: 0.01 # coverage: fraction of surface samples within this distance of a point
progressive:
  splat_radius_scale: 1.0      # surfel radius multiplier; 0 = nearest-pixel splat (no gap closing)
  grazing_cos_min: 0.5         # surfels widen as 1/cos(view angle) down to this cosine
  depth_tolerance: 0.004       # surfels this close behind the front one blend (normalised units)
  cull_backfaces: true         # points facing away from the camera are not drawn
  coverage_test: true          # known only where surfels surround the pixel centre (no silhouette growth)
  merge_border_px: 3           # overlap: known region eroded by this many pixels before merging
  align_depth: true            # scale/shift fit of new depth to the warped depth on the overlap
  min_overlap_px: 200
  outlier_removal: true        # statistical outlier removal of new points
  outlier_k: 20
  outlier_std_ratio: 1.5
  open_hole_detection: true    # regions seen through openings are not merged
  open_hole_epsilon: 0.85
  depth_edge_threshold: 0.03
  min_hole_px: 20
  free_space_check: true       # known only where the ray crosses space earlier views saw empty
  free_space_samples: 16
  free_space_margin: 0.02
  free_space_reach: 0.6
  free_space_tolerance: 0.005
  clip_far_depth: true         # at the steps below, merge only depth nearer than the origin
  clip_far_azimuths_deg: [120.0, -120.0]
