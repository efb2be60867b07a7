"""Crafted run directories, sweep files and report inputs (issue 18, points 1, 3, 6, 7).

What must hold, case by case:

* no code from data files: a cache entry the runner did not write with this user's key
  (a pickle payload that would create a file when unpickled, a digest or tag that does
  not match, a foreign key's tag, the pre-authentication format) is recomputed, never
  loaded: the payload's file is never created;
* no write outside the run: an output path that is absolute, holds ``..`` or a reserved
  name, and a symbolic link or special file anywhere in the run directory, are refused
  with exit status 2 and one line, before anything is written;
* a run directory holds one run: a rerun with fewer scenarios leaves exactly the files
  of a fresh run with the same config (SHA-256 listing), ``--only`` with another seed
  removes the downstream outputs (and report) of the old seed, leftovers are removed,
  a folder that is not a run directory is refused;
* ``sweep.name`` is a plain folder name; ``snc report`` escapes every value it shows.

Each case asserts the exit status, the lines on stderr (one for a refusal; none for a
quiet run; the ``wrote`` line of ``snc report``), no traceback, and that nothing
changed outside the intended place: a snapshot (SHA-256 of every file, target of every
link) of the test's whole folder, the run directory left out only where the run is
meant to write there. Synthetic stages (``make``: seed N -> N scenarios' partitions,
logs and figures; ``rank`` downstream) stand in for the pipeline, so the file runs in
seconds.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import shutil
from html.parser import HTMLParser
from pathlib import Path

import pandas as pd
import pytest

from pipeline.cli import main
from pipeline.runner import authentic_entry, cache_auth
from pipeline.runner.stage import Stage, StageInputs, StageResult

#: What the payload's code would create when unpickled (inside the test's folder).
MARKER = "PWNED"
SCRIPT = "<script>alert('snc')</script>"


# -- synthetic stages ------------------------------------------------------------

def make_stage(inputs: StageInputs) -> StageResult:
    """Seed N -> N scenarios: a signal partition, an MCAP-named log and a figure each."""
    n = inputs.config.run.seed
    out = inputs.output_dir
    for i in range(n):
        part = out / "sensors" / "signals" / f"scenario=s{i}" / "part-0.bin"
        part.parent.mkdir(parents=True)
        part.write_bytes(bytes([i]) * 64)
        (out / "logs").mkdir(exist_ok=True)
        (out / "logs" / f"s{i}.mcap").write_bytes(b"log" * (i + 1))
        (out / "figures").mkdir(exist_ok=True)
        (out / "figures" / f"s{i}.png").write_bytes(b"\x89PNG fake " + bytes([i]))
    labels = pd.DataFrame({"scenario_id": [f"s{i}" for i in range(n)], "speed_mps": [10.0] * n})
    return StageResult(tables={"sensors/labels.parquet": labels},
                       documents={"make/summary.json": {"n_scenarios": n}},
                       value={"n_scenarios": n, "padding": "x" * 400},  # room for a payload
                       metrics={"n_scenarios": n})


def rank_stage(inputs: StageInputs) -> StageResult:
    """Downstream of ``make``: a ranking document of its scenarios."""
    n = inputs.upstream["make"]["n_scenarios"]
    return StageResult(documents={"placement/ranking.json": {"ranked": list(range(n))}},
                       value={"ranked": n}, metrics={"ranked": n})


STAGES = {"make": Stage("make", make_stage, ("run",)),
          "rank": Stage("rank", rank_stage, ("run",), upstream=("make",))}


class Payload:
    """Unpickling this calls ``open(path, "w")``: the file appears if the code runs."""

    def __init__(self, path: Path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


# -- fixtures and helpers --------------------------------------------------------

@pytest.fixture(autouse=True)
def setting(tmp_path, monkeypatch):
    """This test's key (made now, outside the snapshot), the synthetic stages, a
    sentinel folder that crafted paths and links aim at, a working folder."""
    key = tmp_path / "home" / "cache.key"
    monkeypatch.setenv(cache_auth.KEY_ENV, str(key))
    cache_auth.cache_key()
    monkeypatch.setattr("pipeline.runner.pipeline_stages", lambda: STAGES)
    sentinel = tmp_path / "sentinel"
    (sentinel / "figures").mkdir(parents=True)
    (sentinel / "victim.txt").write_text("do not touch\n")
    (tmp_path / "cwd").mkdir()
    monkeypatch.chdir(tmp_path / "cwd")
    return tmp_path


def snapshot(root: Path, leave_out: tuple[str, ...] = ()) -> dict:
    """Relative path -> SHA-256 of a file, ``->target`` of a link, ``dir`` of a folder,
    for everything under ``root`` except the top-level names ``leave_out`` and the key."""
    out = {}
    for folder, dirs, files in os.walk(root):
        here = Path(folder)
        if here == root:
            dirs[:] = [d for d in dirs if d not in leave_out + ("home",)]
            files = [f for f in files if f not in leave_out]
        for name in dirs + files:
            path = here / name
            rel = path.relative_to(root).as_posix()
            if path.is_symlink():
                out[rel] = "->" + os.readlink(path)
            elif path.is_dir():
                out[rel] = "dir"
            elif not path.is_file():
                out[rel] = "special"  # a FIFO: reading it would block
            else:
                out[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def snc(capsys, *args) -> tuple[int, list[str]]:
    """Run ``snc`` in-process; (exit status, stderr lines). Asserts no traceback."""
    capsys.readouterr()
    rc = main([str(a) for a in args])
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    return rc, err.splitlines()


def run(capsys, out: Path, seed: int = 3, *extra) -> None:
    """A quiet run that must succeed silently."""
    rc, lines = snc(capsys, "run", "--out", out, "--seed", seed, "-q", *extra)
    assert (rc, lines) == (0, []), lines


def manifest(out: Path) -> dict:
    return json.loads((out / "manifest.json").read_text())


def entry_dir(out: Path, stage: str = "make") -> Path:
    return out / ".cache" / stage / manifest(out)["stages"][stage]["hash"]


#: Files of a run directory that hold times (listed by name only) and are no stage's.
TIMED = ("manifest.json", "report.html", "run.log")


def listing(out: Path) -> dict[str, str]:
    """SHA-256 of every file of a run directory but its cache and lock (the manifest,
    report and run log hold times: listed by name only)."""
    files = {}
    for path in sorted(out.rglob("*")):
        rel = path.relative_to(out).as_posix()
        if path.is_file() and not rel.startswith(".cache/") and rel != ".lock":
            files[rel] = ("(times)" if rel in TIMED
                          else hashlib.sha256(path.read_bytes()).hexdigest())
    return files


def assert_refused(capsys, root: Path, args: list, text: str, leave_out=()) -> None:
    """Exit 2, one line on stderr holding ``text``, nothing changed under ``root``."""
    before = snapshot(root, leave_out)
    rc, lines = snc(capsys, *args)
    assert rc == 2 and len(lines) == 1, lines
    assert text in lines[0], lines
    assert snapshot(root, leave_out) == before


# -- 1. no code from data files --------------------------------------------------

def _craft_payload(entry: Path, marker: Path) -> bytes:
    data = pickle.dumps(Payload(marker))
    (entry / "value.pkl").write_bytes(data)
    return data


def _retag(entry: Path, stage: str, key: bytes | None = None) -> None:
    text = (entry / "entry.json").read_bytes()
    (entry / "entry.hmac").write_text(cache_auth.entry_tag(stage, entry.name, text, key) + "\n")


def _payload_with_digest(entry: Path, marker: Path) -> None:
    data = _craft_payload(entry, marker)
    doc = json.loads((entry / "entry.json").read_text())
    doc.update(value_sha256=hashlib.sha256(data).hexdigest(), value_bytes=len(data))
    (entry / "entry.json").write_text(json.dumps(doc))


def craft_value_only(entry, marker, tmp):
    _craft_payload(entry, marker)


def craft_value_of_the_same_size(entry, marker, tmp):
    """Entry and tag untouched, value.pkl replaced by a payload padded to the recorded
    size (pickle ignores bytes after its STOP): only the digest check stops it."""
    size = (entry / "value.pkl").stat().st_size
    data = pickle.dumps(Payload(marker))
    assert len(data) < size
    (entry / "value.pkl").write_bytes(data + b"\0" * (size - len(data)))


def craft_value_and_digest(entry, marker, tmp):
    _payload_with_digest(entry, marker)


def craft_tag_removed(entry, marker, tmp):
    _payload_with_digest(entry, marker)
    (entry / "entry.hmac").unlink()


def craft_tag_of_another_key(entry, marker, tmp):
    _payload_with_digest(entry, marker)
    _retag(entry, "make", key=os.urandom(32))


def craft_tag_of_another_entry(entry, marker, tmp):
    _payload_with_digest(entry, marker)
    shutil.copyfile(entry.parents[1] / "rank" / next(
        p.name for p in (entry.parents[1] / "rank").iterdir()) / "entry.hmac", entry / "entry.hmac")


def craft_tag_renamed_stage(entry, marker, tmp):
    """A tag that is right for the same bytes under another stage name."""
    _payload_with_digest(entry, marker)
    _retag(entry, "rank")


def craft_old_format(entry, marker, tmp):
    """An entry as the runner wrote it before entries were authenticated."""
    _craft_payload(entry, marker)
    doc = json.loads((entry / "entry.json").read_text())
    for k in ("value_sha256", "value_bytes", "hash"):
        doc.pop(k)
    (entry / "entry.json").write_text(json.dumps(doc))
    (entry / "entry.hmac").unlink()


def craft_someone_elses_run(entry, marker, tmp):
    """A consistent entry, tagged with its author's key: a run directory handed over."""
    _payload_with_digest(entry, marker)
    _retag(entry, "make")
    os.environ[cache_auth.KEY_ENV] = str(tmp / "home" / "another.key")  # this user's key


@pytest.mark.parametrize("craft", [
    craft_value_only, craft_value_of_the_same_size, craft_value_and_digest, craft_tag_removed,
    craft_tag_of_another_key, craft_tag_of_another_entry, craft_tag_renamed_stage,
    craft_old_format, craft_someone_elses_run])
def test_crafted_value_runs_no_code_and_is_recomputed(setting, capsys, craft):
    """Reference: the contract of pipeline.runner.cache_auth; the payload's ``open``
    would create MARKER if the runner unpickled the crafted bytes."""
    tmp = setting
    out = tmp / "run"
    run(capsys, out)
    reference = listing(out)
    marker = tmp / "sentinel" / MARKER
    craft(entry_dir(out), marker, tmp)
    before = snapshot(tmp, ("run",))
    run(capsys, out)
    assert not marker.exists()
    assert snapshot(tmp, ("run",)) == before
    assert manifest(out)["stages"]["make"]["status"] == "computed"
    assert authentic_entry(entry_dir(out), "make", entry_dir(out).name) is not None
    assert listing(out) == reference


def test_value_swapped_after_the_check_is_not_loaded(setting, capsys, monkeypatch):
    """The bytes that are checked are the bytes that are unpickled: a payload written
    between the digest check and the read would need a second read, which never
    happens (the load reads once, checks, then unpickles that buffer)."""
    out = setting / "run"
    run(capsys, out)
    entry = entry_dir(out)
    doc = cache_auth.read_entry(entry, "make", entry.name)
    marker = setting / "sentinel" / MARKER
    real_read = Path.read_bytes
    reads = []

    def read_then_swap(self):
        data = real_read(self)
        if self.name == "value.pkl":
            reads.append(self)
            self.write_bytes(pickle.dumps(Payload(marker)))  # swapped after the read
        return data

    monkeypatch.setattr(Path, "read_bytes", read_then_swap)
    assert cache_auth.load_value(entry, doc)["n_scenarios"] == 3
    assert len(reads) == 1 and not marker.exists()


def test_key_is_made_private_on_first_use_and_kept(setting, monkeypatch):
    """Reference: the key's contract (README): $SNC_CACHE_KEY_FILE, else
    $XDG_CONFIG_HOME/snc/cache.key, else ~/.config/snc/cache.key; 32 random bytes as
    hex, mode 0600 in a 0700 folder, made once and then read."""
    path = setting / "home" / "new" / "cache.key"
    monkeypatch.setenv(cache_auth.KEY_ENV, str(path))
    key = cache_auth.cache_key()
    assert len(key) == 32 and cache_auth.cache_key() == key
    assert oct(path.stat().st_mode & 0o777) == "0o600"
    assert oct(path.parent.stat().st_mode & 0o777) == "0o700"
    assert path.read_text().strip() == key.hex()
    monkeypatch.delenv(cache_auth.KEY_ENV)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(setting / "home" / "xdg"))
    assert cache_auth.key_path() == setting / "home" / "xdg" / "snc" / "cache.key"
    monkeypatch.setenv("XDG_CONFIG_HOME", "relative/not/used")  # the spec: absolute only
    monkeypatch.setenv("HOME", str(setting / "home" / "user"))
    assert cache_auth.key_path() == setting / "home" / "user" / ".config" / "snc" / "cache.key"


def _key_readable_by_others(key):
    key.chmod(0o644)


def _key_not_a_key(key):
    key.write_text("not hex at all\n")


def _key_is_a_folder(key):
    key.unlink()
    key.mkdir()


def _key_cannot_be_made(key):
    os.environ[cache_auth.KEY_ENV] = str(key.parent / "afile" / "cache.key")
    (key.parent / "afile").write_text("a file, not a folder\n")


@pytest.mark.parametrize("spoil", [_key_readable_by_others, _key_not_a_key, _key_is_a_folder,
                                   _key_cannot_be_made])
def test_unusable_key_is_refused_before_anything_is_written(setting, capsys, spoil):
    """A key other users may read, a file that is no key, a folder, a key that cannot be
    made: exit 2, one line naming the key file, no run directory made."""
    spoil(setting / "home" / "cache.key")
    out = setting / "run"
    assert_refused(capsys, setting, ["run", "--out", out, "-q"], "cache key")
    assert not out.exists()


# -- 2. writes confined to the run directory --------------------------------------

def _bad_paths(tmp: Path) -> list[str]:
    return ["../../../sentinel/evil.bin", str(tmp / "sentinel" / "evil.bin"),
            "figures/../../../../sentinel/evil.bin", "manifest.json", ".cache/make/evil.bin"]


def _set_output_path(entry: Path, path: str) -> None:
    doc = json.loads((entry / "entry.json").read_text())
    doc["outputs"][0]["path"] = path
    (entry / "entry.json").write_text(json.dumps(doc, indent=2, sort_keys=True))


@pytest.mark.parametrize("which", range(5))
def test_crafted_output_path_without_a_tag_is_recomputed(setting, capsys, which):
    """An attacker's entry.json (not tagged with this user's key) naming a path outside
    the run: the entry is absent, recomputed; nothing appears outside."""
    out = setting / "run"
    run(capsys, out)
    reference = listing(out)
    _set_output_path(entry_dir(out), _bad_paths(setting)[which])
    before = snapshot(setting, ("run",))
    run(capsys, out)
    assert snapshot(setting, ("run",)) == before
    assert not (setting / "sentinel" / "evil.bin").exists() and listing(out) == reference


@pytest.mark.parametrize("which", range(5))
def test_authentic_entry_with_an_unsafe_output_path_is_refused(setting, capsys, which):
    """Only a leaked key or a bug can tag such an entry; the runner still refuses to
    publish it: exit 2, one line naming the path, nothing written anywhere."""
    out = setting / "run"
    run(capsys, out)
    entry = entry_dir(out)
    _set_output_path(entry, _bad_paths(setting)[which])
    _retag(entry, "make")
    assert_refused(capsys, setting, ["run", "--out", out, "--seed", 3, "-q"], "output path")


def _link_figures(out, tmp):
    shutil.rmtree(out / "figures")
    os.symlink(tmp / "sentinel" / "figures", out / "figures")


def _link_sensors(out, tmp):
    shutil.rmtree(out / "sensors")
    os.symlink(tmp / "sentinel", out / "sensors", target_is_directory=True)


def _link_partition(out, tmp):
    shutil.rmtree(out / "sensors/signals/scenario=s0")
    os.symlink(tmp / "sentinel", out / "sensors/signals/scenario=s0")


def _link_log_file(out, tmp):
    (out / "logs/s0.mcap").unlink()
    os.symlink(tmp / "sentinel" / "victim.txt", out / "logs/s0.mcap")


def _link_new_folder(out, tmp):
    os.symlink(tmp / "sentinel", out / "placement_extra")


def _link_manifest(out, tmp):
    shutil.copyfile(out / "manifest.json", tmp / "sentinel" / "manifest.json")
    (out / "manifest.json").unlink()
    os.symlink(tmp / "sentinel" / "manifest.json", out / "manifest.json")


def _link_lock(out, tmp):
    (out / ".lock").unlink()
    os.symlink(tmp / "sentinel" / "victim.txt", out / ".lock")


def _link_cache(out, tmp):
    shutil.copytree(out / ".cache", tmp / "sentinel" / "cache")
    shutil.rmtree(out / ".cache")
    os.symlink(tmp / "sentinel" / "cache", out / ".cache")


def _link_cache_stage(out, tmp):
    shutil.rmtree(out / ".cache" / "rank")
    os.symlink(tmp / "sentinel", out / ".cache" / "rank")


def _link_report(out, tmp):
    (out / "report.html").unlink()
    os.symlink(tmp / "sentinel" / "victim.txt", out / "report.html")


def _fifo(out, tmp):
    os.mkfifo(out / "sensors" / "labels.fifo")


@pytest.mark.parametrize("make_link, text", [
    (_link_figures, "symbolic link"), (_link_sensors, "symbolic link"),
    (_link_partition, "symbolic link"), (_link_log_file, "symbolic link"),
    (_link_new_folder, "symbolic link"), (_link_manifest, "symbolic link"),
    (_link_lock, "symbolic link"), (_link_cache, "symbolic link"),
    (_link_cache_stage, "symbolic link"), (_link_report, "symbolic link"),
    (_fifo, "not a regular file"),
])
def test_links_and_special_files_in_a_run_are_refused(setting, capsys, make_link, text):
    """A linked folder or file anywhere in the run (cache included): exit 2, one line,
    nothing written anywhere (the run directory included)."""
    out = setting / "run"
    run(capsys, out)
    make_link(out, setting)
    assert_refused(capsys, setting, ["run", "--out", out, "--seed", 2, "-q"], text)


def test_report_refuses_a_linked_figures_folder(setting, capsys):
    """`snc report` embeds only the run's own figures: a linked figures/ is exit 2."""
    out = setting / "run"
    run(capsys, out)
    _link_figures(out, setting)
    assert_refused(capsys, setting, ["report", out], "symbolic link")


def test_the_run_directory_itself_may_be_a_link(setting, capsys):
    """Where the run lives is the user's choice: --out through a link is fine."""
    (setting / "real").mkdir()
    os.symlink(setting / "real", setting / "link")
    run(capsys, setting / "link")
    assert (setting / "real" / "placement" / "ranking.json").is_file()


def test_a_stage_that_leaves_a_link_fails_and_publishes_nothing(setting, capsys, monkeypatch):
    """A stage streaming a link into its output folder would publish a file from
    outside: the stage fails (exit 1, named), nothing is published or written outside."""
    def linking(inputs):
        (inputs.output_dir / "sensors").mkdir()
        os.symlink(setting / "sentinel" / "victim.txt", inputs.output_dir / "sensors" / "x.bin")
        return StageResult(value=1)

    def escaping(inputs):
        return StageResult(documents={"../../sentinel/evil.json": {}}, value=1)

    for func in (linking, escaping):
        monkeypatch.setattr("pipeline.runner.pipeline_stages",
                            lambda: {"bad": Stage("bad", func, ("run",))})
        out = setting / f"run-{func.__name__}"
        before = snapshot(setting, (out.name,))
        rc, lines = snc(capsys, "run", "--out", out, "-q")
        assert rc == 1 and len(lines) == 1 and "stage 'bad' failed" in lines[0], lines
        assert snapshot(setting, (out.name,)) == before
        assert manifest(out)["stages"]["bad"]["status"] == "failed"
        assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")
                      if not p.is_dir() and p.name not in TIMED) == [".lock"]
        assert (out / "manifest.json").is_file()


# -- 3. a folder that is not a run directory -------------------------------------

def _user_folder(out, tmp):
    out.mkdir()
    (out / "thesis.tex").write_text("months of work\n")


def _manifest_list(out, tmp):
    out.mkdir()
    (out / "manifest.json").write_text("[1, 2, 3]\n")
    (out / "data.csv").write_text("a,b\n")


def _manifest_of_another_program(out, tmp):
    out.mkdir()
    (out / "manifest.json").write_text(json.dumps({"package": "someone-else", "stages": {}}))


def _manifest_garbage(out, tmp):
    out.mkdir()
    (out / "manifest.json").write_bytes(b"\xff\xfe not json")


def _sweep_folder(out, tmp):
    (out / "scenarios" / "s1").mkdir(parents=True)
    (out / "sweep_manifest.json").write_text(json.dumps({"package": "snc-pipeline"}))


@pytest.mark.parametrize("prepare", [_user_folder, _manifest_list, _manifest_of_another_program,
                                     _manifest_garbage, _sweep_folder])
def test_a_folder_that_is_not_a_run_directory_is_refused(setting, capsys, prepare):
    """`--out` at a folder with files but no snc-pipeline manifest: a run would remove
    them; exit 2, one line, nothing changed (no lock, no cache)."""
    out = setting / "theirs"
    prepare(out, setting)
    assert_refused(capsys, setting, ["run", "--out", out, "-q"], "not a run directory")


def test_a_folder_with_only_empty_folders_is_new(setting, capsys):
    """Empty folders hold nothing to lose: the run proceeds."""
    out = setting / "run"
    (out / "figures").mkdir(parents=True)
    run(capsys, out)
    assert (out / "placement" / "ranking.json").is_file()


# -- 4. a run directory holds one run ----------------------------------------------

def test_rerun_with_fewer_scenarios_leaves_exactly_the_new_runs_files(setting, capsys):
    """Done-when of issue 18: seed 3 (three scenarios) then seed 2 into the same folder
    equals a fresh seed-2 run file for file (SHA-256 listing); the manifest lists
    exactly the files there."""
    out, fresh = setting / "run", setting / "fresh"
    run(capsys, out, 3)
    assert (out / "sensors/signals/scenario=s2/part-0.bin").is_file()
    run(capsys, out, 2)
    run(capsys, fresh, 2)
    assert listing(out) == listing(fresh)
    for gone in ("sensors/signals/scenario=s2", "logs/s2.mcap", "figures/s2.png"):
        assert not (out / gone).exists()
    recorded = {o["path"] for s in manifest(out)["stages"].values() for o in s["outputs"]}
    assert recorded == set(listing(out)) - set(TIMED)
    assert manifest(out)["seed"] == 2


def test_only_with_another_seed_removes_the_old_seeds_downstream(setting, capsys):
    """After a full seed-3 run, `--only make --seed 2`: the manifest says seed 2 and
    lists only make; rank's outputs and the report (seed 3's) are gone; the folder
    equals a fresh `--only make --seed 2` run."""
    out, fresh = setting / "run", setting / "fresh"
    run(capsys, out, 3)
    assert (out / "report.html").is_file()
    run(capsys, out, 2, "--only", "make")
    run(capsys, fresh, 2, "--only", "make")
    assert manifest(out)["seed"] == 2 and set(manifest(out)["stages"]) == {"make"}
    assert not (out / "placement").exists() and not (out / "report.html").exists()
    assert listing(out) == listing(fresh)


def test_unchanged_rerun_keeps_stages_and_files_it_did_not_run(setting, capsys):
    """`--only make` with the seed of the full run changes nothing: rank's record and
    files stay (a deleted one is put back from the cache), the report and a file of
    the user's stay too."""
    out = setting / "run"
    run(capsys, out, 3)
    (out / "notes.txt").write_text("mine\n")
    (out / "placement/ranking.json").unlink()
    before = listing(out)
    run(capsys, out, 3, "--only", "make")
    assert set(manifest(out)["stages"]) == {"make", "rank"}
    assert (out / "placement/ranking.json").is_file() and (out / "notes.txt").is_file()
    assert (out / "report.html").is_file()
    assert set(listing(out)) == set(before) | {"placement/ranking.json"}


def test_changed_rerun_removes_files_no_stage_accounts_for(setting, capsys):
    """When any stage changes, the folder keeps only this run's files: a stray
    partition, a detector result of the old data and the user's notes go."""
    out = setting / "run"
    run(capsys, out, 3)
    (out / "sensors/signals/scenario=s9").mkdir()
    (out / "sensors/signals/scenario=s9/part-0.bin").write_bytes(b"stale")
    (out / "ml").mkdir()
    (out / "ml/detection.json").write_text("{}")
    (out / "notes.txt").write_text("mine\n")
    run(capsys, out, 2)
    for gone in ("sensors/signals/scenario=s9", "ml", "notes.txt"):
        assert not (out / gone).exists()


def test_leftovers_of_interrupted_runs_are_removed(setting, capsys):
    """A previous entry left by a replacement killed before deleting it (``.old``), a
    temporary entry and an interrupted prune's folder: all gone after the next run."""
    out = setting / "run"
    run(capsys, out, 3)
    stage_dir = out / ".cache" / "make"
    for name in (".abc.x1.old", ".abc.x2.tmp"):
        (stage_dir / name).mkdir()
        (stage_dir / name / "value.pkl").write_bytes(b"x")
    (out / ".pruned.x3.tmp").mkdir()
    (out / ".pruned.x3.tmp" / "0").write_bytes(b"x")
    run(capsys, out, 3)
    assert not list(stage_dir.glob(".*")) and not (out / ".pruned.x3.tmp").exists()


def test_crafted_manifest_never_reaches_outside(setting, capsys):
    """A manifest whose records name paths outside the run and a hash of no entry: its
    records are dropped, the files it names are neither removed nor written."""
    out = setting / "run"
    run(capsys, out, 3)
    doc = manifest(out)
    doc["stages"]["rank"]["outputs"] = [{"path": "../sentinel/victim.txt", "bytes": 1,
                                         "sha256": "0", "mtime_ns": 0}]
    doc["stages"]["ghost"] = {"hash": "0" * 16, "outputs": [
        {"path": str(setting / "sentinel" / "victim.txt")}]}
    (out / "manifest.json").write_text(json.dumps(doc))
    before = snapshot(setting, ("run",))
    run(capsys, out, 3)
    assert snapshot(setting, ("run",)) == before
    assert set(manifest(out)["stages"]) == {"make", "rank"}
    assert manifest(out)["stages"]["rank"]["outputs"][0]["path"] == "placement/ranking.json"


# -- 5. sweep.name -----------------------------------------------------------------

@pytest.mark.parametrize("name", [
    "ABSOLUTE", "../../escape", "..", "a/b", "a\\\\b", ".hidden", "c:drive", "\\u0000nul", ""])
def test_sweep_name_must_be_a_plain_folder_name(setting, capsys, name):
    """`snc sweep` with a bad sweep.name: exit 2, one line naming sweep.name, nothing
    written (no datasets/sweeps folder anywhere)."""
    name = str(setting / "sentinel" / "out") if name == "ABSOLUTE" else name
    path = setting / "cwd" / "bad.toml"
    path.write_text(f'[sweep]\nname = "{name}"\ndesign = "grid"\n\n'
                    f'[factors.speed]\nvalues = [10.0]\n')
    assert_refused(capsys, setting, ["sweep", path, "-q"], "sweep.name")


@pytest.mark.parametrize("link", ["sensors", "logs", "scenarios/s0", ".sweep.lock"])
def test_sweep_folder_with_a_link_is_refused(setting, capsys, link):
    """`snc sweep --out` at a folder holding a link (where consolidation or the lock would
    write through it): exit 2, one line, nothing written anywhere."""
    out = setting / "sweep"
    (out / "scenarios").mkdir(parents=True)
    os.symlink(setting / "sentinel" / ("victim.txt" if link.endswith("lock") else "figures"),
               out / link)
    path = setting / "cwd" / "ok.toml"
    path.write_text('[sweep]\nname = "ok"\ndesign = "grid"\n\n[factors.speed]\nvalues = [10.0]\n')
    assert_refused(capsys, setting, ["sweep", path, "--out", out, "-q"], "symbolic link")


def test_sweep_name_of_another_type_is_refused(setting, capsys):
    path = setting / "cwd" / "bad.toml"
    path.write_text('[sweep]\nname = 5\n\n[factors.speed]\nvalues = [10.0]\n')
    assert_refused(capsys, setting, ["sweep", path, "-q"], "sweep.name")


# -- 6. the report escapes every value ------------------------------------------------

class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags, self.attrs = [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.attrs += [(tag, k, v) for k, v in attrs]


def _detection(**over) -> dict:
    m = {"sensors": ["a", "b"], "balanced_accuracy": 0.9, "chance_balanced_accuracy": 0.2,
         "margin_over_chance": 0.7, "accuracy": 0.9, "n_test_windows": 10,
         "n_test_scenarios": 2, "per_fault": [{"fault_kind": "pad", "precision": 1.0,
                                               "recall": 1.0, "f1": 1.0, "support": 3}]}
    m.update(over)
    return m


def _inject_detection_name(out):
    (out / "ml").mkdir()
    (out / "ml/detection.json").write_text(json.dumps({SCRIPT: _detection()}))


def _inject_detection_fault_kind(out):
    (out / "ml").mkdir()
    (out / "ml/detection.json").write_text(json.dumps({"all": _detection(per_fault=[
        {"fault_kind": SCRIPT, "precision": SCRIPT, "recall": 1, "f1": 1, "support": SCRIPT}])}))


def _inject_detection_numbers(out):
    (out / "ml").mkdir()
    (out / "ml/detection.json").write_text(json.dumps({"all": _detection(
        balanced_accuracy=SCRIPT, n_test_windows=SCRIPT, accuracy=[SCRIPT],
        margin_over_chance={SCRIPT: SCRIPT})}))


def _edit_manifest(out, edit):
    doc = manifest(out)
    edit(doc)
    (out / "manifest.json").write_text(json.dumps(doc))


def _inject_metric(out):
    _edit_manifest(out, lambda d: d["stages"]["make"]["metrics"].update({SCRIPT: SCRIPT}))


def _inject_error(out):
    _edit_manifest(out, lambda d: d["stages"]["rank"].update(status="failed", error=SCRIPT))


def _inject_status_and_hash(out):
    _edit_manifest(out, lambda d: d["stages"]["rank"].update(status=SCRIPT, hash=SCRIPT))


def _inject_stage_name(out):
    _edit_manifest(out, lambda d: d["stages"].update({SCRIPT: {"status": "computed"}}))


def _inject_config(out):
    _edit_manifest(out, lambda d: (d["config"]["run"].update(name=SCRIPT),
                                   d["config"].update({SCRIPT: {"x": SCRIPT}})))


def _inject_identity(out):
    _edit_manifest(out, lambda d: d.update(config_file=SCRIPT, seed=SCRIPT, scenario_id=SCRIPT,
                                           updated_utc=SCRIPT, versions={SCRIPT: SCRIPT}))


def _inject_figure_name(out):
    (out / "figures" / "x\" onerror=\"alert(1).png").write_bytes(b"\x89PNG")
    (out / "figures" / "<img src=x onerror=alert(1)>.png").write_bytes(b"\x89PNG")


def _inject_sweep(out):
    (out / "sweep_manifest.json").write_text(json.dumps({
        "status": SCRIPT, "n_done": SCRIPT, "dataset_sha256": SCRIPT, "shared_entries": [SCRIPT],
        "sweep": {"name": SCRIPT, "design": SCRIPT, "factors": [
            {"name": SCRIPT, "key": SCRIPT, "values": [SCRIPT]},
            {"name": "r", "key": "k", "min": SCRIPT, "max": SCRIPT}]}}))
    (out / "failures.json").write_text(json.dumps([{"scenario_id": SCRIPT, "stage": SCRIPT,
                                                    "error": SCRIPT}]))
    (out / "scenarios" / "s1").mkdir(parents=True)
    (out / "scenarios" / "s1" / "scenario.json").write_text(json.dumps(
        {"seconds": 1.0, "cpu_seconds": 1.0, "stages": {SCRIPT: {"status": SCRIPT, "seconds": 1}}}))


@pytest.mark.parametrize("inject", [
    _inject_detection_name, _inject_detection_fault_kind, _inject_detection_numbers,
    _inject_metric, _inject_error, _inject_status_and_hash, _inject_stage_name,
    _inject_config, _inject_identity, _inject_figure_name, _inject_sweep])
def test_report_escapes_every_value(setting, capsys, inject):
    """A crafted value in detection.json, the manifest, the sweep files or a figure's
    name appears as text: no script element, no event-handler attribute, every image
    an inline PNG; exit 0 with the one 'wrote' line; only report.html changes."""
    out = setting / "run"
    run(capsys, out)
    inject(out)
    before = snapshot(setting)
    rc, lines = snc(capsys, "report", out)
    assert rc == 0 and len(lines) == 1 and lines[0].startswith("wrote "), lines
    after = snapshot(setting)
    assert {k for k in set(before) | set(after) if before.get(k) != after.get(k)} == {
        "run/report.html"}
    text = (out / "report.html").read_text()
    page = _Page()
    page.feed(text)
    assert "script" not in page.tags
    assert not [a for a in page.attrs if a[1].startswith("on")], page.attrs
    assert all(v.startswith("data:image/png;base64,") for t, k, v in page.attrs
               if t == "img" and k == "src")
    assert "&lt;" in text  # the crafted text is there, escaped
    assert "<script" not in text and "<img src=x" not in text and '" onerror="' not in text


@pytest.mark.parametrize("content", ["[1, 2]", '{"all": [1]}', '{"all": {"per_fault": ["x"]}}',
                                     '"just a string"'])
def test_report_of_malformed_detection_shows_less_not_a_traceback(setting, capsys, content):
    out = setting / "run"
    run(capsys, out)
    (out / "ml").mkdir()
    (out / "ml/detection.json").write_text(content)
    rc, lines = snc(capsys, "report", out)
    assert rc == 0 and len(lines) == 1 and lines[0].startswith("wrote "), lines


def test_report_of_a_folder_with_nothing_usable_is_refused(setting, capsys):
    """detection.json that is not an object, no manifest: exit 2, one line."""
    out = setting / "theirs"
    (out / "ml").mkdir(parents=True)
    (out / "ml/detection.json").write_text("[]")
    assert_refused(capsys, setting, ["report", out], "has no manifest.json")
