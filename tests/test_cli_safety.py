"""Data safety of every writing command: nothing of the user's is ever lost.

The rules live in one helper, ``usblkit/cli/_output.py`` (:class:`OutputTarget` for ``--out``
folders, :class:`PlotTarget` for single files), which every writing command calls. They are
tested once, thoroughly, through the cheapest writing command (``formation``, under a second):

* a new ``--out`` folder gets the outputs and a manifest; a re-run replaces them in place, a
  file the user put into that folder meanwhile survives, and an output the user edited is
  refused rather than replaced; a re-run removes only its own files that it no longer writes;
* ``--out .``, ``--out`` a user's folder, ``--out FILE`` are refused (exit 2, one line) and change
  nothing (tests/test_cli_fuzz.py, for every writing command); with ``--force`` the user's folder
  gets usblkit's files next to the user's, whose bytes are unchanged, and a name clash is still
  refused;
* Ctrl-C mid-run (in-process: the computation raises KeyboardInterrupt), while the outputs are
  staged, and at 0.1 s (a real SIGINT to a subprocess) exit 130 with one line and leave the
  previous output byte for byte (or, for a new folder, nothing at all);
* Ctrl-C during the final renames is held back until they are done: exit 130, and the folder
  holds the complete new output that its manifest describes.

Then one smoke test per writing command (``reproduce``, ``simulate`` with and without a field
log, ``plan``, ``montecarlo``, ``fim-map``, ``formation``, ``link-budget``, ``sweep``,
``error-budget``, ``track``, ``compare-guidance``, ``calibrate``; cheap settings) shows that it
goes through the helper: a user's folder is refused before any computation, ``--force`` writes
through :meth:`OutputTarget.staging` exactly the files its manifest lists, next to the user's,
and Ctrl-C mid-run leaves that output as it was. A real SIGINT at 0.1 s is sent to each
command too (it lands in start-up, which differs by command in what it imports).
"""

from __future__ import annotations

import hashlib
import json
import os
import pkgutil
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from usblkit.cli import _output, app
from usblkit.cli._output import MANIFEST, OutputTarget, prepare_output

runner = CliRunner()

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SPEC = "[axes]\nm = [1, 2]\nphase_noise_rad = [0.01, 0.02]\n"

CHEAP = "formation"  # the command the shared rules are tested through

WRITERS: dict[str, list[str]] = {
    "reproduce": ["reproduce", "--quick"],
    "simulate": ["simulate", "--duration-s", "20", "--frames", "2"],
    "plan": ["plan", "--angle-samples", "12"],
    "montecarlo": ["montecarlo", "--samples", "20", "--m", "1", "--horizontal-distance-m", "100"],
    "fim-map": ["fim-map", "--points", "9"],
    "formation": ["formation"],
    "link-budget": ["link-budget"],
    "sweep": ["sweep", "{spec}", "--scheduler", "synchronous"],
    "error-budget": ["error-budget"],
    "rays": ["rays", "--sound-speed-profile", "munk", "--array-depth-m", "5"],
    "simulate-field": ["simulate", "-s", str(EXAMPLES / "field_marseille.toml"),
                       "--duration-s", "20", "--frames", "2", "--log-format", "nmea"],
    "track": ["track", str(EXAMPLES / "field_survey.nmea")],
    "compare-guidance": ["compare-guidance", "-s", "paper", "--missions", "1", "--duration-s",
                         "20", "--formation-policy", "fixed", "--scheduler", "synchronous"],
    "calibrate": ["calibrate", "--plan", "circle", "--radius-m", "100", "--depth-m", "90"],
}  # fmt: skip

# where each command does its work (patched to raise KeyboardInterrupt "mid-run")
COMPUTE: dict[str, str] = {
    "reproduce": "usblkit.reproduce.reproduce",
    "simulate": "usblkit.mission.simulate_scenario",
    "plan": "usblkit.analysis.plan_scenario",
    "montecarlo": "usblkit.analysis.run_scenario_trials",
    "fim-map": "usblkit.analysis.fim_map",
    "formation": "usblkit.analysis.formation_summary",
    "link-budget": "usblkit.analysis.link_budget_summary",
    "sweep": "usblkit.sweep.run_sweep",
    "error-budget": "usblkit.error_budget.error_budget",
    "rays": "usblkit.analysis.ray_picture",
    "simulate-field": "usblkit.mission.simulate_scenario",
    "track": "usblkit.tracking.track_series",
    "compare-guidance": "usblkit.beyond.guidance_study",
    "calibrate": "usblkit.cli.calibrate_cmd._run_plan",
}

# the command name each one records in the manifest
RECORDED = {name: WRITERS[name][0] for name in WRITERS}


def _patch_one_stage(mp: pytest.MonkeyPatch) -> None:
    """reproduce with one cheap stage (Fig. 3) only: the output rules are the same, in a second.

    Both lists are patched: ``all_stages`` is what runs (the paper's stages, then those beyond
    the paper), ``stages`` is the paper's.
    """
    from usblkit import reproduce

    one = next(s for s in reproduce.stages() if s[0] == "fig3")
    mp.setattr("usblkit.reproduce.stages", lambda: [one])
    mp.setattr("usblkit.reproduce.all_stages", lambda: [one])


@pytest.fixture(autouse=True)
def _one_stage_reproduce(monkeypatch: pytest.MonkeyPatch) -> None:
    _patch_one_stage(monkeypatch)


def run(name: str, out: Path, *extra: str, spec: Path | None = None) -> Any:
    args = [a.format(spec=spec) for a in WRITERS[name]]
    return runner.invoke(app, [*args, "--out", str(out), *extra])


@pytest.fixture(scope="module")
def previous(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished output folder of the cheap command, made once; tests copy it."""
    out = tmp_path_factory.mktemp("previous") / CHEAP
    res = run(CHEAP, out)
    assert res.exit_code == 0, res.stderr
    return out


def copy_previous(previous: Path, tmp_path: Path) -> Path:
    out = tmp_path / "out"
    shutil.copytree(previous, out)
    return out


def snapshot(root: Path) -> dict[str, str]:
    """SHA-256 of every file under ``root`` (and every folder, as an empty entry)."""
    snap = {}
    for dirpath, _dirs, files in os.walk(root):
        snap[os.path.relpath(dirpath, root) + "/"] = ""
        for f in files:
            p = Path(dirpath) / f
            snap[os.path.relpath(p, root)] = hashlib.sha256(p.read_bytes()).hexdigest()
    return snap


@pytest.fixture
def spec(tmp_path: Path) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(SPEC)
    return path


def manifest(out: Path) -> dict[str, Any]:
    data = json.loads((out / MANIFEST).read_text())
    assert data["tool"] == "usblkit"
    return data


def manifest_files(out: Path) -> dict[str, Any]:
    return manifest(out)["files"]


def assert_manifest_describes(out: Path) -> None:
    """Every file the manifest lists is there with the size and SHA-256 it records."""
    files = manifest_files(out)
    assert files
    for rel, entry in files.items():
        p = out / rel
        assert p.is_file(), rel
        assert p.stat().st_size == entry["bytes"], rel
        assert hashlib.sha256(p.read_bytes()).hexdigest() == entry["sha256"], rel


def _patch_raise(monkeypatch: pytest.MonkeyPatch, target: str) -> None:
    def interrupted(*args: Any, **kwargs: Any) -> Any:
        raise KeyboardInterrupt

    monkeypatch.setattr(target, interrupted)


def _user_folder(tmp_path: Path) -> Path:
    user = tmp_path / "mine"
    user.mkdir()
    (user / "data.csv").write_text("1,2,3\n")
    (user / "sub").mkdir()
    (user / "sub" / "x.bin").write_bytes(b"\x00\x01")
    return user


# --------------------------------------------------------------------------------------------
# The rules, once, through the cheap command
# --------------------------------------------------------------------------------------------
def test_new_folder_rerun_and_user_file_kept(tmp_path: Path) -> None:
    out = tmp_path / "out"
    first = run(CHEAP, out)
    assert first.exit_code == 0, first.stderr
    assert_manifest_describes(out)
    assert manifest(out)["created_folder"] is True
    assert {e["command"] for e in manifest_files(out).values()} == {RECORDED[CHEAP]}
    (out / "my-notes.txt").write_text("mine")  # the user adds a file to usblkit's folder
    again = run(CHEAP, out, "--m", "3")  # different content: every output is replaced
    assert again.exit_code == 0, again.stderr
    assert_manifest_describes(out)
    assert (out / "my-notes.txt").read_text() == "mine"
    assert "my-notes.txt" not in manifest_files(out)
    assert json.loads((out / "formation.json").read_text())["m"] == 3
    assert not [p for p in tmp_path.rglob(".usblkit-staging-*")], "staging left behind"


def test_rerun_refuses_an_output_the_user_edited(tmp_path: Path, previous: Path) -> None:
    out = copy_previous(previous, tmp_path)
    (out / "formation.json").write_text('{"edited": "by the user"}\n')
    before = snapshot(tmp_path)
    res = run(CHEAP, out)
    assert res.exit_code == 2, res.stderr
    assert res.stderr.count("\n") == 1
    assert "'formation.json' exists and was not written by usblkit (or was changed" in res.stderr
    assert snapshot(tmp_path) == before


def test_rerun_removes_only_its_own_files_it_no_longer_writes(tmp_path: Path) -> None:
    out = tmp_path / "o"
    for command, names in (("t", ("kept.txt", "stale.txt", "edited.txt")), ("u", ("other.txt",))):
        target = prepare_output(out, command=command)
        assert target is not None
        with target.staging() as tmp:
            for name in names:
                (tmp / name).write_text(f"{command} {name}")
    (out / "edited.txt").write_text("changed by the user")
    target = prepare_output(out, command="t")
    assert target is not None
    with target.staging() as tmp:
        (tmp / "kept.txt").write_text("second run")
    # stale.txt was t's and unchanged: removed; edited.txt is the user's now; other.txt is u's
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "edited.txt", "kept.txt",
                                                     "other.txt"]  # fmt: skip
    assert (out / "edited.txt").read_text() == "changed by the user"
    listed = manifest_files(out)
    assert "stale.txt" not in listed
    assert listed["kept.txt"]["command"] == "t"
    assert listed["other.txt"]["command"] == "u"
    assert (out / "kept.txt").read_text() == "second run"


def test_a_clash_found_only_at_the_final_renames_changes_nothing(tmp_path: Path) -> None:
    # a file a command stages without having announced it (``expected``) is checked again
    # before the first rename: a user's file with that name refuses the whole output
    user = _user_folder(tmp_path)
    (user / "late.txt").write_text("the user's")
    before = snapshot(tmp_path)
    target = prepare_output(user, command="t", force=True, expected=("early.txt",))
    assert target is not None

    def write_both() -> None:
        with target.staging() as tmp:
            (tmp / "early.txt").write_text("ours")
            (tmp / "late.txt").write_text("ours")

    with pytest.raises(ValueError, match="'late.txt' exists and was not written by usblkit"):
        write_both()
    assert snapshot(tmp_path) == before


def test_force_writes_next_to_user_files_never_over_them(tmp_path: Path) -> None:
    user = _user_folder(tmp_path)
    before = snapshot(user)
    refused = run(CHEAP, user)
    assert refused.exit_code == 2
    assert refused.stderr.count("\n") == 1
    assert "usblkit did not create (it holds 'data.csv')" in refused.stderr
    assert snapshot(user) == before
    forced = run(CHEAP, user, "--force")
    assert forced.exit_code == 0, forced.stderr
    after = snapshot(user)
    assert {k: after[k] for k in before} == before, "a user's file changed"
    assert_manifest_describes(user)
    assert manifest(user)["created_folder"] is False
    # again with --force: usblkit replaces only its own files
    again = run(CHEAP, user, "--force", "--m", "3")
    assert again.exit_code == 0, again.stderr
    assert_manifest_describes(user)
    after = snapshot(user)
    assert {k: after[k] for k in before} == before, "a user's file changed"
    # a user's file with one of usblkit's names is refused even with --force, before any work
    for clash in sorted(manifest_files(user)):
        theirs = tmp_path / f"theirs-{clash}"
        theirs.mkdir()
        (theirs / "data.csv").write_text("1,2,3\n")
        (theirs / clash).write_text("the user's own file with usblkit's name")
        before = snapshot(theirs)
        res = run(CHEAP, theirs, "--force")
        assert res.exit_code == 2, res.stderr
        assert f"{clash!r} exists and was not written by usblkit" in res.stderr
        assert res.stderr.count("\n") == 1
        assert snapshot(theirs) == before


def test_ctrl_c_mid_run_keeps_previous_output(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, previous: Path
) -> None:
    out = copy_previous(previous, tmp_path)
    before = snapshot(tmp_path)
    _patch_raise(monkeypatch, COMPUTE[CHEAP])
    res = run(CHEAP, out)
    assert res.exit_code == 130, (res.stdout, res.stderr)
    assert res.stderr == "usblkit: interrupted; the previous output is unchanged\n"
    assert snapshot(tmp_path) == before


def _disguised_interrupt(*args: Any, **kwargs: Any) -> Any:
    """A Ctrl-C as Python sometimes delivers it: inside a class body's ``__set_name__`` it
    becomes "RuntimeError: Error calling __set_name__" (seen when a SIGINT landed while Typer
    imported pydantic), in a C extension's module init an ImportError."""
    try:
        raise KeyboardInterrupt
    except KeyboardInterrupt as exc:
        raise RuntimeError("Error calling __set_name__ on 'Field' instance") from exc


def test_a_ctrl_c_disguised_as_another_error_in_a_command_is_a_ctrl_c(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, previous: Path
) -> None:
    out = copy_previous(previous, tmp_path)
    before = snapshot(tmp_path)
    monkeypatch.setattr(COMPUTE[CHEAP], _disguised_interrupt)
    res = run(CHEAP, out)
    assert res.exit_code == 130, (res.stdout, res.stderr)
    assert res.stderr == "usblkit: interrupted; the previous output is unchanged\n"
    assert snapshot(tmp_path) == before


def test_a_ctrl_c_disguised_as_another_error_while_parsing_is_a_ctrl_c(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from typer.core import TyperGroup

    monkeypatch.setattr(TyperGroup, "main", _disguised_interrupt)
    res = runner.invoke(app, ["formation", "--help"])
    assert res.exit_code == 130, (res.stdout, res.stderr, res.exception)
    assert res.stderr == "usblkit: interrupted\n"


def test_an_internal_error_is_still_an_internal_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken(*args: Any, **kwargs: Any) -> Any:
        raise RuntimeError("a bug")

    monkeypatch.setattr(COMPUTE[CHEAP], broken)
    res = run(CHEAP, tmp_path / "out")
    assert res.exit_code == 2
    assert "internal error (RuntimeError: a bug)" in res.stderr


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # it is the point
def test_a_ctrl_c_lost_in_a_finalizer_still_keeps_the_output_out(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, previous: Path
) -> None:
    # Python runs a signal handler between two bytecodes, possibly inside a finalizer (the
    # garbage collector freeing a figure): the KeyboardInterrupt raised there is printed as
    # "Exception ignored" and the command goes on. Seen with a real SIGINT in `reproduce`
    # (exit 0, output written). The handler counts the signal, so the commit refuses.
    out = copy_previous(previous, tmp_path)
    before = snapshot(tmp_path)
    monkeypatch.setattr(_output, "_SIGINTS", [0])
    compute = pkgutil.resolve_name(COMPUTE[CHEAP])

    class Garbage:
        def __del__(self) -> None:
            _output.raise_interrupt(signal.SIGINT, None)  # the handler, as the signal runs it

    def computes_after_a_lost_ctrl_c(*args: Any, **kwargs: Any) -> Any:
        Garbage()  # freed at once: the KeyboardInterrupt is raised in __del__ and ignored
        assert _output.interrupts() == 1
        return compute(*args, **kwargs)

    monkeypatch.setattr(COMPUTE[CHEAP], computes_after_a_lost_ctrl_c)
    res = run(CHEAP, out)
    assert res.exit_code == 130, (res.stdout, res.stderr)
    assert res.stderr == "usblkit: interrupted; the previous output is unchanged\n"
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("folder", ["existing", "new"])
def test_ctrl_c_while_staging_keeps_previous_output(
    folder: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, previous: Path
) -> None:
    # "new": --out in a parent folder that does not exist either; neither may be left behind
    out = copy_previous(previous, tmp_path) if folder == "existing" else tmp_path / "new" / "out"
    before = snapshot(tmp_path)
    staged: list[str] = []

    def interrupted_commit(self: Any, tmp: Path, existed: bool) -> None:
        staged.extend(p.name for p in tmp.iterdir())
        raise KeyboardInterrupt  # Ctrl-C just before the first rename

    monkeypatch.setattr(OutputTarget, "_commit", interrupted_commit)
    res = run(CHEAP, out)
    assert sorted(staged) == ["formation.json", "formation.png", "formation.svg"]
    assert res.exit_code == 130, res.stderr
    assert res.stderr.count("\n") == 1
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("folder", ["existing", "new"])
def test_ctrl_c_during_the_final_renames_completes_them(
    folder: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, previous: Path
) -> None:
    if folder == "existing":
        out = copy_previous(previous, tmp_path)
        (out / "my-notes.txt").write_text("mine")
    else:
        out = tmp_path / "out"  # the whole staging folder is renamed into place at once
    real_replace = os.replace
    sent: list[int] = []

    def replace_with_sigint(src: Any, dst: Any) -> None:
        into_place = ".usblkit-staging-" in str(src) and ".usblkit-staging-" not in str(dst)
        if into_place and not sent:  # a real SIGINT arrives during the first rename into place
            sent.append(1)
            os.kill(os.getpid(), signal.SIGINT)
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace_with_sigint)
    res = run(CHEAP, out, "--m", "3")
    monkeypatch.setattr(os, "replace", real_replace)
    assert sent
    assert res.exit_code == 130, res.stderr
    assert res.stderr.count("\n") == 1
    assert "output was complete" in res.stderr
    assert_manifest_describes(out)
    assert sorted(manifest_files(out)) == ["formation.json", "formation.png", "formation.svg"]
    assert json.loads((out / "formation.json").read_text())["m"] == 3  # the new output
    if folder == "existing":
        assert (out / "my-notes.txt").read_text() == "mine"
    assert not list(tmp_path.rglob(".usblkit-staging-*"))


def test_ctrl_c_after_the_commit_does_not_claim_the_old_output(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, previous: Path
) -> None:
    # the outputs are in place, the command is still printing its summary when Ctrl-C lands:
    # the line must not say that the previous output is unchanged (it was replaced)
    import usblkit.cli.fim as fim_cmd

    out = copy_previous(previous, tmp_path)

    def interrupted_emit(*args: Any, **kwargs: Any) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(fim_cmd, "emit", interrupted_emit)
    res = run(CHEAP, out, "--m", "3")
    assert res.exit_code == 130, res.stderr
    assert res.stderr == "usblkit: interrupted after the output was complete and in place\n"
    assert_manifest_describes(out)
    assert json.loads((out / "formation.json").read_text())["m"] == 3  # the new output


def test_link_budget_plot_replaces_only_its_own_file(tmp_path: Path) -> None:
    plot = tmp_path / "lb.png"
    assert runner.invoke(app, ["link-budget", "--plot", str(plot)]).exit_code == 0
    first = plot.read_bytes()
    assert first[:4] == b"\x89PNG"
    again = runner.invoke(app, ["link-budget", "--plot", str(plot), "--source-level-db", "190"])
    assert again.exit_code == 0, again.stderr
    assert plot.read_bytes() != first  # a different figure replaced usblkit's own file
    plot.write_bytes(b"edited by the user")
    res = runner.invoke(app, ["link-budget", "--plot", str(plot)])
    assert res.exit_code == 2
    assert plot.read_bytes() == b"edited by the user"


def test_plan_export_replaces_only_its_own_file(tmp_path: Path) -> None:
    export = tmp_path / "mission.plan"
    origin = ["--origin-latitude-deg", "43.2", "--origin-longitude-deg", "5.35"]
    res = runner.invoke(app, ["plan", "--export", str(export), *origin])
    assert res.exit_code == 0, res.stderr
    first = export.read_bytes()
    assert json.loads(first)["fileType"] == "Plan"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mission.plan"]  # nothing else
    again = runner.invoke(app, ["plan", "--export", str(export), "--chord-tolerance-m", "0.01",
                                *origin])  # fmt: skip
    assert again.exit_code == 0, again.stderr
    assert export.read_bytes() != first  # finer waypoints replaced usblkit's own file
    export.write_bytes(b"edited by the user")
    res = runner.invoke(app, ["plan", "--export", str(export), *origin])
    assert res.exit_code == 2
    assert "was not written by usblkit" in res.stderr
    assert export.read_bytes() == b"edited by the user"
    assert not list(tmp_path.glob(".usblkit-staging-*"))


def test_sweep_never_adopts_a_users_tasks_folder(tmp_path: Path, spec: Path) -> None:
    user = tmp_path / "mine"
    (user / "tasks").mkdir(parents=True)
    (user / "tasks" / "task-0.npz").write_bytes(b"the user's own file")
    before = snapshot(user)
    res = run("sweep", user, "--force", spec=spec)
    assert res.exit_code == 2
    assert "'tasks' exists and was not made by usblkit" in res.stderr
    assert snapshot(user) == before


def test_plot_into_a_new_subfolder(tmp_path: Path) -> None:
    plot = tmp_path / "new" / "sub" / "lb.svg"
    res = runner.invoke(app, ["link-budget", "--plot", str(plot)])
    assert res.exit_code == 0, res.stderr
    assert plot.read_text().lstrip().startswith("<?xml")
    assert sorted(p.name for p in plot.parent.iterdir()) == ["lb.svg"]


# --------------------------------------------------------------------------------------------
# Reserved names are usblkit's only when usblkit wrote them
# --------------------------------------------------------------------------------------------
FOREIGN_MANIFESTS: dict[str, Any] = {
    "text": "mine\n",  # echo mine > .usblkit-manifest.json
    "other JSON": '{"tool": "somebody else", "files": {}}\n',
    "half a manifest": '{"tool": "usblkit", "files": {}}\n',
    "a path out of the folder": json.dumps(
        {
            "tool": "usblkit",
            "format": 1,
            "version": "0",
            "created_folder": True,
            "trees": [],
            "files": {"../victim.txt": {"bytes": 4, "sha256": "0" * 64, "command": "formation"}},
        }
    ),  # fmt: skip
    "a folder": None,
}


def _foreign_manifest(folder: Path, kind: str) -> None:
    text = FOREIGN_MANIFESTS[kind]
    if text is None:
        (folder / MANIFEST).mkdir()
        (folder / MANIFEST / "keep.txt").write_text("mine")
    else:
        (folder / MANIFEST).write_text(text)


@pytest.mark.parametrize("kind", list(FOREIGN_MANIFESTS))
@pytest.mark.parametrize("force", [False, True], ids=["", "--force"])
def test_a_manifest_usblkit_did_not_write_is_never_replaced(
    kind: str, force: bool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # repro: echo mine > DIR/.usblkit-manifest.json; usblkit formation --out DIR [--force]
    # replaced the user's file (without --force too: the folder looked empty)
    folder = tmp_path / "mine"
    folder.mkdir()
    _foreign_manifest(folder, kind)
    (tmp_path / "victim.txt").write_text("mine")
    before = snapshot(tmp_path)
    computed: list[int] = []
    monkeypatch.setattr(COMPUTE[CHEAP], lambda *a, **k: computed.append(1))
    res = run(CHEAP, folder, *(["--force"] if force else []))
    assert res.exit_code == 2, res.stderr
    assert res.stderr.count("\n") == 1
    assert f"{MANIFEST!r} there is not a manifest usblkit wrote" in res.stderr
    assert computed == []
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("name", list(WRITERS))
def test_every_writer_refuses_a_users_manifest_with_force(
    name: str, tmp_path: Path, spec: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    user = _user_folder(tmp_path)
    (user / MANIFEST).write_text("mine\n")
    before = snapshot(tmp_path)
    computed: list[int] = []
    monkeypatch.setattr(COMPUTE[name], lambda *a, **k: computed.append(1))
    res = run(name, user, "--force", spec=spec)
    assert res.exit_code == 2, res.stderr
    assert res.stderr.count("\n") == 1, res.stderr
    assert "not a manifest usblkit wrote" in res.stderr
    assert computed == []
    assert snapshot(tmp_path) == before


SINGLE_FILES = {
    "link-budget --plot": (["link-budget", "--plot"], "lb.png"),
    "error-budget --plot": (["error-budget", "--plot"], "eb.svg"),
    "plan --export": (["plan", "--origin-latitude-deg", "43.2", "--origin-longitude-deg", "5.35",
                       "--export"], "route.plan"),
    "profile show --plot": (["profile", "show", "munk", "--plot"], "c.png"),
}  # fmt: skip


@pytest.mark.parametrize("what", list(SINGLE_FILES))
def test_a_single_file_output_writes_nothing_else_into_its_folder(
    what: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # repro: echo mine > .usblkit-manifest.json; usblkit link-budget --plot x.png replaced it;
    # without it, --plot and --export left a stray .usblkit-manifest.json in the folder
    args, name = SINGLE_FILES[what]
    monkeypatch.chdir(tmp_path)
    (tmp_path / MANIFEST).write_text("mine\n")
    first = runner.invoke(app, [*args, name])
    assert first.exit_code == 0, first.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([MANIFEST, name])
    assert (tmp_path / MANIFEST).read_text() == "mine\n"
    # usblkit recognises its own file (its record lives in its state folder, not here) ...
    again = runner.invoke(app, [*args, name])
    assert again.exit_code == 0, again.stderr
    assert _output.written_by_usblkit(tmp_path / name)
    # ... and nothing else: an edited file is the user's
    (tmp_path / name).write_bytes(b"edited by the user")
    before = snapshot(tmp_path)
    res = runner.invoke(app, [*args, name])
    assert res.exit_code == 2
    assert res.stderr.count("\n") == 1
    assert "exists and was not written by usblkit" in res.stderr
    assert snapshot(tmp_path) == before
    # nor a file that merely has usblkit's name
    res = runner.invoke(app, [*args, MANIFEST])
    assert res.exit_code == 2
    assert snapshot(tmp_path) == before


def test_the_record_of_single_files_is_usblkits_own(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    state = tmp_path / "state"
    monkeypatch.setenv(_output.STATE_ENV, str(state))
    assert _output.state_dir() == state
    plot = tmp_path / "lb.png"
    assert runner.invoke(app, ["link-budget", "--plot", str(plot)]).exit_code == 0
    record = json.loads((state / "written-files.json").read_text())
    entry = record["files"][str(plot)]
    assert entry["sha256"] == hashlib.sha256(plot.read_bytes()).hexdigest()
    assert entry["command"] == "plot"
    # a file removed since is forgotten at the next write
    plot.unlink()
    other = tmp_path / "lb.svg"
    assert runner.invoke(app, ["link-budget", "--plot", str(other)]).exit_code == 0
    assert list(json.loads((state / "written-files.json").read_text())["files"]) == [str(other)]
    # a state folder that cannot be written: the plot is written, and refused next time
    monkeypatch.setenv(_output.STATE_ENV, str(tmp_path / "afile" / "state"))
    (tmp_path / "afile").write_text("x")
    third = tmp_path / "third.png"
    assert runner.invoke(app, ["link-budget", "--plot", str(third)]).exit_code == 0
    assert runner.invoke(app, ["link-budget", "--plot", str(third)]).exit_code == 2


def _refused_before_the_work(
    name: str, folder: Path, monkeypatch: pytest.MonkeyPatch, spec: Path, *extra: str
) -> Any:
    computed: list[int] = []
    with monkeypatch.context() as mp:
        mp.setattr(COMPUTE[name], lambda *a, **k: computed.append(1))
        res = run(name, folder, "--force", *extra, spec=spec)
    assert computed == [], "refused only after the work"
    assert res.exit_code == 2, res.stderr
    assert res.stderr.count("\n") == 1, res.stderr
    assert "Errno" not in res.stderr
    return res


CLASHES = {
    # repro: a refusal after 52 s (reproduce announced two of its files)
    "reproduce fig3_formations.png": ("reproduce", "fig3_formations.png", "file"),
    "reproduce report.md": ("reproduce", "report.md", "file"),
    # repro: sweep --force: [Errno 17] File exists: '.../figures'
    "sweep figures a file": ("sweep", "figures", "file"),
    "sweep figures a link": ("sweep", "figures", "link"),
    "sweep figures/<figure>.png": ("sweep", "figures/sweep_m__phase_noise_rad.png", "file"),
    "sweep tasks a file": ("sweep", "tasks", "file"),
    "simulate-field mission.nmea": ("simulate-field", "mission.nmea", "file"),
}


@pytest.mark.parametrize("case", list(CLASHES))
def test_every_name_clash_is_refused_before_the_work(
    case: str, tmp_path: Path, spec: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    name, rel, kind = CLASHES[case]
    user = _user_folder(tmp_path)
    path = user / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == "link":
        (tmp_path / "elsewhere").mkdir()
        path.symlink_to(tmp_path / "elsewhere")
    else:
        path.write_text("the user's")
    before = snapshot(tmp_path)
    res = _refused_before_the_work(name, user, monkeypatch, spec)
    assert repr(rel.split("/")[0] if kind != "file" or rel == "figures" else rel) in res.stderr
    assert snapshot(tmp_path) == before


# --------------------------------------------------------------------------------------------
# Every writing command goes through the helper
# --------------------------------------------------------------------------------------------
def _written_files(out: Path, ignore: set[str]) -> set[str]:
    """Files under ``out`` other than ``ignore``, the manifest and the trees it lists."""
    trees = manifest(out).get("trees", [])
    found = set()
    for p in out.rglob("*"):
        rel = p.relative_to(out).as_posix()
        if p.is_file() and rel not in ignore and rel != MANIFEST:
            if not any(rel.startswith(t + "/") for t in trees):
                found.add(rel)
    return found


@pytest.mark.parametrize("name", list(WRITERS))
def test_each_writer_goes_through_the_shared_helper(
    name: str, tmp_path: Path, spec: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    user = _user_folder(tmp_path)
    before = snapshot(user)
    # a folder usblkit did not create is refused before any computation
    computed: list[int] = []
    with monkeypatch.context() as mp:
        mp.setattr(COMPUTE[name], lambda *a, **k: computed.append(1))
        refused = run(name, user, spec=spec)
    assert refused.exit_code == 2, refused.stderr
    assert "usblkit did not create" in refused.stderr
    assert refused.stderr.count("\n") == 1
    assert computed == []
    assert snapshot(user) == before
    # --force: every file arrives through OutputTarget.staging and is listed in the manifest
    seen: list[tuple[str, bool]] = []
    announced: set[str] = set()
    real_staging = OutputTarget.staging

    def spy(self: OutputTarget) -> Any:
        seen.append((self.command, self.force))
        announced.update(self.expected)
        return real_staging(self)

    monkeypatch.setattr(OutputTarget, "staging", spy)
    cwd = tmp_path / "cwd"  # the working folder: nothing but the output may appear anywhere
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    forced = run(name, user, "--force", spec=spec)
    assert forced.exit_code == 0, forced.stderr
    assert seen == [(RECORDED[name], True)]
    assert list(cwd.iterdir()) == [], "a file written into the working folder"
    after = snapshot(user)
    assert {k: after[k] for k in before} == before, "a user's file changed"
    written = _written_files(user, ignore={"data.csv", "sub/x.bin"})
    assert written, "no output"
    assert written == set(manifest_files(user)), "a file written around the helper"
    # every name was announced before the work (prepare_output's ``expected``): a clash with
    # any of them is refused before any computation, never after it
    assert written <= announced, f"not checked before the work: {sorted(written - announced)}"
    assert_manifest_describes(user)
    assert {e["command"] for e in manifest_files(user).values()} == {RECORDED[name]}
    assert not list(tmp_path.rglob(".usblkit-staging-*"))
    # Ctrl-C mid-run leaves that output as it is
    after = snapshot(tmp_path)
    _patch_raise(monkeypatch, COMPUTE[name])
    res = run(name, user, "--force", spec=spec)
    assert res.exit_code == 130, (res.stdout, res.stderr)
    assert res.stderr.count("\n") == 1, res.stderr
    assert "interrupted" in res.stderr
    assert "Traceback" not in res.stderr
    assert snapshot(tmp_path) == after


# --------------------------------------------------------------------------------------------
# Real SIGINT to a subprocess
# --------------------------------------------------------------------------------------------
def _usblkit() -> list[str]:
    script = Path(sys.executable).with_name("usblkit")
    return [str(script)] if script.exists() else [sys.executable, "-m", "usblkit"]


def _bare_start() -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    return time.perf_counter() - t0


def _interrupt_after(
    args: list[str], delay: float, cwd: Path, **extra_env: str
) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, COLUMNS="120", **extra_env)
    proc = subprocess.Popen(
        [*_usblkit(), *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env=env,
    )  # fmt: skip
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


@pytest.mark.parametrize("name", list(WRITERS))
def test_real_ctrl_c_at_a_tenth_of_a_second(
    name: str, tmp_path: Path, spec: Path, previous: Path
) -> None:
    # the previous output is the cheap command's: any folder usblkit made will do, since
    # what is checked is that it is left byte for byte
    out = copy_previous(previous, tmp_path)
    before = snapshot(tmp_path)
    # 0.1 s on an idle machine; on a loaded one no earlier than 3x a bare interpreter start
    # (before that, Python itself has not yet run a line of usblkit)
    delay = max(0.1, 3.0 * _bare_start())
    args = [a.format(spec=spec) for a in WRITERS[name]] + ["--out", str(out)]
    res = _interrupt_after(args, delay, tmp_path)
    for _ in range(3):  # killed silently before the interpreter set up any handler: too early
        if not (res.returncode == -signal.SIGINT and res.stderr == ""):
            break
        delay *= 2
        res = _interrupt_after(args, delay, tmp_path)
    if res.returncode == 0:
        pytest.skip("the command finished before the signal")  # pragma: no cover
    assert res.returncode == 130, res.stderr
    assert "Traceback" not in res.stderr
    assert len(res.stderr.splitlines()) == 1, res.stderr
    if "output was complete" in res.stderr:  # a loaded machine: the signal came at the end
        assert_manifest_describes(out)
        assert {e["command"] for e in manifest_files(out).values()} >= {RECORDED[name]}
    else:
        assert snapshot(tmp_path) == before, f"the output changed, yet: {res.stderr}"


@pytest.mark.parametrize("kernels", ["cached", "compiling"])
def test_real_ctrl_c_mid_run(kernels: str, tmp_path: Path) -> None:
    # a Monte Carlo of ~15 s: SIGINT after 2 s ends it within seconds, no output written.
    # "compiling": an empty Numba cache (as on a fresh install, CI's case), so the signal
    # arrives while the kernels compile (~5 s from ~0.4 s on)
    out = tmp_path / "out"
    args = ["montecarlo", "--samples", "1000000", "--force", "--out", str(out)]
    cache = tmp_path.parent / f"{tmp_path.name}-numba-cache"
    extra = {"NUMBA_CACHE_DIR": str(cache)} if kernels == "compiling" else {}
    t0 = time.perf_counter()
    res = _interrupt_after(args, 2.0, tmp_path, **extra)
    assert res.returncode == 130, res.stderr
    assert time.perf_counter() - t0 < 15.0
    assert len(res.stderr.splitlines()) == 1, res.stderr
    assert "interrupted" in res.stderr
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_live_record_and_geojson_follow_the_output_rules(tmp_path: Path) -> None:
    """``usblkit live --record DIR --force`` streams its files next to the user's (untouched),
    lists them in the manifest when the run ends, and refuses a second recording there; its
    ``--geojson FILE`` replaces only a file usblkit wrote."""
    user = tmp_path / "mine"
    user.mkdir()
    (user / "notes.txt").write_text("mine\n")
    before = snapshot(user)
    args = ["live", "-i", f"file://{EXAMPLES / 'field_survey.nmea'}?rate=0", "--print", "json"]
    res = runner.invoke(app, [*args, "--record", str(user), "--force", "--geojson",
                              str(tmp_path / "map.geojson")])  # fmt: skip
    assert res.exit_code == 0, res.stderr
    after = snapshot(user)
    assert {k: v for k, v in after.items() if k in before} == before
    manifest = json.loads((user / MANIFEST).read_text())
    assert set(manifest["files"]) == {"live.log", "live.json"}
    for rel, entry in manifest["files"].items():
        assert entry["sha256"] == hashlib.sha256((user / rel).read_bytes()).hexdigest()
        assert entry["command"] == "live"
    res = runner.invoke(app, [*args, "--record", str(user), "--force"])
    assert res.exit_code == 2
    assert "already holds a recording" in res.stderr
    assert snapshot(user) == after
    # the GeoJSON: usblkit's own is replaced, a user's edit of it is refused
    res = runner.invoke(app, [*args, "--geojson", str(tmp_path / "map.geojson")])
    assert res.exit_code == 0, res.stderr
    (tmp_path / "map.geojson").write_text("{}\n")
    res = runner.invoke(app, [*args, "--geojson", str(tmp_path / "map.geojson")])
    assert res.exit_code == 2
    assert "not written by usblkit" in res.stderr
    assert (tmp_path / "map.geojson").read_text() == "{}\n"
