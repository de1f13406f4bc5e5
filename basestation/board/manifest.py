# ruff: noqa: F821 (package() is given by whoever evaluates the manifest)
"""The board image: every module that goes onto the wireless board (micropython-lib style).

Evaluated by tools/images.py (`make images` -> build/board/) like firmware/manifest.py. The
image's entry points are the schedulers (basestation.board.scheduler), the channel survey
(basestation.board.scan) and the board's end of the PC serial link (basestation.board.pc_link), with the packages they sit in and the protocol
modules they import. The PC side of basestation (link, stats, timing, profiles, cli) is not
listed: it runs on the team PC.
"""

package(
    "basestation",
    files=["__init__.py", "board/__init__.py", "board/agility.py", "board/pc_link.py", "board/scan.py", "board/scheduler.py"],
    base_path="../..",
)
package(
    "protocol",
    files=[
        "__init__.py",
        "addresses.py",
        "burst.py",
        "compat.py",
        "errors.py",
        "link.py",
        "messages.py",
        "move.py",
        "portable.py",
        "radio.py",
    ],
    base_path="../..",
)
package("drivers", files=["__init__.py", "nrf24l01.py"], base_path="../..")
