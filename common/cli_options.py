"""Command-line options checked before anything runs.

Every `tetherkite` sub-command builds its parser with :func:`parser` and gives each option one of
the ``type=`` checks below, so that a bad value ends the command at once, before any flight or
render: exit code 2 and one line on stderr, ``<prog>: <option>: expected <what>, got <value>``,
the form scenario-file errors take (tetherkite.common.config_errors). NaN and infinities are
never accepted where a number is asked for, and sizes, counts and ports are bounded.
"""

from __future__ import annotations

import argparse
import ipaddress
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: local worker processes or parallel runs: two cores' worth to a big machine's
WORKERS = (1, 64)


class OptionParser(argparse.ArgumentParser):
    """argparse with its errors on one line, without the usage block: ``prog: message``."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: {message.removeprefix('argument ')}\n")


def parser(prog: str, description: str, **kwargs: Any) -> OptionParser:
    return OptionParser(prog=prog, description=description, **kwargs)


def _got(text: str) -> str:
    return repr(text) if len(text) <= 40 else repr(text[:37] + "...")


def _fail(expected: str, text: str) -> argparse.ArgumentTypeError:
    return argparse.ArgumentTypeError(f"expected {expected}, got {_got(text)}")


def _num(x: float) -> str:
    return f"{x:g}"


def number(
    low: float | None = None,
    high: float | None = None,
    *,
    above: float | None = None,
    unit: str = "",
) -> Callable[[str], float]:
    """A finite number within ``[low, high]`` (``above``: strictly greater than it)."""
    parts = []
    if above is not None:
        parts.append(f"> {_num(above)}")
    if low is not None:
        parts.append(f">= {_num(low)}")
    if high is not None:
        parts.append(f"<= {_num(high)}")
    expected = "a finite number" + (" " + " and ".join(parts) if parts else "")
    expected += f" {unit}" if unit else ""

    def check(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise _fail(expected, text) from None
        if not (
            math.isfinite(x)
            and (above is None or x > above)
            and (low is None or x >= low)
            and (high is None or x <= high)
        ):
            raise _fail(expected, text)
        return x

    return check


def integer(low: int, high: int) -> Callable[[str], int]:
    """A whole number in ``low..high``."""
    expected = f"a whole number in {low}..{high}"

    def check(text: str) -> int:
        try:
            n = int(text.strip())
        except ValueError:
            raise _fail(expected, text) from None
        if not low <= n <= high:
            raise _fail(expected, text)
        return n

    return check


workers = integer(*WORKERS)


def size(
    smallest: tuple[int, int], largest: tuple[int, int], *, even: bool = True
) -> Callable[[str], tuple[int, int]]:
    """``WIDTHxHEIGHT`` within ``smallest`` .. ``largest`` (both even: yuv420p halves them)."""
    expected = (
        f"{'even ' if even else ''}WIDTHxHEIGHT from {smallest[0]}x{smallest[1]} "
        f"to {largest[0]}x{largest[1]}"
    )

    def check(text: str) -> tuple[int, int]:
        m = re.fullmatch(r"\s*(\d{1,6})\s*[xX]\s*(\d{1,6})\s*", text)
        if not m:
            raise _fail(expected, text)
        w, h = int(m.group(1)), int(m.group(2))
        fits = smallest[0] <= w <= largest[0] and smallest[1] <= h <= largest[1]
        if not fits or (even and (w % 2 or h % 2)):
            raise _fail(expected, text)
        return w, h

    return check


def path(text: str) -> Path:
    """A file or folder name: not empty, no NUL byte (the OS refuses it)."""
    if not text.strip() or "\0" in text:
        raise _fail("a file or folder name", text)
    return Path(text)


def new_file(text: str) -> Path:
    """A file to write at the end of a run, in a folder that exists or can be made (its missing
    folders are made when it is written): checked now, not after the run."""
    p = path(text)
    if p.is_dir():
        raise _fail("a file name, not a folder", text)
    ancestor = p.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise _fail("a file in a folder that exists or can be made", text)
    return p


def host(text: str) -> str:
    """An IP address or a host name to bind."""
    try:
        ipaddress.ip_address(text)
        return text
    except ValueError:
        pass
    if re.fullmatch(r"[A-Za-z0-9](?:[A-Za-z0-9-]{0,62}\.?)*", text) and len(text) <= 253:
        return text
    raise _fail("an IP address or a host name", text)


def port_pair(text: str) -> tuple[int, int]:
    """``OFFBOARD,GCS`` destination ports: OFFBOARD 1..65535, GCS 1..65535 or 0 for none."""
    expected = "two ports OFFBOARD,GCS (OFFBOARD 1..65535, GCS 1..65535 or 0 for none)"
    try:
        a, b = (int(x) for x in text.split(","))
    except ValueError:
        raise _fail(expected, text) from None
    if not (0 < a <= 65535 and 0 <= b <= 65535):
        raise _fail(expected, text)
    return a, b


def address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (or ``PORT`` on loopback), port 0..65535."""
    # here, not at the top: they load pymavlink (0.16 s), which `tetherkite explain` never needs
    from tetherkite.common.endpoint import LinkError, parse_address

    try:
        return parse_address(text)
    except LinkError:
        raise _fail("HOST:PORT with a port in 0..65535", text) from None


def link_url(text: str) -> str:
    """``udpin:HOST:PORT`` or ``udpout:HOST:PORT``, port 0..65535."""
    from tetherkite.common.endpoint import LinkError, parse_url

    try:
        parse_url(text)
    except LinkError:
        raise _fail("udpin:HOST:PORT or udpout:HOST:PORT with a port in 0..65535", text) from None
    return text


def signing_key(text: str) -> str:
    """64 hex digits; the key itself is never echoed (a mistyped secret is nearly the secret)."""
    from tetherkite.common.signing import SigningKeyError, parse_signing_key

    try:
        parse_signing_key(text)
    except SigningKeyError:
        raise argparse.ArgumentTypeError(
            f"expected 64 hex digits (a 32-byte secret), got {len(text)} characters"
            + ("" if len(text) != 64 else " with one that is not a hex digit")
        ) from None
    return text
