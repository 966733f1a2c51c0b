"""jaxtex: a differentiable multiscale simulator of woven fabrics for composite forming.

The chain: yarn properties and weave (:mod:`jaxtex.fabric`) -> periodic unit cell of
beam yarns in frictional contact (:mod:`jaxtex.unitcell`) -> homogenised sheet
stiffness -> triangle-mesh sheet in 3-D (:mod:`jaxtex.sheet`) with moulds
(:mod:`jaxtex.mold`) -> solvers (:mod:`jaxtex.solve`) -> wrinkle metrics
(:mod:`jaxtex.metrics`).

All solvers run in float64: x64 is enabled here, once, at import of the package, and so
is JAX's persistent compilation cache (:mod:`jaxtex.compile_cache`; ``JAXTEX_CACHE_DIR``
sets the directory, ``JAXTEX_CACHE_DIR=off`` disables it).
Units inside the code are SI; conversions live in :mod:`jaxtex.units`.
"""

import jax

jax.config.update("jax_enable_x64", True)

from jaxtex import compile_cache as _compile_cache  # noqa: E402

_compile_cache.setup()

from jaxtex.errors import JaxtexError  # noqa: E402

__all__ = ["JaxtexError"]
__version__ = "0.1.0"
