# Keys of configs/eval.yaml (every `gceval run` flag sets one of them).
# The defaults, written from gceval.config.EvalConfig (each is set there, once); every key is validated on load.
workers: 0                     # parallel worker processes (1: one; 0: one per CPU core, at most one per asset; ray: tasks in flight, 0 = as many as the cluster's CPUs allow)
worker_max_jobs: 20            # jobs a worker process does before it is replaced (0: never)
kernel_cache: null             # folder whose .drjit holds Dr.Jit's compiled kernels, shared by the workers (default: $GCDATA_KERNEL_CACHE, else your home)
engine: local                  # where the per-asset work runs: local (processes on this machine) or ray (a Ray cluster: pip install 'garmentcrafter-toolkit[ray]')
address: null                  # ray: the cluster to join (e.g. auto, or HEAD:6379); default: a Ray instance started on this machine for the run
retries: 2                     # ray: times a task whose worker died (crash, out of memory) runs again elsewhere
devices: null                  # local: GPUs to pin workers to, comma-separated (e.g. 0,1): one worker process per device, which sees only it (CUDA_VISIBLE_DEVICES); replaces workers
method: ours                   # method name (`gceval methods` lists them) or module:Class
name: null                     # results folder name under OUT (default: from the method and its options)
assets: null                   # folder of garment files; default: the embedded sample garments
data: null                     # a protocol render made earlier (instead of --assets)
split: auto                    # assets evaluated: auto = the test split of the --data/--assets folder's splits.json when it has one, else all; a splits.json path (its test split); none
out: results                   # results folder
force: false                   # re-evaluate assets whose results are complete
seed: 0                        # seeds the methods' random choices and the metric samples
method_timeout_s: 1800.0       # a method call running longer fails its asset, seconds
align: none                    # none, or similarity: scale, rotation and offset of each output estimated against the ground truth (a protocol variant: 'aligned to the ground truth', never ranked beside unaligned runs)
frame: null                    # JSON file with a known 4x4 applied to the outputs: {"matrix": ...} for every asset and/or {"assets": {ASSET: ...}} (docs/baselines.md)
benchmark: null                # a test-set manifest (`gceval benchmark create`, or `samples` for the built-in one): every file of --assets is checked against it first
options:                       # options of the methods
  completer: classical         # completer family of `ours`: classical, learned or oracle (sets the three below)
  image_completer: null        # image completer f_img: a name or module:Class (default: the family's)
  depth_completer: null        # depth completer f_depth: a name or module:Class
  depth_estimator: null        # initial depth estimator I0 -> D0: a name or module:Class
  learned_silhouette: free     # learned f_img: the view's garment is the network's silhouette (free) or that silhouette inside the classical one (within_base: it may remove pixels, not add them); free scored better on the validation garments
  learned_weights: null        # learned completers: folder holding f_img.onnx and f_depth.onnx (default: the weights shipped with gceval)
  proxy_front: auto            # `ours`: the shape prior's front surface, which the classical completers (and the learned ones' base) project into every view: the inflated silhouette's, or the input view's estimated depth D_0 with the inflation's thickness behind it (auto: D_0 where the depth estimator is not the inflation's own front, so a learned or the oracle's D_0 shapes every view)
  trajectory: zigzag           # `ours`: zigzag or circular
  step_deg: 60.0               # `ours`: trajectory step, degrees (30, 60, 90, 120)
  random_views: 4              # `ours`: random views completed after the trajectory
  random_elevation_deg: [-30.0, 60.0] # `ours`: elevation range of random views
  progressive:                 # `ours`: the progressive engine's measures
    splat_radius_scale: 1.0    # surfel radius multiplier; 0 = nearest-pixel splat (no gap closing)
    grazing_cos_min: 0.5       # surfel radius grows as 1/cos(view angle) down to this cosine
    depth_tolerance: 0.004     # surfels this close behind the front one blend
    cull_backfaces: true       # points facing away from the camera are not drawn (they still occlude)
    coverage_test: true        # known only where surfels surround the pixel centre (no silhouette growth)
    merge_border_px: 3         # known region eroded by this many pixels before merging (overlap)
    align_depth: true          # scale/shift fit of new depth to the warped depth on the overlap
    min_overlap_px: 200        # fewest overlap pixels for the depth fit
    outlier_removal: true      # statistical outlier removal of new points
    outlier_k: 20              # neighbours of the outlier statistic
    outlier_std_ratio: 1.5     # outlier threshold: mean + this many standard deviations
    open_hole_detection: true  # regions seen through openings are not merged
    open_hole_epsilon: 0.85    # fraction of boundary pixels nearer than the region's mean depth
    depth_edge_threshold: 0.03 # depth jump between neighbours that makes an edge
    min_hole_px: 20            # smallest open hole, pixels
    free_space_check: true     # known only where the pixel's ray crosses space earlier views saw empty
    free_space_samples: 16     # samples along each ray of the free-space check
    free_space_margin: 0.02    # distance in front of the surface left unchecked
    free_space_reach: 0.6      # how far in front of the surface the ray is checked
    free_space_tolerance: 0.005 # a sample is seen empty this far in front of an observed depth
    carve_new_points: true     # new points are not merged where an earlier view saw empty space (outside its silhouette, or in front of its depth by more than carve_tolerance); `gceval run` turns it on
    carve_views: input         # the views whose empty space carves new points: the input view only, or every earlier step too
    carve_tolerance: 0.01      # a new point is carved this far in front of a view's depth
    carve_border_px: 2         # a carving view's silhouette grown, and its depth taken as the nearest within, this many pixels (rims and depth edges carve nothing)
    clip_far_depth: true       # at the steps below, merge only depth nearer than the origin
    clip_far_azimuths_deg: [120.0, -120.0] # azimuths (degrees) of the far-depth clipping
  proxy_thickness: 0.8         # classical shape prior: depth of the inflated silhouette relative to a round cross-section
  proxy_stride: 2              # classical shape prior: pixels between proxy vertices
  poisson_depth: null          # Screened Poisson octree depth (default: 8 for `ours`, whose completed clouds gain nothing from 9; 9 where the evaluator meshes a point-only method's cloud, such as the oracle's exact one)
  poisson_iters: 8             # Screened Poisson solver iterations per level
  trim_distance: 3.0           # Poisson vertices farther than this many median point spacings from every point are removed (0: off)
  density_trim: 0.0            # fraction of Poisson vertices with the lowest Poisson density also removed
  color_subdivisions: null     # midpoint subdivisions of the Poisson mesh, whose vertices then take the nearest point's colour; 0: Poisson's vertex colours (default: 1 for `ours`, 0 where the evaluator meshes)
  min_component_fraction: 0.02 # connected components with fewer faces than this fraction of the largest are removed
  max_faces: 2000000           # `precomputed`, `command`: a predicted mesh with more faces is refused
  pred: null                   # `precomputed`: folder of another system's outputs (PRED/ASSET/...)
  command: null                # `command`: the command line run per asset in its own environment, with {input}, {output} and {asset} replaced (docs/baselines.md)
  command_env: []              # `command`: KEY=VALUE entries added to the subprocess environment
method_option: []              # the method's own options, KEY=VALUE each (values as YAML scalars), for a method that declares them (its Options dataclass; `gceval run --method NAME --help` lists them)
protocol:                      # the protocol (--protocol: its views) and the conditions it is scored under
  name: garmentcrafter-v1      # the protocol: a registered name (`gceval protocols`) or a protocol YAML file (its input view and view sets)
  resolution: 512              # ground-truth and scored image size, pixels
  spp: 24                      # samples per pixel of the ground truth (multijitter at 24: two seeds agree to >= 43 dB PSNR on the shared assets; independent at 64, the earlier choice, to >= 41.6 at 1.8x the time)
  sampler: multijitter         # sample generator of the ground truth (gcdata render's --sampler)
  fov_deg: 40.0                # horizontal field of view of every view, degrees
  camera_distance: 2.0         # camera distance from the origin, normalised units
  background: white            # colour every image is composited over before the image metrics: white or black
  albedo_samples: 4            # rays per pixel axis when rendering a reconstruction (unlit, box filter)
  chamfer_samples: 100000      # surface samples of the Chamfer distance
  fscore_threshold: 0.01       # F-score distance threshold, normalised units
