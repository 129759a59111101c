"""Segmentation from the images alone: the cylindrical B-spline as an explicit active surface."""
