# A protocol of your own: `gceval run --protocol examples/protocol_quick.yaml` (`gceval protocols` lists the
# registered ones; `gceval protocols garmentcrafter-v1` prints the default as YAML to start from). Keys left out keep
# the default protocol's values; the conditions (resolution, spp, ...) stay `gceval run` keys. Angles in degrees.
name: quick-4x3
description: 4 reconstruction views at 10 degrees elevation, 3 novel views at 20 degrees
citation: an example of the gceval toolkit (examples/protocol_quick.yaml)
input_view: recon4_000          # the method sees this view's image and camera
reconstruction:
  trajectory: recon4            # views recon4_000 ... recon4_003 in the ground-truth render
  angles: [[0, 10], [90, 10], [180, 10], [270, 10]]
nvs:
  trajectory: nvs3
  angles: [[45, 20], [165, 20], [285, 20]]
