"""The algorithms: primary visibility, the ray tree (the one tree loop, for any shading model),
Algorithm A, Algorithm B, the render entry point and its context (context.py), worker processes.
"""
