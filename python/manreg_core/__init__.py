"""manreg: robust maneuver regulation for VTOL aerial robots.

The compiled core (``manreg_core._core``) holds the vehicle model, the feedback
linearization, trajectories, the projection operator and the controller; everything
is re-exported here.
"""

from __future__ import annotations

from . import _core
from ._core import *  # noqa: F401,F403

__version__ = _core.__version__
__all__ = [name for name in dir(_core) if not name.startswith("_")]
