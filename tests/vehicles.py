"""Vehicles the physics tests run on: both presets and a strongly asymmetric one."""

from vtolbook import VTOLParams

ASYMMETRIC = VTOLParams(mc=1.2, Jc=0.006, mr=0.45, ml=0.15, d=0.35, mu=0.2, g=9.81, f_max=20.0)

VEHICLES = {
    "seed": VTOLParams.seed(),
    "controlbook": VTOLParams.controlbook(),
    "asymmetric": ASYMMETRIC,
}
SYMMETRIC = {k: v for k, v in VEHICLES.items() if v.is_symmetric}
