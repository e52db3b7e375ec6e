"""Demonstrations: data classes, HDF5 I/O and scripted teleoperators."""
