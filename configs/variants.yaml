# gcdata variants: garments made from garments (procedural fabrics, smooth deformations, plane cuts).
# The defaults, written from gcdata.variants.VariantsConfig (each is set there, once); every key is validated on load.
count: 40                      # variants to write (sources taken in turn)
seed: 0                        # seeds every draw (recorded in variants.json)
fabric_probability: 0.6        # chance that a UV-mapped part gets a procedural fabric
hue_jitter: 0.5                # largest hue turn of the parts that keep their own colours (1 = a full turn)
texture_size: 256              # size of the painted fabric textures, pixels
scale_range: [0.85, 1.15]      # per-axis scale range
taper: 0.25                    # largest taper (x, z scaled by 1 + t * u_y)
bend: 0.2                      # largest bend (x, z shifted by b * u_y^2), in bounding-box units
wobble: 0.03                   # largest low-frequency wobble amplitude, bounding-box units
cut_probability: 0.35          # chance of a plane cut (shorter hem, legs or sleeves)
cut_fraction: [0.08, 0.25]     # fraction of the extent cut off
force: false                   # write variants again although they exist
