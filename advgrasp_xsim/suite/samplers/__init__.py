"""The three grasp families' samplers, as plain functions (also used to make classifier training data).

Each takes (obj, rng, n, *, settings, contact_model, checker, check_collision) and returns up to n
`Candidate`s best first.
"""

from collections.abc import Callable

from advgrasp_xsim.suite.candidate import Candidate
from advgrasp_xsim.suite.samplers.dexnet import sample_dexnet
from advgrasp_xsim.suite.samplers.gendex import sample_gendex
from advgrasp_xsim.suite.samplers.graspnet import graspnet_score, required_friction, sample_graspnet

SAMPLERS: dict[str, Callable[..., list[Candidate]]] = {"dexnet": sample_dexnet, "graspnet": sample_graspnet,
                                                       "gendex": sample_gendex}

__all__ = ["Candidate", "SAMPLERS", "sample_dexnet", "sample_graspnet", "sample_gendex", "graspnet_score",
           "required_friction"]
