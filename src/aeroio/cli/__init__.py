"""The ``aeroio`` command. Sub-commands live in small modules and import heavy code lazily."""

from __future__ import annotations

import sys

from aeroio.cli.app import app


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the Typer app; any :class:`aeroio.errors.AeroioError` (and OS-level file
    errors) becomes one line on stderr and exit code 2."""
    from aeroio.errors import AeroioError

    try:
        app(args=argv, prog_name="aeroio")  # usage errors: Typer prints them and exits 2
    except AeroioError as e:
        print(f"aeroio: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"aeroio: error: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("aeroio: interrupted", file=sys.stderr)
        return 130
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
