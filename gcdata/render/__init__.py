"""Rendering family: the Mitsuba scene (:mod:`.scene`), the safe variant probe (:mod:`.variant`) and the batch
job (:mod:`.job`) behind ``gcdata render``."""
from .job import RenderConfig, RenderTask, collect_jobs, load_render_config, render_asset, render_dataset

__all__ = ["RenderConfig", "RenderTask", "collect_jobs", "load_render_config", "render_asset", "render_dataset"]
