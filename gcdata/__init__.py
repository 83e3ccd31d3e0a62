"""gcdata: ground-truth renders and progressive-NVS training pairs for single-view 3D garment reconstruction."""
__version__ = "0.1.0"
