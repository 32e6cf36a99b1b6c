"""Per-camera silhouettes: images -> silhouettes (the first stage of the voxpose graph)."""
