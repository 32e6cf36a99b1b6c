"""The whole-body fit: an articulated skeleton fitted to the hull and the silhouettes."""
