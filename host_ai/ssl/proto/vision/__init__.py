"""Generated from the .proto files here (python -m tools.protos)."""
