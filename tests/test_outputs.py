"""scara_drake.outputs: the rules for writing the user's files (issue 9, rows 3-6, 11)."""

import pytest

from scara_drake.outputs import (
    OutputError,
    check_output_file,
    check_output_folder,
    staged_folder,
    write_atomically,
)

MINE = "mine\n"


def _listing(folder):
    return sorted(p.name for p in folder.iterdir())


def test_check_output_file_rules(tmp_path):
    (tmp_path / "a").write_text(MINE)
    with pytest.raises(OutputError, match="exists"):
        check_output_file(tmp_path / "a", what="--x")
    assert check_output_file(tmp_path / "a", force=True) == tmp_path / "a"
    with pytest.raises(OutputError, match="is a folder"):
        check_output_file(tmp_path, force=True)
    with pytest.raises(OutputError, match="does not exist"):
        check_output_file(tmp_path / "no" / "b")
    with pytest.raises(OutputError, match="is a file"):
        check_output_file(tmp_path / "a" / "b")


def test_atomic_write_leaves_the_old_file_when_the_writer_fails(tmp_path):
    p = tmp_path / "x.txt"
    p.write_text(MINE)
    write_atomically(p, "new\n")
    assert p.read_text() == "new\n"

    class Boom(Exception):
        pass

    with pytest.raises(Boom), staged_folder(tmp_path / "folder") as stage:
        (stage / "half.csv").write_text("1,2")
        raise Boom
    assert _listing(tmp_path) == ["x.txt"]


def test_check_output_folder_names_the_clashes(tmp_path):
    (tmp_path / "notes.txt").write_text(MINE)
    assert check_output_folder(tmp_path, writes=["*.csv"]) == tmp_path
    (tmp_path / "t.csv").write_text(MINE)
    with pytest.raises(OutputError, match=r"t\.csv"):
        check_output_folder(tmp_path, writes=["*.csv"])
    check_output_folder(tmp_path, writes=["*.csv"], force=True)


OLD_BYTES = b"the user's file\r\n\x00\xff\xfe 1,2,3\n"


def test_a_write_failing_part_way_leaves_the_old_file_byte_for_byte(tmp_path):
    """All or nothing: text that cannot be encoded half-way through (a lone surrogate
    after 10 000 good characters) raises, the old file keeps every byte and the folder
    holds no temporary file; a direct write would have truncated the old file to empty."""
    p = tmp_path / "data.csv"
    p.write_bytes(OLD_BYTES)
    text = "1.0,2.0\n" * 1250 + "\ud800" + "3.0,4.0\n" * 1250
    with pytest.raises(UnicodeEncodeError):
        write_atomically(p, text)
    assert p.read_bytes() == OLD_BYTES
    assert _listing(tmp_path) == ["data.csv"]
    with pytest.raises(UnicodeEncodeError):                # the same with a narrow codec
        write_atomically(p, "abc" * 1000 + "\u00e9" + "def", encoding="ascii")
    assert p.read_bytes() == OLD_BYTES
    assert _listing(tmp_path) == ["data.csv"]
    # and a write that succeeds replaces it exactly
    write_atomically(p, b"\x01new\r\n")
    assert p.read_bytes() == b"\x01new\r\n"
    assert _listing(tmp_path) == ["data.csv"]


def test_a_file_writer_raising_after_half_leaves_the_old_file_and_no_temporary(tmp_path):
    """atomic_path for writers that take a file name (savefig, savetxt): one that writes
    half its output and raises leaves the old file byte for byte and nothing else."""
    from scara_drake.outputs import atomic_path

    p = tmp_path / "plot.png"
    p.write_bytes(OLD_BYTES)

    class Half(Exception):
        pass

    with pytest.raises(Half), atomic_path(p) as tmp:
        with open(tmp, "wb") as f:
            f.write(b"\x89PNG half of it")
        raise Half
    assert p.read_bytes() == OLD_BYTES
    assert _listing(tmp_path) == ["plot.png"]
    with atomic_path(p) as tmp:                            # completes: replaced exactly
        tmp.write_bytes(b"\x89PNG whole")
    assert p.read_bytes() == b"\x89PNG whole"
    assert _listing(tmp_path) == ["plot.png"]
