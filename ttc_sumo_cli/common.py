"""What the commands share: the parser and its help layout, one-line errors, output checks
made before any work, the metrics table and JSON written atomically."""

from __future__ import annotations

import argparse
import fcntl
import json
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn

from ttc_sumo.atomic_files import atomic_path
from ttc_sumo.envs.metrics import METRIC_FIELDS

PROG = "ttc-sumo"


def fail(message: object) -> int:
    """Print ``ttc-sumo: error: MESSAGE`` (one line) and return the exit code 2."""
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return 2


class DefaultsFormatter(argparse.HelpFormatter):
    """Shows an option's default unless it has none or its help already says it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        unset = action.default is None or action.default is False or action.default == argparse.SUPPRESS
        if unset or "default" in text or not action.option_strings:
            return text
        return f"{text} (default: %(default)s)" if text else "default: %(default)s"


class CliParser(argparse.ArgumentParser):
    """argparse, with its errors on one line (``prog: error: ... (see prog --help)``, exit 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def add_command(sub: argparse._SubParsersAction, name: str, help: str) -> CliParser:
    """A subcommand's parser, its defaults shown in its help."""
    parser: CliParser = sub.add_parser(name, formatter_class=DefaultsFormatter, help=help)
    return parser


def seed(text: str) -> int:
    """``--seed``: SUMO and numpy take seeds in 0..2**31-1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 0 <= value < 2**31 - 1_000_000:
        raise argparse.ArgumentTypeError(f"{value} is out of range: give 0 <= SEED < 2**31 - 10**6")
    return value


def check_output_file(flag: str, path: str | Path | None) -> None:
    """Refuse, before any work, an output file that could not be written: a directory, or
    below an existing file."""
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{flag} {path}: is a directory; give a file name")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ValueError(f"{flag} {path}: {parent} is a file, not a directory")
            break


def check_output_dir(flag: str, path: str | Path | None) -> None:
    """Refuse, before any work, an output directory that is a file (or below one)."""
    if path is None:
        return
    for p in (Path(path), *Path(path).parents):
        if p.exists():
            if not p.is_dir():
                raise ValueError(f"{flag} {path}: {p} is a file, not a directory")
            break


@contextmanager
def only_writer(flag: str, out: Path, command: str) -> Iterator[None]:
    """Hold ``out/.lock`` while writing there: a second run on the same directory would
    interleave its rows (refused in one line naming ``flag``)."""
    with (out / ".lock").open("a") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ValueError(f"{flag} {out}: another {command} is writing there") from None
        yield


def check_outputs(args: argparse.Namespace, one_episode: bool = False) -> None:
    """The outputs of ``run``, ``eval`` and (``one_episode``) ``replay``: ``--json``,
    ``--save-trace`` (a directory of traces, or replay's one file), ``--sumo-output``, ``--record``."""
    check_output_file("--json", getattr(args, "json", None))
    _check_trace(args.save_trace, args.command, one_episode)
    if args.save_trace is not None and getattr(args, "reset", None) == "fast":
        raise ValueError(
            "--save-trace records episodes that replay --trace re-runs one at a time, which --reset fast "
            "cannot reproduce after the first episode: drop --reset fast"
        )
    check_output_dir("--sumo-output", args.sumo_output)
    record = getattr(args, "record", None)
    check_output_dir("--record", record)
    if record is not None and Path(record).is_dir() and any(Path(record).glob("frame_*.png")):
        raise ValueError(f"--record {record}: holds the frames of an earlier recording; give a new or empty directory")


def _check_trace(trace: str | None, command: str, one_episode: bool) -> None:
    if one_episode:  # one episode: one file
        check_output_file("--save-trace", trace)
    elif trace is not None and Path(trace).suffix == ".jsonl":
        raise ValueError(
            f"--save-trace {trace}: {command} writes one trace per episode (episode_<k>.jsonl) "
            "into a directory; give a directory (replay --save-trace takes a .jsonl file)"
        )
    else:
        check_output_dir("--save-trace", trace)


def metrics_table(rows: list[tuple[str, dict[str, float]]]) -> str:
    """One line per episode (its label, then :data:`METRIC_FIELDS`), under a header."""
    head = f"{'episode':>8} " + " ".join(f"{f:>13}" for f in METRIC_FIELDS)
    lines = [head, "-" * len(head)]
    for label, m in rows:
        lines.append(f"{label:>8} " + " ".join(_cell(m.get(f, 0)) for f in METRIC_FIELDS))
    return "\n".join(lines)


def _cell(v: float) -> str:
    return f"{v:>13.2f}" if isinstance(v, float) and not float(v).is_integer() else f"{v:>13g}"


def write_json_atomically(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename (never half a file)."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2) + "\n")
