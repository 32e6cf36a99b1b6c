"""Tools around the voxpose graph: the command line, supervisor, bag player and recorder."""
