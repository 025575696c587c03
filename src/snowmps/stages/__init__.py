"""The stages of one MPS step (timestep.py): rheology, prediction, density, pressure,
correction, viscous solve, erosion; each a function of one StepContext (stages/context.py)."""
