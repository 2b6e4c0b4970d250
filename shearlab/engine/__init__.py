"""The Numba DEM core. No shear-test words here.

Public API:

* :class:`ContactLaw` — validated law parameters (linear, Hertz, MEPA; damping, friction,
  rolling resistance);
* :func:`plane`, :func:`cylinder`, :func:`triangle` (:func:`plate`, :func:`mesh`,
  :func:`stl_mesh` from an STL file), :class:`Servo` — walls;
* :class:`Scene` — particles, walls and laws, advanced by a compiled multi-step kernel;
* :func:`trace_contact` — one contact driven through a prescribed overlap history;
* :func:`estimate_time_step` — the stable step from the stiffest reachable branch.
"""

from shearlab.engine.scene import set_threading_layer

set_threading_layer()

from shearlab.engine.laws import ContactLaw, damping_factor  # noqa: E402
from shearlab.engine.scene import Scene  # noqa: E402
from shearlab.engine.timestep import TimeStepEstimate, estimate_time_step  # noqa: E402
from shearlab.engine.trace import trace_contact  # noqa: E402
from shearlab.engine.walls import Servo, Wall, cylinder, mesh, plane, plate, read_stl, stl_mesh, triangle  # noqa: E402

__all__ = [
    "ContactLaw",
    "Scene",
    "Servo",
    "TimeStepEstimate",
    "Wall",
    "cylinder",
    "damping_factor",
    "estimate_time_step",
    "mesh",
    "plane",
    "plate",
    "read_stl",
    "stl_mesh",
    "trace_contact",
    "triangle",
]
