"""gceval: metrics, method runners and leaderboard reports for single-view 3D garment reconstruction."""
__version__ = "0.1.0"
