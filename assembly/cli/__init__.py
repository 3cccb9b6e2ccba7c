"""The command line ``assemble``: one module per command; parse, call the pipeline, print."""
