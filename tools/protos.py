"""Generate the Python code of the SSL protocols' transcription (host_ai/ssl/proto/**/*.proto)
with grpcio-tools' protoc: `python -m tools.protos` writes each `*_pb2.py` and `*_pb2.pyi` next
to its `.proto`; `python -m tools.protos --check` writes nothing and exits 1 if a committed file
differs from what protoc makes now (tests/tools/test_protos.py runs the same comparison).

The generated code is committed so that installing the package needs no compiler; it pins the
protobuf runtime's major version (pyproject's `protobuf` dependency). The files are compiled from
the repository root, so each import between them is a package path
(`host_ai.ssl.proto.vision.ssl_vision_detection_pb2`) and every message keeps the league's
global name (none of the league's files declares a protobuf package).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from tools.sources import ROOT

PROTO_ROOT = ROOT / "host_ai" / "ssl" / "proto"


def proto_files() -> list[Path]:
    return sorted(PROTO_ROOT.rglob("*.proto"))


def generate(out_dir: Path) -> dict[Path, bytes]:
    """Compile every .proto into out_dir; the generated files by path relative to the root."""
    import grpc_tools
    from grpc_tools import protoc

    include = Path(grpc_tools.__file__).parent / "_proto"
    args = ["protoc", f"-I{ROOT}", f"-I{include}", f"--python_out={out_dir}", f"--pyi_out={out_dir}"]
    args += [str(path.relative_to(ROOT)) for path in proto_files()]
    if protoc.main(args) != 0:
        raise RuntimeError("protoc failed on " + " ".join(args[5:]))
    return {path.relative_to(out_dir): path.read_bytes()
            for path in sorted(out_dir.rglob("*_pb2.py*"))}


def committed() -> dict[Path, bytes]:
    return {path.relative_to(ROOT): path.read_bytes() for path in sorted(PROTO_ROOT.rglob("*_pb2.py*"))}


def differences() -> list[str]:
    """The generated files that are missing, stale or left over in the tree (one line each)."""
    with tempfile.TemporaryDirectory() as tmp:
        fresh = generate(Path(tmp))
    ours = committed()
    found = [f"{path}: missing" for path in fresh if path not in ours]
    found += [f"{path}: differs from protoc's output" for path in fresh if path in ours and ours[path] != fresh[path]]
    found += [f"{path}: no .proto makes it" for path in ours if path not in fresh]
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.protos", description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare only; exit 1 on a difference")
    args = parser.parse_args(argv)
    if args.check:
        found = differences()
        print("\n".join(found) if found else "generated files up to date")
        return 1 if found else 0
    with tempfile.TemporaryDirectory() as tmp:
        fresh = generate(Path(tmp))
    for path in committed():
        if path not in fresh:
            (ROOT / path).unlink()
    for path, data in fresh.items():
        (ROOT / path).write_bytes(data)
    print(f"wrote {len(fresh)} files under {PROTO_ROOT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
