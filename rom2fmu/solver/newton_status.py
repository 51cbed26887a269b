"""Status codes of the compiled Newton step: ``kernels.py`` returns them and ``compiled.py``
reads them, here so that reading them needs no numba (the ahead-of-time kernels' callers,
``ahead_of_time.py``, do not import it). numba freezes them into the compiled code and its
cache does not see this file: a change here must come with one in ``kernels.py``."""
CONVERGED, DIVERGED = 0, 1
