"""Simulation family: replaying inference on rendered ground truth to make training pairs -- reconstruction pairs
(:mod:`.recon`) and editing pairs (:mod:`.edit`) -- and the batch job behind ``gcdata simulate`` (:mod:`.job`)."""
from .job import SimulateConfig, SimulateTask, load_simulate_config, simulate_dataset
from .recon import GroundTruthCompletion, loop_views, simulate_asset

__all__ = ["SimulateConfig", "SimulateTask", "load_simulate_config", "simulate_dataset", "GroundTruthCompletion",
           "loop_views", "simulate_asset"]
