"""CANopen (CiA 301) framing: COB-IDs, NMT, SYNC, heartbeat, EMCY, expedited SDO and object variables.

Only what the mower's drives need is here, by hand, over python-can messages. Every object the agent reads or
writes is at most four bytes, so SDO transfers are always *expedited* (the value travels in the request
itself); segmented and block transfers are not implemented and a drive that answers with one gets an error.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

import can

NMT_ID = 0x000
SYNC_ID = 0x080
EMCY_BASE = 0x080
TPDO1_BASE = 0x180
RPDO1_BASE = 0x200
SDO_RESPONSE_BASE = 0x580
SDO_REQUEST_BASE = 0x600
HEARTBEAT_BASE = 0x700


class NmtCommand(IntEnum):
    START = 0x01
    STOP = 0x02
    ENTER_PRE_OPERATIONAL = 0x80
    RESET_NODE = 0x81
    RESET_COMMUNICATION = 0x82


class NmtState(IntEnum):
    """The state byte of a heartbeat message."""

    BOOT_UP = 0x00
    STOPPED = 0x04
    OPERATIONAL = 0x05
    PRE_OPERATIONAL = 0x7F


class SdoAbortCode(IntEnum):
    TIMEOUT = 0x05040000
    COMMAND_NOT_VALID = 0x05040001
    UNSUPPORTED_ACCESS = 0x06010000
    WRITE_ONLY = 0x06010001
    READ_ONLY = 0x06010002
    OBJECT_DOES_NOT_EXIST = 0x06020000
    CANNOT_MAP = 0x06040041
    LENGTH_MISMATCH = 0x06070010
    SUBINDEX_DOES_NOT_EXIST = 0x06090011
    VALUE_OUT_OF_RANGE = 0x06090030
    GENERAL_ERROR = 0x08000000
    WRONG_DEVICE_STATE = 0x08000022


def describe_abort(code: int) -> str:
    try:
        return SdoAbortCode(code).name.lower().replace("_", " ")
    except ValueError:
        return f"abort code 0x{code:08X}"


@dataclass(frozen=True)
class Var:
    """One object-dictionary entry: index, subindex and its ``struct`` format (little-endian)."""

    index: int
    sub: int
    fmt: str

    @property
    def size(self) -> int:
        return struct.calcsize("<" + self.fmt)

    @property
    def key(self) -> tuple[int, int]:
        return (self.index, self.sub)

    def encode(self, value: int) -> bytes:
        return struct.pack("<" + self.fmt, value)

    def decode(self, data: bytes) -> int:
        return struct.unpack("<" + self.fmt, bytes(data[: self.size]))[0]

    def mapping(self) -> int:
        """The 32-bit PDO mapping entry for this variable: index, subindex, length in bits."""
        return (self.index << 16) | (self.sub << 8) | (self.size * 8)

    def at(self, sub: int) -> Var:
        return Var(self.index, sub, self.fmt)

    def __str__(self) -> str:
        return f"0x{self.index:04X}:{self.sub:02X}"


# CiA 301 communication objects used here.
DEVICE_TYPE = Var(0x1000, 0, "I")
ERROR_REGISTER = Var(0x1001, 0, "B")
CONSUMER_HEARTBEAT = Var(0x1016, 1, "I")
"""(producer node id << 16) | timeout in ms: the handshake the drive watches."""
PRODUCER_HEARTBEAT_MS = Var(0x1017, 0, "H")
RPDO1_COB_ID = Var(0x1400, 1, "I")
RPDO1_TRANSMISSION = Var(0x1400, 2, "B")
RPDO1_MAPPING = Var(0x1600, 0, "B")
"""Subindex 0 holds the number of entries; subindex 1..n (format ``I``) hold the entries."""
TPDO1_COB_ID = Var(0x1800, 1, "I")
TPDO1_TRANSMISSION = Var(0x1800, 2, "B")
TPDO1_MAPPING = Var(0x1A00, 0, "B")
PDO_DISABLED = 0x8000_0000
"""Bit 31 of a PDO COB-ID: the PDO is not valid (must be set while its mapping is changed)."""
TRANSMISSION_SYNC = 1
"""Transmission type: a TPDO sent after every SYNC."""
TRANSMISSION_ASYNC = 255
"""Transmission type: an RPDO acted on as soon as it arrives."""


def frame(cob_id: int, data: bytes = b"") -> can.Message:
    return can.Message(arbitration_id=cob_id, data=data, is_extended_id=False)


def nmt(command: NmtCommand, node_id: int = 0) -> can.Message:
    """An NMT command to one node, or to all with ``node_id`` 0."""
    return frame(NMT_ID, bytes([command, node_id]))


def sync() -> can.Message:
    return frame(SYNC_ID)


def heartbeat(node_id: int, state: NmtState) -> can.Message:
    return frame(HEARTBEAT_BASE + node_id, bytes([state]))


def emcy(node_id: int, error_code: int, error_register: int) -> can.Message:
    """An emergency message; error code 0 signals "error reset / no error"."""
    return frame(EMCY_BASE + node_id, struct.pack("<HB5x", error_code, error_register))


EMCY_HEARTBEAT_ERROR = 0x8130
"""Emergency code: a heartbeat the device consumes has stopped (for a drive: the controller's)."""


def parse_emcy(data: bytes) -> tuple[int, int]:
    code, register = struct.unpack("<HB", bytes(data[:3]))
    return code, register


# -- expedited SDO ---------------------------------------------------------------------------------------

_CCS_DOWNLOAD = 0x20
_CCS_UPLOAD = 0x40
_SCS_DOWNLOAD_OK = 0x60
_ABORT = 0x80


@dataclass(frozen=True)
class SdoFrame:
    """A decoded SDO message.

    ``kind``: ``download``, ``upload``, ``download_ok``, ``upload_ok``, ``abort`` or ``unsupported``.
    """

    kind: str
    index: int
    sub: int
    data: bytes = b""
    abort_code: int = 0


def _sdo(cob_id: int, command: int, index: int, sub: int, payload: bytes = b"") -> can.Message:
    return frame(cob_id, struct.pack("<BHB", command, index, sub) + payload.ljust(4, b"\x00"))


def _expedited(base_command: int, size: int) -> int:
    # e=1 (expedited), s=1 (size indicated), n = bytes that do not hold data
    return base_command | ((4 - size) << 2) | 0x03


def sdo_download(node_id: int, var: Var, value: int) -> can.Message:
    """Client request: write ``value`` to ``var`` on ``node_id``."""
    return _sdo(
        SDO_REQUEST_BASE + node_id, _expedited(_CCS_DOWNLOAD, var.size), var.index, var.sub, var.encode(value)
    )


def sdo_upload(node_id: int, var: Var) -> can.Message:
    """Client request: read ``var`` from ``node_id``."""
    return _sdo(SDO_REQUEST_BASE + node_id, _CCS_UPLOAD, var.index, var.sub)


def sdo_download_ok(node_id: int, index: int, sub: int) -> can.Message:
    return _sdo(SDO_RESPONSE_BASE + node_id, _SCS_DOWNLOAD_OK, index, sub)


def sdo_upload_ok(node_id: int, index: int, sub: int, data: bytes) -> can.Message:
    return _sdo(SDO_RESPONSE_BASE + node_id, _expedited(_CCS_UPLOAD, len(data)), index, sub, data)


def sdo_abort(cob_id: int, index: int, sub: int, code: int) -> can.Message:
    return _sdo(cob_id, _ABORT, index, sub, struct.pack("<I", code))


def parse_sdo(data: bytes, *, from_server: bool) -> SdoFrame:
    """Decode an SDO request (``from_server=False``) or response (``from_server=True``)."""
    data = bytes(data).ljust(8, b"\x00")
    command, index, sub = struct.unpack("<BHB", data[:4])
    if command == _ABORT:
        return SdoFrame("abort", index, sub, abort_code=struct.unpack("<I", data[4:8])[0])
    top = command & 0xE0
    expedited_size = 4 - ((command >> 2) & 0x03) if command & 0x03 == 0x03 else 4
    if not from_server and top == _CCS_DOWNLOAD:
        if not command & 0x02:
            return SdoFrame("unsupported", index, sub)
        return SdoFrame("download", index, sub, data[4 : 4 + expedited_size])
    if not from_server and top == _CCS_UPLOAD:
        return SdoFrame("upload", index, sub)
    if from_server and command == _SCS_DOWNLOAD_OK:
        return SdoFrame("download_ok", index, sub)
    if from_server and top == _CCS_UPLOAD and command & 0x02:
        return SdoFrame("upload_ok", index, sub, data[4 : 4 + expedited_size])
    return SdoFrame("unsupported", index, sub)
