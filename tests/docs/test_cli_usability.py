"""The small command-line points of issue 19: `snc --version` without the heavy imports,
`snc info` in pipeline order with the chosen sensors, `snc info --json | head` without a
traceback, and one help line per lazily built subcommand.

Speed is measured by scripts/bench_cli_start.py (it prints the figures); the test here
checks the cause of the slowness the issue measured: what `--version` imports.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from pipeline.cli import LAZY_COMMANDS, build_parser, main
from pipeline.runner.outputs import write_table
from pipeline.runner.registry import DEFAULT_TARGETS

REPO = Path(__file__).resolve().parents[2]


def _python(code: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code, *args], cwd=REPO, capture_output=True, text=True,
                          timeout=120)


def test_version_imports_neither_runner_nor_pandas():
    """`snc --version` prints the version and loads none of the modules that made it take
    1.2-2.3 s (the runner, the config schema, pandas, pyarrow, numpy)."""
    code = ("import sys\nfrom pipeline.cli import main\nrc = main(['--version'])\n"
            "heavy = [m for m in ('pipeline.runner', 'pipeline.config', 'pandas', 'pyarrow', 'numpy') "
            "if m in sys.modules]\nprint('RC', rc, 'HEAVY', heavy)")
    res = _python(code)
    assert res.returncode == 0, res.stderr
    assert "snc-pipeline 0.1.0" in res.stdout
    assert "RC 0 HEAVY []" in res.stdout


def test_top_level_help_does_not_import_the_runner():
    """`snc --help` lists the commands without the runner either (the --all help of
    `snc run`, which names the default targets, is built only for `snc run`)."""
    res = _python("import sys\nfrom pipeline.cli import main\nrc = main(['--help'])\n"
                  "print('RUNNER', 'pipeline.runner' in sys.modules)")
    assert "RUNNER False" in res.stdout and "export-inp" in res.stdout


def test_run_help_names_the_default_targets(capsys):
    assert main(["run", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "default: " + ", ".join(DEFAULT_TARGETS) in out


def test_each_lazy_command_has_its_own_help_line(capsys):
    """export-inp, modes and receptance (and every other lazily built command) show their
    own help line in `snc --help`, the same one their real parser declares: the listing
    with the placeholders equals the listing with each command's module loaded."""
    placeholder = build_parser([]).format_help()
    lines = {}
    for commands, _, _ in LAZY_COMMANDS:
        for name, help_text in commands.items():
            assert build_parser([name]).format_help() == placeholder, name
            lines[name] = help_text
    assert len(set(lines.values())) == len(lines)            # no shared help line
    for name in ("export-inp", "modes", "receptance"):
        row = next(line for line in placeholder.splitlines() if line.strip().startswith(name))
        assert lines[name] in " ".join(placeholder.split()), name
        assert row.split(maxsplit=1)[0] == name


def _fake_run(run_dir: Path) -> Path:
    """A run directory as `snc info` reads it: the manifest (stages stored by name, as the
    runner's sort_keys JSON stores them) and placement/ranking.parquet."""
    run_dir.mkdir()
    stages = {name: {"status": "computed", "hash": f"{i:016x}", "seconds": 1.0 + i,
                     "outputs": [{"path": f"{name}/x", "bytes": 10}], "metrics": {}}
              for i, name in enumerate(["fe_model", "fe_passage", "mbs", "placement", "population", "sensors",
                                            "track"])}
    stages["placement"]["metrics"] = {"n_selected": 2, "criterion": "detection"}
    manifest = {"config_file": "(embedded default)", "seed": 1, "scenario_id": "default",
                "versions": {"snc-pipeline": "0.1.0"}, "stages": stages}
    (run_dir / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True))
    ranking = pd.DataFrame({"rank": [3, 1, 2], "sensor_id": ["SG0_web_field_z_p00300", "AC1_sleeper_top_z_m00300",
                                                             "SB0_web_both_pm45_p00000"],
                            "kind": ["strain_gauge", "accelerometer", "shear_bridge"],
                            "x_m": [0.3, -0.3, 0.0], "rail_label": ["stock"] * 3,
                            "face": ["web_field", "sleeper_top", "web_both"]})
    write_table(ranking, run_dir / "placement" / "ranking.parquet")
    return run_dir


def test_info_lists_stages_in_pipeline_order_and_the_chosen_sensors(tmp_path, capsys):
    run = _fake_run(tmp_path / "run")
    assert main(["info", str(run)]) == 0
    out = capsys.readouterr().out
    rows = [line.split()[0] for line in out.splitlines() if line.split() and line.split()[0] in DEFAULT_TARGETS]
    assert rows == list(DEFAULT_TARGETS)   # track, mbs, fe_model, fe_passage, sensors, population, placement
    chosen = out[out.index("chosen sensors"):].splitlines()
    assert "2, detection criterion" in chosen[0]
    assert chosen[2].split()[:2] == ["1", "AC1_sleeper_top_z_m00300"]
    assert chosen[3].split()[:2] == ["2", "SB0_web_both_pm45_p00000"]
    assert len(chosen) == 4                                  # rank 3 is a candidate, not chosen


def test_info_without_placement_lists_no_sensors(tmp_path, capsys):
    run = _fake_run(tmp_path / "run")
    (run / "placement" / "ranking.parquet").unlink()
    assert main(["info", str(run)]) == 0
    assert "chosen sensors" not in capsys.readouterr().out


def test_info_json_into_a_closed_pipe_ends_quietly(tmp_path):
    """`snc info --json | head -1`: the reader closes the pipe after one line; the command
    ends with status 141 (128 + SIGPIPE) and nothing on stderr (no BrokenPipe traceback,
    no "Exception ignored" from the interpreter's last flush)."""
    run = _fake_run(tmp_path / "run")
    # a manifest larger than the pipe buffer (64 KiB), so the writer meets the closed pipe
    manifest = json.loads((run / "manifest.json").read_text())
    manifest["config"] = {f"key_{i}": "x" * 64 for i in range(4000)}
    (run / "manifest.json").write_text(json.dumps(manifest))
    proc = subprocess.Popen([sys.executable, "-m", "pipeline", "info", "--json", str(run)], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ})
    first = proc.stdout.readline()
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141
    assert first.strip() == b"{"
    assert err == ""


@pytest.mark.parametrize("argv", [["info", "--json"], ["info"]])
def test_info_output_complete_into_an_open_pipe(tmp_path, argv):
    """The same command read to the end exits 0 (the pipe handling changes nothing else)."""
    run = _fake_run(tmp_path / "run")
    res = subprocess.run([sys.executable, "-m", "pipeline", *argv, str(run)], cwd=REPO, capture_output=True,
                         timeout=120)
    assert res.returncode == 0 and res.stderr == b""
