"""Gymnasium environments of the ring-and-rail task."""
