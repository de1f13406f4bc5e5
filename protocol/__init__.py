"""The radio frames every station speaks: one definition of each frame, nothing else packs bytes.

`encode`/`decode` (construct, CPython) and `protocol.portable` (struct only, MicroPython) agree byte for byte.
"""
