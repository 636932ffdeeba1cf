"""jamrheo: DEM rheology of dense granular matter under homogeneous simple shear."""
from __future__ import annotations
