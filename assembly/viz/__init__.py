"""Pictures of assemblies, fits and flights (pyvista, off-screen where there is no display)."""
