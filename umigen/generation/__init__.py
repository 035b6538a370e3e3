"""DemoGen-style generation with visibility-aware optimisation (VAO), vectorised over variants.

From source episodes and their annotation, one generated episode per source × placement ×
perturbation: skill stages move with their object's placement (SE(3): translation and yaw about the
object's vertical axis), motion stages are replanned to join them, observations follow the same rigid
motions, and with VAO each frame keeps only what the camera would see.
"""

from umigen.generation.job import GenerationJob, load_job
from umigen.generation.synthesize import generate_variants
from umigen.generation.variants import Variant, expand_variants

__all__ = ["GenerationJob", "Variant", "expand_variants", "generate_variants", "load_job"]
