"""The speed benchmark's command: sections, and the Markdown page it writes."""

import pytest

from radar_avoid_gym import perf


def test_markdown_page_holds_the_printout_and_the_command(tmp_path, capsys):
    page = tmp_path / "perf.md"
    assert perf.main(["--quick", "--sections", "resets", "--markdown", str(page)]) == 0
    printed = capsys.readouterr().out
    text = page.read_text()
    assert text.startswith("# Speed, as measured")
    assert "radar-avoid perf --quick --sections resets --markdown" in text
    assert "forest 2D" in text and "target <= 0.3 ms" in text
    # the page holds what was printed, line for line, inside one text block
    body = text.split("```text\n", 1)[1].rsplit("\n```", 1)[0]
    assert body == printed.rstrip()


def test_an_unknown_section_is_refused():
    with pytest.raises(SystemExit):
        perf.main(["--sections", "resets,warp"])
