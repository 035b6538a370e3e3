"""DP3 (3D Diffusion Policy, Ze et al. 2024): a light PointNet encoder and a conditional 1-D UNet.

The implementation of ``schemas.policy.DP3Config``: its model and its observation preprocessing.
"""

from umigen.policy.dp3.modeling_dp3 import DP3Policy
from umigen.policy.dp3.processor_dp3 import make_processor

__all__ = ["DP3Policy", "make_processor"]
