"""Which cells a reading updates: the geometry of cones and rays on a grid, and the compiled loops that list them.

Below both the theories (each names its geometry) and the engine (which folds the cells the geometry
lists): it imports neither.
"""
