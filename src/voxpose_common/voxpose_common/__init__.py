"""Shared pieces of voxpose: conversions, the rig file, body naming, QoS and DDS defaults."""
