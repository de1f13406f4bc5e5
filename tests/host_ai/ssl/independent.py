"""Message classes built at run time from the league's field lists (written here in the
reference's own notation, `number=name:label type`), with no use of our .proto files: the
independent encoder of the golden-packet tests.

The classes live in a descriptor pool of their own, so they never meet our generated ones.
"""

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

F = descriptor_pb2.FieldDescriptorProto
SCALARS = {
    "double": F.TYPE_DOUBLE, "float": F.TYPE_FLOAT, "int32": F.TYPE_INT32, "int64": F.TYPE_INT64,
    "uint32": F.TYPE_UINT32, "uint64": F.TYPE_UINT64, "sint64": F.TYPE_SINT64, "bool": F.TYPE_BOOL,
    "string": F.TYPE_STRING,
}
LABELS = {"required": F.LABEL_REQUIRED, "optional": F.LABEL_OPTIONAL, "repeated": F.LABEL_REPEATED}

MESSAGES = {
    "SSL_WrapperPacket": "1=detection:optional SSL_DetectionFrame; 2=geometry:optional SSL_GeometryData; 3=source:optional enum SSL_Source",
    "SSL_DetectionFrame": "1=frame_number:required uint32; 2=t_capture:required double; 3=t_sent:required double; 4=camera_id:required uint32; 5=balls:repeated SSL_DetectionBall; 6=robots_yellow:repeated SSL_DetectionRobot; 7=robots_blue:repeated SSL_DetectionRobot; 8=t_capture_camera:optional double",
    "SSL_DetectionBall": "1=confidence:required float; 2=area:optional uint32; 3=x:required float; 4=y:required float; 5=z:optional float; 6=pixel_x:required float; 7=pixel_y:required float",
    "SSL_DetectionRobot": "1=confidence:required float; 2=robot_id:optional uint32; 3=x:required float; 4=y:required float; 5=orientation:optional float; 6=pixel_x:required float; 7=pixel_y:required float; 8=height:optional float",
    "SSL_GeometryData": "1=field:required SSL_GeometryFieldSize; 2=calib:repeated SSL_GeometryCameraCalibration; 3=models:optional SSL_GeometryModels",
    "SSL_GeometryFieldSize": "1=field_length:required int32; 2=field_width:required int32; 3=goal_width:required int32; 4=goal_depth:required int32; 5=boundary_width:required int32; 6=field_lines:repeated SSL_FieldLineSegment; 7=field_arcs:repeated SSL_FieldCircularArc; 8=penalty_area_depth:optional int32; 9=penalty_area_width:optional int32; 10=center_circle_radius:optional int32; 11=line_thickness:optional int32; 12=goal_center_to_penalty_mark:optional int32; 13=goal_height:optional int32; 14=ball_radius:optional float; 15=max_robot_radius:optional float; 16=boundary_width_goal_line:optional int32; 17=goal_substitution_area_width:optional int32",
    "SSL_FieldLineSegment": "1=name:required string; 2=p1:required Vector2f; 3=p2:required Vector2f; 4=thickness:required float; 5=type:optional enum SSL_FieldShapeType",
    "SSL_FieldCircularArc": "1=name:required string; 2=center:required Vector2f; 3=radius:required float; 4=a1:required float; 5=a2:required float; 6=thickness:required float; 7=type:optional enum SSL_FieldShapeType",
    "Vector2f": "1=x:required float; 2=y:required float",
    "SSL_GeometryCameraCalibration": "1=camera_id:required uint32; 2=focal_length:required float; 3=principal_point_x:required float; 4=principal_point_y:required float; 5=distortion:required float; 6=q0:required float; 7=q1:required float; 8=q2:required float; 9=q3:required float; 10=tx:required float; 11=ty:required float; 12=tz:required float; 13=derived_camera_world_tx:optional float; 14=derived_camera_world_ty:optional float; 15=derived_camera_world_tz:optional float; 16=pixel_image_width:optional uint32; 17=pixel_image_height:optional uint32",
    "SSL_GeometryModels": "1=straight_two_phase:optional SSL_BallModelStraightTwoPhase; 2=chip_fixed_loss:optional SSL_BallModelChipFixedLoss",
    "SSL_BallModelStraightTwoPhase": "1=acc_slide:required double; 2=acc_roll:required double; 3=k_switch:required double",
    "SSL_BallModelChipFixedLoss": "1=damping_xy_first_hop:required double; 2=damping_xy_other_hops:required double; 3=damping_z:required double",
    "Referee": "1=packet_timestamp:required uint64; 2=stage:required enum Referee.Stage; 3=stage_time_left:optional sint64; 4=command:required enum Referee.Command; 5=command_counter:required uint32; 6=command_timestamp:required uint64; 7=yellow:required Referee.TeamInfo; 8=blue:required Referee.TeamInfo; 9=designated_position:optional Referee.Point; 10=blue_team_on_positive_half:optional bool; 12=next_command:optional enum Referee.Command; 15=current_action_time_remaining:optional int64; 16=game_events:repeated GameEvent; 18=source_identifier:optional string; 19=match_type:optional enum MatchType; 20=status_message:optional string",
    "Referee.TeamInfo": "1=name:required string; 2=score:required uint32; 3=red_cards:required uint32; 4=yellow_card_times:repeated uint32; 5=yellow_cards:required uint32; 6=timeouts:required uint32; 7=timeout_time:required uint32; 8=goalkeeper:required uint32; 9=foul_counter:optional uint32; 10=ball_placement_failures:optional uint32; 12=can_place_ball:optional bool; 13=max_allowed_bots:optional uint32; 14=bot_substitution_intent:optional bool; 15=ball_placement_failures_reached:optional bool; 16=bot_substitution_allowed:optional bool; 17=bot_substitutions_left:optional uint32; 18=bot_substitution_time_left:optional uint32; 19=hull_color:optional enum HullColor",
    "Referee.Point": "1=x:required float; 2=y:required float",
    "GameEvent": "40=type:optional enum GameEvent.Type; 41=origin:repeated string",
    "TrackerWrapperPacket": "1=uuid:required string; 2=source_name:optional string; 3=tracked_frame:optional TrackedFrame",
    "TrackedFrame": "1=frame_number:required uint32; 2=timestamp:required double; 3=balls:repeated TrackedBall; 4=robots:repeated TrackedRobot; 5=kicked_ball:optional KickedBall; 6=capabilities:repeated enum Capability",
    "TrackedBall": "1=pos:required Vector3; 2=vel:optional Vector3; 3=visibility:optional float",
    "TrackedRobot": "1=robot_id:required RobotId; 2=pos:required Vector2; 3=orientation:required float; 4=vel:optional Vector2; 5=vel_angular:optional float; 6=visibility:optional float",
    "KickedBall": "1=pos:required Vector2; 2=vel:required Vector3; 3=start_timestamp:required double; 4=stop_timestamp:optional double; 5=stop_pos:optional Vector2; 6=robot_id:optional RobotId",
    "Vector2": "1=x:required float; 2=y:required float",
    "Vector3": "1=x:required float; 2=y:required float; 3=z:required float",
    "RobotId": "1=id:optional uint32; 2=team:optional enum Team",
    "RobotControl": "1=robot_commands:repeated RobotCommand",
    "RobotCommand": "1=id:required uint32; 2=move_command:optional RobotMoveCommand; 3=kick_speed:optional float; 4=kick_angle:optional float; 5=dribbler_speed:optional float",
    "RobotMoveCommand": "1=wheel_velocity:optional MoveWheelVelocity; 2=local_velocity:optional MoveLocalVelocity; 3=global_velocity:optional MoveGlobalVelocity",
    "MoveWheelVelocity": "1=front_right:required float; 2=back_right:required float; 3=back_left:required float; 4=front_left:required float",
    "MoveLocalVelocity": "1=forward:required float; 2=left:required float; 3=angular:required float",
    "MoveGlobalVelocity": "1=x:required float; 2=y:required float; 3=angular:required float",
    "RobotFeedback": "1=id:required uint32; 2=dribbler_ball_contact:optional bool",
    "RobotControlResponse": "1=errors:repeated SimulatorError; 2=feedback:repeated RobotFeedback",
    "SimulatorError": "1=code:optional string; 2=message:optional string",
    "TeleportBall": "1=x:optional float; 2=y:optional float; 3=z:optional float; 4=vx:optional float; 5=vy:optional float; 6=vz:optional float; 7=teleport_safely:optional bool; 8=roll:optional bool; 9=by_force:optional bool",
    "TeleportRobot": "1=id:required RobotId; 2=x:optional float; 3=y:optional float; 4=orientation:optional float; 5=v_x:optional float; 6=v_y:optional float; 7=v_angular:optional float; 8=present:optional bool; 9=by_force:optional bool",
    "SimulatorControl": "1=teleport_ball:optional TeleportBall; 2=teleport_robot:repeated TeleportRobot; 3=simulation_speed:optional float",
    "SimulatorCommand": "1=control:optional SimulatorControl",
    "SimulatorResponse": "1=errors:repeated SimulatorError",
    "grSim_Packet": "1=commands:optional grSim_Commands",
    "grSim_Commands": "1=timestamp:required double; 2=isteamyellow:required bool; 3=robot_commands:repeated grSim_Robot_Command",
    "grSim_Robot_Command": "1=id:required uint32; 2=kickspeedx:required float; 3=kickspeedz:required float; 4=veltangent:required float; 5=velnormal:required float; 6=velangular:required float; 7=spinner:required bool; 8=wheelsspeed:required bool; 9=wheel1:optional float; 10=wheel2:optional float; 11=wheel3:optional float; 12=wheel4:optional float",
}
ENUMS = {
    "SSL_Source": "SSL_SOURCE_UNKNOWN=0, SSL_SOURCE_OTHER=1, SSL_SOURCE_SSL_VISION=2, SSL_SOURCE_VISION_PROCESSOR=3, SSL_SOURCE_GRSIM=4, SSL_SOURCE_ERFORCE_SIM=5",
    "SSL_FieldShapeType": "Undefined=0, CenterCircle=1, TopTouchLine=2, BottomTouchLine=3, LeftGoalLine=4, RightGoalLine=5, HalfwayLine=6, CenterLine=7, LeftPenaltyStretch=8, RightPenaltyStretch=9",
    "Referee.Stage": "NORMAL_FIRST_HALF_PRE=0, NORMAL_FIRST_HALF=1, NORMAL_HALF_TIME=2, POST_GAME=13",
    "Referee.Command": "HALT=0, STOP=1, NORMAL_START=2, FORCE_START=3, PREPARE_KICKOFF_YELLOW=4, PREPARE_KICKOFF_BLUE=5, BALL_PLACEMENT_YELLOW=16, BALL_PLACEMENT_BLUE=17",
    "GameEvent.Type": "UNKNOWN_GAME_EVENT_TYPE=0, BALL_LEFT_FIELD_TOUCH_LINE=6, GOAL=8, BOT_TOO_FAST_IN_STOP=28",
    "MatchType": "UNKNOWN_MATCH=0, GROUP_PHASE=1, ELIMINATION_PHASE=2, FRIENDLY=3",
    "HullColor": "HULL_COLOR_UNKNOWN=0, HULL_COLOR_DARK=1, HULL_COLOR_LIGHT=2",
    "Capability": "CAPABILITY_UNKNOWN=0, CAPABILITY_DETECT_FLYING_BALLS=1, CAPABILITY_DETECT_MULTIPLE_BALLS=2, CAPABILITY_DETECT_KICKED_BALLS=3",
    "Team": "UNKNOWN=0, YELLOW=1, BLUE=2",
}


def _file() -> descriptor_pb2.FileDescriptorProto:
    file = descriptor_pb2.FileDescriptorProto(name="independent/ssl.proto", syntax="proto2")
    messages: dict[str, descriptor_pb2.DescriptorProto] = {}
    for full in MESSAGES:  # outer messages come before their nested ones in the table
        outer, _, inner = full.partition(".")
        if inner:
            messages[full] = messages[outer].nested_type.add(name=inner)
        else:
            messages[full] = file.message_type.add(name=full)
    for full, values in ENUMS.items():
        outer, _, inner = full.partition(".")
        enum = messages[outer].enum_type.add(name=inner) if inner else file.enum_type.add(name=full)
        for item in values.split(", "):
            name, number = item.split("=")
            enum.value.add(name=name, number=int(number))
    for full, spec in MESSAGES.items():
        for item in spec.split("; "):
            number, rest = item.split("=", 1)
            name, rest = rest.split(":", 1)
            label, _, kind = rest.partition(" ")
            field = messages[full].field.add(name=name, number=int(number), label=LABELS[label])
            if kind.startswith("enum "):
                field.type, field.type_name = F.TYPE_ENUM, "." + kind[5:]
            elif kind in SCALARS:
                field.type = SCALARS[kind]
            else:
                field.type, field.type_name = F.TYPE_MESSAGE, "." + kind
    return file


_POOL = descriptor_pool.DescriptorPool()
_POOL.Add(_file())


def message(name: str):
    """A new, empty message of the independent pool (`Referee.TeamInfo` for a nested one)."""
    return message_factory.GetMessageClass(_POOL.FindMessageTypeByName(name))()
