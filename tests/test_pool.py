"""repro.store.pool: which command lines start the fork server before the CLI parses them (a head
start only: a wrong guess costs an idle server or no head start, never a different run)."""

from __future__ import annotations

import pytest

from repro.store import pool


@pytest.mark.parametrize("argv, starts", [
    (["run", "{sweep}"], True), (["run", "--out", "runs", "{sweep}"], True), (["run", "{sweep}", "--no-record"], True),
    (["run", "{sweep}", "-j", "1"], False), (["run", "-j1", "{sweep}"], False), (["run", "--jobs=1", "{sweep}"], False),
    (["run", "{sweep}", "--jobs", "2"], True), (["run", "{sweep}", "--executor", "ray"], False),
    (["run", "{single}"], False), (["run", "{single}", "--seeds", "5"], True), (["run", "{single}", "--seeds", "1"], False),
    (["run", "{included}"], True), (["run", "flat-trot"], False), (["run", "terrain-sweep"], True),
    (["run", "no-such-experiment"], False), (["run", "{broken}"], False), (["run", "--jobs", "x", "{sweep}"], False),
    (["report"], False), ([], False),
])  # fmt: skip
def test_which_command_lines_start_the_pool_early(tmp_path, monkeypatch, argv, starts):
    files = {"sweep": "name: a\nsweep:\n  seed: [0, 1]\n", "single": "name: b\nbase: {duration: 1.0}\n",
             "included": "name: c\ninclude: [flat-trot]\n", "broken": "name: [unclosed\n"}  # fmt: skip
    paths = {k: str(tmp_path / f"{k}.yaml") for k in files}
    for k, text in files.items():
        (tmp_path / f"{k}.yaml").write_text(text)
    started = []
    monkeypatch.setattr(pool, "start_fork_server", lambda: started.append(True))
    monkeypatch.setattr("os.cpu_count", lambda: 2)  # a machine with cores for a pool
    got = pool.start_early_for([a.format(**paths) for a in argv])
    assert got == starts and bool(started) == starts
