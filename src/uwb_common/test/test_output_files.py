"""Output files are whole or absent, and unwritable places are named before any work."""

import pytest

from uwb_common.core.errors import ConfigurationError
from uwb_common.core.output_files import (
    check_writable,
    directory_written_atomically,
    remove_previous_recording,
    write_text_atomically,
    written_atomically,
)


def test_a_writable_place_passes_and_leaves_nothing_behind(tmp_path):
    check_writable(tmp_path / "new" / "report.json", "report")
    assert list((tmp_path / "new").iterdir()) == []


def test_a_path_under_a_file_is_refused_by_name(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ConfigurationError, match=r"cannot write report .*file/report.json"):
        check_writable(tmp_path / "file" / "report.json", "report")


def test_a_directory_is_no_output_file(tmp_path):
    with pytest.raises(ConfigurationError, match="is a directory"):
        check_writable(tmp_path, "report")


def test_a_failed_write_leaves_neither_the_file_nor_a_temporary(tmp_path):
    with pytest.raises(RuntimeError), written_atomically(tmp_path / "out.png") as temporary:
        temporary.write_bytes(b"half")
        raise RuntimeError("disk full")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("name", "suffix"), [("plot.png", ".png"), ("plot", ""), ("archive.tar.gz", ".gz")])
def test_the_temporary_has_the_files_extension_and_no_other(tmp_path, name, suffix):
    """matplotlib picks the format by the name: `replay --plot plot` failed with "Format 'x7k2q'
    is not supported" after the whole run."""
    with written_atomically(tmp_path / name) as temporary:
        assert temporary.suffix == suffix


def test_a_complete_write_replaces_the_file_in_one_step(tmp_path):
    (tmp_path / "report.json").write_text("old")
    write_text_atomically(tmp_path / "report.json", "new")
    assert (tmp_path / "report.json").read_text() == "new" and len(list(tmp_path.iterdir())) == 1


def test_a_directory_output_appears_only_when_complete(tmp_path):
    with directory_written_atomically(tmp_path / "bag") as temporary:
        temporary.mkdir()
        (temporary / "data.mcap").write_bytes(b"x")
        assert not (tmp_path / "bag").exists()
    assert (tmp_path / "bag" / "data.mcap").read_bytes() == b"x"


def test_a_failed_directory_output_leaves_nothing(tmp_path):
    with pytest.raises(OSError), directory_written_atomically(tmp_path / "bag") as temporary:
        temporary.mkdir()
        raise OSError(28, "No space left on device")
    assert list(tmp_path.iterdir()) == []


def test_a_previous_recording_is_removed_and_anything_else_left_alone(tmp_path):
    recording, other = tmp_path / "recording_0", tmp_path / "notes"
    recording.mkdir()
    (recording / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (recording / "recording_0.mcap").write_bytes(b"\x89MCAP0\r\n")
    other.mkdir()
    (other / "thesis.tex").write_text("mine")
    remove_previous_recording(recording)
    remove_previous_recording(other)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["notes"]
    assert (other / "thesis.tex").read_text() == "mine"
