"""spine_ref — reference port of the 18-DOF stability-based trunk model.

Franklin et al. (Virginia Tech, 2006–2008), rebuilt and verified in MATLAB R2021b in a later
master's thesis (University of Kansas, "Modeling of the human trunk"). See SPEC.md (shared),
ASSUMPTIONS.md and VERIFICATION.md.
"""
__version__ = "0.1.0"
