"""bincode 2 (`config::standard()`) reading and writing, the subset rulesim's messages use.

Integers (lengths and enum variant indices included) are varints: a value below 251 is one
byte, else a tag 251/252/253/254 followed by the value as little-endian u16/u32/u64/u128.
`f64` is 8 bytes little-endian, `bool` one byte, `String`/`Vec` a varint length then the
items, `Option` a byte 0/1 then the value, structs their fields in order (schemas/WIRE.md).
"""

import struct
from typing import Any, Callable, List, Optional, TypeVar

T = TypeVar("T")

_WIDTH = {251: 2, 252: 4, 253: 8, 254: 16}


class DecodeError(ValueError):
    """A message that is not what its type says (too short, bad tag, bad UTF-8)."""


class Reader:
    """Reads bincode values from a buffer, front to back."""

    def __init__(self, buf: bytes) -> None:
        self.buf = bytes(buf)
        self.pos = 0

    def _take(self, n: int) -> bytes:
        if self.pos + n > len(self.buf):
            raise DecodeError(
                f"message ends at byte {len(self.buf)}, {n} more bytes expected at {self.pos}"
            )
        b = self.buf[self.pos : self.pos + n]
        self.pos += n
        return b

    def varint(self) -> int:
        tag = self._take(1)[0]
        if tag < 251:
            return tag
        if tag not in _WIDTH:
            raise DecodeError(f"bad varint tag {tag} at byte {self.pos - 1}")
        return int.from_bytes(self._take(_WIDTH[tag]), "little")

    def f64(self) -> float:
        return float(struct.unpack("<d", self._take(8))[0])

    def bool(self) -> bool:
        b = self._take(1)[0]
        if b > 1:
            raise DecodeError(f"bad bool {b} at byte {self.pos - 1}")
        return b == 1

    def bytes(self) -> bytes:
        return self._take(self.varint())

    def string(self) -> str:
        at = self.pos
        raw = self.bytes()
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError as e:
            raise DecodeError(f"string at byte {at} is not UTF-8: {e}") from e

    def option(self, read: Callable[[], T]) -> Optional[T]:
        tag = self._take(1)[0]
        if tag == 0:
            return None
        if tag == 1:
            return read()
        raise DecodeError(f"bad option tag {tag} at byte {self.pos - 1}")

    def seq(self, read: Callable[[], T]) -> List[T]:
        return [read() for _ in range(self.varint())]

    def end(self) -> None:
        """Refuses bytes after the message (as the Rust decoder does)."""
        if self.pos != len(self.buf):
            raise DecodeError(f"{len(self.buf) - self.pos} trailing bytes after byte {self.pos}")


class Writer:
    """Appends bincode values to a buffer."""

    def __init__(self) -> None:
        self.out = bytearray()

    def varint(self, v: int) -> "Writer":
        if v < 0:
            raise ValueError(f"unsigned integer expected, got {v}")
        if v < 251:
            self.out.append(v)
            return self
        for tag, width in ((251, 2), (252, 4), (253, 8), (254, 16)):
            if v < 1 << (8 * width):
                self.out.append(tag)
                self.out += v.to_bytes(width, "little")
                return self
        raise ValueError(f"integer {v} too large")

    def f64(self, v: float) -> "Writer":
        self.out += struct.pack("<d", v)
        return self

    def bool(self, v: bool) -> "Writer":
        self.out.append(1 if v else 0)
        return self

    def string(self, s: str) -> "Writer":
        b = s.encode("utf-8")
        self.varint(len(b))
        self.out += b
        return self

    def option(self, v: Any, write: Callable[[Any], "Writer"]) -> "Writer":
        if v is None:
            self.out.append(0)
        else:
            self.out.append(1)
            write(v)
        return self

    def finish(self) -> bytes:
        return bytes(self.out)
