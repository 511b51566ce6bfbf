"""The one compilation policy for cpod's numeric core.

Every compiled function is cached on disk (``cache=True``) so that a second process
loads machine code instead of compiling, and is compiled lazily at its first call so
that ``import cpod`` stays quick.  fastmath stays off: the physics must be
bit-reproducible and IEEE-exact, not merely close.
"""

from numba import njit

compiled = njit(cache=True, nogil=True)
