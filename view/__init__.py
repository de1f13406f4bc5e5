"""The live view in the browser: a small web server (view.server) streaming the field, the AI's
intent and the radio over a WebSocket to a page shipped here (view/static/), live or from a
record. It imports nothing else of ours: the producers (the simulated match, `host-ai replay`,
the venue tools) hand it plain data built with view.state, so every layer above it can use it."""
