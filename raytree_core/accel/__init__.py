"""The search for hits: the paper's culling tests a to d, the brute force of Algorithms A and B,
the octree of C and D.
"""
