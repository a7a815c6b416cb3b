"""``usblkit scenario list | show NAME | validate FILE``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from usblkit.cli import _common as c


@c.guarded
def scenario_list(fmt: c.FormatOpt = c.OutputFormat.table) -> None:
    """List the scenario presets shipped with usblkit."""
    from usblkit.scenario.presets import list_presets, preset_description

    names = list_presets()
    if fmt is c.OutputFormat.json:
        typer.echo(c.dumps([{"name": n, "description": preset_description(n)} for n in names]))
        return
    for n in names:
        c.stdout.print(f"[bold]{n}[/bold]  {preset_description(n)}")


@c.guarded
def scenario_show(
    name: Annotated[str, typer.Argument(help="Preset name or TOML file.")],
    fmt: c.FormatOpt = c.OutputFormat.table,
) -> None:
    """Print a scenario: the preset's TOML with its comments, or the validated content as JSON."""
    from usblkit.scenario import list_presets, load_scenario, preset_text

    sc = load_scenario(name)
    if fmt is c.OutputFormat.json:
        typer.echo(c.dumps(sc.to_dict()))
    elif name in list_presets() and not Path(name).exists():
        typer.echo(preset_text(name), nl=False)
    else:
        typer.echo(Path(name).read_text(encoding="utf-8"), nl=False)


@c.guarded
def scenario_validate(
    file: Annotated[Path, typer.Argument(help="Scenario TOML file to check.")],
) -> None:
    """Check a scenario file; exit 0 when valid, 2 with the first problem otherwise."""
    from usblkit.scenario import load_scenario

    sc = load_scenario(file if file.suffix == ".toml" or file.exists() else str(file))
    c.stdout.print(
        f"{file}: valid ({len(sc.auvs)} AUVs, SL = {sc.sonar.source_level:g} dB, "
        f"f = {sc.sonar.frequency / 1e3:g} kHz)"
    )
