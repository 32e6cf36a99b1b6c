"""Synthetic multi-camera studio with ground truth (body, motion, cameras, rendering, recordings)."""
