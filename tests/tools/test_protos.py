"""The committed protobuf code is what protoc makes from the committed .proto files now."""

from tools.protos import differences, proto_files


def test_regenerating_the_protocol_code_gives_the_committed_files():
    assert proto_files(), "no .proto files found"
    assert differences() == []
