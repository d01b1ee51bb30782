"""Colour at a hit: lights and their beams, the paper's Phong model, the calibrated (Cycles-unit)
model.
"""
