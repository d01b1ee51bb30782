"""Colour at a hit: lights and their beams, and the shading models the ray tree asks (model.py,
the interface; table.py, the models by name): the paper's Phong model (paper.py) and the
calibrated, Cycles-unit one (calibrated.py).
"""
