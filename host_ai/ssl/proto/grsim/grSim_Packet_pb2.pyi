from host_ai.ssl.proto.grsim import grSim_Commands_pb2 as _grSim_Commands_pb2
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class grSim_Packet(_message.Message):
    __slots__ = ("commands",)
    COMMANDS_FIELD_NUMBER: _ClassVar[int]
    commands: _grSim_Commands_pb2.grSim_Commands
    def __init__(self, commands: _Optional[_Union[_grSim_Commands_pb2.grSim_Commands, _Mapping]] = ...) -> None: ...
