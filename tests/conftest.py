"""Shared test set-up: one torch thread (CI has 2 cores) and quiet ManiSkill warnings."""

import logging
import warnings

import torch

torch.set_num_threads(1)
logging.getLogger("mani_skill").setLevel(logging.ERROR)
warnings.filterwarnings("ignore", module="gymnasium")
