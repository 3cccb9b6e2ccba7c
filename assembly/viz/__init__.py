"""Pictures of assemblies, fits and flights (pyvista, off-screen where there is no display)."""

VIEWS = ("iso", "top", "front", "side")  # camera directions of every picture
