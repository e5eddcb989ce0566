"""The options' types (every numeric option bounded on both sides, files and folders checked before any
work) and the one-line parser; stdout kept for JSON while libraries print."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
from pathlib import Path


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(2)


def number(kind, least: float, most: float, open_below: bool = False):
    """An option's value of `kind` in [least, most] ((least, most] if `open_below`): every numeric option
    is bounded on both sides, so no typo reaches arithmetic that overflows or work that never ends."""
    noun = "an integer" if kind is int else "a number"

    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not {noun}: {text!r}") from None
        if value != value or (value <= least if open_below else value < least) or value > most:
            side = "(" if open_below else "["
            raise argparse.ArgumentTypeError(f"must lie in {side}{least:g}, {most:g}], got {text}")
        return value

    return parse


def positive(kind, most: float):
    return number(kind, 0, most, open_below=True)


def nonnegative(kind, most: float):
    return number(kind, 0, most)


def origin(text: str) -> tuple[float, float, float]:
    """LAT,LON[,ALT]: degrees, degrees, metres above mean sea level."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected LAT,LON[,ALT] in numbers") from None
    if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected LAT,LON[,ALT]")
    if not -90 <= values[0] <= 90 or not -180 <= values[1] <= 180:
        raise argparse.ArgumentTypeError(
            f"{text!r}: latitude within ±90°, longitude within ±180°, in that order"
        )
    return (values[0], values[1], values[2] if len(values) == 3 else 0.0)


def folder(text: str) -> str:
    """A folder to write into: made if missing, but its parent must exist (checked before any work)."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a file, not a folder")
    if not path.resolve().parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: no such folder {str(path.parent)!r}")
    return text


def tiles(text: str) -> str:
    """A base-map tile URL (http or https, with {z}, {x} and {y}) or `none`."""
    if text == "none":
        return text
    if not text.startswith(("http://", "https://")) or not all(k in text for k in ("{z}", "{x}", "{y}")):
        raise argparse.ArgumentTypeError(f"{text!r}: an http(s) URL with {{z}}, {{x}} and {{y}}, or none")
    return text


def scheduler(text: str) -> str:
    """A Dask scheduler address: [tcp:// or tls://]HOST:PORT."""
    import re

    match = re.fullmatch(r"(?:(?:tcp|tls)://)?([A-Za-z0-9.\-]+|\[[0-9A-Fa-f:]+\]):(\d{1,5})", text)
    if match is None or not 0 < int(match.group(2)) < 65536:
        raise argparse.ArgumentTypeError(f"{text!r}: a scheduler address tcp://HOST:PORT is needed")
    return text


def output_file(*suffixes: str):
    """A file to write: its folder must exist (checked before any work), its suffix one of `suffixes`, and
    it is no symbolic link (a write would land on whatever file the link names, an input file too)."""

    def parse(text: str) -> str:
        path = Path(text)
        if suffixes and path.suffix.lower() not in suffixes:
            raise argparse.ArgumentTypeError(f"{text}: the file name must end in {' or '.join(suffixes)}")
        if path.is_symlink():
            raise argparse.ArgumentTypeError(f"{text}: is a symbolic link; name the file itself")
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{text}: is a folder, not a file")
        if not path.resolve().parent.is_dir():
            raise argparse.ArgumentTypeError(f"{text}: no such folder {str(path.parent)!r}")
        return text

    return parse


RESULTS = dict(metavar="DIR", help="results folder (default: ./results, or $UAVBENCH_RESULTS)")  # --results
MAX_MAP_SIDE = 1e5  # m: a generated map is at most 100 km a side (its 1-m grid is then refused by memory)


def map_size(text: str) -> tuple[float, float]:
    parts = text.lower().replace("×", "x").split("x")
    try:
        w, h = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH in metres, e.g. 100x80, got {text!r}") from None
    if not (1 <= w <= MAX_MAP_SIDE and 1 <= h <= MAX_MAP_SIDE):  # NaN fails too
        raise argparse.ArgumentTypeError(f"map sides must lie in [1, {MAX_MAP_SIDE:g}] m, got {text!r}")
    return w, h


def param(text: str) -> tuple[str, object]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


@contextlib.contextmanager
def library_output_to_stderr():
    """While solvers run, whatever a library prints (banners, logs, even from C) goes to stderr, so
    that stdout carries one JSON document."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
