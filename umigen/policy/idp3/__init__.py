"""iDP3 (Improved 3D Diffusion Policy, Ze et al. 2024b): egocentric camera-frame clouds, multi-stage
PointNet encoder.

The implementation of ``schemas.policy.IDP3Config``: its model and its observation preprocessing.
"""

from umigen.policy.idp3.modeling_idp3 import IDP3Policy
from umigen.policy.idp3.processor_idp3 import make_processor

__all__ = ["IDP3Policy", "make_processor"]
