"""The algorithms: primary visibility, the ray tree, Algorithm A, Algorithm B, the render entry
point, worker processes.
"""
