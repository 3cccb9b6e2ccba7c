"""The application layer: each command headless, returning typed outcomes."""
