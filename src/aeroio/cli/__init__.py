"""The ``aeroio`` command. Sub-commands live in small modules and import heavy code lazily."""

from __future__ import annotations

import sys

from aeroio.cli.app import app


def _usage_errors() -> tuple[type[Exception], type[Exception]]:
    """Click's UsageError (the base of Typer's public BadParameter, whichever Click Typer runs
    on) and Typer's Abort."""
    import typer

    usage = next((c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError"),
                 typer.BadParameter)
    return usage, typer.Abort


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the Typer app; any :class:`aeroio.errors.AeroioError`, usage error (an
    unknown option, a missing argument, a value of the wrong type) and OS-level file error
    becomes one line on stderr and exit code 2."""
    from aeroio.errors import AeroioError

    UsageError, Abort = _usage_errors()

    try:
        code = app(args=argv, prog_name="aeroio", standalone_mode=False)
        return code if isinstance(code, int) else 0
    except UsageError as e:
        ctx = getattr(e, "ctx", None)
        where = ctx.command_path if ctx is not None else "aeroio"
        said = e.format_message()  # type: ignore[attr-defined]
        print(f"{where}: error: {said} (see {where} --help)".replace("\n", " "), file=sys.stderr)
        return 2
    except Abort:
        print("aeroio: interrupted", file=sys.stderr)
        return 130
    except AeroioError as e:
        print(f"aeroio: error: {e}", file=sys.stderr)
        return 2
    except (FileExistsError, NotADirectoryError) as e:  # mkdir where a file is in the way
        from pathlib import Path

        path = Path(e.filename or "")
        block = next((p for p in (path, *path.parents) if p.exists() and not p.is_dir()), path)
        print(f"aeroio: error: {block}: is a file, in the way of the folder {path} to write "
              "(-o names a folder here)", file=sys.stderr)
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
