# Keys of configs/render.yaml (every `gcdata render` flag sets one of them).
# The defaults, written from gcdata.render.job.RenderConfig (each is set there, once); every key is validated on load.
workers: 1                     # parallel worker processes (1: in this process; 0: one per CPU core, at most one per asset; ray: tasks in flight, 0 = as many as the cluster's CPUs allow)
worker_max_jobs: 20            # jobs a worker process does before it is replaced (0: never)
kernel_cache: null             # folder whose .drjit holds Dr.Jit's compiled kernels, shared by the workers (default: $GCDATA_KERNEL_CACHE, else your home)
engine: local                  # where the per-asset work runs: local (processes on this machine) or ray (a Ray cluster: pip install 'garmentcrafter-toolkit[ray]')
address: null                  # ray: the cluster to join (e.g. auto, or HEAD:6379); default: a Ray instance started on this machine for the run
retries: 2                     # ray: times a task whose worker died (crash, out of memory) runs again elsewhere
devices: null                  # local: GPUs to pin workers to, comma-separated (e.g. 0,1): one worker process per device, which sees only it (CUDA_VISIBLE_DEVICES); replaces workers
resolution: 512                # image width and height, pixels
spp: 16                        # samples per pixel of the RGB pass (some samplers round it up; meta.json records the count rendered)
sampler: multijitter           # Mitsuba sample generator, one of independent, stratified, multijitter, orthogonal, ldsampler (multijitter at 16 spp is cleaner than independent at 32: benchmarks/render_speed.py)
seed: 0                        # global seed: rotations, random views and render noise derive from it and each asset's content
force: false                   # re-render assets that are already complete
fov_deg: 40.0                  # horizontal field of view, degrees
camera_distance: 2.0           # camera distance from the origin, normalised units
trajectories: [zigzag, random] # any of zigzag, circular, random, or a table of view_tables
view_tables: {}                # named angle tables, {NAME: [[azimuth, elevation], ...]} in degrees: views NAME_000, ... wherever trajectories names NAME (an evaluation protocol's views; YAML only)
zigzag_step_deg: 60.0          # zigzag step (0, +s, -s, +2s, ...; also the circular step), degrees
random_views: 4                # number of random views
random_elevation_deg: [-30.0, 60.0] # elevation range of random views, degrees
max_rotation_deg: 5.0          # bound of the random object rotation on each axis, degrees
target_extent: 1.0             # largest bounding-box extent after normalisation
front_axis: +z                 # the asset file's garment-front direction (turned to +Z): +z, -z, +x, -x
integrator: direct             # 'direct' (one bounce, fast) or 'path'
rays_in_box: true              # the RGB pass casts rays only through the pixels of the garment's projected bounding box (the others are background, 0 either way): faster; the same image in expectation and noise level as whole-frame rays, another draw of the noise (--no-rays-in-box: whole-frame rays, the bytes of renders made before the key, and the protocol's ground truth)
max_depth: 3                   # path integrator only: longest path
lighting: sky                  # sky (brighter from above, broad key light: shows shape), uniform (flat white environment) or envmap (the file of key envmap); fixed in the world frame
env_radiance: 1.0              # brightness: the uniform environment's radiance; the sky's brightest irradiance equals it; the envmap's scale
envmap: null                   # lighting envmap: an HDR environment map (EXR/HDR, latitude-longitude, +Y up)
envmap_rotation_deg: 0.0       # lighting envmap: turn of the map about +Y, degrees
random_lighting: false         # per-asset seeded lighting changes (key direction, brightness; a map's turn), recorded in meta.json: augmentation
layers: [rgb, depth, depth_ns, mask, normals] # the images each view gets, comma- or space-separated (docs/conventions.md; parts: 16-bit part index, albedo: unlit colour); a layer not named is neither rendered nor written
write_linear_exr: false        # also write linear RGBA EXR per view
variant: auto                  # Mitsuba variant; 'auto' probes cuda_ad_rgb > llvm_ad_rgb > scalar_rgb
samples: false                 # first write the embedded sample garments into the (single) input folder
texture_policy: lenient        # a texture that cannot be used: 'lenient' (the material's colour, a warning) or 'strict' (the asset fails)
