# gcdata render: every key here is validated on load; every CLI flag sets one of them (`gcdata render --help`).
resolution: 512          # square images, pixels
spp: 16                  # samples per pixel of the RGB pass (meta.json records the count a sampler rounds it to)
sampler: multijitter     # independent, stratified, multijitter, orthogonal or ldsampler (benchmarks/render_speed.py)
seed: 0                  # global seed (rotations, random views, render noise derive from it and each asset's content)
workers: 1               # parallel worker processes (1 = in this process)
worker_max_jobs: 20      # assets a worker process renders before it is replaced (0 = never)
kernel_cache: null       # folder whose .drjit keeps Dr.Jit's compiled kernels, shared by workers (null: $GCDATA_KERNEL_CACHE, else home)
engine: local            # local (processes on this machine) or ray (a Ray cluster: pip install 'garmentcrafter-toolkit[ray]')
address: null            # ray: the cluster to join (auto, HEAD:6379); null: a Ray instance started for the run
retries: 2               # ray: times a task whose worker died runs again on another worker
devices: null            # local: GPUs to pin one worker each to (0,1,...: CUDA_VISIBLE_DEVICES); replaces workers
force: false             # re-render assets already complete
fov_deg: 40.0            # horizontal field of view, degrees
camera_distance: 2.0     # camera distance from the origin, normalised units
trajectories: [zigzag, random]   # any of zigzag, circular, random, or a table of view_tables
view_tables: {}                  # named angle tables {NAME: [[azimuth, elevation], ...]} (degrees): views NAME_000, ... where trajectories names NAME
zigzag_step_deg: 60.0    # 0, +60, -60, +120, -120, 180 (also the circular step)
random_views: 4
random_elevation_deg: [-30.0, 60.0]
max_rotation_deg: 5.0    # random object rotation bound, each axis
target_extent: 1.0       # largest bounding-box extent after normalisation
front_axis: "+z"         # the file's garment-front direction, turned to +Z
integrator: direct       # direct (one bounce) or path
max_depth: 3             # path only
lighting: sky            # sky (brighter from above + soft key light), uniform, or envmap (the file below)
env_radiance: 1.0        # brightness: uniform radiance; the sky's brightest irradiance equals it; envmap scale
envmap: null             # lighting envmap: EXR/HDR latitude-longitude map, +Y up
envmap_rotation_deg: 0.0 # lighting envmap: turn about +Y, degrees
random_lighting: false   # per-asset seeded key direction / brightness (augmentation), recorded in meta.json
layers: [rgb, depth, depth_ns, mask, normals]   # per view (depth_ns: depth for nerfstudio); also parts, albedo
write_linear_exr: false
variant: auto            # cuda_ad_rgb > llvm_ad_rgb > scalar_rgb, probed safely
samples: false           # write the embedded sample garments into the input folder first
texture_policy: lenient  # a texture that cannot be used: lenient (material colour + warning) or strict (asset fails)
