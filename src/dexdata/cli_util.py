"""Small helpers shared by the ``python -m dexdata.<stage>`` entry points that rules call."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from typing import Any, Callable


def json_arg(text: str) -> Any:
    """argparse type: a JSON value given on the command line."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise argparse.ArgumentTypeError(f"not valid JSON: {e}") from e


def setup_logging(verbose: bool = True) -> logging.Logger:
    logging.basicConfig(
        level=logging.INFO if verbose else logging.WARNING, stream=sys.stderr,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    return logging.getLogger("dexdata")


def run_main(main: Callable[[list[str] | None], int], argv: list[str] | None = None) -> None:
    """Run an entry point; a DexdataError becomes one clear line on stderr and exit code 1."""
    from dexdata.errors import DexdataError

    try:
        sys.exit(main(argv))
    except DexdataError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
