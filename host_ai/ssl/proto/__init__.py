"""Our transcription of the SSL protocols (.proto files, league names, numbers, types and labels)
and the Python code protoc generates from it (`python -m tools.protos`; committed, checked by
tests/tools/test_protos.py). One import tree, as the game controller lays it out: vision/,
state/, geom/, tracker/, simulation/, grsim/."""
