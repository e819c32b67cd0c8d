"""A study's storage URL is checked without connecting or creating anything (issue 19)."""

from __future__ import annotations

import pytest

pytest.importorskip("optuna", reason="study storage is optuna's: the tune extra")

from ubot_env.tuning.search import shown_url, storage_problem  # noqa: E402


def test_a_good_sqlite_url_has_no_problem_and_nothing_is_made(tmp_path) -> None:
    assert storage_problem(f"sqlite:///{tmp_path / 'study.db'}") is None
    assert storage_problem("sqlite://", shared=False) is None
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(("url", "words"), [
    ("not a url", "not a database URL"),
    ("foo://host/db", "no database kind 'foo'"),
    ("sqlite://", "in-memory"),
    ("sqlite:///{tmp}/missing/study.db", "does not exist"),
    ("sqlite:///{tmp}", "is a folder"),
    ("sqlite:///{tmp}/text.db", "not an SQLite database"),
])
def test_a_bad_url_is_named_with_why(tmp_path, url, words) -> None:
    (tmp_path / "text.db").write_text("not sqlite")
    assert words in storage_problem(url.format(tmp=tmp_path))


def test_a_password_is_never_shown() -> None:
    assert shown_url("postgresql://user:secret@host/db") == "postgresql://user:***@host/db"
    assert "secret" not in (storage_problem("postgresql://user:secret@host/db") or "")
