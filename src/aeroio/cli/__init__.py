"""The ``aeroio`` command. Sub-commands live in small modules and import heavy code lazily."""

from __future__ import annotations

import sys

from aeroio.cli.app import app


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the Typer app; any :class:`aeroio.errors.AeroioError` (and OS-level file
    errors) becomes one line on stderr and exit code 2."""
    from aeroio.errors import AeroioError

    try:
        app(args=argv, standalone_mode=False)
    except AeroioError as e:
        print(f"aeroio: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"aeroio: error: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("aeroio: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # click's own usage errors
        import click

        if isinstance(e, click.exceptions.ClickException):
            e.show()
            return 2
        if isinstance(e, click.exceptions.Exit):
            return e.exit_code
        if isinstance(e, click.exceptions.Abort):
            return 130
        raise
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
