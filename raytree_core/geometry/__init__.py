"""The scene and its precomputed polygon data: the scene contract, polygons (planes, envelopes'
inputs, bounding spheres), the camera, rays.
"""
