"""The study's SQLite storage: a write-ahead log that is folded back when the tune ends."""

from __future__ import annotations

import sqlite3

from test_tune import KD1, spec_file  # skips without optuna

from jibsway.cli import main


def test_the_study_is_in_wal_mode_and_its_log_is_gone_after_the_tune(tmp_path):
    spec = spec_file(tmp_path, KD1, trials=3)
    out = tmp_path / "t"
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    con = sqlite3.connect(out / "study.db")
    try:
        assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert con.execute("SELECT COUNT(*) FROM trials").fetchone()[0] == 3
    finally:
        con.close()
    # the log was folded back into study.db: the file alone holds the study
    assert not (out / "study.db-wal").exists() and not (out / "study.db-shm").exists()
    # resumed with more trials, the first three are kept and the new ones added
    spec.write_text(spec.read_text().replace("trials = 3", "trials = 4"))
    assert main(["tune", str(spec), "--out", str(out), "-q"]) == 0
    con = sqlite3.connect(out / "study.db")
    try:
        assert con.execute("SELECT COUNT(*) FROM trials").fetchone()[0] == 4
    finally:
        con.close()


def test_a_linked_log_is_refused_in_one_line(tmp_path, capsys):
    spec = spec_file(tmp_path, KD1, trials=2)
    out = tmp_path / "t"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere"
    (out / "study.db-wal").symlink_to(elsewhere)
    code = main(["tune", str(spec), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "study.db-wal" in err[0]
    assert not elsewhere.exists() and not (out / "study.db").exists()
