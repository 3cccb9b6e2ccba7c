"""Fitting a part onto a mesh or a scan, and identifying a scan against a library."""
