"""Things that move in time: the particle's spacetime constraints and assembly motion."""
