"""Command-line options shared by several commands."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

FormatOpt = Annotated[str | None, typer.Option(
    "--format", "-f", help="Reader to use (default: detected from the file).")]
ShippedModelOpt = Annotated[str | None, typer.Option(
    "--model", "-m", help="Shipped model name (`aeroio models`) or checkpoint (.pt); default: "
    "the shipped aiio-sim.")]
MappingOpt = Annotated[Path | None, typer.Option(
    "--mapping", help="TOML column mapping for the generic CSV reader (docs/formats.md).")]
MaxImuGapOpt = Annotated[float | None, typer.Option(
    "--max-imu-gap", help="Longest IMU gap bridged by interpolation, s; longer gaps split a "
    "flight-controller log and its longest part is read (default: 0.05, flight-controller "
    "logs 0.4).")]
SessionOpt = Annotated[int | None, typer.Option(
    "--session", help="Session of a file that holds several (blackbox logs; from 1; default "
    "the longest).")]


def read_input(path, fmt: str | None = None, max_imu_gap: float | None = None,
               session: int | None = None, parts: bool = False, **kw):
    """The flight log at ``path`` as every command reads it (``--format``, ``--max-imu-gap``,
    ``--session``); ``parts``: the list of the parts IMU gaps split it into
    (:func:`aeroio.readers.read_parts`)."""
    from aeroio.errors import AeroioError
    from aeroio.log.clean import GapPolicy
    from aeroio.readers import read_log

    if max_imu_gap is not None and not max_imu_gap > 0:
        raise AeroioError(f"--max-imu-gap must be > 0 s, got {max_imu_gap}")
    if session is not None and session < 1:
        raise AeroioError(f"--session counts from 1, got {session}")
    policy = kw.pop("policy", None)
    if max_imu_gap is not None:
        import dataclasses

        policy = dataclasses.replace(policy or GapPolicy(), imu=max_imu_gap)
    if parts:
        from aeroio.readers import read_parts

        return read_parts(path, fmt, policy=policy, session=session, **kw)
    return read_log(path, fmt, policy=policy, session=session, **kw)


def recommended_model(flight) -> str:
    """The shipped model ``aeroio inspect`` recommends for ``flight``, said (what ``run`` and
    ``replay`` take without ``-m``)."""
    from aeroio.models.recommend import recommend
    from aeroio.models.shipped import available

    rec = recommend(flight, available())
    typer.echo(f"model: {rec.model} (recommended for this log: {rec.why}; -m to choose)")
    return rec.model


def parse_outage(text: str | None) -> tuple[float, float] | None:
    """``--gps-outage T0[:T1]`` as (T0, T1) s (T1 = inf without one); a one-line error naming the
    option otherwise."""
    if text is None:
        return None
    from aeroio.errors import AeroioError

    try:
        vals = [float(p) for p in text.replace(",", ":").split(":")]
    except ValueError:
        vals = []
    if len(vals) not in (1, 2) or not all(abs(v) < float("inf") for v in vals[:1]) \
            or any(v != v for v in vals):
        raise AeroioError(f"--gps-outage {text!r}: give T0 or T0:T1, seconds on the log's "
                          "clock")
    t0, t1 = vals[0], vals[1] if len(vals) == 2 else float("inf")
    if not t1 > t0:
        raise AeroioError(f"--gps-outage {text!r}: T1 must come after T0")
    return t0, t1


def field_docs(cls) -> dict[str, str]:
    """The attribute docstrings of a dataclass (the string after each field), by field name:
    one definition of every option's meaning, for the CLI's help as for the API's."""
    import ast
    import inspect
    import itertools
    import textwrap

    node = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0]
    assert isinstance(node, ast.ClassDef)
    body = node.body
    out = {}
    for a, b in itertools.pairwise(body):
        if (isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name)
                and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant)
                and isinstance(b.value.value, str)):
            out[a.target.id] = " ".join(b.value.value.split())
    return out


FILTER_CONFIG_HELP = "TOML file of FilterConfig fields (over the model's settings)."
PANEL = "Filter (default: the model's tuned settings, `aeroio tune`; else FilterConfig's)"


def filter_options(func):
    """Give a command one ``--option`` per :class:`~aeroio.filter.config.FilterConfig` field
    (help from the field's docstring; booleans as ``--x/--no-x``, three-vectors as three
    numbers) and ``--filter-config FILE.toml``. The command receives them as one keyword
    argument, ``filter_settings``: a function of a checkpoint (or None) that returns the model's
    tuned settings, then the file's fields, then the options given."""
    import dataclasses
    import functools
    import inspect

    from aeroio.filter.config import FilterConfig

    docs = field_docs(FilterConfig)
    kinds = {"float": float, "int": int, "bool": bool, "Vec3": tuple[float, float, float]}
    new = [inspect.Parameter("filter_config", inspect.Parameter.KEYWORD_ONLY, default=None,
                             annotation=Annotated[Path | None, typer.Option(
                                 "--filter-config", help=FILTER_CONFIG_HELP,
                                 rich_help_panel=PANEL)])]
    names = []
    for f in dataclasses.fields(FilterConfig):
        typ = kinds[str(f.type)]
        names.append(f.name)
        flag = f.name.replace("_", "-")
        opt = (typer.Option(f"--{flag}/--no-{flag}", help=docs[f.name], rich_help_panel=PANEL)
               if typ is bool else typer.Option(help=docs[f.name], rich_help_panel=PANEL))
        new.append(inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=None,
                                     annotation=Annotated[typ | None, opt]))
    import typing

    sig = inspect.signature(func)
    hints = typing.get_type_hints(func, include_extras=True)  # the command module's names
    own = [p.replace(annotation=hints.get(p.name, p.annotation))
           for p in sig.parameters.values() if p.name != "filter_settings"]
    clash = {p.name for p in own} & {p.name for p in new}
    if clash:
        raise TypeError(f"{func.__name__}: options {sorted(clash)} clash with FilterConfig")

    @functools.wraps(func)
    def wrapper(*args, **kw):
        say_if_compiling()
        given = {k: kw.pop(k) for k in names}
        config_file = kw.pop("filter_config")
        return func(*args, filter_settings=lambda ck: filter_overrides(ck, config_file, **given),
                    **kw)

    wrapper.__signature__ = sig.replace(parameters=own + new, return_annotation=None)
    wrapper.__annotations__ = {p.name: p.annotation for p in own + new}
    return wrapper


def say_if_compiling() -> None:
    """Say that this run compiles the filter's kernels (a minute) when numba's cache lacks them
    (:mod:`aeroio.filter.jit`; ``make install`` fills it)."""
    from aeroio.filter.jit import COMPILING, compiled

    if not compiled():
        typer.echo(COMPILING, err=True)


def filter_overrides(checkpoint, config_file: Path | None = None, **options):
    """The filter settings of ``checkpoint`` (tuned, else defaults), then the fields of
    ``config_file``, then the ``options`` that were given (None: not given)."""
    from dataclasses import asdict

    from aeroio.errors import AeroioError
    from aeroio.filter.config import FilterConfig
    from aeroio.filter.settings import filter_config

    cfg = filter_config(checkpoint)
    if config_file is not None:
        from aeroio.files import read_toml

        d = read_toml(config_file, "filter config")
        try:
            cfg = FilterConfig.from_dict({**asdict(cfg), **d})
        except (AeroioError, TypeError) as e:
            raise AeroioError(f"{config_file}: {e}") from None
    changes = {k: v for k, v in options.items() if v is not None}
    return FilterConfig.from_dict({**asdict(cfg), **changes}) if changes else cfg


def require_positive(**values: float) -> None:
    """Each ``--name value`` must be a finite number > 0 (a usage error, exit 2, otherwise)."""
    import math

    for name, v in values.items():
        if not (math.isfinite(v) and v > 0):
            raise typer.BadParameter(f"must be > 0, got {v}",
                                     param_hint=f"--{name.replace('_', '-')}")


def host_port(value: str, option: str) -> tuple[str, int]:
    """``HOST:PORT`` → (host, port), or a usage error naming ``option``."""
    host, sep, port = value.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise typer.BadParameter(f"{value!r} is not HOST:PORT (e.g. 127.0.0.1:9870)",
                                 param_hint=option)
    return host, int(port)
