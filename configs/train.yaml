# Keys of configs/train.yaml (every `gceval train-completers` flag sets one).
# The defaults, written from gceval.train.trainer.TrainConfig (each is set there, once); every key is validated on load.
out: run                       # run folder: checkpoint, history, loss curve, export/ (the ONNX files)
device: cpu                    # cpu or cuda (when torch sees a GPU)
seed: 0                        # seeds the initial weights and every batch
threads: 1                     # torch CPU threads (fixed: results depend on it; more than one only on an idle machine -- OpenMP barriers stall when the cores are shared)
input_size: 96                 # internal image size of the networks, pixels (a multiple of 8)
widths: [16, 32, 64, 128]      # channels of the U-Net levels
models: [f_img, f_depth]       # which networks to train: f_img, f_depth
steps: 300                     # optimiser steps per network
batch_size: 8                  # samples per step
lr: 0.003                      # Adam learning rate (linear warm-up, then cosine decay to 0)
warmup_steps: 50               # steps of the learning-rate warm-up
lpips_weight: 0.2              # f_img: weight of the LPIPS term
silhouette_weight: 0.3         # f_img: weight of the silhouette cross-entropy
anchor_fraction: 0.25          # f_depth: share of samples that are anchor views, nothing known (D_0)
base_front: inflation          # the shape prior's front in the pairs' classical bases: the inflated silhouette's, or the anchor's D_0 from d0_weights' d_0.onnx (what `ours --completer learned` gives the networks at inference with proxy_front auto)
d0_weights: null               # base_front d0: folder holding d_0.onnx (default: the weights shipped with gceval)
log_every: 25                  # a progress line every this many steps
checkpoint_every: 100          # steps between checkpoints (and at the end)
val_every: 100                 # steps between validation passes (and at the end); 0 = only at the end
max_val_pairs: 96              # validation pairs used (the first of the val split)
force: false                   # start over although RUN holds a checkpoint
