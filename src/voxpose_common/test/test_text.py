"""counted(): the noun's number follows the count."""

from voxpose_common.text import counted


def test_one_is_singular_every_other_count_plural() -> None:
    assert counted(1, "number") == "1 number"
    assert counted(0, "number") == "0 numbers"
    assert counted(3, "frame set") == "3 frame sets"
    assert counted(1, "person", "people") == "1 person" and counted(2, "person", "people") == "2 people"
