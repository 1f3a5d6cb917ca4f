"""Splitting a byte stream into NMEA sentences and parsing them with pynmeagps, never raising.

Receivers and radio links produce broken input: bad checksums, truncated sentences, line noise, fields that
are empty or not numbers. :class:`NmeaStream` turns every line into either a parsed message or an
:class:`NmeaError` saying what was wrong; garbage between sentences is skipped and a line without an end is
dropped once it exceeds the NMEA maximum length.
"""

from __future__ import annotations

from dataclasses import dataclass

from pynmeagps import NMEAMessage, NMEAReader
from pynmeagps.exceptions import NMEAMessageError, NMEAParseError, NMEAStreamError, NMEATypeError

MAX_SENTENCE = 128  # NMEA 0183 allows 82 characters; some receivers' proprietary sentences run longer


@dataclass(frozen=True)
class NmeaError:
    reason: str
    raw: bytes


def parse_sentence(line: bytes) -> NMEAMessage | NmeaError:
    """Parse one sentence (with or without CR LF); the checksum is required and checked."""
    raw = line.strip()
    if not raw.startswith(b"$"):
        return NmeaError("not an NMEA sentence (no leading '$')", raw[:MAX_SENTENCE])
    if len(raw) > MAX_SENTENCE:
        return NmeaError(f"sentence longer than {MAX_SENTENCE} bytes", raw[:MAX_SENTENCE])
    if len(raw) < 6 or raw[-3:-2] != b"*":
        return NmeaError("truncated sentence or missing checksum", raw)
    try:
        raw.decode("ascii")
    except UnicodeDecodeError:
        return NmeaError("non-ASCII bytes in sentence", raw)
    try:
        msg = NMEAReader.parse(raw + b"\r\n")
    except NMEAParseError as exc:
        return NmeaError(f"parse error: {exc}", raw)
    except (NMEAMessageError, NMEATypeError, NMEAStreamError, ValueError, TypeError, IndexError) as exc:
        return NmeaError(f"malformed fields: {exc}", raw)
    if msg is None:
        return NmeaError("unparseable sentence", raw)
    return msg


class NmeaStream:
    """Incremental line splitter and parser: ``feed(bytes)`` returns the messages and errors it completed."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.messages = 0
        self.errors = 0
        self.last_error: NmeaError | None = None

    def feed(self, data: bytes) -> list[NMEAMessage | NmeaError]:
        self._buf.extend(data)
        out: list[NMEAMessage | NmeaError] = []
        while True:
            nl = self._buf.find(b"\n")
            if nl < 0:
                break
            line = bytes(self._buf[: nl + 1])
            del self._buf[: nl + 1]
            start = line.rfind(b"$")
            if start < 0:
                if line.strip():
                    out.append(NmeaError("garbage bytes without a sentence", line.strip()[:MAX_SENTENCE]))
                continue
            out.append(parse_sentence(line[start:]))
        if len(self._buf) > MAX_SENTENCE:
            start = self._buf.rfind(b"$")
            dropped = bytes(self._buf[: start if start > 0 else len(self._buf)])
            del self._buf[: start if start > 0 else len(self._buf)]
            if len(self._buf) > MAX_SENTENCE:
                dropped += bytes(self._buf)
                self._buf.clear()
            out.append(NmeaError("line too long without an end; dropped", dropped[:MAX_SENTENCE]))
        for item in out:
            if isinstance(item, NmeaError):
                self.errors += 1
                self.last_error = item
            else:
                self.messages += 1
        return out
