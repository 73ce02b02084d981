"""OpenSim and robotics file formats at the edge of the program, one module a format.

* :mod:`.sto` - ``.sto`` / ``.mot`` tables: read (every fault an InputError) and write (no clobber).
* :mod:`.files` - atomic writes with the umask's permissions (not mkstemp's 0600).
* :mod:`.kinematics` - what the columns of such tables mean: IK coordinate columns (OpenSim 3 and 4
  labels), degrees -> radians once, inverse-dynamics moments.
* :mod:`.external_loads` - OpenSim ExternalLoads ``.xml``: read, write, and the GRF ``.mot`` column
  layout it points at.
* :mod:`.osim` - an OpenSim 4 ``.osim`` model as a neutral document (bodies, joints with their frames and
  spatial transforms, coordinates, couplers) and its forward kinematics; the planar reduction is
  :mod:`slipocp.model.from_osim`.
* :mod:`.urdf` - URDF export of the built model and its loader (gravity restored).
"""
