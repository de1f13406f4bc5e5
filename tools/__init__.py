"""Developer tools run from the repository root (`python -m tools.images`); no device runs them."""
