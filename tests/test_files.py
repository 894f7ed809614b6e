"""Writing a file in place of another (aeroio.files.replacing): never half-written, nothing left
behind, a folder in the way said before anything is written."""

import pytest

from aeroio.cli import main
from aeroio.errors import AeroioError
from aeroio.files import replacing


def test_the_new_content_replaces_the_old_only_when_the_block_ends(tmp_path):
    path = tmp_path / "a.json"
    path.write_text("old")
    with replacing(path) as tmp:
        tmp.write_text("new")
        assert path.read_text() == "old"  # not yet
    assert path.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


def test_a_failing_block_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "a.json"
    path.write_text("old")
    with pytest.raises(RuntimeError), replacing(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("disk full")
    assert path.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


def test_a_folder_in_the_way_is_one_line_before_anything_is_written(tmp_path):
    (tmp_path / "out").mkdir()
    with pytest.raises(AeroioError, match="out: is a folder, not a file name"), \
            replacing(tmp_path / "out"):
        pytest.fail("the block must not run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_run_into_a_file_in_the_way_of_its_output_folder_is_one_line(tmp_path, sim_files,
                                                                      capsys):
    (tmp_path / "taken").write_text("the user's")
    for out in ("taken", "taken/sub"):
        assert main(["run", str(sim_files / "f0.h5"), "-o", str(tmp_path / out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"{tmp_path / 'taken'}: is a file, in the way" in err
    assert (tmp_path / "taken").read_text() == "the user's"
