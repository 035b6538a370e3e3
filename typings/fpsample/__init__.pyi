# The one fpsample function UMIGen calls (fpsample ships no types); pyright reads typings/ for stubs.
import numpy as np
from numpy.typing import NDArray

def bucket_fps_kdline_sampling(
    pc: NDArray[np.float32], n_samples: int, h: int | None = None, start_idx: int | list[int] | None = None
) -> NDArray[np.uint64]: ...
