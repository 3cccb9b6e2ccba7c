"""The core: parts, the global problem, parameters, diagnostics, limits, errors, statuses."""
