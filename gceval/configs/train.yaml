# gceval train-completers: every key is validated on load; every CLI flag sets one of them (`gceval train-completers --help`).
out: run                 # run folder: checkpoint.pt, history.json, loss_curve.png, export/ (f_img.onnx, f_depth.onnx)
device: cpu              # cpu or cuda (when torch sees a GPU)
seed: 0                  # seeds the initial weights and every batch
threads: 1               # torch CPU threads (fixed: results depend on it; >1 only on an idle machine)
input_size: 96           # internal image size of the networks, pixels (a multiple of 8)
widths: [16, 32, 64, 128]  # channels of the U-Net levels (~0.49 M parameters per network)
models: [f_img, f_depth] # which networks to train
steps: 300               # optimiser steps per network
batch_size: 8
lr: 0.003                # Adam; linear warm-up, then cosine decay to 0
warmup_steps: 50
lpips_weight: 0.2        # f_img: L1 + this x LPIPS (the toolkit's AlexNet weights) + silhouette_weight x BCE
silhouette_weight: 0.3
anchor_fraction: 0.25    # f_depth: share of samples that are anchor views with nothing known (the D_0 task)
log_every: 25            # a progress line every this many steps
checkpoint_every: 100    # atomic checkpoint (resume after a kill) every this many steps, and at the end
val_every: 100           # validation on the pairs' val split (and at the end); 0 = only at the end
max_val_pairs: 96
force: false             # start over although the run folder holds a checkpoint
