
import pytest

from flexarm.outputs import staged, write_atomic


def test_staged_moves_all_files_on_success(tmp_path):
    target = tmp_path / "out"
    with staged(target) as stage:
        (stage / "a.csv").write_text("1")
        (stage / "sub").mkdir()
        (stage / "sub" / "b.png").write_bytes(b"x")
    assert (target / "a.csv").read_text() == "1"
    assert (target / "sub" / "b.png").read_bytes() == b"x"
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_staged_writes_nothing_on_failure(tmp_path):
    target = tmp_path / "out"
    with pytest.raises(RuntimeError):
        with staged(target) as stage:
            (stage / "a.csv").write_text("1")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_write_atomic_replaces(tmp_path):
    p = tmp_path / "f.txt"
    write_atomic(p, "one")
    write_atomic(p, b"two")
    assert p.read_text() == "two"
    assert [x.name for x in tmp_path.iterdir()] == ["f.txt"]
