"""What every benchmark script does with its Markdown report: the machine line, print, write."""

import argparse
import datetime
import os
import platform
import sys
from typing import Callable, Optional, Sequence

import numpy as np

#: The repository's root (this file is in ``bench/``).
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def machine_line() -> str:
    """Describe when and on what a timing was taken (date, Python, numpy, cores, BLAS, GC)."""
    return (f'Date (UTC): {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M}; '
            f'Python {platform.python_version()}, numpy {np.__version__}, '
            f'{platform.machine()}, {os.cpu_count()} cores (shared with other jobs); '
            f'OPENBLAS_NUM_THREADS={os.environ.get("OPENBLAS_NUM_THREADS")}; GC paused.')


def publish(text: str, path: str) -> None:
    """Print ``text`` and write it to ``path``, creating its directory."""
    print(text)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(text)


def command_line(script: str, arguments: Optional[Sequence[str]] = None,
                 environment: str = 'OPENBLAS_NUM_THREADS=1') -> str:
    """Return the command that ran a benchmark, for its report.

    It is ``environment``, ``.venv/bin/python bench/<script>`` and ``arguments`` (default:
    this process's), empty parts left out.
    """
    arguments = sys.argv[1:] if arguments is None else list(arguments)
    parts = [environment, '.venv/bin/python', f'bench/{os.path.basename(script)}', *arguments]
    return ' '.join(part for part in parts if part)


def report_parser(doc: str, report: str) -> argparse.ArgumentParser:
    """Return a benchmark's argument parser: described by ``doc``'s first line, with ``--output``.

    ``--output`` is where the report goes, ``bench/results/<report>`` by default.
    """
    arguments = argparse.ArgumentParser(description=doc.split('\n', 1)[0])
    arguments.add_argument('--output', default=os.path.join(ROOT, 'bench', 'results', report),
                           help='where to write the Markdown report')
    return arguments


def positive(kind: type = int, allow_zero: bool = False) -> Callable[[str], float]:
    """Return an argparse ``type``: the text as ``kind``, refused unless > 0 (>= 0 with zero)."""
    def parse(text: str) -> float:
        value = kind(text)
        if not (value >= 0 if allow_zero else value > 0):
            raise argparse.ArgumentTypeError(
                f'must be {">=" if allow_zero else ">"} 0, got {text}')
        return value
    return parse
