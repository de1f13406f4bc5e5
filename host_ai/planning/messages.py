"""The planner's wire format: newline-delimited JSON requests, checked into typed values.

`parse_request(line)` turns one line into a `Request` or raises `RequestError` with a code from
`ERROR_CODES` and a message naming the offending field; `field_message` writes a Field the way
the request's "field" is read (every dimension the planner uses); `error_reply` and `ok_reply`
build the answers, `encode` writes one, and `encode_plans` writes a plan reply with all its paths
in one vectorised pass (`polylines_json`: most of a reply's bytes are path coordinates). Extra
fields are ignored, so clients may send more than this version reads. The format is documented
in docs/host_ai.md ("Planning" -> "Messages").

Every number a request carries is bounded (the module's MAX_* names): a field, a speed, a count
outside them is refused with `bad_value` before any work is done, so the size of a plan, and
with it the time and memory to make and send it, is bounded too. An integer beyond any float,
NaN where a number is read, nesting deeper than the parser recurses: each is a RequestError.

It does not plan and does no I/O.
"""

import json
from dataclasses import dataclass
from dataclasses import field as dataclass_field

import numpy as np

from host_ai.field import Field
from host_ai.planning.planner import Limits, Plan, PlanRobot
from protocol.portable import ROBOT_COUNT_MAX, ROBOT_ID_MAX

VERSION = 1
OPS = ("plan_batch", "plan", "ping", "stats")
ERROR_CODES = (
    "bad_json",  # not JSON, or not a JSON object
    "too_large",  # the line exceeds the server's limit
    "bad_version",  # "v" is not VERSION
    "unknown_op",
    "missing_field",
    "bad_type",  # a field has the wrong JSON type
    "bad_value",  # NaN/inf, a number out of its bounds (MAX_*), too many items, duplicate ids, bad ignore
    "out_of_field",  # a robot's start or target lies off the field
    "over_budget",  # planning took longer than the server's time budget for one request
    "busy",  # the server has as many connections as it takes (sent once, then it closes)
    "internal",  # the planner failed (a bug); the server keeps serving
)
# The bounds of every number in a request (SI units). An SSL Division A field is 12 x 9 m plus
# run-off; robots move at up to ~4 m/s and 6 m/s^2. The bounds leave room above all of that and
# keep a path (points 0.05 m apart) and a reply small: a field side of MAX_FIELD_SIDE_M puts the
# longest straight path at ~570 points.
MAX_FIELD_SIDE_M = 20.0  # field length and width, defense depth and width
MAX_COORDINATE_M = MAX_FIELD_SIDE_M  # |x|, |y| of an obstacle
MAX_OBSTACLE_RADIUS_M = 5.0
MAX_OBSTACLES = 128  # both teams' robots and the ball are 23
MAX_ZONES = 16  # the game state's forbidden rectangles: at most 3 in any state today
MAX_SPEED_M_S = 10.0  # each velocity component, and limits.v_max
MAX_ACCEL_M_S2 = 50.0  # limits.a_max
MAX_DT_S = 1.0
MAX_ROBOTS = ROBOT_COUNT_MAX  # robots per plan_batch; ids are 0..ROBOT_ID_MAX
MAX_ID_INT = 2**53  # a request id: an integer a JSON double holds exactly, or a short string
MAX_ID_CHARS = 128
# The request's "field" object: (wire key, Field attribute). Length and width are required (> 0),
# the defense area's depth and width optional (>= 0, the Field's defaults when left out).
FIELD_WIRE = (
    ("length", "length_m"),
    ("width", "width_m"),
    ("defense_depth", "defense_depth_m"),
    ("defense_width", "defense_width_m"),
)
_FIELD_REQUIRED = ("length", "width")


class RequestError(ValueError):
    """A request that cannot be served; `code` is one of ERROR_CODES."""

    def __init__(self, code: str, message: str, request_id: object = None) -> None:
        super().__init__(message)
        self.code = code
        self.message = message
        self.request_id = request_id


@dataclass
class Request:
    op: str
    request_id: object = None
    field: Field = dataclass_field(default_factory=Field)
    obstacles: np.ndarray = dataclass_field(default_factory=lambda: np.zeros((0, 3)))
    robots: list[PlanRobot] = dataclass_field(default_factory=list)
    limits: Limits | None = None
    dt_s: float = 0.016
    zones: np.ndarray = dataclass_field(default_factory=lambda: np.zeros((0, 4)))


def _get(obj: dict, key: str, where: str) -> object:
    if key not in obj:
        raise RequestError("missing_field", f"{where}{key} is missing")
    return obj[key]


def _number(value: object, where: str, low: float, high: float, low_open: bool = False) -> float:
    """`value` as a float in [low, high] (or (low, high] with `low_open`); compared before it is
    converted, so an integer too large for a float is refused, not an OverflowError."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RequestError("bad_type", f"{where} must be a number")
    if value != value:
        raise RequestError("bad_value", f"{where} must be finite")
    if value < low or value > high or (low_open and value == low):
        side = "(" if low_open else "["
        raise RequestError("bad_value", f"{where} must be in {side}{low:g}, {high:g}]")
    return float(value)


def _point(value: object, where: str, bound: float) -> np.ndarray:
    if not isinstance(value, list) or len(value) != 2:
        raise RequestError("bad_type", f"{where} must be [x, y]")
    return np.array([_number(v, f"{where}[{k}]", -bound, bound) for k, v in enumerate(value)])


def _list(value: object, where: str, most: int, what: str) -> list:
    if not isinstance(value, list):
        raise RequestError("bad_type", f"{where} must be a list")
    if len(value) > most:
        raise RequestError("bad_value", f"{where} lists {len(value)} {what}; at most {most}")
    return value


def _object(value: object, where: str) -> dict:
    if not isinstance(value, dict):
        raise RequestError("bad_type", f"{where} must be an object")
    return value


def _ignore(value: object, where: str, obstacle_count: int, what: str = "obstacles") -> tuple[int, ...]:
    """Indices into the request's obstacles (or zones) that do not apply to this robot."""
    if not isinstance(value, list):
        raise RequestError("bad_type", f"{where} must be a list of indices into {what}")
    for k, index in enumerate(value):
        if isinstance(index, bool) or not isinstance(index, int):
            raise RequestError("bad_type", f"{where}[{k}] must be an integer")
        if not 0 <= index < obstacle_count:
            message = f"{where}[{k}] = {index} is not an index of the {obstacle_count} {what}"
            raise RequestError("bad_value", message)
    if len(set(value)) != len(value):
        raise RequestError("bad_value", f"{where} lists an index twice")
    return tuple(value)


def _robot(value: object, where: str, field_: Field, obstacle_count: int, zone_count: int = 0) -> PlanRobot:
    obj = _object(value, where)
    robot_id = _get(obj, "id", f"{where}.")
    if isinstance(robot_id, bool) or not isinstance(robot_id, int):
        raise RequestError("bad_type", f"{where}.id must be an integer")
    if not 0 <= robot_id <= ROBOT_ID_MAX:
        raise RequestError("bad_value", f"{where}.id must be in 0..{ROBOT_ID_MAX}")
    allow = obj.get("allow_defense_area", False)
    if not isinstance(allow, bool):
        raise RequestError("bad_type", f"{where}.allow_defense_area must be true or false")
    state = PlanRobot(
        robot_id,
        _point(_get(obj, "pos", f"{where}."), f"{where}.pos", MAX_COORDINATE_M),
        _point(_get(obj, "vel", f"{where}."), f"{where}.vel", MAX_SPEED_M_S),
        _point(_get(obj, "target", f"{where}."), f"{where}.target", MAX_COORDINATE_M),
        allow,
        _ignore(obj.get("ignore", []), f"{where}.ignore", obstacle_count),
        _ignore(obj.get("ignore_zones", []), f"{where}.ignore_zones", zone_count, "zones"),
    )
    half_x, half_y = field_.length_m / 2, field_.width_m / 2
    for name in ("pos", "target"):
        x, y = getattr(state, name).tolist()
        if not (-half_x <= x <= half_x and -half_y <= y <= half_y):  # Field.contains, scalar
            raise RequestError("out_of_field", f"{where}.{name} is off the field")
    return state


def _field(value: object) -> Field:
    obj = _object(value, "field")
    sizes = {}
    for wire, name in FIELD_WIRE:
        if wire in _FIELD_REQUIRED:
            value = _get(obj, wire, "field.")
            sizes[name] = _number(value, f"field.{wire}", 0.0, MAX_FIELD_SIDE_M, low_open=True)
        elif wire in obj:
            sizes[name] = _number(obj[wire], f"field.{wire}", 0.0, MAX_FIELD_SIDE_M)
    return Field(**sizes)


def field_message(field_: Field) -> dict[str, float]:
    """A request's "field" object for `field_`: every dimension the planner reads, so that the
    server plans on the caller's field (parsing it gives these dimensions back)."""
    if not isinstance(field_, Field):
        raise TypeError(f"field must be a host_ai.field.Field, not {type(field_).__name__}")
    return {wire: float(getattr(field_, name)) for wire, name in FIELD_WIRE}


_OBSTACLE_BOUNDS = (
    ("x", -MAX_COORDINATE_M, MAX_COORDINATE_M),
    ("y", -MAX_COORDINATE_M, MAX_COORDINATE_M),
    ("r", 0.0, MAX_OBSTACLE_RADIUS_M),
)


_ZONE_KEYS = ("xmin", "ymin", "xmax", "ymax")


def _zones(value: object) -> np.ndarray:
    listed = _list(value, "zones", MAX_ZONES, "zones")
    rows = np.zeros((len(listed), 4))
    for k, item in enumerate(listed):
        obj = _object(item, f"zones[{k}]")
        for col, key in enumerate(_ZONE_KEYS):
            where = f"zones[{k}].{key}"
            rows[k, col] = _number(_get(obj, key, f"zones[{k}]."), where, -MAX_COORDINATE_M, MAX_COORDINATE_M)
        if rows[k, 0] > rows[k, 2] or rows[k, 1] > rows[k, 3]:
            raise RequestError("bad_value", f"zones[{k}] has xmin > xmax or ymin > ymax")
    return rows


def _obstacles(value: object) -> np.ndarray:
    listed = _list(value, "obstacles", MAX_OBSTACLES, "obstacles")
    rows = np.zeros((len(listed), 3))
    for k, item in enumerate(listed):
        obj = _object(item, f"obstacles[{k}]")
        for col, (key, low, high) in enumerate(_OBSTACLE_BOUNDS):
            where = f"obstacles[{k}].{key}"
            rows[k, col] = _number(_get(obj, key, f"obstacles[{k}]."), where, low, high)
    return rows


def parse_request(line: bytes | str) -> Request:
    """One request line -> Request, or RequestError (carrying the request id when it was read)."""
    try:
        message = json.loads(line)
    except (ValueError, UnicodeDecodeError) as exc:  # ValueError: also an integer of > 4300 digits
        raise RequestError("bad_json", f"not JSON: {exc}") from None
    except RecursionError:
        raise RequestError("bad_json", "not JSON: nested deeper than the parser goes") from None
    if not isinstance(message, dict):
        raise RequestError("bad_json", "a request must be a JSON object")
    request_id = _request_id(message.get("id"))
    try:
        return _parse(message, request_id)
    except RequestError as exc:
        exc.request_id = request_id
        raise


def _request_id(value: object) -> object:
    """The id to answer with; an id that cannot be echoed (NaN, a float, a list, 1e400, a long
    string) is refused, and its error reply carries id null."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | str):
        raise RequestError("bad_type", "id must be an integer or a string")
    if isinstance(value, int) and abs(value) > MAX_ID_INT:
        raise RequestError("bad_value", "an integer id must be within +-2**53")
    if isinstance(value, str) and len(value) > MAX_ID_CHARS:
        raise RequestError("bad_value", f"a string id is at most {MAX_ID_CHARS} characters")
    return value


def _parse(message: dict, request_id: object) -> Request:
    version = _get(message, "v", "")
    if isinstance(version, bool) or version != VERSION:
        raise RequestError("bad_version", f"v must be {VERSION}, got {version!r}")
    op = _get(message, "op", "")
    if op not in OPS:
        raise RequestError("unknown_op", f"op must be one of {', '.join(OPS)}, got {op!r}")
    if op in ("ping", "stats"):
        return Request(op, request_id)
    field_ = _field(_get(message, "field", ""))
    obstacles = _obstacles(_get(message, "obstacles", ""))
    zones = _zones(message.get("zones", []))
    limits_obj = _object(_get(message, "limits", ""), "limits")
    limits = Limits(
        _number(_get(limits_obj, "v_max", "limits."), "limits.v_max", 0.0, MAX_SPEED_M_S, True),
        _number(_get(limits_obj, "a_max", "limits."), "limits.a_max", 0.0, MAX_ACCEL_M_S2, True),
    )
    dt_s = _number(_get(message, "dt", ""), "dt", 0.0, MAX_DT_S, low_open=True)
    if op == "plan":
        robots = [_robot(_get(message, "robot", ""), "robot", field_, len(obstacles), len(zones))]
    else:
        listed = _list(_get(message, "robots", ""), "robots", MAX_ROBOTS, "robots")
        robots = [
            _robot(item, f"robots[{k}]", field_, len(obstacles), len(zones)) for k, item in enumerate(listed)
        ]
        ids = [robot.robot_id for robot in robots]
        if len(set(ids)) != len(ids):
            raise RequestError("bad_value", "robot ids in one plan_batch must differ")
    return Request(op, request_id, field_, obstacles, robots, limits, dt_s, zones)


def error_reply(code: str, message: str, request_id: object = None) -> dict:
    return {
        "v": VERSION,
        "id": request_id,
        "ok": False,
        "error": {"code": code, "message": message},
    }


def ok_reply(request_id: object, **fields: object) -> dict:
    return {"v": VERSION, "id": request_id, "ok": True, **fields}


def encode(reply: dict) -> bytes:
    return encode_text(reply) + b"\n"


_MICROMETRES = 1_000_000


def _chunks(rows: list[bytes]) -> np.ndarray:
    """Byte strings of up to four bytes, zero-padded, each packed as one uint32."""
    return np.frombuffer(b"".join(row.ljust(4, b"\0") for row in rows), dtype=np.uint32)


# Text is built from four-byte chunks (three digits or one character, then padding) and a
# parallel mask of the bytes that are kept; one boolean compress then yields the text.
# For 0..999: its three ASCII digits; which are not leading zeros; which are not trailing zeros.
_DIGITS = _chunks([b"%03d" % k for k in range(1000)])
_NOT_LEADING = _chunks([bytes([k >= 100, k >= 10, k >= 1]) for k in range(1000)])
_NOT_TRAILING = _chunks([bytes([k % 1000 > 0, k % 100 > 0, k % 10 > 0]) for k in range(1000)])
_MINUS, _POINT, _OPEN, _COMMA, _CLOSE = _chunks([b"-", b".", b"[", b",", b"]"])
_FIRST, _LAST, _ALL = _chunks([b"\1", b"\0\0\1", b"\1\1\1"])


def _number_chunks(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`values` (M,) rounded to 1e-6 as (M, C) text chunks and (M, C) kept-byte masks: a sign if
    negative, the integer digits without leading zeros, '.', and the six decimals without
    trailing zeros (at least one). Parsed back, each gives `np.round(value, 6)` exactly.
    """
    micro = np.rint(values * _MICROMETRES).astype(np.int64)
    whole, fraction = np.divmod(np.abs(micro), _MICROMETRES)
    count = max(len(str(int(whole.max(initial=0)))) + 2, 3) // 3
    text = np.empty((len(values), count + 4), dtype=np.uint32)
    keep = np.empty_like(text)
    text[:, 0], keep[:, 0] = _MINUS, np.where(micro < 0, _FIRST, 0)
    higher = np.zeros(len(values), dtype=bool)  # a more significant group is not zero
    for column, power in enumerate(range(count - 1, -1, -1), start=1):
        group = whole // 1000**power % 1000
        text[:, column] = _DIGITS[group]
        keep[:, column] = np.where(higher, _ALL, _NOT_LEADING[group])
        higher |= group > 0
    keep[:, count] |= _LAST
    high, low = np.divmod(fraction, 1000)
    text[:, count + 1], keep[:, count + 1] = _POINT, _FIRST
    text[:, count + 2] = _DIGITS[high]
    keep[:, count + 2] = np.where(low > 0, _ALL, _NOT_TRAILING[high]) | _FIRST
    text[:, count + 3], keep[:, count + 3] = _DIGITS[low], _NOT_TRAILING[low]
    return text, keep


def polylines_json(paths: list[np.ndarray]) -> list[bytes]:
    """Each (P, 2) path as the JSON text of `np.round(path, 6).tolist()`: one numpy pass for all
    of them instead of a float repr per coordinate."""
    if not paths:
        return []
    points = np.concatenate(paths).reshape(-1, 2)
    text, keep = _number_chunks(points.reshape(-1))
    width = text.shape[1]
    point_text = np.empty((len(points), 2 * width + 4), dtype=np.uint32)
    point_keep = np.empty_like(point_text)
    x, y = slice(1, width + 1), slice(width + 2, 2 * width + 2)
    point_text[:, x], point_keep[:, x] = text[0::2], keep[0::2]
    point_text[:, y], point_keep[:, y] = text[1::2], keep[1::2]
    for column, chunk in ((0, _OPEN), (width + 1, _COMMA), (-2, _CLOSE), (-1, _COMMA)):
        point_text[:, column], point_keep[:, column] = chunk, _FIRST
    flat = np.compress(point_keep.view(bool).ravel(), point_text.view(np.uint8).ravel()).tobytes()
    # Kept bytes per point: each chunk's mask bytes are 0 or 1, so one multiply adds them up.
    per_point = (point_keep * np.uint32(0x01010101) >> np.uint32(24)).sum(axis=1)
    ends = np.cumsum(per_point)[np.cumsum([len(p) for p in paths]) - 1].tolist()
    starts = [0, *ends[:-1]]
    # Each path's points without the comma after its last one.
    return [b"[" + flat[a : b - 1] + b"]" for a, b in zip(starts, ends, strict=True)]


def encode_plans(request_id: object, plans: list[Plan], elapsed_ms: float, op: str) -> bytes:
    """The encoded reply to `plan` (one plan) or `plan_batch`: the same JSON as
    `encode(ok_reply(request_id, plans=[plan.to_dict() ...], elapsed_ms=...))`."""
    objects = [
        b'{"path":' + path + b"," + encode_text(plan.summary())[1:]
        for plan, path in zip(plans, polylines_json([plan.path for plan in plans]), strict=True)
    ]
    head = encode_text(ok_reply(request_id))[:-1]
    if op == "plan":
        body = b',"plan":' + objects[0]
    else:
        body = b',"plans":[' + b",".join(objects) + b"]"
    return head + body + b',"elapsed_ms":' + encode_text(round(elapsed_ms, 3)) + b"}\n"


def encode_text(value: object) -> bytes:
    return json.dumps(value, separators=(",", ":"), allow_nan=False).encode()
