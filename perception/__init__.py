"""Perception: frames and camera models, segmentation, fusion, plant graph, agronomic rules."""
